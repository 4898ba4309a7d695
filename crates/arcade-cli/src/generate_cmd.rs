//! `arcade-cli generate`: candidate demonstrations from one demonstration.

use std::path::PathBuf;

use anyhow::Result;
use arcade_plan::generate::GenerateOptions;
use arcade_plan::pipeline::{DemoContext, GenerateRequest, generate_to_file, load_scene};
use clap::Args;

use crate::common::progress_bar;

/// Arguments of `arcade-cli generate`.
#[derive(Args, Debug)]
pub struct GenerateArgs {
    /// The demonstration (.mcap).
    pub demo: PathBuf,
    /// Number of candidate indices to try.
    #[arg(short = 'n', long, default_value_t = 15)]
    pub count: u64,
    /// Scene: a scene file (ARCADE YAML/JSON or MoveIt PlanningScene YAML) or an embedded task scene name.
    #[arg(long)]
    pub scene: Option<String>,
    /// Seed of the run: candidate i uses the RNG stream (seed, i).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// First candidate index.
    #[arg(long, default_value_t = 0)]
    pub first_index: u64,
    /// Episode of the demo file.
    #[arg(long, default_value_t = 0)]
    pub episode: usize,
    /// URDF instead of the one in the demo file.
    #[arg(long)]
    pub urdf: Option<PathBuf>,
    /// A directory that holds ROS packages, for the URDF's `package://` mesh
    /// URIs (repeatable; NAME=DIR maps one package; ROS_PACKAGE_PATH is searched too).
    #[arg(long = "package-dir", value_name = "DIR|NAME=DIR")]
    pub package_dirs: Vec<String>,
    /// Shortest waypoint interval j (steps).
    #[arg(long, default_value_t = 10)]
    pub min_gap: usize,
    /// Longest waypoint interval k (steps).
    #[arg(long, default_value_t = 30)]
    pub max_gap: usize,
    /// Output candidates (.mcap).
    #[arg(short, long)]
    pub output: PathBuf,
}

/// Runs the subcommand.
pub fn run(args: &GenerateArgs) -> Result<()> {
    if args.count == 0 {
        anyhow::bail!("-n must be at least 1");
    }
    let ctx = DemoContext::from_file_with(
        &args.demo,
        args.episode,
        args.urdf.as_deref(),
        &crate::robot_cmd::load_options(&args.package_dirs),
    )?;
    let task = ctx.task();
    let (scene, scene_desc) = load_scene(args.scene.as_deref(), task.as_deref())?;
    let options = GenerateOptions {
        min_gap: args.min_gap,
        max_gap: args.max_gap,
        ..GenerateOptions::default()
    };
    eprintln!(
        "generating {} candidates from '{}' ({} steps, {} key poses) in {scene_desc}",
        args.count,
        ctx.demo.meta.id,
        ctx.demo.len(),
        ctx.demo.meta.key_pose_indices.len()
    );
    let pb = progress_bar(args.count, "candidates");
    let report = generate_to_file(
        &ctx,
        &scene,
        &scene_desc,
        &GenerateRequest {
            options,
            seed: args.seed,
            first_index: args.first_index,
            count: args.count,
        },
        &args.output,
        |done, planned| {
            pb.set_position(done);
            pb.set_message(format!("{planned} planned"));
        },
    );
    pb.finish_and_clear();
    let report = report?;
    println!(
        "wrote {}: {} of {} candidates planned in {:.2} s ({:.1} per second)",
        args.output.display(),
        report.planned,
        report.tried,
        report.seconds,
        report.tried as f64 / report.seconds.max(1e-9)
    );
    for (k, n) in &report.failed {
        println!("  failed ({k}): {n}, e.g. {}", report.examples[k]);
    }
    Ok(())
}
