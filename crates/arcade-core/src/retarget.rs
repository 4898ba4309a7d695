//! AR hand-tracking recordings and their retargeting to the robot (the
//! paper's collection method).
//!
//! # Recording format
//! One frame per line, CSV with a header row, or JSON lines with the same keys:
//!
//! | key | unit | meaning |
//! |---|---|---|
//! | `t` | s | timestamp, strictly increasing |
//! | `palm_x`, `palm_y`, `palm_z` | m | palm position in the headset's world frame |
//! | `palm_qw`, `palm_qx`, `palm_qy`, `palm_qz` | | palm orientation (unit quaternion), same frame |
//! | `thumb_x`, `thumb_y`, `thumb_z` | m | thumb-tip position (optional if `pinch_m` is given) |
//! | `index_x`, `index_y`, `index_z` | m | index-tip position (optional if `pinch_m` is given) |
//! | `pinch_m` | m | thumb-index distance (optional; computed from the tips otherwise) |
//! | `confidence` | 0..1 | tracking confidence (optional, default 1) |
//!
//! The headset frame is whatever the headset reports (right-handed, metres;
//! convert a left-handed Unity frame before writing). A calibration
//! ([`Calibration`]) gives `base_from_headset`, the headset world frame in the
//! robot's base frame, and `palm_from_tip`, the gripper (tip link) pose
//! relative to the palm.
//!
//! # Retargeting
//! The tip target of frame `i` is `base_from_headset * headset_from_palm_i *
//! palm_from_tip`. IK is seeded with the previous frame's solution (the first
//! frame with `initial_q`) so the arm moves continuously; a solution whose
//! largest joint step exceeds `max_joint_step_rad` is retried from the seed as
//! position-only and, failing that, the frame is an error naming it. The
//! largest joint step is reported. The pinch distance drives the gripper with
//! hysteresis: it closes below `close_below_m` and opens above `open_above_m`.
//! Frames with confidence below `min_confidence` (or non-finite values) are
//! lost; gaps up to `max_gap_s` are bridged by interpolating the palm pose
//! (position linearly, orientation by slerp) and holding the gripper; longer
//! gaps are an error. What was bridged is reported.

use std::path::Path;

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};
use rand::SeedableRng;
use serde::{Deserialize, Serialize};

use crate::chain::KinematicChain;
use crate::demo::{DemoMeta, DemoSource, Demonstration};
use crate::error::{Error, Result};
use crate::ik::{IkOptions, IkSolution, IkSolver, IkTarget};
use crate::transform::Transform;

/// One frame of a hand-tracking recording.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HandFrame {
    /// Time (s).
    pub t: f64,
    /// Palm pose in the headset frame.
    pub palm: Isometry3<f64>,
    /// Thumb-index distance (m).
    pub pinch_m: f64,
    /// Tracking confidence, 0..1.
    pub confidence: f64,
}

/// The transforms between the headset, the robot and the hand.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Calibration {
    /// Headset world frame in the robot base frame: translation (m).
    pub base_from_headset_xyz: [f64; 3],
    /// ... and rotation as a quaternion w, x, y, z.
    pub base_from_headset_wxyz: [f64; 4],
    /// Tip link relative to the palm: translation (m).
    pub palm_from_tip_xyz: [f64; 3],
    /// ... and rotation w, x, y, z.
    pub palm_from_tip_wxyz: [f64; 4],
}

impl Default for Calibration {
    fn default() -> Self {
        Self {
            base_from_headset_xyz: [0.0; 3],
            base_from_headset_wxyz: [1.0, 0.0, 0.0, 0.0],
            palm_from_tip_xyz: [0.0; 3],
            palm_from_tip_wxyz: [1.0, 0.0, 0.0, 0.0],
        }
    }
}

fn iso(xyz: [f64; 3], wxyz: [f64; 4], what: &str) -> Result<Isometry3<f64>> {
    let q = Quaternion::new(wxyz[0], wxyz[1], wxyz[2], wxyz[3]);
    if !(q.norm().is_finite() && q.norm() > 1e-9) || xyz.iter().any(|v| !v.is_finite()) {
        return Err(Error::InvalidArgument {
            what: what.to_owned(),
            reason: "translation must be finite and the quaternion non-zero".into(),
        });
    }
    Ok(Isometry3::from_parts(
        Translation3::new(xyz[0], xyz[1], xyz[2]),
        UnitQuaternion::from_quaternion(q),
    ))
}

