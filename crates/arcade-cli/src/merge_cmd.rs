//! `arcade-cli merge`: shard files of one scale run into the run's file.

use std::path::PathBuf;

use anyhow::Result;
use arcade_plan::merge::{MergeOptions, merge_shards};
use arcade_plan::scale::StopReason;
use clap::Args;

/// Arguments of `arcade-cli merge`.
#[derive(Args, Debug)]
pub struct MergeArgs {
    /// Shard files written by `arcade-cli scale --shard K/N` (any order; all
    /// N shards of the run).
    #[arg(required = true)]
    pub shards: Vec<PathBuf>,
    /// Output dataset: the file the unsharded run would have written.
    #[arg(short, long, default_value = "scale.mcap")]
    pub output: PathBuf,
}

/// Runs the subcommand.
pub fn run(args: &MergeArgs) -> Result<()> {
    let report = merge_shards(&args.shards, &args.output, &MergeOptions::default())?;
    let p = &report.progress;
    println!(
        "wrote {}: {} shards merged, {} scaled demonstrations from candidates {}..{} ({} tried, {} planned, {} rejected by DTW)",
        args.output.display(),
        report.shard_count,
        p.kept,
        p.next_index - p.tried,
        p.next_index,
        p.tried,
        p.generated,
        p.rejected
    );
    if !report.unneeded.is_empty() {
        println!(
            "  target {} reached at candidate {}: shard(s) {:?} not needed",
            report.target,
            report.cut_index.unwrap_or_default(),
            report.unneeded
        );
    }
    if report.stop == StopReason::Budget {
        println!(
            "  note: the candidate budget ran out before the target ({} of {} kept)",
            p.kept, report.target
        );
    }
    Ok(())
}
