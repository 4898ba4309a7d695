//! The embedded Fetch robot and its planning groups.
//!
//! `assets/fetch.urdf` is ARCADE's own description of the Fetch mobile
//! manipulator: the published kinematic and inertial facts of Fetch
//! (fetch_ros 0.8.3, `fetch_description`) with primitive collision shapes that
//! cover each link's collision mesh (see `assets/README.md`). The official
//! description, or any other URDF, can be loaded by path instead; the same
//! group definitions apply to any robot that has Fetch's joint names.
//!
//! Acceleration limits are not part of URDF 1.0; the values below are those
//! of Fetch's MoveIt configuration (`fetch_moveit_config/config/joint_limits.yaml`,
//! fetch_ros 0.8.3), in rad/s^2 and m/s^2.

use crate::chain::GroupSpec;
use crate::error::Result;
use crate::robot::{LoadOptions, Robot};

/// The embedded URDF text.
pub const FETCH_URDF: &str = include_str!("../assets/fetch.urdf");

/// Fetch's seven arm joints, shoulder to wrist.
pub const FETCH_ARM_JOINTS: [&str; 7] = [
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "upperarm_roll_joint",
    "elbow_flex_joint",
    "forearm_roll_joint",
    "wrist_flex_joint",
    "wrist_roll_joint",
];

/// The torso joint (prismatic, 0 to 0.38615 m).
pub const FETCH_TORSO_JOINT: &str = "torso_lift_joint";

/// The finger joints (prismatic, 0 closed to 0.05 m each; the opening is twice the value).
pub const FETCH_FINGER_JOINTS: [&str; 2] = ["l_gripper_finger_joint", "r_gripper_finger_joint"];

/// Acceleration limits from Fetch's MoveIt configuration.
pub const FETCH_ACCELERATION_LIMITS: [(&str, f64); 8] = [
    ("torso_lift_joint", 0.5),
    ("shoulder_pan_joint", 1.5),
    ("shoulder_lift_joint", 1.0),
    ("upperarm_roll_joint", 1.5),
    ("elbow_flex_joint", 1.5),
    ("forearm_roll_joint", 1.5),
    ("wrist_flex_joint", 2.5),
    ("wrist_roll_joint", 2.5),
];

/// Loads the embedded Fetch.
pub fn fetch() -> Result<Robot> {
    let mut robot =
        Robot::from_urdf_str(FETCH_URDF, "embedded Fetch", None, &LoadOptions::default())?;
    apply_fetch_acceleration_limits(&mut robot)?;
    Ok(robot)
}

/// The robot a user names: the URDF at `path` (with Fetch's acceleration limits
/// when it has Fetch's joints), or the embedded Fetch when `path` is `None`.
pub fn load_robot(path: Option<&std::path::Path>, options: &LoadOptions) -> Result<Robot> {
    match path {
        None => fetch(),
        Some(p) => {
            let mut robot = Robot::from_urdf_file(p, options)?;
            if is_fetch_like(&robot) {
                apply_fetch_acceleration_limits(&mut robot)?;
            }
            Ok(robot)
        }
    }
}

/// Whether `robot` has Fetch's arm and torso joints (so the Fetch groups apply).
pub fn is_fetch_like(robot: &Robot) -> bool {
    FETCH_ARM_JOINTS
        .iter()
        .chain(std::iter::once(&FETCH_TORSO_JOINT))
        .all(|n| robot.joint_index(n).is_ok())
        && robot.link_index("base_link").is_ok()
        && robot.link_index("gripper_link").is_ok()
}

/// Sets the MoveIt acceleration limits on the joints of a Fetch-like robot that lack one.
pub fn apply_fetch_acceleration_limits(robot: &mut Robot) -> Result<()> {
    for (name, a) in FETCH_ACCELERATION_LIMITS {
        if let Ok(i) = robot.joint_index(name)
            && robot.joints[i].limits.acceleration.is_none()
        {
            robot.set_acceleration_limit(name, a)?;
        }
    }
    Ok(())
}

/// Fetch's groups: `arm` (7 joints; the torso is held) and `arm_with_torso` (8),
/// from `base_link` to `tip` (`gripper_link` or `wrist_roll_link`).
pub fn fetch_group(name: &str, tip: &str) -> Option<GroupSpec> {
    let mut joints: Vec<String> = FETCH_ARM_JOINTS.iter().map(|s| (*s).to_owned()).collect();
    match name {
        "arm" => {}
        "arm_with_torso" => joints.insert(0, FETCH_TORSO_JOINT.to_owned()),
        _ => return None,
    }
    Some(GroupSpec {
        name: name.to_owned(),
        base_link: "base_link".to_owned(),
        tip_link: tip.to_owned(),
        joints: Some(joints),
    })
}
