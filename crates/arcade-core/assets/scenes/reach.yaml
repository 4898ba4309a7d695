# ARCADE scene (docs/scene_format.md): 3-Waypoints-Reach.
# Frame: Fetch's base_link (x forward, z up, metres); quaternions w, x, y, z.
# The gripper passes close to the three goals (the task's waypoints), in order.
name: reach
frame: base_link
objects:
  - name: table
    shape: {type: box, size: [0.6, 1.2, 0.7]}
    position: [0.85, 0.0, 0.35]
    orientation_wxyz: [1.0, 0.0, 0.0, 0.0]
    task_object: false
goals:
  - [0.68, 0.22, 0.82]
  - [0.72, -0.02, 0.88]
  - [0.62, -0.24, 0.80]
