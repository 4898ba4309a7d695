<?xml version="1.0"?>
<!--
  Fetch mobile manipulator: ARCADE's embedded robot description.

  Kinematic and inertial values are the published Fetch facts (fetch_ros 0.8.3 fetch_description);
  geometry is primitive shapes derived by scripts/derive_fetch_collision.py; written for ARCADE.

  * 26 links, 25 joints; names, types, parents, children, origins, axes, limits and damping as published.
    Continuous joints carry no lower/upper (loaders such as urdf-rs then report [0, 0]: treat them as
    unbounded). Fixed joints carry no axis (it has no meaning there).
  * Inertials (mass, centre of mass, inertia) as published, except the two gripper fingers: the published
    finger inertia is singular (ixx 0.002, iyy 0, izz 0), which physics engines reject, so this file uses
    the inertia of a solid cuboid of the finger's size and published mass.
  * Collision: boxes, cylinders and spheres only, no meshes. Each link's collision is one or several
    primitives (the mesh cut by planes into parts, one primitive per part); their union contains
    every point of that link's Fetch collision mesh with at least 1 mm to spare (rounded outwards to
    0.1 mm); the check mode of scripts/derive_fetch_collision.py verifies this against the meshes.
    The comment above each link's collision gives the count and the union / convex-hull volume ratio.
    Visuals are one primitive per link (the single-primitive cover of the same mesh, coarser than the
    collision geometry). Camera frames have neither geometry nor mass.
