# ARCADE scene (docs/scene_format.md): Pouring-Water.
# Frame: Fetch's base_link (x forward, z up, metres); quaternions w, x, y, z.
# The gripper grasps the bottle, holds it over the cup and tilts it; the goal is the cup's centre.
name: pouring
frame: base_link
objects:
  - name: table
    shape: {type: box, size: [0.6, 1.2, 0.7]}
    position: [0.85, 0.0, 0.35]
    orientation_wxyz: [1.0, 0.0, 0.0, 0.0]
    task_object: false
  - name: bottle
    shape: {type: cylinder, radius: 0.03, length: 0.18}
    position: [0.80, 0.25, 0.79]
    orientation_wxyz: [1.0, 0.0, 0.0, 0.0]
    task_object: true
  - name: cup
    shape: {type: cylinder, radius: 0.045, length: 0.09}
    position: [0.82, -0.15, 0.745]
    orientation_wxyz: [1.0, 0.0, 0.0, 0.0]
    task_object: false
goals:
  - [0.82, -0.15, 0.745]
