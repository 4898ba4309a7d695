//! `arcade-cli import`: a ROS 2 bag of `/joint_states` or a hand-tracking
//! recording into a demonstration file.

use std::collections::HashMap;
use std::io::Read;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use arcade_core::group::load_group;
use arcade_core::kinesthetic::{
    BagImportOptions, first_values, import_joint_states, kinesthetic_meta,
};
use arcade_core::mcap_io::read_joint_state_bag;
use arcade_core::retarget::{RetargetOptions, ar_meta, read_hand_recording, retarget};
use clap::{Args, ValueEnum};

use crate::common::{RobotSel, load_calibration, with_key_poses, write_demo};

/// What the input is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Format {
    /// Detect: an MCAP file is a bag, anything else a hand recording.
    Auto,
    /// A rosbag2 MCAP file with `/joint_states`.
    Bag,
    /// A hand-tracking recording (CSV or JSON lines, see docs/demonstrations.md).
    Hand,
}

/// Arguments of `arcade-cli import`.
#[derive(Args, Debug)]
pub struct ImportArgs {
    /// The recording.
    pub input: PathBuf,
    /// Output demonstration (.mcap).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Input format.
    #[arg(long, value_enum, default_value_t = Format::Auto)]
    pub format: Format,
    #[command(flatten)]
    pub robot: RobotSel,
    /// Task name stored with the demo (e.g. push).
    #[arg(long)]
    pub task: Option<String>,
    /// Bag: resample at this rate (Hz); 0 keeps the bag's own steps.
    #[arg(long, default_value_t = 30.0)]
    pub rate: f64,
    /// Bag: keep still periods at the start and end.
    #[arg(long)]
    pub no_trim: bool,
    /// Hand: calibration JSON (base_from_headset_xyz, base_from_headset_wxyz, palm_from_tip_xyz, palm_from_tip_wxyz).
    #[arg(long)]
    pub calibration: Option<PathBuf>,
    /// Hand: IK seed of the first frame, comma separated (default: the middle of the joint ranges).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub initial_q: Option<Vec<f64>>,
    /// Hand: largest joint change allowed between frames (rad).
    #[arg(long, default_value_t = 0.35)]
    pub max_joint_step: f64,
}

fn is_mcap(path: &Path) -> Result<bool> {
    let mut f =
        std::fs::File::open(path).with_context(|| format!("cannot open {}", path.display()))?;
    let mut magic = [0u8; 5];
    let n = f
        .read(&mut magic)
        .with_context(|| format!("cannot read {}", path.display()))?;
    Ok(n == 5 && &magic == b"\x89MCAP")
}

/// Runs the subcommand.
pub fn run(args: &ImportArgs) -> Result<()> {
    let bag = match args.format {
        Format::Auto => is_mcap(&args.input)?,
        Format::Bag => true,
        Format::Hand => false,
    };
    let robot = args.robot.robot()?;
    let origin = args.input.display().to_string();
    let stem = args
        .input
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "demo".into());
    let mut held = args.robot.held()?;
    let (mut demo, chain, summary) = if bag {
        {
            let samples = read_joint_state_bag(&args.input)?;
            // Joints outside the group are held at their first recorded values.
            let spec_chain = load_group(&robot, &args.robot.group, None, &HashMap::new())?;
            let group_joints = spec_chain.joint_names();
            let others: Vec<String> = robot
                .joints
                .iter()
                .filter(|j| j.kind.is_movable() && !group_joints.contains(&j.name))
                .map(|j| j.name.clone())
                .collect();
            for (name, v) in first_values(&samples, &others) {
                if let Ok(ji) = robot.joint_index(&name) {
                    let l = robot.joints[ji].limits;
                    held.entry(name).or_insert(v.clamp(l.lower, l.upper));
                }
            }
            let chain = load_group(&robot, &args.robot.group, None, &held)?;
            let options = BagImportOptions {
                trim_still: !args.no_trim,
                resample_hz: (args.rate > 0.0).then_some(args.rate),
                ..BagImportOptions::default()
            };
            if !args.rate.is_finite() || args.rate < 0.0 {
                bail!("--rate {} must be >= 0", args.rate);
            }
            let meta = kinesthetic_meta(&stem, &robot.name, &chain.name, args.task.as_deref());
            let (demo, report) = import_joint_states(&samples, &chain, &options, meta, &origin)?;
            let moved: Vec<String> = report
                .held_joint_ranges
                .iter()
                .filter(|(n, r)| *r > 1e-3 && chain.joint_names().iter().all(|g| g != n))
                .map(|(n, r)| format!("{n} ({r:.4})"))
                .collect();
            let mut s = format!(
                "{} messages, {} steps at {:.1} Hz in, trimmed {:.2} s + {:.2} s, fingers {}",
                report.messages,
                report.steps_in,
                if report.median_interval_s > 0.0 {
                    1.0 / report.median_interval_s
                } else {
                    0.0
                },
                report.trimmed_start_s,
                report.trimmed_end_s,
                if report.fingers_found {
                    "found"
                } else {
                    "not found (gripper open throughout)"
                },
            );
            if !moved.is_empty() {
                s.push_str(&format!(
                    "; note: joints outside the group moved and were held at their first value: {}",
                    moved.join(", ")
                ));
            }
            (demo, chain, s)
        }
    } else {
        {
            let frames = read_hand_recording(&args.input)?;
            let calibration = load_calibration(args.calibration.as_deref())?;
            let chain = load_group(&robot, &args.robot.group, None, &held)?;
            let options = RetargetOptions {
                calibration,
                initial_q: args.initial_q.clone(),
                max_joint_step_rad: args.max_joint_step,
                ..RetargetOptions::default()
            };
            let meta = ar_meta(&stem, &robot.name, &chain.name, args.task.as_deref());
            let (demo, report) = retarget(&frames, &chain, &options, meta, &origin)?;
            let s = format!(
                "{} frames ({} bridged, longest gap {:.3} s), largest joint step {:.3} rad ({}), {} position-only, IK error <= {:.1} mm",
                report.frames,
                report.bridged_frames,
                report.longest_gap_s,
                report.max_joint_step,
                report.max_joint_step_joint,
                report.position_only_frames,
                report.max_position_error_m * 1e3
            );
            (demo, chain, s)
        }
    };
    with_key_poses(&mut demo)?;
    write_demo(&args.output, &demo, &robot, &chain, &held)?;
    println!(
        "wrote {}: {} steps, {:.2} s, {} key poses; {summary}",
        args.output.display(),
        demo.len(),
        demo.times_s.last().copied().unwrap_or(0.0),
        demo.meta.key_pose_indices.len()
    );
    Ok(())
}
