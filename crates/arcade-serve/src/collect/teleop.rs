//! What every collection transport shares: a palm pose in, the arm's answer out, the gripper,
//! the recording, and saving it.
//!
//! The goal of frame `i` becomes the tip target `base_from_headset * palm_i * palm_from_tip`
//! (the calibration of hand-tracking recordings; identity by default, since the HoloLens app
//! already sends poses in the robot's base frame). With [`GoalFrame::RelativeToStart`] the
//! goal is instead an offset from the tip's pose at the start configuration, the convention of
//! relaxed-IK's `ee_pose_goals`: position `p0 + p`, orientation `r * r0`. The arm follows with
//! [`arcade_core::retarget::Retargeter`]: never more than `max_joint_step_rad` per goal on any
//! joint, so a hand that moves too fast or leaves the workspace makes the twin lag or hold,
//! never jump; each answer says which happened.
//!
//! A recording holds one sample per answered goal while recording is on: the time the goal
//! arrived (relative to the start of the recording, on the server's clock: client stamps may
//! be unset or on another clock), the joints, their forward kinematics, the gripper state.
//! `save` appends it as an episode to the output dataset and rewrites the file atomically
//! (temporary file, then rename), so the file always holds every saved episode.

use std::collections::HashMap;
use std::path::PathBuf;
use std::time::Instant;

use arcade_core::demo::{Dataset, DatasetMeta, Demonstration};
use arcade_core::mcap_io::write_dataset;
use arcade_core::retarget::{Calibration, PinchGripper, RetargetStep, Retargeter, StepOutcome};
use arcade_core::{IkOptions, KinematicChain, Robot, Transform};
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
use serde::Serialize;

use crate::collect::CollectError;

/// How goal poses are expressed.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum GoalFrame {
    /// The palm pose in the robot's base frame (ARCADE's app).
    #[default]
    Base,
    /// An offset from the tip pose at the start configuration (relaxed-IK's convention).
    RelativeToStart,
}

/// Settings of a collection session.
#[derive(Clone, Debug)]
pub struct TeleopOptions {
    /// Headset-to-base and palm-to-tip transforms.
    pub calibration: Calibration,
    /// How goals are expressed.
    pub goal_frame: GoalFrame,
    /// IK settings (seeded with the previous answer).
    pub ik: IkOptions,
    /// Largest joint change per goal (rad or m).
    pub max_joint_step_rad: f64,
    /// The gripper closes when the pinch distance drops below this (m).
    pub close_below_m: f64,
    /// ... and opens when it rises above this (m).
    pub open_above_m: f64,
    /// Where the arm starts (`None`: the middle of the joint ranges).
    pub initial_q: Option<Vec<f64>>,
    /// The dataset that `save` writes.
    pub output: PathBuf,
    /// The task recorded (metadata).
    pub task: Option<String>,
    /// Joints held outside the group (metadata, so later steps rebuild the same chain).
    pub held: HashMap<String, f64>,
}

impl TeleopOptions {
    /// Defaults of hand-tracking retargeting, writing to `output`.
    pub fn new(output: impl Into<PathBuf>) -> Self {
        let r = arcade_core::retarget::RetargetOptions::default();
        Self {
            calibration: Calibration::default(),
            goal_frame: GoalFrame::Base,
            ik: r.ik,
            // Goals arrive at ~100 Hz: 0.1 rad per goal is ~10 rad/s, above Fetch's limits.
            max_joint_step_rad: 0.1,
            close_below_m: r.close_below_m,
            open_above_m: r.open_above_m,
            initial_q: None,
            output: output.into(),
            task: None,
            held: HashMap::new(),
        }
    }
}

fn iso(xyz: [f64; 3], wxyz: [f64; 4]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(xyz[0], xyz[1], xyz[2]),
        UnitQuaternion::from_quaternion(Quaternion::new(wxyz[0], wxyz[1], wxyz[2], wxyz[3])),
    )
}

/// The answer to one goal.
#[derive(Clone, Debug)]
pub struct Answer {
    /// The arm's configuration (the group's joints in order).
    pub q: Vec<f64>,
    /// The tip pose at `q` (FK).
    pub tip: Transform,
    /// How IK did.
    pub step: RetargetStep,
}

