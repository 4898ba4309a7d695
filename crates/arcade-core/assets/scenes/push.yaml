# ARCADE scene (docs/scene_format.md): Push.
# Frame: Fetch's base_link (x forward, z up, metres); quaternions w, x, y, z.
# The gripper pushes the 5 cm cube along the table to the goal (the cube's centre).
name: push
frame: base_link
objects:
  - name: table
    shape: {type: box, size: [0.6, 1.2, 0.7]}
    position: [0.85, 0.0, 0.35]
    orientation_wxyz: [1.0, 0.0, 0.0, 0.0]
    task_object: false
  - name: cube
    shape: {type: box, size: [0.05, 0.05, 0.05]}
    position: [0.70, 0.15, 0.725]
    orientation_wxyz: [1.0, 0.0, 0.0, 0.0]
    task_object: true
goals:
  - [0.70, -0.10, 0.725]
