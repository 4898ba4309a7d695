//! The paper's four tasks in their embedded table-top scenes, and the
//! built-in scripted demonstrations.
//!
//! Frames: Fetch's `base_link` (x forward, z up, metres). A table stands in
//! front of the robot; the arm group is used with the torso held at
//! [`TORSO_HEIGHT_M`]. Each task lists its objects (boxes and cylinders with
//! poses; task objects are the ones the robot moves) and goals.
//!
//! Scripted demonstrations are produced the way a real user would produce
//! them: a simulated hand-tracking recording (minimum-jerk segments between
//! key frames of the hand, pauses at grasp and release, a few millimetres of
//! seeded Gaussian tracking noise, a pinch that closes and opens) that goes
//! through the same retargeting as a real recording ([`crate::retarget`]).

use nalgebra::{UnitQuaternion, Vector3};
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use serde::Serialize;

use crate::error::{Error, Result};
use crate::retarget::{HandFrame, palm_at};
use crate::scene::{Scene, SceneShape};

/// Torso height the tasks use (m).
pub const TORSO_HEIGHT_M: f64 = 0.15;
/// Height of the table top above the base frame (m).
pub const TABLE_TOP_Z_M: f64 = 0.70;

/// The four tasks of the paper.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum TaskKind {
    /// 3-Waypoints-Reach: pass close to three points.
    Reach,
    /// Push a cube to a goal on the table.
    Push,
    /// Pick a cube up and place it at a goal.
    PickAndPlace,
    /// Grasp a bottle, hold it over a cup and tilt it.
    Pouring,
}

impl TaskKind {
    /// All tasks.
    pub const ALL: [TaskKind; 4] = [
        TaskKind::Reach,
        TaskKind::Push,
        TaskKind::PickAndPlace,
        TaskKind::Pouring,
    ];

    /// The CLI name.
    pub fn name(self) -> &'static str {
        match self {
            TaskKind::Reach => "reach",
            TaskKind::Push => "push",
            TaskKind::PickAndPlace => "pick_and_place",
            TaskKind::Pouring => "pouring",
        }
    }

    /// Parses a CLI name (`reach`, `push`, `pick_and_place`, `pouring`; `-` and `_` alike).
    pub fn parse(s: &str) -> Result<Self> {
        let n = s.replace('-', "_").to_ascii_lowercase();
        Self::ALL
            .into_iter()
            .find(|t| t.name() == n || (n == "3_waypoints_reach" && *t == TaskKind::Reach))
            .ok_or_else(|| Error::InvalidArgument {
                what: "task".into(),
                reason: format!(
                    "unknown task '{s}' (expected reach, push, pick_and_place or pouring)"
                ),
            })
    }
}

/// A scene object.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SceneObject {
    /// Name.
    pub name: String,
    /// Shape.
    pub shape: ObjectShape,
    /// Centre position in the base frame (m).
    pub position: [f64; 3],
    /// Orientation (w, x, y, z).
    pub orientation_wxyz: [f64; 4],
    /// Whether the task moves it (otherwise an obstacle).
    pub task_object: bool,
}

/// Primitive shapes.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum ObjectShape {
    /// Box with full side lengths.
    Box {
        /// Side lengths (m).
        size: [f64; 3],
    },
    /// Cylinder along z.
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
}

impl From<&SceneObject> for crate::scene::SceneObject {
    fn from(o: &SceneObject) -> Self {
        let shape = match o.shape {
            ObjectShape::Box { size } => SceneShape::Box { size },
            ObjectShape::Cylinder { radius, length } => SceneShape::Cylinder { radius, length },
            ObjectShape::Sphere { radius } => SceneShape::Sphere { radius },
        };
        Self {
            name: o.name.clone(),
            shape,
            position: o.position,
            orientation_wxyz: o.orientation_wxyz,
            task_object: o.task_object,
        }
    }
}

impl TryFrom<&crate::scene::SceneObject> for SceneObject {
    type Error = Error;

