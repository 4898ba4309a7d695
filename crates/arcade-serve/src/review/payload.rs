//! What the page draws, as JSON: the robot's shapes (per link, in the link's
//! frame), the scene, the demonstration's end-effector path, and for each
//! candidate the poses of every drawn link at every step, computed here with
//! the project's forward kinematics (the page does no kinematics).
//!
//! Poses are `[x, y, z, qx, qy, qz, qw]` in the group's base frame (the
//! scene's frame), rounded to 1e-6 (a micrometre; the page draws in f32).

use arcade_core::demo::Demonstration;
use arcade_core::fetch::FETCH_FINGER_JOINTS;
use arcade_core::robot::{Geometry, Shape};
use arcade_core::scene::{Scene, SceneShape, TriangleMesh};
use arcade_core::{KinematicChain, Robot, Transform};
use nalgebra::{Rotation3, UnitQuaternion};
use serde_json::{Value, json};

use crate::error::Result;

fn r6(x: f64) -> f64 {
    (x * 1e6).round() / 1e6
}

/// `[x, y, z, qx, qy, qz, qw]` of a transform.
pub fn pose7(t: &Transform) -> [f64; 7] {
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(t.rot));
    [
        r6(t.trans.x),
        r6(t.trans.y),
        r6(t.trans.z),
        r6(q.i),
        r6(q.j),
        r6(q.k),
        r6(q.w),
    ]
}

fn mesh_json(mesh: &TriangleMesh, scale: [f64; 3]) -> Value {
    let vertices: Vec<f64> = mesh
        .vertices
        .iter()
        .flat_map(|v| {
            [
                r6(v[0] * scale[0]),
                r6(v[1] * scale[1]),
                r6(v[2] * scale[2]),
            ]
        })
        .collect();
    let triangles: Vec<u32> = mesh.triangles.iter().flatten().copied().collect();
    json!({"kind": "mesh", "vertices": vertices, "triangles": triangles})
}

fn shape_json(link: &str, shape: &Shape, notes: &mut Vec<String>) -> Option<Value> {
    let mut v = match &shape.geometry {
        Geometry::Box { size } => json!({"kind": "box", "size": size}),
        Geometry::Cylinder { radius, length } => {
            json!({"kind": "cylinder", "radius": radius, "length": length})
        }
        Geometry::Capsule { radius, length } => {
            json!({"kind": "capsule", "radius": radius, "length": length})
        }
        Geometry::Sphere { radius } => json!({"kind": "sphere", "radius": radius}),
        Geometry::Mesh { uri, path, scale } => {
            let stl = path
                .as_ref()
                .filter(|p| p.extension().is_some_and(|e| e.eq_ignore_ascii_case("stl")));
            match stl.map(TriangleMesh::from_stl_file) {
                Some(Ok(mesh)) => mesh_json(&mesh, *scale),
                Some(Err(e)) => {
                    notes.push(format!("link '{link}': mesh '{uri}' not drawn: {e}"));
                    return None;
                }
                None => {
                    notes.push(format!(
                        "link '{link}': mesh '{uri}' not drawn (only resolved STL meshes are read)"
                    ));
                    return None;
                }
            }
        }
    };
    if let Value::Object(m) = &mut v {
        m.insert("origin".into(), json!(pose7(&shape.origin)));
        m.insert(
            "rgba".into(),
            json!(shape.rgba.unwrap_or([0.7, 0.7, 0.72, 1.0])),
        );
    }
    Some(v)
}

/// The robot's drawn links: for each link, its visual shapes (its collision
/// shapes where it has no visual). Returns (JSON, robot link index of each
/// drawn link).
pub fn robot_json(robot: &Robot, notes: &mut Vec<String>) -> (Value, Vec<usize>) {
    let mut links = Vec::new();
    let mut indices = Vec::new();
    for (i, link) in robot.links.iter().enumerate() {
        let source = if link.visual.is_empty() {
            &link.collision
        } else {
            &link.visual
        };
        let shapes: Vec<Value> = source
            .iter()
            .filter_map(|s| shape_json(&link.name, s, notes))
            .collect();
        if !shapes.is_empty() {
            links.push(json!({"name": link.name, "shapes": shapes}));
            indices.push(i);
        }
    }
    (json!({"name": robot.name, "links": links}), indices)
}