/// Retargeting settings.
#[derive(Clone, Debug)]
pub struct RetargetOptions {
    /// Calibration.
    pub calibration: Calibration,
    /// IK seed of the first frame (`None`: the middle of the joint ranges).
    pub initial_q: Option<Vec<f64>>,
    /// IK settings.
    pub ik: IkOptions,
    /// Largest joint change allowed between frames (rad or m).
    pub max_joint_step_rad: f64,
    /// The gripper closes when the pinch distance drops below this (m).
    pub close_below_m: f64,
    /// The gripper opens when the pinch distance rises above this (m).
    pub open_above_m: f64,
    /// Frames below this confidence are lost.
    pub min_confidence: f64,
    /// Longest gap of lost frames that is bridged (s).
    pub max_gap_s: f64,
}

impl Default for RetargetOptions {
    fn default() -> Self {
        Self {
            calibration: Calibration::default(),
            initial_q: None,
            // The seed (the previous frame's solution), then restarts near it:
            // a full-pose solution close to the previous one keeps the arm
            // continuous where a plain solve from the seed would stall.
            ik: IkOptions {
                max_attempts: 6,
                near_seed_attempts: 5,
                near_seed_radius: 0.15,
                ..IkOptions::default()
            },
            max_joint_step_rad: 0.35,
            close_below_m: 0.03,
            open_above_m: 0.05,
            min_confidence: 0.5,
            max_gap_s: 0.5,
        }
    }
}

/// What retargeting did.
#[derive(Clone, Debug, Default, Serialize)]
pub struct RetargetReport {
    /// Frames read.
    pub frames: usize,
    /// Frames bridged because tracking was lost.
    pub bridged_frames: usize,
    /// Longest bridged gap (s).
    pub longest_gap_s: f64,
    /// Largest joint change between consecutive frames (rad or m).
    pub max_joint_step: f64,
    /// The joint that made it.
    pub max_joint_step_joint: String,
    /// Frames solved position-only because the full pose would have jumped.
    pub position_only_frames: usize,
    /// Largest IK position error (m).
    pub max_position_error_m: f64,
}

fn parse_err(path: &Path, line: usize, reason: String) -> Error {
    Error::InvalidArgument {
        what: format!("hand-tracking recording (line {line})"),
        reason: format!("{reason}, in {}", path.display()),
    }
}

/// Reads a recording (CSV with a header, or JSON lines, told apart by the first character).
pub fn read_hand_recording(path: &Path) -> Result<Vec<HandFrame>> {
    let text = std::fs::read_to_string(path).map_err(|source| Error::Io {
        action: "read",
        path: path.to_owned(),
        source,
    })?;
    parse_hand_recording(&text, path)
}

