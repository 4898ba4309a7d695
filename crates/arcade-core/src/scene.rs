//! Scenes: the objects around the robot, which of them the task moves, and
//! the task's goals. One scene feeds both the planner (collision checking)
//! and the simulator.
//!
//! All poses are in the robot's base frame (metres, quaternions w, x, y, z).

use serde::{Deserialize, Serialize};

/// A primitive or mesh shape, centred on its object's pose.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum SceneShape {
    /// Box with full side lengths (m).
    Box {
        /// Side lengths along x, y, z (m).
        size: [f64; 3],
    },
    /// Cylinder along the object's z axis, centred.
    Cylinder {
        /// Radius (m).
        radius: f64,
        /// Length (m).
        length: f64,
    },
    /// Sphere.
    Sphere {
        /// Radius (m).
        radius: f64,
    },
    /// Triangle mesh in the object's frame (vertices in metres after `scale`).
    Mesh {
        /// Where the mesh came from (file path as written in the scene).
        source: String,
        /// Vertices (m).
        vertices: Vec<[f64; 3]>,
        /// Triangles (indices into `vertices`).
        triangles: Vec<[u32; 3]>,
    },
}

/// One object of a scene.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SceneObject {
    /// Unique name.
    pub name: String,
    /// Shape.
    pub shape: SceneShape,
    /// Position of the shape's centre in the base frame (m).
    pub position: [f64; 3],
    /// Orientation (w, x, y, z).
    pub orientation_wxyz: [f64; 4],
    /// Whether the task moves the object (otherwise it is a fixed obstacle).
    #[serde(default)]
    pub task_object: bool,
}

/// A scene: obstacles and task objects, plus the task's goals and waypoints.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Scene {
    /// Scene name.
    #[serde(default)]
    pub name: String,
    /// Frame the poses are given in (the robot's base link).
    #[serde(default = "default_frame")]
    pub frame: String,
    /// Objects.
    #[serde(default)]
    pub objects: Vec<SceneObject>,
    /// Goal positions of the task (m).
    #[serde(default)]
    pub goals: Vec<[f64; 3]>,
    /// Waypoint positions of the task (m), where it has any.
    #[serde(default)]
    pub waypoints: Vec<[f64; 3]>,
}

fn default_frame() -> String {
    "base_link".into()
}