impl Answer {
    /// The outcome as a word (`pose`, `position_only`, `limited`, `unreachable`).
    pub fn outcome_name(&self) -> &'static str {
        match self.step.outcome {
            StepOutcome::Pose => "pose",
            StepOutcome::PositionOnly => "position_only",
            StepOutcome::Jump { .. } => "limited",
            StepOutcome::Unreachable { .. } => "unreachable",
        }
    }
}

/// Turns palm poses into arm configurations (owns the IK state; one per session).
pub struct Teleop<'a> {
    chain: &'a KinematicChain,
    retargeter: Retargeter<'a>,
    base_from_headset: Isometry3<f64>,
    palm_from_tip: Isometry3<f64>,
    goal_frame: GoalFrame,
    start_tip: Isometry3<f64>,
}

impl<'a> Teleop<'a> {
    /// A session on `chain`.
    pub fn new(chain: &'a KinematicChain, options: &TeleopOptions) -> Result<Self, CollectError> {
        let c = &options.calibration;
        for v in c
            .base_from_headset_xyz
            .iter()
            .chain(&c.base_from_headset_wxyz)
            .chain(&c.palm_from_tip_xyz)
            .chain(&c.palm_from_tip_wxyz)
        {
            if !v.is_finite() {
                return Err(CollectError::State(
                    "the calibration has a value that is not finite".into(),
                ));
            }
        }
        let retargeter = Retargeter::new(
            chain,
            options.initial_q.as_deref(),
            options.ik,
            options.max_joint_step_rad,
        )?;
        let start_tip = chain.fk_unchecked(retargeter.q()).to_isometry();
        Ok(Self {
            chain,
            retargeter,
            base_from_headset: iso(c.base_from_headset_xyz, c.base_from_headset_wxyz),
            palm_from_tip: iso(c.palm_from_tip_xyz, c.palm_from_tip_wxyz),
            goal_frame: options.goal_frame,
            start_tip,
        })
    }

    /// The tip target of a palm pose.
    pub fn target(&self, palm: &Isometry3<f64>) -> Transform {
        let goal = self.base_from_headset * palm * self.palm_from_tip;
        let goal = match self.goal_frame {
            GoalFrame::Base => goal,
            GoalFrame::RelativeToStart => Isometry3::from_parts(
                Translation3::from(self.start_tip.translation.vector + goal.translation.vector),
                goal.rotation * self.start_tip.rotation,
            ),
        };
        Transform::from_isometry(&goal)
    }

    /// Answers one palm pose.
    pub fn answer(&mut self, palm: &Isometry3<f64>) -> Answer {
        let target = self.target(palm);
        let step = self.retargeter.step(&target, false);
        let q = self.retargeter.q().to_vec();
        Answer {
            tip: self.chain.fk_unchecked(&q),
            q,
            step,
        }
    }

    /// The current configuration.
    pub fn q(&self) -> &[f64] {
        self.retargeter.q()
    }
}

/// A command of the recording (terminal keys, the `/arcade/record` topic).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Command {
    /// Start a new recording (a recording in progress goes on).
    Start,
    /// Stop recording; the samples are kept until saved or discarded.
    Stop,
    /// Drop the samples recorded since the last save.
    Discard,
    /// Append the recording as an episode of the output dataset and rewrite it.
    Save,
}

impl Command {
    /// Parses `start` / `stop` / `discard` / `save` (or their first letters: `r` for record,
    /// `s` stop, `d` discard, `w` write).
    pub fn parse(s: &str) -> Option<Command> {
        match s.trim().to_ascii_lowercase().as_str() {
            "start" | "r" | "record" => Some(Command::Start),
            "stop" | "s" => Some(Command::Stop),
            "discard" | "d" => Some(Command::Discard),
            "save" | "w" | "write" => Some(Command::Save),
            _ => None,
        }
    }
}