/// Parses recording text; `path` is for messages.
pub fn parse_hand_recording(text: &str, path: &Path) -> Result<Vec<HandFrame>> {
    let mut rows: Vec<(usize, std::collections::HashMap<String, f64>)> = Vec::new();
    let trimmed = text.trim_start();
    if trimmed.starts_with('{') {
        for (k, line) in text.lines().enumerate() {
            if line.trim().is_empty() {
                continue;
            }
            let v: serde_json::Map<String, serde_json::Value> = serde_json::from_str(line)
                .map_err(|e| parse_err(path, k + 1, format!("invalid JSON ({e})")))?;
            let mut m = std::collections::HashMap::new();
            for (key, val) in v {
                let x = match val {
                    serde_json::Value::Number(n) => n.as_f64().unwrap_or(f64::NAN),
                    serde_json::Value::Null => f64::NAN,
                    _ => return Err(parse_err(path, k + 1, format!("'{key}' is not a number"))),
                };
                m.insert(key, x);
            }
            rows.push((k + 1, m));
        }
    } else {
        let mut lines = text
            .lines()
            .enumerate()
            .filter(|(_, l)| !l.trim().is_empty());
        let Some((_, header)) = lines.next() else {
            return Err(parse_err(path, 1, "the recording is empty".into()));
        };
        let keys: Vec<String> = header.split(',').map(|s| s.trim().to_owned()).collect();
        for (k, line) in lines {
            let cells: Vec<&str> = line.split(',').collect();
            if cells.len() != keys.len() {
                return Err(parse_err(
                    path,
                    k + 1,
                    format!("{} fields, the header has {}", cells.len(), keys.len()),
                ));
            }
            let mut m = std::collections::HashMap::new();
            for (key, cell) in keys.iter().zip(cells) {
                let c = cell.trim();
                let x = if c.is_empty() || c.eq_ignore_ascii_case("nan") {
                    f64::NAN
                } else {
                    c.parse::<f64>().map_err(|_| {
                        parse_err(path, k + 1, format!("'{key}' = '{c}' is not a number"))
                    })?
                };
                m.insert(key.clone(), x);
            }
            rows.push((k + 1, m));
        }
    }
    if rows.is_empty() {
        return Err(parse_err(path, 1, "the recording has no frames".into()));
    }
    let mut frames = Vec::with_capacity(rows.len());
    for (line, m) in &rows {
        let get = |k: &str| -> Result<f64> {
            m.get(k)
                .copied()
                .ok_or_else(|| parse_err(path, *line, format!("missing field '{k}'")))
        };
        let t = get("t")?;
        if !t.is_finite() {
            return Err(parse_err(path, *line, "the timestamp is not finite".into()));
        }
        let p = [get("palm_x")?, get("palm_y")?, get("palm_z")?];
        let q = [
            get("palm_qw")?,
            get("palm_qx")?,
            get("palm_qy")?,
            get("palm_qz")?,
        ];
        let pinch_m = match m.get("pinch_m") {
            Some(&v) => v,
            None => {
                let th = [get("thumb_x")?, get("thumb_y")?, get("thumb_z")?];
                let ix = [get("index_x")?, get("index_y")?, get("index_z")?];
                ((th[0] - ix[0]).powi(2) + (th[1] - ix[1]).powi(2) + (th[2] - ix[2]).powi(2)).sqrt()
            }
        };
        let mut confidence = m.get("confidence").copied().unwrap_or(1.0);
        let quat = Quaternion::new(q[0], q[1], q[2], q[3]);
        let finite = p.iter().chain(q.iter()).all(|v| v.is_finite())
            && pinch_m.is_finite()
            && quat.norm() > 1e-9;
        if !finite {
            confidence = 0.0; // lost: bridged or reported later
        }
        let palm = if finite {
            Isometry3::from_parts(
                Translation3::new(p[0], p[1], p[2]),
                UnitQuaternion::from_quaternion(quat),
            )
        } else {
            Isometry3::identity()
        };
        frames.push(HandFrame {
            t,
            palm,
            pinch_m: if pinch_m.is_finite() { pinch_m } else { 0.0 },
            confidence,
        });
    }
    for (k, w) in frames.windows(2).enumerate() {
        if !(w[1].t > w[0].t) {
            return Err(parse_err(
                path,
                rows[k + 1].0,
                format!("timestamps are not increasing ({} then {})", w[0].t, w[1].t),
            ));
        }
    }
    Ok(frames)
}

/// Bridges lost frames (see the module docs); returns the number bridged and the longest gap.
fn bridge(frames: &mut [HandFrame], o: &RetargetOptions, origin: &str) -> Result<(usize, f64)> {
    let good: Vec<usize> = (0..frames.len())
        .filter(|&i| frames[i].confidence >= o.min_confidence)
        .collect();
    let (Some(&first), Some(&last)) = (good.first(), good.last()) else {
        return Err(Error::InvalidArgument {
            what: "hand-tracking recording".into(),
            reason: format!(
                "no frame has confidence >= {}, in {origin}",
                o.min_confidence
            ),
        });
    };
    let mut bridged = 0;
    let mut longest: f64 = 0.0;
    // Leading and trailing lost frames are held at the first/last good frame.
    for i in 0..first {
        frames[i].palm = frames[first].palm;
        frames[i].pinch_m = frames[first].pinch_m;
        bridged += 1;
    }
    longest = longest.max(frames[first].t - frames[0].t);
    for i in last + 1..frames.len() {
        frames[i].palm = frames[last].palm;
        frames[i].pinch_m = frames[last].pinch_m;
        bridged += 1;
    }
    longest = longest.max(frames[frames.len() - 1].t - frames[last].t);
    for w in good.windows(2) {
        let (a, b) = (w[0], w[1]);
        if b == a + 1 {
            continue;
        }
        let gap = frames[b].t - frames[a].t;
        longest = longest.max(gap);
        for i in a + 1..b {
            let s = (frames[i].t - frames[a].t) / gap;
            frames[i].palm = frames[a].palm.lerp_slerp(&frames[b].palm, s);
            frames[i].pinch_m = frames[a].pinch_m;
            bridged += 1;
        }
    }
    if longest > o.max_gap_s {
        return Err(Error::InvalidArgument {
            what: "hand-tracking recording".into(),
            reason: format!(
                "tracking was lost for {longest:.3} s (more than {} s), in {origin}",
                o.max_gap_s
            ),
        });
    }
    Ok((bridged, longest))
}