/// The scene: objects (with poses), goals, waypoints.
pub fn scene_json(scene: &Scene) -> Value {
    let objects: Vec<Value> = scene
        .objects
        .iter()
        .map(|o| {
            let mut v = match &o.shape {
                SceneShape::Box { size } => json!({"kind": "box", "size": size}),
                SceneShape::Cylinder { radius, length } => {
                    json!({"kind": "cylinder", "radius": radius, "length": length})
                }
                SceneShape::Sphere { radius } => json!({"kind": "sphere", "radius": radius}),
                SceneShape::Mesh {
                    vertices,
                    triangles,
                    ..
                } => mesh_json(
                    &TriangleMesh {
                        vertices: vertices.clone(),
                        triangles: triangles.clone(),
                    },
                    [1.0; 3],
                ),
            };
            let pose = Transform::from_isometry(&o.pose());
            if let Value::Object(m) = &mut v {
                m.insert("name".into(), json!(o.name));
                m.insert("origin".into(), json!(pose7(&pose)));
                m.insert("task_object".into(), json!(o.task_object));
            }
            v
        })
        .collect();
    json!({
        "name": scene.name,
        "frame": scene.frame,
        "objects": objects,
        "goals": scene.goals,
        "waypoints": scene.waypoints,
    })
}

/// End-effector positions of a demonstration, rounded.
pub fn ee_path(demo: &Demonstration) -> Vec<[f64; 3]> {
    demo.ee_positions()
        .into_iter()
        .map(|p| [r6(p[0]), r6(p[1]), r6(p[2])])
        .collect()
}

/// Forward kinematics of a demonstration for drawing: the poses of the drawn
/// links at each step.
pub struct LinkPoser<'a> {
    robot: &'a Robot,
    chain: &'a KinematicChain,
    base: usize,
    drawn: &'a [usize],
    fingers: Vec<(usize, f64)>,
}

impl<'a> LinkPoser<'a> {
    /// For `chain` of `robot`, drawing links `drawn` (robot link indices).
    pub fn new(robot: &'a Robot, chain: &'a KinematicChain, drawn: &'a [usize]) -> Result<Self> {
        let base = robot.link_index(&chain.base_link)?;
        let fingers = FETCH_FINGER_JOINTS
            .iter()
            .filter_map(|n| robot.joint_index(n).ok())
            .map(|j| (j, robot.joints[j].limits.upper.max(0.0)))
            .collect();
        Ok(Self {
            robot,
            chain,
            base,
            drawn,
            fingers,
        })
    }

    /// Per step, `7 * drawn.len()` numbers: the drawn links' poses in the
    /// group's base frame. The gripper's fingers follow the recorded finger
    /// opening (half to each finger), or the binary state (closed: 0, open:
    /// the joint's upper limit) when no opening is recorded.
    pub fn poses(&self, demo: &Demonstration) -> Result<Vec<Vec<f64>>> {
        let mut full = vec![0.0; self.robot.joints.len()];
        let mut links = vec![Transform::IDENTITY; self.robot.links.len()];
        let mut out = Vec::with_capacity(demo.len());
        for (i, q) in demo.joints.iter().enumerate() {
            let opening = demo
                .finger_opening_m
                .as_ref()
                .map(|f| f.get(i).copied().unwrap_or(0.0));
            let closed = demo.gripper_closed.get(i).copied().unwrap_or(false);
            out.push(self.row_into(q, opening, closed, &mut full, &mut links)?);
        }
        Ok(out)
    }

    /// The drawn links' poses (`7 * drawn.len()` numbers) at one configuration `q`, the
    /// fingers at `opening` (m, half to each finger) or, without one, closed or fully open.
    pub fn row(&self, q: &[f64], opening: Option<f64>, closed: bool) -> Result<Vec<f64>> {
        let mut full = vec![0.0; self.robot.joints.len()];
        let mut links = vec![Transform::IDENTITY; self.robot.links.len()];
        self.row_into(q, opening, closed, &mut full, &mut links)
    }

    fn row_into(
        &self,
        q: &[f64],
        opening: Option<f64>,
        closed: bool,
        full: &mut [f64],
        links: &mut [Transform],
    ) -> Result<Vec<f64>> {
        self.chain.full_joint_values(q, full)?;
        for &(j, upper) in &self.fingers {
            let v = match opening {
                Some(o) => 0.5 * o,
                None if closed => 0.0,
                None => upper,
            };
            full[j] = v.clamp(0.0, upper.max(0.0));
        }
        self.robot.link_poses(full, links)?;
        let base_inv = links[self.base].inverse();
        let mut row = Vec::with_capacity(7 * self.drawn.len());
        for &l in self.drawn {
            row.extend_from_slice(&pose7(&base_inv.mul(&links[l])));
        }
        Ok(row)
    }
}