/// What a command did.
#[derive(Clone, Debug, Serialize)]
pub struct CommandReply {
    /// One line for the user.
    pub message: String,
    /// Episodes in the output file after the command.
    pub saved_episodes: usize,
}

/// A snapshot of the session.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Status {
    /// Connected clients.
    pub clients: usize,
    /// Goals answered since the start.
    pub goals: u64,
    /// Goals answered in the last second.
    pub rate_hz: f64,
    /// Median server latency (goal read to answer written) over the last 1000 goals (us).
    pub latency_p50_us: f64,
    /// 99th percentile of the same (us).
    pub latency_p99_us: f64,
    /// Smallest distance of a joint from its limits at the current configuration (rad or m).
    pub joint_margin: f64,
    /// The joint closest to a limit.
    pub joint_margin_name: String,
    /// Goals that were unreachable since the start.
    pub unreachable: u64,
    /// Goals answered with a limited (lagging) step since the start.
    pub limited: u64,
    /// Whether recording is on.
    pub recording: bool,
    /// Samples in the current recording.
    pub samples: usize,
    /// Length of the current recording (s).
    pub seconds: f64,
    /// Gripper closed.
    pub gripper_closed: bool,
    /// Episodes saved to the output file.
    pub saved_episodes: usize,
}

impl Status {
    /// One status line for a terminal.
    pub fn line(&self) -> String {
        format!(
            "{} | {:5.1} Hz | latency p50 {:.0} us p99 {:.0} us | margin {:.3} ({}) | gripper {} | {} {} samples {:.1} s | saved {} | unreachable {} limited {}",
            if self.clients == 1 {
                "1 client".to_owned()
            } else {
                format!("{} clients", self.clients)
            },
            self.rate_hz,
            self.latency_p50_us,
            self.latency_p99_us,
            self.joint_margin,
            self.joint_margin_name,
            if self.gripper_closed {
                "closed"
            } else {
                "open"
            },
            if self.recording { "REC" } else { "---" },
            self.samples,
            self.seconds,
            self.saved_episodes,
            self.unreachable,
            self.limited,
        )
    }
}

/// The recording and the facts needed to save it.
pub(crate) struct Recorder {
    pub(crate) recording: bool,
    started: Option<Instant>,
    times_s: Vec<f64>,
    joints: Vec<Vec<f64>>,
    poses: Vec<Transform>,
    closed: Vec<bool>,
    saved: Vec<Demonstration>,
    pub(crate) gripper: PinchGripper,
    output: PathBuf,
    robot: String,
    urdf: String,
    group: String,
    joint_names: Vec<String>,
    tip_link: String,
    task: Option<String>,
    held: HashMap<String, f64>,
}

impl Recorder {
    pub(crate) fn new(
        robot: &Robot,
        chain: &KinematicChain,
        options: &TeleopOptions,
    ) -> Result<Self, CollectError> {
        Ok(Self {
            recording: false,
            started: None,
            times_s: Vec::new(),
            joints: Vec::new(),
            poses: Vec::new(),
            closed: Vec::new(),
            saved: Vec::new(),
            gripper: PinchGripper::new(options.close_below_m, options.open_above_m)?,
            output: options.output.clone(),
            robot: robot.name.clone(),
            urdf: robot.urdf.clone(),
            group: chain.name.clone(),
            joint_names: chain.joint_names(),
            tip_link: chain.tip_link.clone(),
            task: options.task.clone(),
            held: options.held.clone(),
        })
    }

    pub(crate) fn push(&mut self, arrived: Instant, answer: &Answer) {
        if !self.recording {
            return;
        }
        let t0 = *self.started.get_or_insert(arrived);
        self.times_s
            .push(arrived.saturating_duration_since(t0).as_secs_f64());
        self.joints.push(answer.q.clone());
        self.poses.push(answer.tip);
        self.closed.push(self.gripper.closed());
    }

    pub(crate) fn samples(&self) -> usize {
        self.times_s.len()
    }

    pub(crate) fn seconds(&self) -> f64 {
        self.times_s.last().copied().unwrap_or(0.0)
    }

    pub(crate) fn saved_episodes(&self) -> usize {
        self.saved.len()
    }