/// How one streamed frame was solved (see [`Retargeter::step`]).
#[derive(Clone, Debug, PartialEq)]
pub enum StepOutcome {
    /// The full pose was reached within the joint-step bound.
    Pose,
    /// The full pose would have jumped (or failed); the position alone was reached.
    PositionOnly,
    /// Every solution found was farther than the joint-step bound from the previous
    /// configuration: the arm moved towards it by at most the bound (live) or the frame is
    /// refused (batch).
    Jump {
        /// Largest joint change the solution asked for (rad or m).
        step: f64,
        /// Variable index of that joint.
        joint: usize,
    },
    /// No solution: the target is outside the reachable workspace (or not finite). The arm
    /// holds its previous configuration.
    Unreachable {
        /// Why IK failed.
        error: String,
    },
}

/// The result of one streamed frame.
#[derive(Clone, Debug)]
pub struct RetargetStep {
    /// How the frame was solved.
    pub outcome: StepOutcome,
    /// Remaining IK position error of the configuration taken (m; for a held or limited
    /// configuration, the distance of its tip from the target).
    pub position_error_m: f64,
    /// Largest joint change from the previous configuration (rad or m).
    pub max_step: f64,
    /// Variable index of that joint.
    pub max_step_joint: usize,
}

/// Streaming retargeting, one target at a time: the rules of [`retarget`] for live collection.
///
/// Each target is solved by IK seeded with the previous configuration (full pose, then
/// position-only), so the arm moves continuously. A solution farther than
/// `max_joint_step` from the previous configuration is never taken whole: the arm moves
/// towards it by at most `max_joint_step` on every joint (the same direction, scaled), and the
/// next target, seeded from there, catches up. An unreachable target leaves the arm where it
/// was. Either way the outcome says what happened, so a caller can report it.
#[derive(Clone, Debug)]
pub struct Retargeter<'a> {
    chain: &'a KinematicChain,
    solver: IkSolver<'a>,
    rng: rand_chacha::ChaCha8Rng,
    ik: IkOptions,
    max_joint_step: f64,
    q: Vec<f64>,
}

impl<'a> Retargeter<'a> {
    /// Starts at `initial_q` (`None`: the middle of the joint ranges).
    pub fn new(
        chain: &'a KinematicChain,
        initial_q: Option<&[f64]>,
        ik: IkOptions,
        max_joint_step: f64,
    ) -> Result<Self> {
        if !(max_joint_step > 0.0 && max_joint_step.is_finite()) {
            return Err(Error::InvalidArgument {
                what: "max joint step".into(),
                reason: format!("must be a positive number, got {max_joint_step}"),
            });
        }
        let q = match initial_q {
            Some(q) => {
                chain.check_configuration(q)?;
                q.to_vec()
            }
            None => chain.mid_configuration(),
        };
        Ok(Self {
            chain,
            solver: IkSolver::new(chain),
            rng: rand_chacha::ChaCha8Rng::seed_from_u64(0),
            ik,
            max_joint_step,
            q,
        })
    }

    /// The current configuration.
    pub fn q(&self) -> &[f64] {
        &self.q
    }

    /// Moves the arm to `q` (checked against the chain's limits).
    pub fn reset(&mut self, q: &[f64]) -> Result<()> {
        self.chain.check_configuration(q)?;
        self.q.copy_from_slice(q);
        Ok(())
    }

    fn largest_step(&self, q: &[f64]) -> (f64, usize) {
        q.iter()
            .zip(&self.q)
            .map(|(a, b)| (a - b).abs())
            .enumerate()
            .fold((0.0, 0), |acc, (k, d)| if d > acc.0 { (d, k) } else { acc })
    }

