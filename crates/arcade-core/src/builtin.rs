//! The built-in demonstrations of the paper's four tasks, made through the
//! code paths real demonstrations take:
//!
//! - [`DemoKind::Ar`]: a simulated hand-tracking recording (30 Hz, 2 mm of
//!   tracking noise; [`Task::scripted_hand_recording`]) retargeted by
//!   [`crate::retarget::retarget`], as an AR headset's recording is;
//! - [`DemoKind::Kinesthetic`]: a simulated kinesthetic recording of the whole
//!   Fetch joint list written as a rosbag2 MCAP file and read back by
//!   [`crate::kinesthetic::import_bag`] (trimmed, resampled at
//!   30 Hz), as a bag recorded on the robot is.
//!
//! Both use the Fetch `arm` group with the torso held at the task's height.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use crate::chain::KinematicChain;
use crate::demo::Demonstration;
use crate::error::{Error, Result};
use crate::fetch::FETCH_TORSO_JOINT;
use crate::group::load_group;
use crate::kinesthetic::{
    BagImportOptions, import_bag, kinesthetic_meta, write_simulated_kinesthetic_bag,
};
use crate::retarget::{RetargetOptions, ar_meta, retarget};
use crate::robot::Robot;
use crate::task::{Task, TaskKind};

/// Rate of the built-in demonstrations (Hz).
pub const BUILTIN_RATE_HZ: f64 = 30.0;
/// Tracking noise of the simulated hand recordings (m, standard deviation).
pub const BUILTIN_TRACKING_NOISE_M: f64 = 0.002;

/// How a built-in demonstration is recorded.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DemoKind {
    /// AR hand tracking, retargeted (tau_AR).
    Ar,
    /// Kinesthetic teaching, a ROS 2 bag (tau_ki).
    Kinesthetic,
}

impl DemoKind {
    /// Parses `ar` or `kinesthetic`.
    pub fn parse(s: &str) -> Result<Self> {
        match s {
            "ar" => Ok(Self::Ar),
            "kinesthetic" => Ok(Self::Kinesthetic),
            _ => Err(Error::InvalidArgument {
                what: "demonstration source".into(),
                reason: format!("'{s}' is not one of: ar, kinesthetic"),
            }),
        }
    }

    /// Lower-case name.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Ar => "ar",
            Self::Kinesthetic => "kinesthetic",
        }
    }
}

/// The arm group of `robot` with the torso held at the task's height.
pub fn task_chain(robot: &Robot, task: &Task) -> Result<KinematicChain> {
    let held = HashMap::from([(FETCH_TORSO_JOINT.to_owned(), task.torso_height_m)]);
    load_group(robot, "arm", None, &held)
}

/// The built-in demonstration of `kind` recorded as `source`, seeded. With
/// `keep_bag`, the kinesthetic recording's bag is written there (otherwise to
/// a temporary file that is removed).
pub fn builtin_demo(
    robot: &Robot,
    kind: TaskKind,
    source: DemoKind,
    seed: u64,
    keep_bag: Option<&Path>,
) -> Result<Demonstration> {
    let task = Task::new(kind);
    let chain = task_chain(robot, &task)?;
    let id = format!("{}-{}", kind.name(), source.as_str());
    let mut demo = match source {
        DemoKind::Ar => {
            let frames =
                task.scripted_hand_recording(BUILTIN_RATE_HZ, BUILTIN_TRACKING_NOISE_M, seed)?;
            let options = RetargetOptions {
                initial_q: Some(task.start_q.clone()),
                ..RetargetOptions::default()
            };
            let meta = ar_meta(&id, &robot.name, &chain.name, Some(kind.name()));
            retarget(&frames, &chain, &options, meta, "built-in hand recording")?.0
        }
        DemoKind::Kinesthetic => {
            let (path, temporary) = match keep_bag {
                Some(p) => (p.to_path_buf(), false),
                None => (temp_bag_path(kind, seed), true),
            };
            write_simulated_kinesthetic_bag(&path, &task, robot, &chain, seed)?;
            let meta = kinesthetic_meta(&id, &robot.name, &chain.name, Some(kind.name()));
            let result = import_bag(&path, &chain, &BagImportOptions::default(), meta);
            if temporary {
                // Best effort: the bag was only a means of going through the import.
                let _ = std::fs::remove_file(&path);
            }
            result?.0
        }
    };
    demo.meta.seed = Some(seed);
    Ok(demo)
}

fn temp_bag_path(kind: TaskKind, seed: u64) -> PathBuf {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.subsec_nanos())
        .unwrap_or(0);
    std::env::temp_dir().join(format!(
        "arcade-{}-{}-{}-{nanos}.mcap",
        kind.name(),
        seed,
        std::process::id()
    ))
}