-->
<robot name="fetch">

  <!-- ===== Mobile base: root link, drive wheels, emergency-stop button, base laser scanner ===== -->

  <link name="base_link">
    <inertial>
      <origin xyz="-0.0036 0 0.0014" rpy="0 0 0"/>
      <mass value="70.1294"/>
      <inertia ixx="1.225" ixy="0.0099" ixz="0.0062" iyy="1.2853" iyz="-0.0034" izz="0.987"/>
    </inertial>
    <!-- 1 primitive covering base_link_collision.STL; 1.102 x its hull volume -->
    <visual>
      <origin xyz="-0.0006 0 0.1795" rpy="0 0 0"/>
      <geometry><cylinder radius="0.2882" length="0.361"/></geometry>
      <material name="arcade_dark"><color rgba="0.30 0.31 0.33 1"/></material>
    </visual>
    <collision>
      <origin xyz="-0.0006 0 0.1795" rpy="0 0 0"/>
      <geometry><cylinder radius="0.2882" length="0.361"/></geometry>
    </collision>
  </link>

  <joint name="r_wheel_joint" type="continuous">
    <parent link="base_link"/>
    <child link="r_wheel_link"/>
    <origin xyz="0.0012914 -0.18738 0.055325" rpy="-6.123e-17 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="8.85" velocity="17.4"/>
  </joint>
  <link name="r_wheel_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="4.3542"/>
      <inertia ixx="0.0045" ixy="0" ixz="0" iyy="0.005" iyz="0" izz="0.0045"/>
    </inertial>
    <!-- 1 primitive covering r_wheel_link_collision.STL and r_wheel_link.STL; 1.313 x its hull volume (union) -->
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.0614"/></geometry>
      <material name="arcade_black"><color rgba="0.08 0.08 0.08 1"/></material>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.0614"/></geometry>
    </collision>
  </link>

  <joint name="l_wheel_joint" type="continuous">
    <parent link="base_link"/>
    <child link="l_wheel_link"/>
    <origin xyz="0.0012914 0.18738 0.055325" rpy="-6.123e-17 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="8.85" velocity="17.4"/>
  </joint>
  <link name="l_wheel_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="4.3542"/>
      <inertia ixx="0.0045" ixy="0" ixz="0" iyy="0.005" iyz="0" izz="0.0045"/>
    </inertial>
    <!-- 1 primitive covering l_wheel_link_collision.STL and l_wheel_link.STL; 1.313 x its hull volume (union) -->
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.0614"/></geometry>
      <material name="arcade_black"><color rgba="0.08 0.08 0.08 1"/></material>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.0614"/></geometry>
    </collision>
  </link>

  <joint name="estop_joint" type="fixed">
    <parent link="base_link"/>
    <child link="estop_link"/>
    <origin xyz="-0.12465 0.23892 0.31127" rpy="1.5708 0 0"/>
  </joint>
  <link name="estop_link">
    <inertial>
      <origin xyz="0.002434512737072 -0.00330608315239905 0.00665139196650039" rpy="0 0 0"/>
      <mass value="0.00196130439134723"/>
      <inertia ixx="3.02810026604417e-07" ixy="-1.5862023118056e-08" ixz="3.16561396557437e-08" iyy="2.93322917127605e-07" iyz="-4.28833522751273e-08" izz="2.28513272627183e-07"/>
    </inertial>
    <!-- 1 primitive covering estop_link.STL; 1.516 x its hull volume (union) -->
    <visual>
      <origin xyz="0.0033 -0.0051 0.0106" rpy="0 0.5289 -0.9713"/>
      <geometry><cylinder radius="0.0171" length="0.0454"/></geometry>
      <material name="arcade_red"><color rgba="0.80 0.05 0.05 1"/></material>
    </visual>
    <collision>
      <origin xyz="0.0033 -0.0051 0.0106" rpy="0 0.5289 -0.9713"/>
      <geometry><cylinder radius="0.0171" length="0.0454"/></geometry>
    </collision>
  </link>

  <joint name="laser_joint" type="fixed">
    <parent link="base_link"/>
    <child link="laser_link"/>
    <origin xyz="0.235 0 0.2878" rpy="3.14159265359 0 0"/>
  </joint>
  <link name="laser_link">
    <inertial>
      <origin xyz="-0.0306228970175641 0.0007091682908278 0.0551974119471302" rpy="0 0 0"/>
      <mass value="0.00833634573995571"/>
      <inertia ixx="1.01866461240801e-06" ixy="-5.88447626567756e-08" ixz="7.83857244757914e-08" iyy="5.10039589974707e-07" iyz="-7.12664289617235e-09" izz="1.28270671527309e-06"/>
    </inertial>
    <!-- 2 primitives covering laser_link.STL; 0.933 x its hull volume (union) -->
    <visual>
      <origin xyz="-0.0089 0 0.0507" rpy="0 0.1605 0"/>
      <geometry><box size="0.0802 0.0398 0.0216"/></geometry>
      <material name="arcade_dark"><color rgba="0.30 0.31 0.33 1"/></material>
    </visual>
    <collision>
      <origin xyz="-0.0316 0 0.0535" rpy="0 0 0"/>
      <geometry><box size="0.0334 0.0398 0.0184"/></geometry>
    </collision>
    <collision>
      <origin xyz="0.028 0.012 0.0357" rpy="0 0 0.1607"/>
      <geometry><box size="0.0022 0.0026 0.0038"/></geometry>
    </collision>
  </link>

  <!-- ===== Torso: fixed column, lifting torso (prismatic, 0 to 0.38615 m), the two bellows covers ===== -->

  <joint name="torso_fixed_joint" type="fixed">
    <parent link="base_link"/>
    <child link="torso_fixed_link"/>
    <origin xyz="-0.086875 0 0.377425" rpy="-6.12303176911189e-17 0 0"/>
  </joint>
  <link name="torso_fixed_link">
    <inertial>
      <origin xyz="-0.0722 0.0057 0.2656" rpy="0 0 0"/>
      <mass value="13.2775"/>
      <inertia ixx="0.3861" ixy="0.0015" ixz="-0.0102" iyy="0.3388" iyz="0.0117" izz="0.1018"/>
    </inertial>
    <!-- 1 primitive covering torso_fixed_link.STL; 1.102 x its hull volume (union) -->
    <visual>
      <origin xyz="-0.1002 0 0.2124" rpy="0 0 0"/>
      <geometry><box size="0.1384 0.3128 0.464"/></geometry>
      <material name="arcade_blue"><color rgba="0.15 0.45 0.75 1"/></material>
    </visual>
    <collision>
      <origin xyz="-0.1002 0 0.2124" rpy="0 0 0"/>
      <geometry><box size="0.1384 0.3128 0.464"/></geometry>
    </collision>
  </link>

  <joint name="torso_lift_joint" type="prismatic">
    <parent link="base_link"/>
    <child link="torso_lift_link"/>
    <origin xyz="-0.086875 0 0.37743" rpy="-6.123e-17 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0" upper="0.38615" effort="450" velocity="0.1"/>
    <dynamics damping="100"/>
  </joint>
  <link name="torso_lift_link">
    <inertial>
      <origin xyz="-0.0013 -0.0009 0.2935" rpy="0 0 0"/>
      <mass value="10.7796"/>
      <inertia ixx="0.3354" ixy="0" ixz="-0.0162" iyy="0.3354" iyz="-0.0006" izz="0.0954"/>
    </inertial>
    <!-- 3 primitives covering torso_lift_link_collision.STL; 1.033 x its hull volume -->
    <visual>
      <origin xyz="-0.0681 0 0.3157" rpy="0 0 0"/>
      <geometry><box size="0.2364 0.3438 0.5766"/></geometry>
      <material name="arcade_light"><color rgba="0.88 0.88 0.86 1"/></material>
    </visual>
    <visual>
      <origin xyz="0.1103 0 0.2416" rpy="0 0 0"/>
      <geometry><box size="0.1246 0.1062 0.1222"/></geometry>
      <material name="arcade_light"><color rgba="0.88 0.88 0.86 1"/></material>
    </visual>
    <visual>
      <origin xyz="0.0911 0 0.5392" rpy="0 0 0"/>
      <geometry><box size="0.0862 0.162 0.1298"/></geometry>
      <material name="arcade_light"><color rgba="0.88 0.88 0.86 1"/></material>
    </visual>
    <collision>
      <origin xyz="-0.0681 0 0.3157" rpy="0 0 0"/>
      <geometry><box size="0.2364 0.3438 0.5766"/></geometry>
    </collision>
    <collision>
      <origin xyz="0.1103 0 0.2416" rpy="0 0 0"/>
      <geometry><box size="0.1246 0.1062 0.1222"/></geometry>
    </collision>
    <collision>
      <origin xyz="0.0911 0 0.5392" rpy="0 0 0"/>
      <geometry><box size="0.0862 0.162 0.1298"/></geometry>
    </collision>
  </link>

  <joint name="bellows_joint" type="prismatic">
    <parent link="torso_lift_link"/>
    <child link="bellows_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="0" upper="0.4" effort="5" velocity="0.1"/>
  </joint>
  <link name="bellows_link">
    <inertial>
      <origin xyz="0.0191320000286228 -1.67219873481315e-16 -0.134861625443387" rpy="0 0 0"/>
      <mass value="0.169374038216602"/>
      <inertia ixx="0.00331159128762117" ixy="-8.9230964321455e-18" ixz="-5.38622201018293e-08" iyy="0.00174447292786627" iyz="-8.06964979976371e-17" izz="0.00169417568121457"/>
    </inertial>
    <!-- 1 primitive covering bellows_link_collision.STL and bellows_link.STL; 1.101 x its hull volume (union) -->
    <visual>
      <origin xyz="0.005 0 -0.1349" rpy="0 0 0"/>
      <geometry><box size="0.0786 0.3008 0.329"/></geometry>
      <material name="arcade_black"><color rgba="0.08 0.08 0.08 1"/></material>
    </visual>
    <collision>
      <origin xyz="0.005 0 -0.1349" rpy="0 0 0"/>
      <geometry><box size="0.0786 0.3008 0.329"/></geometry>
    </collision>
  </link>

  <joint name="bellows_joint2" type="fixed">
    <parent link="torso_lift_link"/>
    <child link="bellows_link2"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="bellows_link2">
    <inertial>
      <origin xyz="0.0191320000286228 -1.67219873481315e-16 -0.134861625443387" rpy="0 0 0"/>
      <mass value="0.169374038216602"/>
      <inertia ixx="0.00331159128762117" ixy="-8.9230964321455e-18" ixz="-5.38622201018293e-08" iyy="0.00174447292786627" iyz="-8.06964979976371e-17" izz="0.00169417568121457"/>
    </inertial>
    <!-- 1 primitive covering bellows_link_collision.STL and bellows_link.STL; 1.101 x its hull volume (union) -->
    <visual>
      <origin xyz="0.005 0 -0.1349" rpy="0 0 0"/>
      <geometry><box size="0.0786 0.3008 0.329"/></geometry>
      <material name="arcade_black"><color rgba="0.08 0.08 0.08 1"/></material>
    </visual>
    <collision>
      <origin xyz="0.005 0 -0.1349" rpy="0 0 0"/>
      <geometry><box size="0.0786 0.3008 0.329"/></geometry>
    </collision>
  </link>

  <!-- ===== Head: pan, tilt, RGB-D camera frames (frames only: no mass, no geometry) ===== -->

  <joint name="head_pan_joint" type="revolute">
    <parent link="torso_lift_link"/>
    <child link="head_pan_link"/>
    <origin xyz="0.053125 0 0.603001417713939" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.57" upper="1.57" effort="0.32" velocity="1.57"/>
  </joint>
  <link name="head_pan_link">
    <inertial>
      <origin xyz="0.0321 0.0161 0.039" rpy="0 0 0"/>
      <mass value="2.2556"/>
      <inertia ixx="0.0129" ixy="0.0002" ixz="0.0007" iyy="0.0095" iyz="0" izz="0.0184"/>
    </inertial>
    <!-- 4 primitives covering head_pan_link_collision.STL; 1.259 x its hull volume (union) -->
    <visual>
      <origin xyz="0.0363 0 0.055" rpy="0 0 0"/>
      <geometry><box size="0.3244 0.2882 0.1182"/></geometry>
      <material name="arcade_dark"><color rgba="0.30 0.31 0.33 1"/></material>
    </visual>
    <collision>
      <origin xyz="-0.0846 0 0.0422" rpy="0 0 0"/>
      <geometry><box size="0.0828 0.2472 0.0926"/></geometry>
    </collision>
    <collision>
      <origin xyz="-0.004 0 0.0545" rpy="0 0 0"/>
      <geometry><box size="0.0828 0.2882 0.1172"/></geometry>
    </collision>
    <collision>
      <origin xyz="0.0766 0 0.055" rpy="0 0 0"/>
      <geometry><box size="0.0828 0.2882 0.1182"/></geometry>
    </collision>
    <collision>
      <origin xyz="0.1572 0 0.0568" rpy="0 0 0"/>
      <geometry><box size="0.0826 0.2882 0.1144"/></geometry>
    </collision>
  </link>

  <joint name="head_tilt_joint" type="revolute">
    <parent link="head_pan_link"/>
    <child link="head_tilt_link"/>
    <origin xyz="0.14253 0 0.057999" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.76" upper="1.45" effort="0.68" velocity="1.57"/>
  </joint>
  <link name="head_tilt_link">
    <inertial>
      <origin xyz="0.0081 0.0025 0.0113" rpy="0 0 0"/>
      <mass value="0.9087"/>
      <inertia ixx="0.0061" ixy="0" ixz="0.0002" iyy="0.0014" iyz="-0.0001" izz="0.0061"/>
    </inertial>
    <!-- 1 primitive covering head_tilt_link_collision.STL; 1.263 x its hull volume (union) -->
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.112 0.212 0.1122"/></geometry>
      <material name="arcade_blue"><color rgba="0.15 0.45 0.75 1"/></material>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.112 0.212 0.1122"/></geometry>
    </collision>
  </link>

  <joint name="head_camera_joint" type="fixed">
    <parent link="head_tilt_link"/>
    <child link="head_camera_link"/>
    <origin xyz="0.055 0 0.0225" rpy="0 0 0"/>
  </joint>
  <link name="head_camera_link"/>

  <joint name="head_camera_rgb_joint" type="fixed">
    <parent link="head_camera_link"/>
    <child link="head_camera_rgb_frame"/>
    <origin xyz="0 0.02 0" rpy="0 0 0"/>
  </joint>
  <link name="head_camera_rgb_frame"/>

  <joint name="head_camera_rgb_optical_joint" type="fixed">
    <parent link="head_camera_rgb_frame"/>
    <child link="head_camera_rgb_optical_frame"/>
    <origin xyz="0 0 0" rpy="-1.57079632679 0 -1.57079632679"/>
  </joint>
  <link name="head_camera_rgb_optical_frame"/>

  <joint name="head_camera_depth_joint" type="fixed">
    <parent link="head_camera_link"/>
    <child link="head_camera_depth_frame"/>
    <origin xyz="0 0.045 0" rpy="0 0 0"/>
  </joint>
  <link name="head_camera_depth_frame"/>

  <joint name="head_camera_depth_optical_joint" type="fixed">
    <parent link="head_camera_depth_frame"/>
    <child link="head_camera_depth_optical_frame"/>
    <origin xyz="0 0 0" rpy="-1.57079632679 0 -1.57079632679"/>
  </joint>
  <link name="head_camera_depth_optical_frame"/>

  <!-- ===== Arm: seven joints, torso to wrist (the three roll joints are continuous) ===== -->

  <joint name="shoulder_pan_joint" type="revolute">
    <parent link="torso_lift_link"/>
    <child link="shoulder_pan_link"/>
    <origin xyz="0.119525 0 0.34858" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.6056" upper="1.6056" effort="33.82" velocity="1.256"/>
    <dynamics damping="1"/>
  </joint>
  <link name="shoulder_pan_link">
    <inertial>
      <origin xyz="0.0927 -0.0056 0.0564" rpy="0 0 0"/>
      <mass value="2.5587"/>
      <inertia ixx="0.0043" ixy="-0.0001" ixz="0.001" iyy="0.0087" iyz="-0.0001" izz="0.0087"/>
    </inertial>
    <!-- 5 primitives covering shoulder_pan_link_collision.STL; 1.470 x its hull volume (union) -->
    <visual>
      <origin xyz="0.0522 -0.0163 0.0377" rpy="0 -0.4864 -0.3021"/>
      <geometry><box size="0.271 0.1062 0.151"/></geometry>
      <material name="arcade_light"><color rgba="0.88 0.88 0.86 1"/></material>
    </visual>
    <collision>
      <origin xyz="-0.0291 -0.0004 0.019" rpy="0 0 0"/>
      <geometry><box size="0.048 0.1062 0.1362"/></geometry>
    </collision>
    <collision>
      <origin xyz="0.0168 -0.0074 0.0337" rpy="0 0 0"/>
      <geometry><box size="0.048 0.121 0.1656"/></geometry>
    </collision>
    <collision>
      <origin xyz="0.0627 -0.0162 0.0362" rpy="0 0 0"/>
      <geometry><box size="0.048 0.1188 0.1706"/></geometry>
    </collision>
    <collision>
      <origin xyz="0.1086 -0.0234 0.0461" rpy="0 0 0"/>
      <geometry><box size="0.048 0.1044 0.1508"/></geometry>
    </collision>
    <collision>
      <origin xyz="0.1545 -0.0306 0.0586" rpy="0 0 0"/>
      <geometry><box size="0.048 0.09 0.1224"/></geometry>
    </collision>
  </link>

  <joint name="shoulder_lift_joint" type="revolute">
    <parent link="shoulder_pan_link"/>
    <child link="shoulder_lift_link"/>
    <origin xyz="0.117 0 0.0599999999999999" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.221" upper="1.518" effort="131.76" velocity="1.454"/>
    <dynamics damping="1"/>
  </joint>
  <link name="shoulder_lift_link">
    <inertial>
      <origin xyz="0.1432 0.0072 -0.0001" rpy="0 0 0"/>
      <mass value="2.6615"/>
      <inertia ixx="0.0028" ixy="-0.0021" ixz="0" iyy="0.0111" iyz="0" izz="0.0112"/>
    </inertial>
    <!-- 3 primitives covering shoulder_lift_link_collision.STL; 1.389 x its hull volume (union) -->
    <visual>
      <origin xyz="0.0573 0.0136 0" rpy="0 0 -0.1567"/>
      <geometry><box size="0.2478 0.113 0.1214"/></geometry>
      <material name="arcade_blue"><color rgba="0.15 0.45 0.75 1"/></material>
    </visual>
    <collision>
      <origin xyz="-0.0213 0.0236 0" rpy="0 0 0"/>
      <geometry><box size="0.0794 0.096 0.1214"/></geometry>
    </collision>
    <collision>
      <origin xyz="0.056 0.0124 0" rpy="0 0 0"/>
      <geometry><box size="0.0794 0.1184 0.1204"/></geometry>
    </collision>
    <collision>
      <origin xyz="0.1333 0.0097 0" rpy="0 1.5707963268 0"/>
      <geometry><cylinder radius="0.0628" length="0.0796"/></geometry>
    </collision>
  </link>

  <joint name="upperarm_roll_joint" type="continuous">
    <parent link="shoulder_lift_link"/>
    <child link="upperarm_roll_link"/>
    <origin xyz="0.219 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit effort="76.94" velocity="1.571"/>
    <dynamics damping="5"/>
  </joint>
  <link name="upperarm_roll_link">
    <inertial>
      <origin xyz="0.1165 0.0014 0" rpy="0 0 0"/>
      <mass value="2.3311"/>
      <inertia ixx="0.0019" ixy="-0.0001" ixz="0" iyy="0.0045" iyz="0" izz="0.0047"/>
    </inertial>
    <!-- 3 primitives covering upperarm_roll_link_collision.STL; 1.353 x its hull volume (union) -->
    <visual>
      <origin xyz="0.0672 -0.0123 0" rpy="0 0 -0.1346"/>
      <geometry><box size="0.2478 0.1118 0.1062"/></geometry>
      <material name="arcade_light"><color rgba="0.88 0.88 0.86 1"/></material>
    </visual>
    <collision>
      <origin xyz="-0.0092 -0.0079 0" rpy="0 1.5707963268 0"/>
      <geometry><cylinder radius="0.061" length="0.0798"/></geometry>
    </collision>
    <collision>
      <origin xyz="0.0685 -0.0129 0" rpy="0 0 0"/>
      <geometry><box size="0.0798 0.1174 0.1062"/></geometry>
    </collision>
    <collision>
      <origin xyz="0.1462 -0.0234 0" rpy="0 0 0"/>
      <geometry><box size="0.0798 0.0964 0.1062"/></geometry>
    </collision>
  </link>

  <joint name="elbow_flex_joint" type="revolute">
    <parent link="upperarm_roll_link"/>
    <child link="elbow_flex_link"/>
    <origin xyz="0.133 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.251" upper="2.251" effort="66.18" velocity="1.521"/>
    <dynamics damping="1"/>
  </joint>
  <link name="elbow_flex_link">
    <inertial>
      <origin xyz="0.1279 0.0073 0" rpy="0 0 0"/>
      <mass value="2.1299"/>
      <inertia ixx="0.0024" ixy="-0.0016" ixz="0" iyy="0.0082" iyz="0" izz="0.0084"/>
    </inertial>
    <!-- 3 primitives covering elbow_flex_link_collision.STL; 1.375 x its hull volume (union) -->
    <visual>
      <origin xyz="0.06 0.0192 0" rpy="0 1.5707963268 -0.2066"/>
      <geometry><cylinder radius="0.061" length="0.2374"/></geometry>
      <material name="arcade_blue"><color rgba="0.15 0.45 0.75 1"/></material>
    </visual>
    <collision>
      <origin xyz="-0.0157 0.0239 0" rpy="0 0 0"/>
      <geometry><box size="0.0748 0.0954 0.106"/></geometry>
    </collision>
    <collision>
      <origin xyz="0.057 0.0117 0" rpy="0 0 0"/>
      <geometry><box size="0.0748 0.1198 0.106"/></geometry>
    </collision>
    <collision>
      <origin xyz="0.1297 0.0079 0" rpy="0 1.5707963268 0"/>
      <geometry><cylinder radius="0.061" length="0.0748"/></geometry>
    </collision>
  </link>

  <joint name="forearm_roll_joint" type="continuous">
    <parent link="elbow_flex_link"/>
    <child link="forearm_roll_link"/>
    <origin xyz="0.197 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit effort="29.35" velocity="1.571"/>
    <dynamics damping="5"/>
  </joint>
  <link name="forearm_roll_link">
    <inertial>
      <origin xyz="0.1097 -0.0266 0" rpy="0 0 0"/>
      <mass value="1.6563"/>
      <inertia ixx="0.0016" ixy="-0.0003" ixz="0" iyy="0.003" iyz="0" izz="0.0035"/>
    </inertial>
    <!-- 6 primitives covering forearm_roll_link_collision.STL; 1.433 x its hull volume (union) -->
    <visual>
      <origin xyz="0.0618 -0.0343 0" rpy="0 1.5707963268 -0.4266"/>
      <geometry><cylinder radius="0.0563" length="0.2444"/></geometry>
      <material name="arcade_light"><color rgba="0.88 0.88 0.86 1"/></material>
    </visual>
    <collision>
      <origin xyz="-0.0146 -0.0072 0" rpy="0 1.5707963268 0"/>
      <geometry><cylinder radius="0.0603" length="0.037"/></geometry>
    </collision>
    <collision>
      <origin xyz="0.0201 -0.0118 0" rpy="0 0 0"/>
      <geometry><box size="0.0368 0.1294 0.1062"/></geometry>
    </collision>
    <collision>
      <origin xyz="0.0549 -0.0293 0" rpy="0 1.5707963268 0"/>
      <geometry><cylinder radius="0.063" length="0.037"/></geometry>
    </collision>
    <collision>
      <origin xyz="0.0896 -0.0381 0" rpy="0 0 0"/>
      <geometry><box size="0.0368 0.1 0.1062"/></geometry>
    </collision>
    <collision>
      <origin xyz="0.1244 -0.0489 0" rpy="0 0 0"/>
      <geometry><box size="0.037 0.0784 0.1062"/></geometry>
    </collision>
    <collision>
      <origin xyz="0.1591 -0.0597 0" rpy="0 0 0"/>
      <geometry><box size="0.0368 0.0568 0.1"/></geometry>
    </collision>
  </link>

  <joint name="wrist_flex_joint" type="revolute">
    <parent link="forearm_roll_link"/>
    <child link="wrist_flex_link"/>
    <origin xyz="0.1245 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.16" upper="2.16" effort="25.7" velocity="2.268"/>
    <dynamics damping="1"/>
  </joint>
  <link name="wrist_flex_link">
    <inertial>
      <origin xyz="0.0882 0.0009 -0.0001" rpy="0 0 0"/>
      <mass value="1.725"/>
      <inertia ixx="0.0018" ixy="-0.0001" ixz="0" iyy="0.0042" iyz="0" izz="0.0042"/>
    </inertial>
    <!-- 1 primitive covering wrist_flex_link_collision.STL; 1.252 x its hull volume (union) -->
    <visual>
      <origin xyz="0.0322 0.0065 0" rpy="0 0 0"/>
      <geometry><box size="0.1706 0.1232 0.1062"/></geometry>
      <material name="arcade_blue"><color rgba="0.15 0.45 0.75 1"/></material>
    </visual>
    <collision>
      <origin xyz="0.0322 0.0065 0" rpy="0 0 0"/>
      <geometry><box size="0.1706 0.1232 0.1062"/></geometry>
    </collision>
  </link>

  <joint name="wrist_roll_joint" type="continuous">
    <parent link="wrist_flex_link"/>
    <child link="wrist_roll_link"/>
    <origin xyz="0.1385 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit effort="7.36" velocity="2.268"/>
    <dynamics damping="5"/>
  </joint>
  <link name="wrist_roll_link">
    <inertial>
      <origin xyz="0.0095 0.0004 -0.0002" rpy="0 0 0"/>
      <mass value="0.1354"/>
      <inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.0001" iyz="0" izz="0.0001"/>
    </inertial>
    <!-- 1 primitive covering wrist_roll_link_collision.STL; 1.228 x its hull volume (union) -->
    <visual>
      <origin xyz="-0.0017 0 0" rpy="0 1.5707963268 0"/>
      <geometry><cylinder radius="0.0531" length="0.0448"/></geometry>
      <material name="arcade_light"><color rgba="0.88 0.88 0.86 1"/></material>
    </visual>
    <collision>
      <origin xyz="-0.0017 0 0" rpy="0 1.5707963268 0"/>
      <geometry><cylinder radius="0.0531" length="0.0448"/></geometry>
    </collision>
  </link>

  <!-- ===== Gripper: palm 0.16645 m along wrist_roll x; fingers slide 0 (closed) to 0.05 m ===== -->

  <joint name="gripper_axis" type="fixed">
    <parent link="wrist_roll_link"/>
    <child link="gripper_link"/>
    <origin xyz="0.16645 0 0" rpy="0 0 0"/>
  </joint>
  <link name="gripper_link">
    <inertial>
      <origin xyz="-0.09 -0.0001 -0.0017" rpy="0 0 0"/>
      <mass value="1.5175"/>
      <inertia ixx="0.0013" ixy="0" ixz="0" iyy="0.0019" iyz="0" izz="0.0024"/>
    </inertial>
    <!-- 1 primitive covering gripper_link.STL; 1.183 x its hull volume -->
    <visual>
      <origin xyz="-0.093 0 -0.0001" rpy="0 0 0"/>
      <geometry><box size="0.124 0.1282 0.0816"/></geometry>
      <material name="arcade_dark"><color rgba="0.30 0.31 0.33 1"/></material>
    </visual>
    <collision>
      <origin xyz="-0.093 0 -0.0001" rpy="0 0 0"/>
      <geometry><box size="0.124 0.1282 0.0816"/></geometry>
    </collision>
  </link>

  <joint name="r_gripper_finger_joint" type="prismatic">
    <parent link="gripper_link"/>
    <child link="r_gripper_finger_link"/>
    <origin xyz="0 0.015425 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="0.05" effort="60" velocity="0.05"/>
    <dynamics damping="100"/>
  </joint>
  <link name="r_gripper_finger_link">
    <!-- inertia: solid cuboid of the finger pad (60 x 14.3 x 26.3 mm, the published mass);
         the published value (ixx 0.002, iyy 0, izz 0) is singular and fails the triangle inequality -->
    <inertial>
      <origin xyz="-0.01 0 0" rpy="0 0 0"/>
      <mass value="0.0798"/>
      <inertia ixx="5.96e-06" ixy="0" ixz="0" iyy="2.854e-05" iyz="0" izz="2.53e-05"/>
    </inertial>
    <!-- 1 primitive covering r_gripper_finger_link.STL placed at y=+0.101425; 1.297 x its hull volume (union) -->
    <visual>
      <origin xyz="0.001 -0.0086 0" rpy="0 0 0"/>
      <geometry><box size="0.062 0.0164 0.0284"/></geometry>
      <material name="arcade_dark"><color rgba="0.30 0.31 0.33 1"/></material>
    </visual>
    <collision>
      <origin xyz="0.001 -0.0086 0" rpy="0 0 0"/>
      <geometry><box size="0.062 0.0164 0.0284"/></geometry>
    </collision>
  </link>

  <joint name="l_gripper_finger_joint" type="prismatic">
    <parent link="gripper_link"/>
    <child link="l_gripper_finger_link"/>
    <origin xyz="0 -0.015425 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0" upper="0.05" effort="60" velocity="0.05"/>
    <dynamics damping="100"/>
  </joint>
  <link name="l_gripper_finger_link">
    <!-- inertia: solid cuboid of the finger pad (60 x 14.3 x 26.3 mm, the published mass);
         the published value (ixx 0.002, iyy 0, izz 0) is singular and fails the triangle inequality -->
    <inertial>
      <origin xyz="-0.01 0 0" rpy="0 0 0"/>
      <mass value="0.0798"/>
      <inertia ixx="5.96e-06" ixy="0" ixz="0" iyy="2.854e-05" iyz="0" izz="2.53e-05"/>
    </inertial>
    <!-- 1 primitive covering l_gripper_finger_link.STL placed at y=-0.101425; 1.297 x its hull volume (union) -->
    <visual>
      <origin xyz="0.001 0.0086 0" rpy="0 0 0"/>
      <geometry><box size="0.062 0.0164 0.0284"/></geometry>
      <material name="arcade_dark"><color rgba="0.30 0.31 0.33 1"/></material>
    </visual>
    <collision>
      <origin xyz="0.001 0.0086 0" rpy="0 0 0"/>
      <geometry><box size="0.062 0.0164 0.0284"/></geometry>
    </collision>
  </link>
</robot>