    /// Solves one target and moves the arm (see the type's docs). `free_step` lifts the
    /// joint-step bound for this target (the first frame of a batch recording).
    pub fn step(&mut self, target: &Transform, free_step: bool) -> RetargetStep {
        // The first frame of a recording has no previous solution to stay near: restarts.
        let ik = if free_step {
            IkOptions {
                max_attempts: self.ik.max_attempts.max(40),
                ..self.ik
            }
        } else {
            self.ik
        };
        let bound = if free_step {
            f64::INFINITY
        } else {
            self.max_joint_step
        };
        let seed = self.q.clone();
        let full = self
            .solver
            .solve(&IkTarget::Pose(*target), Some(&seed), &ik, &mut self.rng);
        let mut far: Option<IkSolution> = None;
        match full {
            Ok(s) if self.largest_step(&s.q).0 <= bound => {
                return self.take(s, StepOutcome::Pose);
            }
            Ok(s) => far = Some(s),
            Err(_) => {}
        }
        let pos = self.solver.solve(
            &IkTarget::Position(target.trans),
            Some(&seed),
            &ik,
            &mut self.rng,
        );
        match pos {
            Ok(s) if self.largest_step(&s.q).0 <= bound => self.take(s, StepOutcome::PositionOnly),
            Ok(s) => {
                // Of the two too-far solutions, move towards the nearer one.
                let s = match far {
                    Some(f) if self.largest_step(&f.q).0 < self.largest_step(&s.q).0 => f,
                    _ => s,
                };
                self.limited(&s.q, target)
            }
            Err(e) => match far {
                Some(f) => self.limited(&f.q, target),
                None => {
                    let err = self.chain.fk_unchecked(&self.q).trans - target.trans;
                    RetargetStep {
                        outcome: StepOutcome::Unreachable {
                            error: e.to_string(),
                        },
                        position_error_m: if err.iter().all(|v| v.is_finite()) {
                            err.norm()
                        } else {
                            f64::INFINITY
                        },
                        max_step: 0.0,
                        max_step_joint: 0,
                    }
                }
            },
        }
    }

    fn take(&mut self, s: IkSolution, outcome: StepOutcome) -> RetargetStep {
        let (max_step, max_step_joint) = self.largest_step(&s.q);
        self.q.copy_from_slice(&s.q);
        RetargetStep {
            outcome,
            position_error_m: s.position_error_m,
            max_step,
            max_step_joint,
        }
    }

    fn limited(&mut self, goal: &[f64], target: &Transform) -> RetargetStep {
        let (d, k) = self.largest_step(goal);
        let scale = (self.max_joint_step / d).min(1.0);
        for (q, g) in self.q.iter_mut().zip(goal) {
            *q += (g - *q) * scale;
        }
        let err = (self.chain.fk_unchecked(&self.q).trans - target.trans).norm();
        RetargetStep {
            outcome: StepOutcome::Jump { step: d, joint: k },
            position_error_m: err,
            max_step: d * scale,
            max_step_joint: k,
        }
    }
}

/// The binary gripper state from the thumb-index distance, with hysteresis: it closes below
/// `close_below_m` and opens above `open_above_m`.
#[derive(Clone, Copy, Debug)]
pub struct PinchGripper {
    close_below_m: f64,
    open_above_m: f64,
    closed: bool,
}

impl PinchGripper {
    /// An open gripper; `close_below_m` must be below `open_above_m`.
    pub fn new(close_below_m: f64, open_above_m: f64) -> Result<Self> {
        if !(close_below_m < open_above_m) {
            return Err(Error::InvalidArgument {
                what: "gripper hysteresis".into(),
                reason: format!(
                    "close_below_m {close_below_m} must be below open_above_m {open_above_m}"
                ),
            });
        }
        Ok(Self {
            close_below_m,
            open_above_m,
            closed: false,
        })
    }

    /// Feeds one pinch distance (m) and returns whether the gripper is closed. Non-finite
    /// distances leave the state as it was.
    pub fn update(&mut self, pinch_m: f64) -> bool {
        if self.closed && pinch_m > self.open_above_m {
            self.closed = false;
        } else if !self.closed && pinch_m < self.close_below_m {
            self.closed = true;
        }
        self.closed
    }

    /// Sets the state directly (a client that sends a Bool).
    pub fn set(&mut self, closed: bool) {
        self.closed = closed;
    }

    /// Whether the gripper is closed.
    pub fn closed(&self) -> bool {
        self.closed
    }
}

