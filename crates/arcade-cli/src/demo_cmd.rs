//! `arcade-cli demo`: the built-in demonstration of a task.

use std::collections::HashMap;
use std::path::PathBuf;

use anyhow::Result;
use arcade_core::builtin::{DemoKind, builtin_demo, task_chain};
use arcade_core::fetch::FETCH_TORSO_JOINT;
use arcade_core::task::{Task, TaskKind};
use clap::Args;

use crate::common::{with_key_poses, write_demo};

/// Arguments of `arcade-cli demo`.
#[derive(Args, Debug)]
pub struct DemoArgs {
    /// Task: reach, push, pick_and_place, pouring.
    #[arg(long, default_value = "pick_and_place")]
    pub task: String,
    /// How the demo is recorded: `ar` (simulated hand tracking, retargeted) or
    /// `kinesthetic` (a simulated ROS 2 bag of the whole joint list, imported).
    #[arg(long, default_value = "ar")]
    pub source: String,
    /// Seed of the simulated tracking and encoder noise.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// With `--source kinesthetic`: also keep the simulated bag here.
    #[arg(long)]
    pub save_bag: Option<PathBuf>,
    /// Output dataset (.mcap).
    #[arg(short, long)]
    pub output: PathBuf,
}

/// Runs the subcommand.
pub fn run(args: &DemoArgs) -> Result<()> {
    let kind = TaskKind::parse(&args.task)?;
    let source = DemoKind::parse(&args.source)?;
    if args.save_bag.is_some() && source != DemoKind::Kinesthetic {
        anyhow::bail!("--save-bag needs --source kinesthetic");
    }
    let robot = arcade_core::fetch::fetch()?;
    let task = Task::new(kind);
    let chain = task_chain(&robot, &task)?;
    let mut demo = builtin_demo(&robot, kind, source, args.seed, args.save_bag.as_deref())?;
    with_key_poses(&mut demo)?;
    let held = HashMap::from([(FETCH_TORSO_JOINT.to_owned(), task.torso_height_m)]);
    write_demo(&args.output, &demo, &robot, &chain, &held)?;
    println!(
        "wrote {}: task {}, source {}, {} steps, {:.2} s, {} key poses",
        args.output.display(),
        kind.name(),
        source.as_str(),
        demo.len(),
        demo.times_s.last().copied().unwrap_or(0.0),
        demo.meta.key_pose_indices.len()
    );
    Ok(())
}
