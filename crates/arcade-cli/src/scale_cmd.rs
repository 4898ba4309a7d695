//! `arcade-cli scale`: generate and validate until the dataset is big enough.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::{Context, Result, bail};
use arcade_plan::pipeline::{AcceptedSource, DemoContext, ScaleRequest, load_scene, scale_to_file};
use arcade_plan::review::KeyPoseRule;
use arcade_plan::scale::{ShardSpec, StopReason};
use clap::Args;

/// Arguments of `arcade-cli scale`.
#[derive(Args, Debug)]
pub struct ScaleArgs {
    /// Algorithm 2's beta: keep a candidate iff its DTW sum <= beta * min(S).
    #[arg(long, default_value_t = 0.95)]
    pub beta: f64,
    /// The demonstration (default: the built-in demo of --task).
    #[arg(long)]
    pub demo: Option<PathBuf>,
    /// A directory that holds ROS packages, for `package://` mesh URIs of the
    /// demo file's URDF (repeatable; NAME=DIR maps one package; ROS_PACKAGE_PATH is searched too).
    #[arg(long = "package-dir", value_name = "DIR|NAME=DIR")]
    pub package_dirs: Vec<String>,
    /// The accepted set (e.g. from `arcade-cli review`); default: candidates
    /// 0..--review-count judged by the rule-based reviewer.
    #[arg(long)]
    pub accepted: Option<PathBuf>,
    /// Kept candidates to stop at.
    #[arg(long, default_value_t = 100)]
    pub target: usize,
    /// Candidate indices to try at most.
    #[arg(long, default_value_t = 20_000)]
    pub max_candidates: u64,
    /// Seed of the run.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Task of the built-in demo (without --demo).
    #[arg(long, default_value = "pick_and_place")]
    pub task: String,
    /// Source of the built-in demo: ar or kinesthetic.
    #[arg(long, default_value = "ar")]
    pub source: String,
    /// Without --accepted: how many candidates the rule-based reviewer judges.
    #[arg(long, default_value_t = 12)]
    pub review_count: u64,
    /// Scene file or embedded scene name (default: the demo's task scene).
    #[arg(long)]
    pub scene: Option<String>,
    /// Candidates per parallel batch (default: 64 per thread).
    #[arg(long)]
    pub batch: Option<usize>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Continue the run that wrote --output.
    #[arg(long)]
    pub resume: bool,
    /// Try only shard K of N of the candidate budget (contiguous index
    /// ranges, e.g. 2/4) and write a shard file for `arcade-cli merge`.
    #[arg(long, value_name = "K/N")]
    pub shard: Option<String>,
    /// Output dataset.
    #[arg(short, long, default_value = "scale.mcap")]
    pub output: PathBuf,
}

/// Runs the subcommand.
pub fn run(args: &ScaleArgs) -> Result<()> {
    if !(args.beta.is_finite() && args.beta > 0.0) {
        bail!("--beta {} must be a finite number > 0", args.beta);
    }
    if args.target == 0 {
        bail!("--target must be at least 1");
    }
    if args.max_candidates == 0 {
        bail!("--max-candidates must be at least 1");
    }
    let shard = match &args.shard {
        Some(s) => ShardSpec::parse(s).with_context(|| format!("--shard {s}"))?,
        None => ShardSpec::WHOLE,
    };
    if let Some(t) = args.threads {
        rayon::ThreadPoolBuilder::new()
            .num_threads(t)
            .build_global()
            .context("--threads")?;
    }
    let ctx = match &args.demo {
        Some(p) => DemoContext::from_file_with(
            p,
            0,
            None,
            &crate::robot_cmd::load_options(&args.package_dirs),
        )?,
        None => DemoContext::builtin(&args.task, &args.source, args.seed)?,
    };
    eprintln!("demo: {} ({} steps)", ctx.origin, ctx.demo.len());
    let (scene, scene_desc) = load_scene(args.scene.as_deref(), ctx.task().as_deref())?;
    eprintln!("scene: {scene_desc}");
    let request = ScaleRequest {
        beta: args.beta,
        target: args.target,
        max_candidates: args.max_candidates,
        seed: args.seed,
        batch_size: args.batch,
        accepted: match &args.accepted {
            Some(p) => AcceptedSource::File(p.clone()),
            None => AcceptedSource::Rule {
                count: args.review_count,
                rule: KeyPoseRule::default(),
            },
        },
        resume: args.resume,
        shard,
    };
    let stop = Arc::new(AtomicBool::new(false));
    {
        let stop = Arc::clone(&stop);
        // Without a handler (e.g. one already installed) Ctrl-C simply kills the run: no file.
        let _ = ctrlc::set_handler(move || {
            if stop.swap(true, Ordering::SeqCst) {
                std::process::exit(130);
            }
            eprintln!(
                "\ninterrupted: finishing the current batch and writing what was kept (Ctrl-C again to abort)"
            );
        });
    }
    let pb = indicatif::ProgressBar::new(args.target as u64);
    pb.set_style(
        indicatif::ProgressStyle::with_template(
            "kept {pos}/{len} {bar:30} [{elapsed_precise}] {msg}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let summary = scale_to_file(
        &ctx,
        &scene,
        &scene_desc,
        &request,
        &args.output,
        &stop,
        |p| {
            pb.set_position(p.kept as u64);
            pb.set_message(format!(
                "tried {}, acceptance {:.1}%, {:.1} candidates/s",
                p.tried,
                100.0 * p.acceptance_rate(),
                p.tried as f64 / p.elapsed_s.max(1e-9)
            ));
        },
    );
    pb.finish_and_clear();
    let summary = summary?;
    for n in &summary.review_notes {
        eprintln!("  review: {n}");
    }
    eprintln!("accepted set: {}", summary.accepted_desc);
    let report = &summary.report;
    let p = &report.progress;
    if !shard.is_whole() {
        println!(
            "shard {shard}: candidates {}..{} of the budget; merge all {} shards with `arcade-cli merge`",
            report.range[0], report.range[1], shard.count
        );
    }
    println!(
        "wrote {}: 1 original + {} accepted + {} scaled demonstrations (beta {}, threshold {:.4})",
        args.output.display(),
        summary.accepted,
        p.kept,
        args.beta,
        report.threshold
    );
    println!(
        "  tried {} candidates in {:.1} s ({:.1}/s): {} planned, {} kept ({:.1}% of planned), {} rejected by DTW; generation {:.1} s, validation {:.2} s",
        p.tried,
        p.elapsed_s,
        p.tried as f64 / p.elapsed_s.max(1e-9),
        p.generated,
        p.kept,
        100.0 * p.acceptance_rate(),
        p.rejected,
        p.generate_s,
        p.validate_s
    );
    for (k, n) in &p.failed {
        println!("  failed ({k}): {n}");
    }
    let ph = summary.phases;
    println!(
        "  where the generation time goes (seconds over all threads, phases that completed): IK {:.1}, planning {:.1}, exact re-validation {:.1}, timing {:.1}",
        ph.ik_s, ph.plan_s, ph.exact_s, ph.timing_s
    );
    match report.stop {
        StopReason::Target => {}
        StopReason::Budget if !shard.is_whole() => {}
        StopReason::Budget => println!(
            "  note: the candidate budget ran out before the target ({} of {} kept); raise --max-candidates or lower the target",
            p.kept, args.target
        ),
        StopReason::Interrupted => println!(
            "  interrupted: {} kept so far; `--resume` continues from candidate {}",
            p.kept, p.next_index
        ),
    }
    Ok(())
}