    /// Primitives convert; a mesh is an error naming the object (task objects
    /// and obstacles of the scripted tasks are primitives).
    fn try_from(o: &crate::scene::SceneObject) -> Result<Self> {
        let shape = match o.shape {
            SceneShape::Box { size } => ObjectShape::Box { size },
            SceneShape::Cylinder { radius, length } => ObjectShape::Cylinder { radius, length },
            SceneShape::Sphere { radius } => ObjectShape::Sphere { radius },
            SceneShape::Mesh { .. } => {
                return Err(Error::InvalidArgument {
                    what: format!("task object '{}'", o.name),
                    reason: "tasks take boxes, cylinders and spheres, not meshes".into(),
                });
            }
        };
        Ok(Self {
            name: o.name.clone(),
            shape,
            position: o.position,
            orientation_wxyz: o.orientation_wxyz,
            task_object: o.task_object,
        })
    }
}

/// A task: its scene and goals.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Task {
    /// Which task.
    pub kind: TaskKind,
    /// Objects, the table first.
    pub objects: Vec<SceneObject>,
    /// Goal positions (m): the three waypoints of Reach, the object goal of Push and
    /// Pick-And-Place, the cup of Pouring.
    pub goals: Vec<[f64; 3]>,
    /// Joints held outside the arm group.
    pub torso_height_m: f64,
    /// Arm configuration the demonstration starts from.
    pub start_q: Vec<f64>,
}

/// A hand key frame: gripper position, orientation, pinch, and the time to get there.
struct KeyFrame {
    pos: [f64; 3],
    rot: UnitQuaternion<f64>,
    closed: bool,
    duration_s: f64,
}

/// Height of gripper_link above the table when pushing (m).
const PUSH_HEIGHT_M: f64 = 0.045;
/// Height of gripper_link above the table when grasping the cube (m).
const GRASP_HEIGHT_M: f64 = 0.045;

/// Side length of the cube of Push and Pick-And-Place (m).
const CUBE: f64 = 0.05;

/// The gripper pointing forward (x ahead, fingers along y).
fn forward() -> UnitQuaternion<f64> {
    UnitQuaternion::identity()
}

/// The gripper pointing down (its x axis along -z).
fn down() -> UnitQuaternion<f64> {
    UnitQuaternion::from_axis_angle(&Vector3::y_axis(), std::f64::consts::FRAC_PI_2)
}

impl Task {
    /// The embedded task: its scene is the embedded scene file of the same
    /// name (`assets/scenes/<name>.yaml`, [`Scene::embedded`]).
    pub fn new(kind: TaskKind) -> Self {
        // The scene files are compiled in and every one of them is parsed and
        // checked by this module's tests, so this cannot fail at run time.
        #[allow(clippy::expect_used)]
        let scene = Scene::embedded(kind.name()).expect("embedded task scenes parse (tested)");
        #[allow(clippy::expect_used)]
        let objects = scene
            .objects
            .iter()
            .map(SceneObject::try_from)
            .collect::<Result<Vec<_>>>()
            .expect("embedded task scenes hold primitives only (tested)");
        Self {
            kind,
            objects,
            goals: scene.goals,
            torso_height_m: TORSO_HEIGHT_M,
            // IK seed of the first frame: the gripper down in front of the
            // robot, or (Pouring) forward at the bottle's height.
            start_q: match kind {
                TaskKind::Pouring => vec![0.0, -0.6, 0.0, 1.6, 0.0, 0.6, 0.0],
                _ => vec![0.0, -1.0, 0.0, 1.1, 0.0, 1.5, 0.0],
            },
        }
    }

    /// The task with another scene, for example one a user wrote. The scene
    /// must give what the task's scripted demonstration uses: three goals for
    /// Reach; a task object and a goal for the others (the first task object
    /// is the one pushed, picked or poured); its objects must be primitives.
    pub fn with_scene(kind: TaskKind, scene: &Scene) -> Result<Self> {
        let mut task = Self::new(kind);
        let goals_needed = if kind == TaskKind::Reach { 3 } else { 1 };
        if scene.goals.len() < goals_needed {
            return Err(Error::InvalidArgument {
                what: format!("scene '{}' for task {}", scene.name, kind.name()),
                reason: format!(
                    "needs {goals_needed} goal(s), the scene has {}",
                    scene.goals.len()
                ),
            });
        }
        if kind != TaskKind::Reach && scene.task_objects().next().is_none() {
            return Err(Error::InvalidArgument {
                what: format!("scene '{}' for task {}", scene.name, kind.name()),
                reason: "needs an object marked task_object".into(),
            });
        }
        scene.validate(&format!("scene '{}'", scene.name))?;
        task.objects = scene
            .objects
            .iter()
            .map(SceneObject::try_from)
            .collect::<Result<Vec<_>>>()?;
        task.goals = scene.goals.clone();
        Ok(task)
    }

