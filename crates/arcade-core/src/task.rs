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

const CUBE: f64 = 0.05;

fn table() -> SceneObject {
    SceneObject {
        name: "table".into(),
        shape: ObjectShape::Box {
            size: [0.6, 1.2, TABLE_TOP_Z_M],
        },
        position: [0.85, 0.0, TABLE_TOP_Z_M / 2.0],
        orientation_wxyz: [1.0, 0.0, 0.0, 0.0],
        task_object: false,
    }
}

fn boxed(name: &str, pos: [f64; 3], size: [f64; 3], task_object: bool) -> SceneObject {
    SceneObject {
        name: name.into(),
        shape: ObjectShape::Box { size },
        position: pos,
        orientation_wxyz: [1.0, 0.0, 0.0, 0.0],
        task_object,
    }
}

fn cylinder(name: &str, pos: [f64; 3], radius: f64, length: f64, task_object: bool) -> SceneObject {
    SceneObject {
        name: name.into(),
        shape: ObjectShape::Cylinder { radius, length },
        position: pos,
        orientation_wxyz: [1.0, 0.0, 0.0, 0.0],
        task_object,
    }
}

/// The gripper pointing forward (x ahead, fingers along y).
fn forward() -> UnitQuaternion<f64> {
    UnitQuaternion::identity()
}

/// The gripper pointing down (its x axis along -z).
fn down() -> UnitQuaternion<f64> {
    UnitQuaternion::from_axis_angle(&Vector3::y_axis(), std::f64::consts::FRAC_PI_2)
}

impl Task {
    /// The embedded task.
    pub fn new(kind: TaskKind) -> Self {
        let z = TABLE_TOP_Z_M;
        let start_q = vec![0.0, -0.6, 0.0, 1.6, 0.0, 0.6, 0.0];
        let (objects, goals) = match kind {
            TaskKind::Reach => (
                vec![table()],
                vec![
                    [0.75, 0.25, z + 0.15],
                    [0.85, -0.05, z + 0.25],
                    [0.70, -0.30, z + 0.12],
                ],
            ),
            TaskKind::Push => (
                vec![
                    table(),
                    boxed("cube", [0.80, 0.15, z + CUBE / 2.0], [CUBE; 3], true),
                ],
                vec![[0.80, -0.10, z + CUBE / 2.0]],
            ),
            TaskKind::PickAndPlace => (
                vec![
                    table(),
                    boxed("cube", [0.68, 0.18, z + CUBE / 2.0], [CUBE; 3], true),
                ],
                vec![[0.68, -0.18, z + CUBE / 2.0]],
            ),
            TaskKind::Pouring => (
                vec![
                    table(),
                    cylinder("bottle", [0.80, 0.25, z + 0.09], 0.03, 0.18, true),
                    cylinder("cup", [0.82, -0.15, z + 0.045], 0.045, 0.09, false),
                ],
                vec![[0.82, -0.15, z + 0.045]],
            ),
        };
        Self {
            kind,
            objects,
            goals,
            torso_height_m: TORSO_HEIGHT_M,
            start_q,
        }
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
                let mut v = vec![kf([0.6, 0.0, z + 0.25], forward(), false, 0.0)];
                for g in &self.goals {
                    v.push(kf(*g, forward(), false, 1.5));
                    v.push(kf(*g, forward(), false, 0.4)); // pause at the waypoint
                }
                v.push(kf([0.6, 0.0, z + 0.25], forward(), false, 1.5));
                v
            }
            TaskKind::Push => {
                let c = self.objects[1].position;
                let g = self.goals[0];
                let behind = [c[0], c[1] + 0.10, z + 0.03];
                vec![
                    kf([0.6, 0.25, z + 0.20], forward(), true, 0.0),
                    kf([behind[0], behind[1], z + 0.15], forward(), true, 1.5),
                    kf(behind, forward(), true, 1.0),
                    kf(behind, forward(), true, 0.4),
                    kf(
                        [g[0], g[1] + CUBE / 2.0 + 0.045, z + 0.03],
                        forward(),
                        true,
                        2.5,
                    ),
                    kf(
                        [g[0], g[1] + CUBE / 2.0 + 0.045, z + 0.03],
                        forward(),
                        true,
                        0.4,
                    ),
                    kf([g[0], g[1] + 0.15, z + 0.20], forward(), true, 1.2),
                ]
            }
            TaskKind::PickAndPlace => {
                let c = self.objects[1].position;
                let g = self.goals[0];
                let grasp_z = c[2] + 0.0;
                vec![
                    kf([0.6, 0.0, z + 0.25], down(), false, 0.0),
                    kf([c[0], c[1], z + 0.18], down(), false, 1.5),
                    kf([c[0], c[1], grasp_z], down(), false, 1.0),
                    kf([c[0], c[1], grasp_z], down(), true, 0.5),
                    kf([c[0], c[1], z + 0.18], down(), true, 1.0),
                    kf([g[0], g[1], z + 0.18], down(), true, 1.8),
                    kf([g[0], g[1], g[2] + 0.005], down(), true, 1.0),
                    kf([g[0], g[1], g[2] + 0.005], down(), false, 0.5),
                    kf([g[0], g[1], z + 0.18], down(), false, 1.0),
                ]
            }
            TaskKind::Pouring => {
                let b = self.objects[1].position;
                let cup = self.goals[0];
                let tilt = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), -1.9);
                let hold = [cup[0] - 0.0, cup[1] + 0.09, cup[2] + 0.20];
                vec![
                    kf([0.55, 0.25, b[2]], forward(), false, 0.0),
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
                    kf([0.55, 0.25, b[2] + 0.05], forward(), false, 1.2),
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