    /// Whether there are samples that are not saved.
    pub(crate) fn unsaved(&self) -> bool {
        !self.times_s.is_empty()
    }

    fn reply(&self, message: String) -> CommandReply {
        CommandReply {
            message,
            saved_episodes: self.saved.len(),
        }
    }

    fn clear(&mut self) {
        self.started = None;
        self.times_s.clear();
        self.joints.clear();
        self.poses.clear();
        self.closed.clear();
    }

    pub(crate) fn command(&mut self, c: Command) -> Result<CommandReply, CollectError> {
        match c {
            Command::Start => {
                let was = self.recording;
                self.recording = true;
                Ok(self.reply(if was {
                    "already recording".into()
                } else {
                    format!("recording (episode {})", self.saved.len() + 1)
                }))
            }
            Command::Stop => {
                self.recording = false;
                Ok(self.reply(format!(
                    "stopped: {} samples, {:.1} s (save with w, discard with d)",
                    self.samples(),
                    self.seconds()
                )))
            }
            Command::Discard => {
                let n = self.samples();
                self.recording = false;
                self.clear();
                Ok(self.reply(format!("discarded {n} samples")))
            }
            Command::Save => self.save(),
        }
    }

    fn save(&mut self) -> Result<CommandReply, CollectError> {
        if self.samples() < 2 {
            return Err(CollectError::State(format!(
                "nothing to save: the recording has {} samples (start it with r, or publish 'start' on /arcade/record)",
                self.samples()
            )));
        }
        let id = format!("collect-{:03}", self.saved.len() + 1);
        let mut meta =
            arcade_core::retarget::ar_meta(&id, &self.robot, &self.group, self.task.as_deref());
        meta.parent = None;
        let mut demo = Demonstration {
            meta,
            joint_names: self.joint_names.clone(),
            times_s: self.times_s.clone(),
            joints: self.joints.clone(),
            ee_poses: self.poses.clone(),
            gripper_closed: self.closed.clone(),
            finger_opening_m: None,
        };
        // Two answers in the same microsecond would make time stand still: spread them.
        for i in 1..demo.times_s.len() {
            if demo.times_s[i] <= demo.times_s[i - 1] {
                demo.times_s[i] = demo.times_s[i - 1] + 1e-6;
            }
        }
        demo.validate()?;
        arcade_plan::pipeline::fill_key_poses(&mut demo)?;
        let mut episodes = self.saved.clone();
        episodes.push(demo);
        let mut extra = serde_json::Map::new();
        extra.insert(
            "held_joints".into(),
            serde_json::Value::Object(
                self.held
                    .iter()
                    .map(|(k, v)| (k.clone(), serde_json::json!(v)))
                    .collect(),
            ),
        );
        extra.insert("tip_link".into(), serde_json::json!(self.tip_link));
        extra.insert(
            "tool".into(),
            serde_json::json!(concat!("arcade collect ", env!("CARGO_PKG_VERSION"))),
        );
        let dataset = Dataset {
            meta: DatasetMeta {
                robot: self.robot.clone(),
                group: self.group.clone(),
                joint_names: self.joint_names.clone(),
                task: self.task.clone(),
                beta: None,
                seed: None,
                extra,
            },
            urdf: Some(self.urdf.clone()),
            episodes,
        };
        write_dataset(&self.output, &dataset)?;
        let n = self.samples();
        let secs = self.seconds();
        self.saved = dataset.episodes;
        self.recording = false;
        self.clear();
        Ok(self.reply(format!(
            "saved episode {} ({n} samples, {secs:.1} s) to {}",
            self.saved.len(),
            self.output.display()
        )))
    }
}

/// The joint nearest a limit: (margin, name).
pub(crate) fn joint_margin(chain: &KinematicChain, q: &[f64]) -> (f64, String) {
    let mut best = (f64::INFINITY, String::new());
    for (j, v) in chain.joints().iter().zip(q) {
        let m = (v - j.limits.lower).min(j.limits.upper - v);
        if m < best.0 {
            best = (m, j.name.clone());
        }
    }
    best
}