    /// The task's scene (objects and goals), as the planner and simulator see it.
    pub fn scene(&self) -> Scene {
        Scene {
            name: self.kind.name().to_owned(),
            frame: "base_link".to_owned(),
            objects: self.objects.iter().map(Into::into).collect(),
            goals: self.goals.clone(),
            ..Scene::default()
        }
    }

    /// Position of the object the task moves (the first task object).
    fn task_object_position(&self) -> [f64; 3] {
        self.objects
            .iter()
            .find(|o| o.task_object)
            .map_or([0.0; 3], |o| o.position)
    }

    /// Key frames of the scripted hand (gripper_link targets).
    fn key_frames(&self) -> Vec<KeyFrame> {
        let z = TABLE_TOP_Z_M;
        let kf =
            |pos: [f64; 3], rot: UnitQuaternion<f64>, closed: bool, duration_s: f64| KeyFrame {
                pos,
                rot,
                closed,
                duration_s,
            };
        match self.kind {
            TaskKind::Reach => {
                // The gripper points down throughout (the posture of the other
                // table-top tasks; pointing forward this close to the robot
                // folds the arm against the torso).
                let home = [0.65, 0.0, z + 0.20];
                let mut v = vec![kf(home, down(), false, 0.0)];
                for g in &self.goals {
                    v.push(kf(*g, down(), false, 1.5));
                    v.push(kf(*g, down(), false, 0.4)); // pause at the waypoint
                }
                v.push(kf(home, down(), false, 1.5));
                v
            }
            TaskKind::Push => {
                let c = self.task_object_position();
                let g = self.goals.first().copied().unwrap_or_default();
                // The closed gripper points down, its fingertips 1.3 cm above
                // the table, and pushes the cube along -y with the fingers
                // (together 6 cm wide along y).
                let h = z + PUSH_HEIGHT_M;
                let behind = [c[0], c[1] + 0.10, h];
                let end = [g[0], g[1] + CUBE / 2.0 + 0.03, h];
                vec![
                    kf([0.65, 0.25, z + 0.20], down(), true, 0.0),
                    kf([behind[0], behind[1], z + 0.15], down(), true, 1.5),
                    kf(behind, down(), true, 1.0),
                    kf(behind, down(), true, 0.4),
                    kf(end, down(), true, 2.5),
                    kf(end, down(), true, 0.4),
                    kf([end[0], end[1] + 0.10, z + 0.20], down(), true, 1.2),
                ]
            }
            TaskKind::PickAndPlace => {
                let c = self.task_object_position();
                let g = self.goals.first().copied().unwrap_or_default();
                // Fingertips (3.2 cm below gripper_link when pointing down) 1.3 cm
                // above the table: the fingers close on the cube's upper part.
                let grasp_z = z + GRASP_HEIGHT_M;
                vec![
                    kf([0.65, 0.0, z + 0.20], down(), false, 0.0),
                    kf([c[0], c[1], z + 0.18], down(), false, 1.5),
                    kf([c[0], c[1], grasp_z], down(), false, 1.0),
                    kf([c[0], c[1], grasp_z], down(), true, 0.5),
                    kf([c[0], c[1], z + 0.18], down(), true, 1.0),
                    kf([g[0], g[1], z + 0.18], down(), true, 1.8),
                    kf([g[0], g[1], grasp_z + 0.005], down(), true, 1.0),
                    kf([g[0], g[1], grasp_z + 0.005], down(), false, 0.5),
                    kf([g[0], g[1], z + 0.18], down(), false, 1.0),
                ]
            }
            TaskKind::Pouring => {
                let b = self.task_object_position();
                let cup = self.goals.first().copied().unwrap_or_default();
                let tilt = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), -1.9);
                let hold = [cup[0] - 0.0, cup[1] + 0.09, cup[2] + 0.20];
                vec![
                    kf([0.62, 0.25, b[2] + 0.05], forward(), false, 0.0),
                    kf([b[0] - 0.02, b[1], b[2]], forward(), false, 1.5),
                    kf([b[0] - 0.02, b[1], b[2]], forward(), true, 0.5),
                    kf([b[0] - 0.02, b[1], b[2] + 0.15], forward(), true, 1.0),
                    kf(hold, forward(), true, 1.8),
                    kf(hold, tilt, true, 1.5),
                    kf(hold, tilt, true, 1.0),
                    kf(hold, forward(), true, 1.2),
                    kf([b[0] - 0.02, b[1], b[2] + 0.15], forward(), true, 1.8),
                    kf([b[0] - 0.02, b[1], b[2] + 0.005], forward(), true, 1.0),
                    kf([b[0] - 0.02, b[1], b[2] + 0.005], forward(), false, 0.5),
                    kf([0.62, 0.25, b[2] + 0.05], forward(), false, 1.2),
                ]
            }
        }
    }

    /// A simulated hand-tracking recording of this task at `rate_hz`, with
    /// `noise_m` standard deviation of tracking noise on the palm position,
    /// seeded. The palm frame equals the gripper_link target (identity calibration).
    pub fn scripted_hand_recording(
        &self,
        rate_hz: f64,
        noise_m: f64,
        seed: u64,
    ) -> Result<Vec<HandFrame>> {
        if !(rate_hz.is_finite() && rate_hz > 0.0 && noise_m.is_finite() && noise_m >= 0.0) {
            return Err(Error::InvalidArgument {
                what: "scripted recording".into(),
                reason: format!(
                    "rate {rate_hz} Hz and noise {noise_m} m must be positive and finite"
                ),
            });
        }
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let normal = Normal::new(0.0, noise_m.max(1e-12)).map_err(|e| Error::InvalidArgument {
            what: "noise".into(),
            reason: e.to_string(),
        })?;
        let keys = self.key_frames();
        let dt = 1.0 / rate_hz;
        let mut frames = Vec::new();
        let mut t = 0.0;
        let pinch = |closed: bool| if closed { 0.015 } else { 0.08 };
        let mut push = |t: f64,
                        pos: Vector3<f64>,
                        rot: UnitQuaternion<f64>,
                        closed: bool,
                        frames: &mut Vec<HandFrame>| {
            let n = if noise_m > 0.0 {
                Vector3::new(
                    normal.sample(&mut rng),
                    normal.sample(&mut rng),
                    normal.sample(&mut rng),
                )
            } else {
                Vector3::zeros()
            };
            frames.push(HandFrame {
                t,
                palm: palm_at(pos + n, rot),
                pinch_m: pinch(closed),
                confidence: 1.0,
            });
        };
        let first = &keys[0];
        push(
            0.0,
            Vector3::from(first.pos),
            first.rot,
            first.closed,
            &mut frames,
        );
        for w in keys.windows(2) {
            let (a, b) = (&w[0], &w[1]);
            let steps = (b.duration_s * rate_hz).round().max(1.0) as usize;
            for k in 1..=steps {
                let s = k as f64 / steps as f64;
                // Minimum-jerk profile: 10 s^3 - 15 s^4 + 6 s^5.
                let m = s * s * s * (10.0 - 15.0 * s + 6.0 * s * s);
                let pos = Vector3::from(a.pos).lerp(&Vector3::from(b.pos), m);
                let rot = a.rot.slerp(&b.rot, m);
                // The pinch switches halfway through a segment that changes it.
                let closed = if s < 0.5 { a.closed } else { b.closed };
                t += dt;
                push(t, pos, rot, closed, &mut frames);
            }
        }
        Ok(frames)
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;

    /// A task, its objects (name, shape, position, task object) and its goals.
    type Expected = (
        TaskKind,
        Vec<(&'static str, SceneShape, [f64; 3], bool)>,
        Vec<[f64; 3]>,
    );

    fn close(a: &[f64], b: &[f64]) -> bool {
        a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-12)
    }

    /// The objects and goals the tasks were built from in code before the
    /// scenes moved to files: the files must say exactly this.
    #[test]
    fn embedded_scene_files_hold_the_task_definitions() {
        let z = TABLE_TOP_Z_M;
        let ident = [1.0, 0.0, 0.0, 0.0];
        let table = (
            "table",
            SceneShape::Box {
                size: [0.6, 1.2, z],
            },
            [0.85, 0.0, z / 2.0],
            false,
        );
        let cube = |p: [f64; 3]| ("cube", SceneShape::Box { size: [CUBE; 3] }, p, true);
        let expected: Vec<Expected> = vec![
            (
                TaskKind::Reach,
                vec![table.clone()],
                vec![
                    [0.68, 0.22, z + 0.12],
                    [0.72, -0.02, z + 0.18],
                    [0.62, -0.24, z + 0.10],
                ],
            ),
            (
                TaskKind::Push,
                vec![table.clone(), cube([0.70, 0.15, z + CUBE / 2.0])],
                vec![[0.70, -0.10, z + CUBE / 2.0]],
            ),
            (
                TaskKind::PickAndPlace,
                vec![table.clone(), cube([0.68, 0.18, z + CUBE / 2.0])],
                vec![[0.68, -0.18, z + CUBE / 2.0]],
            ),
            (
                TaskKind::Pouring,
                vec![
                    table.clone(),
                    (
                        "bottle",
                        SceneShape::Cylinder {
                            radius: 0.03,
                            length: 0.18,
                        },
                        [0.80, 0.25, z + 0.09],
                        true,
                    ),
                    (
                        "cup",
                        SceneShape::Cylinder {
                            radius: 0.045,
                            length: 0.09,
                        },
                        [0.82, -0.15, z + 0.045],
                        false,
                    ),
                ],
                vec![[0.82, -0.15, z + 0.045]],
            ),
        ];
        for (kind, objects, goals) in expected {
            let task = Task::new(kind);
            let scene = task.scene();
            assert_eq!(scene.objects.len(), objects.len(), "{kind:?}");
            for (o, (name, shape, pos, task_object)) in scene.objects.iter().zip(&objects) {
                assert_eq!(o.name, *name);
                match (&o.shape, shape) {
                    (SceneShape::Box { size: a }, SceneShape::Box { size: b }) => {
                        assert!(close(a, b), "{kind:?} {name}")
                    }
                    (
                        SceneShape::Cylinder {
                            radius: r1,
                            length: l1,
                        },
                        SceneShape::Cylinder {
                            radius: r2,
                            length: l2,
                        },
                    ) => assert!(close(&[*r1, *l1], &[*r2, *l2]), "{kind:?} {name}"),
                    other => panic!("{kind:?} {name}: {other:?}"),
                }
                assert!(close(&o.position, pos), "{kind:?} {name}");
                assert!(close(&o.orientation_wxyz, &ident), "{kind:?} {name}");
                assert_eq!(o.task_object, *task_object, "{kind:?} {name}");
            }
            assert_eq!(task.goals.len(), goals.len());
            for (g, e) in task.goals.iter().zip(&goals) {
                assert!(close(g, e), "{kind:?} goal");
            }
            assert_eq!(scene.name, kind.name());
            assert_eq!(scene, Scene::embedded(kind.name()).unwrap());
        }
    }

    #[test]
    fn with_scene_checks_what_the_task_needs() {
        let mut scene = Task::new(TaskKind::Push).scene();
        scene.objects[1].position[1] = 0.2;
        let task = Task::with_scene(TaskKind::Push, &scene).unwrap();
        assert_eq!(task.objects[1].position[1], 0.2);
        assert!(Task::with_scene(TaskKind::Reach, &scene).is_err());
        scene.objects[1].task_object = false;
        assert!(Task::with_scene(TaskKind::Push, &scene).is_err());
    }
}