/// Retargets a recording to `chain`: IK per frame, gripper by pinch with hysteresis.
pub fn retarget(
    frames: &[HandFrame],
    chain: &KinematicChain,
    options: &RetargetOptions,
    meta: DemoMeta,
    origin: &str,
) -> Result<(Demonstration, RetargetReport)> {
    let c = &options.calibration;
    let base_from_headset = iso(
        c.base_from_headset_xyz,
        c.base_from_headset_wxyz,
        "calibration base_from_headset",
    )?;
    let palm_from_tip = iso(
        c.palm_from_tip_xyz,
        c.palm_from_tip_wxyz,
        "calibration palm_from_tip",
    )?;
    let mut frames = frames.to_vec();
    let (bridged, longest) = bridge(&mut frames, options, origin)?;
    let mut live = Retargeter::new(
        chain,
        options.initial_q.as_deref(),
        options.ik,
        options.max_joint_step_rad,
    )?;
    let mut report = RetargetReport {
        frames: frames.len(),
        bridged_frames: bridged,
        longest_gap_s: longest,
        ..Default::default()
    };
    let mut gripper = PinchGripper::new(options.close_below_m, options.open_above_m)?;
    let t0 = frames[0].t;
    let mut demo = Demonstration {
        meta,
        joint_names: chain.joint_names(),
        times_s: Vec::with_capacity(frames.len()),
        joints: Vec::with_capacity(frames.len()),
        ee_poses: Vec::with_capacity(frames.len()),
        gripper_closed: Vec::with_capacity(frames.len()),
        finger_opening_m: None,
    };
    for (i, f) in frames.iter().enumerate() {
        let target = Transform::from_isometry(&(base_from_headset * f.palm * palm_from_tip));
        // The first frame has no previous solution to stay near: any step is allowed.
        let step = live.step(&target, i == 0);
        match step.outcome {
            StepOutcome::Pose => {}
            StepOutcome::PositionOnly => report.position_only_frames += 1,
            StepOutcome::Jump { step: d, .. } => {
                return Err(Error::InvalidArgument {
                    what: format!("retargeting frame {i} (t = {:.3} s)", f.t),
                    reason: format!(
                        "the arm would jump {d:.3} rad (limit {}): the hand moved too fast or left the workspace, in {origin}",
                        options.max_joint_step_rad
                    ),
                });
            }
            StepOutcome::Unreachable { ref error } => {
                return Err(Error::InvalidArgument {
                    what: format!("retargeting frame {i} (t = {:.3} s)", f.t),
                    reason: format!("the hand left the reachable workspace ({error}), in {origin}"),
                });
            }
        }
        if i > 0 && step.max_step > report.max_joint_step {
            report.max_joint_step = step.max_step;
            report.max_joint_step_joint = chain.joints()[step.max_step_joint].name.clone();
        }
        report.max_position_error_m = report.max_position_error_m.max(step.position_error_m);
        demo.times_s.push(f.t - t0);
        demo.ee_poses.push(chain.fk_unchecked(live.q()));
        demo.gripper_closed.push(gripper.update(f.pinch_m));
        demo.joints.push(live.q().to_vec());
    }
    demo.validate()?;
    Ok((demo, report))
}

/// Metadata of a retargeted AR demonstration.
pub fn ar_meta(id: &str, robot: &str, group: &str, task: Option<&str>) -> DemoMeta {
    DemoMeta {
        id: id.to_owned(),
        source: DemoSource::Ar,
        role: Default::default(),
        parent: None,
        seed: None,
        candidate_index: None,
        task: task.map(str::to_owned),
        robot: robot.to_owned(),
        group: group.to_owned(),
        accepted: None,
        waypoint_indices: Vec::new(),
        key_pose_indices: Vec::new(),
    }
}

/// Writes frames as CSV in the documented format (for simulated recordings and tests).
pub fn hand_recording_csv(frames: &[HandFrame]) -> String {
    let mut s =
        String::from("t,palm_x,palm_y,palm_z,palm_qw,palm_qx,palm_qy,palm_qz,pinch_m,confidence\n");
    for f in frames {
        let p = f.palm.translation.vector;
        let q = f.palm.rotation;
        s.push_str(&format!(
            "{},{},{},{},{},{},{},{},{},{}\n",
            f.t, p.x, p.y, p.z, q.w, q.i, q.j, q.k, f.pinch_m, f.confidence
        ));
    }
    s
}

/// Palm position helper for tests and simulated recordings.
pub fn palm_at(xyz: Vector3<f64>, rot: UnitQuaternion<f64>) -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::from(xyz), rot)
}
