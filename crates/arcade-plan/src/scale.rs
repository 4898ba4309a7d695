//! The scale loop (the paper's step 4): generate candidates in parallel
//! batches, validate each against the accepted set with DTW (Algorithm 2,
//! [`arcade_dtw::Validator`]), keep the accepted ones, stop at the target.
//!
//! One implementation for the CLI, Python and distributed shards:
//!
//! - Candidates are tried in index order from [`ScaleOptions::first_index`]
//!   up to [`ScaleOptions::end_index`] (the candidate budget). Candidate `i`
//!   is [`Generator::candidate`]`(seed, i)` and its left-out index `l` is
//!   drawn from `(seed, i)`, so the decision on every index is the same
//!   whatever the batch size, thread count or shard that tries it.
//! - Kept candidates are the accepted ones in index order; the run stops at
//!   the first index where [`ScaleOptions::target`] are kept. Batches are
//!   computed in parallel, so a batch may generate candidates past that
//!   index: they are not reported, and the reported counts stop at the index
//!   that completed the target, so the counts too are deterministic.
//! - The DTW compares states: the group's joints followed by the gripper
//!   state (0 open, 1 closed) per step, the learning view's state.
//! - A candidate's path is re-validated exactly ([`Generator::verify`]) only
//!   when DTW accepts it: a kept candidate always passed, and one that fails
//!   is counted as failed (`exact_check`), not kept. A candidate DTW rejects
//!   is counted as rejected without the check (the kept set is the same as
//!   checking every candidate first; only such a candidate's count could
//!   differ). In `arcade-cli scale --beta 0.95` this took the run from
//!   11.7 / 8.6 s to 6.1 / 5.0 s (two alternating pairs of runs, the same
//!   output file byte for byte).
//! - A stop flag (Ctrl-C) is honoured between batches; everything kept so far
//!   is handed to the sink before the loop returns.
//!
//! # Shards (`docs/distributed.md`)
//! A run's budget `first_index .. end_index` (`B` indices) splits into `N`
//! contiguous shards: shard `K` of `N` (1-based) tries
//! `first + floor(B (K-1) / N) .. first + floor(B K / N)` with the run's
//! target as its own stopping rule (a shard never needs more than `target`
//! kept: a candidate after its `target`-th kept one has `target` kept
//! candidates before it in index order). Its file records the run, the
//! budget, the shard and its range, and the fate of every index it tried
//! ([`ScaleRecord`]); [`crate::merge::merge_shards`] walks the shards in
//! index order, cuts at the `target`-th kept candidate and writes exactly
//! the file of the unsharded run.
//!
//! An unsharded run ([`run_to_file`]) is shard 1 of 1: it writes its shard to
//! a temporary file next to the output and merges that one shard into the
//! output. The output is thus made by the same code from the same decoded
//! episodes whether the run was split or not, and the two files are equal
//! byte for byte (a direct write would differ from a merged one in the last
//! bit of some quaternions: a rotation read back from its quaternion does
//! not always give the same quaternion again). The file records no wall-clock
//! times, so the same run gives the same bytes.

use std::collections::BTreeMap;
use std::ops::Range;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use std::path::{Path, PathBuf};

use arcade_core::demo::{DatasetMeta, Demonstration, EpisodeRole};
use arcade_core::mcap_io::{DatasetReader, DatasetWriter};
use arcade_dtw::{Series, Validator};
use serde::{Deserialize, Serialize};

use crate::error::Result;
use crate::generate::{FailureReason, Generator};
use crate::merge::{MergeOptions, merge_shards, read_scale_record};
use rayon::prelude::*;

/// The DTW series of a demonstration: joints then gripper (0/1), per step.
pub fn state_series(demo: &Demonstration) -> Vec<f64> {
    let mut out = Vec::with_capacity(demo.len() * (demo.dof() + 1));
    for (q, &g) in demo.joints.iter().zip(&demo.gripper_closed) {
        out.extend_from_slice(q);
        out.push(if g { 1.0 } else { 0.0 });
    }
    out
}

/// Settings of a scale run.
#[derive(Clone, Debug)]
pub struct ScaleOptions {
    /// Seed of the run (candidates and left-out draws).
    pub seed: u64,
    /// Kept candidates to stop at.
    pub target: usize,
    /// First candidate index to try.
    pub first_index: u64,
    /// One past the last candidate index to try.
    pub end_index: u64,
    /// Candidates generated per parallel batch.
    pub batch_size: usize,
}

/// Counts of a run so far.
#[derive(Clone, Debug, Default, Serialize)]
pub struct ScaleProgress {
    /// Candidate indices decided (generated and validated, or failed).
    pub tried: u64,
    /// Candidates planned successfully.
    pub generated: u64,
    /// Candidates kept (accepted by the validation).
    pub kept: usize,
    /// Candidates the validation rejected.
    pub rejected: u64,
    /// Failed candidates by reason.
    pub failed: BTreeMap<String, u64>,
    /// The next candidate index to try (for resuming).
    pub next_index: u64,
    /// Time spent generating (s, wall clock).
    pub generate_s: f64,
    /// Time spent validating (s, wall clock).
    pub validate_s: f64,
    /// Total time (s).
    pub elapsed_s: f64,
}

impl ScaleProgress {
    /// Kept over generated (0 when none was generated).
    pub fn acceptance_rate(&self) -> f64 {
        if self.generated == 0 {
            0.0
        } else {
            self.kept as f64 / self.generated as f64
        }
    }
}

/// Why a run ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StopReason {
    /// The target was reached.
    Target,
    /// Every candidate index of the range was tried.
    Budget,
    /// The stop flag was raised.
    Interrupted,
}

/// Runs the loop. `on_kept` receives each kept candidate (role
/// [`EpisodeRole::Scaled`], accepted), in index order, as soon as its batch
/// is done; `on_progress` the counts after each batch.
pub fn run_scale(
    generator: &Generator<'_>,
    validator: &Validator,
    options: &ScaleOptions,
    stop: &AtomicBool,
    on_kept: impl FnMut(Demonstration) -> Result<()>,
    on_progress: impl FnMut(&ScaleProgress),
) -> Result<(ScaleProgress, StopReason)> {
    run_scale_recorded(
        generator,
        validator,
        options,
        stop,
        on_kept,
        |_, _| {},
        on_progress,
    )
}

/// [`run_scale`], also telling `on_failed(index, reason)` about each failed
/// candidate (in index order, up to the index that completed the target).
pub fn run_scale_recorded(
    generator: &Generator<'_>,
    validator: &Validator,
    options: &ScaleOptions,
    stop: &AtomicBool,
    mut on_kept: impl FnMut(Demonstration) -> Result<()>,
    mut on_failed: impl FnMut(u64, &'static str),
    mut on_progress: impl FnMut(&ScaleProgress),
) -> Result<(ScaleProgress, StopReason)> {
    let t0 = Instant::now();
    let mut p = ScaleProgress {
        next_index: options.first_index,
        ..Default::default()
    };
    let batch = options.batch_size.max(1) as u64;
    let mut next = options.first_index;
    let reason = loop {
        if p.kept >= options.target {
            break StopReason::Target;
        }
        if next >= options.end_index {
            break StopReason::Budget;
        }
        if stop.load(Ordering::Relaxed) {
            break StopReason::Interrupted;
        }
        let end = next.saturating_add(batch).min(options.end_index);
        let tg = Instant::now();
        let results = generator.batch_unverified(options.seed, next..end);
        p.generate_s += tg.elapsed().as_secs_f64();
        let ok: Vec<(u64, &Demonstration)> = results
            .iter()
            .filter_map(|(i, r)| r.as_ref().ok().map(|c| (*i, &c.demo)))
            .collect();
        let series_data: Vec<Vec<f64>> = ok.iter().map(|(_, d)| state_series(d)).collect();
        let dims = generator_dims(&ok);
        let mut series = Vec::with_capacity(ok.len());
        for s in &series_data {
            series.push(Series::new(s, dims)?);
        }
        let indices: Vec<u64> = ok.iter().map(|(i, _)| *i).collect();
        let tv = Instant::now();
        let decisions = validator.validate_indexed(&series, options.seed, &indices)?;
        p.validate_s += tv.elapsed().as_secs_f64();
        let mut accepted_at: BTreeMap<u64, bool> = BTreeMap::new();
        for d in &decisions {
            accepted_at.insert(d.index, d.accepted);
        }
        // The exact re-validation, of the accepted candidates only (the
        // others are not used), in parallel: `Some` accepted and valid,
        // `None` rejected by DTW.
        let tg = Instant::now();
        let results: Vec<(
            u64,
            std::result::Result<Option<Demonstration>, FailureReason>,
        )> = results
            .into_par_iter()
            .map(|(i, r)| {
                let r = r.and_then(|c| {
                    if accepted_at.get(&i).copied().unwrap_or(false) {
                        generator.verify(&c)?;
                        Ok(Some(c.demo))
                    } else {
                        Ok(None)
                    }
                });
                (i, r)
            })
            .collect();
        p.generate_s += tg.elapsed().as_secs_f64();
        for (i, r) in results {
            match r {
                Err(f) => {
                    *p.failed.entry(f.kind().to_owned()).or_default() += 1;
                    on_failed(i, f.kind());
                }
                Ok(Some(mut demo)) => {
                    p.generated += 1;
                    demo.meta.role = EpisodeRole::Scaled;
                    demo.meta.accepted = Some(true);
                    p.kept += 1;
                    on_kept(demo)?;
                }
                Ok(None) => {
                    p.generated += 1;
                    p.rejected += 1;
                }
            }
            p.tried += 1;
            p.next_index = i + 1;
            if p.kept >= options.target {
                break;
            }
        }
        next = p.next_index;
        p.elapsed_s = t0.elapsed().as_secs_f64();
        on_progress(&p);
    };
    p.elapsed_s = t0.elapsed().as_secs_f64();
    Ok((p, reason))
}

fn generator_dims(ok: &[(u64, &Demonstration)]) -> usize {
    ok.first().map(|(_, d)| d.dof() + 1).unwrap_or(1)
}

/// Which share of a run's candidate indices a shard tries: shard `index` of
/// `count`, 1-based (see the module docs for the ranges).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct ShardSpec {
    /// This shard, `1..=count`.
    pub index: u64,
    /// Number of shards of the run.
    pub count: u64,
}

impl ShardSpec {
    /// The whole run (shard 1 of 1).
    pub const WHOLE: ShardSpec = ShardSpec { index: 1, count: 1 };

    /// Shard `index` of `count`; errors unless `1 <= index <= count`.
    pub fn new(index: u64, count: u64) -> Result<Self> {
        if count == 0 || index == 0 || index > count {
            return Err(invalid_arg(
                "shard",
                format!("{index}/{count}: it must be K/N with 1 <= K <= N"),
            ));
        }
        Ok(Self { index, count })
    }

    /// Parses `K/N` (e.g. `2/4`).
    pub fn parse(text: &str) -> Result<Self> {
        let bad = || {
            invalid_arg(
                "shard",
                format!("'{text}': expected K/N, e.g. 2/4 (shard 2 of 4)"),
            )
        };
        let (k, n) = text.split_once('/').ok_or_else(bad)?;
        let k = k.trim().parse::<u64>().map_err(|_| bad())?;
        let n = n.trim().parse::<u64>().map_err(|_| bad())?;
        Self::new(k, n)
    }

    /// Whether this is the whole run.
    pub fn is_whole(&self) -> bool {
        self.count == 1
    }

    /// The candidate indices this shard tries, out of the run's budget
    /// `first .. end`: `first + floor(B (K-1) / N) .. first + floor(B K / N)`
    /// with `B = end - first`. The shards of a run tile the budget.
    pub fn range(&self, first: u64, end: u64) -> Range<u64> {
        let b = u128::from(end.saturating_sub(first));
        let at = |k: u64| -> u64 {
            let off = b * u128::from(k) / u128::from(self.count.max(1));
            first.saturating_add(u64::try_from(off).unwrap_or(u64::MAX))
        };
        at(self.index - 1)..at(self.index)
    }
}

impl std::fmt::Display for ShardSpec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// What identifies a run (checked on resume and merge).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunId {
    /// Seed of the run.
    pub seed: u64,
    /// Algorithm 2's beta.
    pub beta: f64,
    /// Id of the original demonstration.
    pub demo: String,
    /// Ids of the accepted set, in order.
    pub accepted: Vec<String>,
}

/// A shard and the indices it covers.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct ShardRange {
    /// The shard, 1-based.
    pub index: u64,
    /// Number of shards of the run.
    pub count: u64,
    /// First candidate index of its range.
    pub first_index: u64,
    /// One past the last candidate index of its range.
    pub end_index: u64,
}

/// Counts as recorded in a file (no wall-clock times, so that the same run
/// gives the same bytes).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RecordedProgress {
    /// Candidate indices decided.
    pub tried: u64,
    /// Candidates planned.
    pub generated: u64,
    /// Candidates kept.
    pub kept: usize,
    /// Candidates the validation rejected.
    pub rejected: u64,
    /// Failed candidates by reason.
    pub failed: BTreeMap<String, u64>,
    /// The next candidate index to try: indices `shard.first_index ..
    /// next_index` were all decided.
    pub next_index: u64,
}

/// The record of a scale run in a file's metadata (`extra["scale"]`): all a
/// resume or a merge needs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ScaleRecord {
    /// The run.
    pub run: RunId,
    /// First candidate index of the run's budget.
    pub first_index: u64,
    /// One past the last candidate index of the run's budget.
    pub end_index: u64,
    /// Kept candidates the run stops at.
    pub target: usize,
    /// This file's shard (1 of 1 for a whole or merged run).
    pub shard: ShardRange,
    /// Counts over `shard.first_index .. progress.next_index`.
    pub progress: RecordedProgress,
    /// Why the shard stopped.
    pub stop: StopReason,
    /// Candidate indices kept, ascending.
    pub kept_indices: Vec<u64>,
    /// Candidate indices that failed, by reason, ascending; every other
    /// index tried and not kept was rejected by the validation.
    pub failed_indices: BTreeMap<String, Vec<u64>>,
    /// The acceptance threshold `beta * min(S)`.
    pub threshold: f64,
    /// `S_i` of the accepted set.
    pub s_values: Vec<f64>,
}

/// A whole scale run written to a dataset file: the original demo, the
/// accepted set and the kept candidates, each marked with its role.
pub struct ScaleJob<'a> {
    /// The generator (demo, robot group, checkers).
    pub generator: &'a Generator<'a>,
    /// The original demonstration.
    pub demo: &'a Demonstration,
    /// The accepted set (Xi_accepted).
    pub accepted: &'a [Demonstration],
    /// Algorithm 2's beta.
    pub beta: f64,
    /// Loop settings: the run's seed, target and budget (a shard's range is
    /// cut out of the budget).
    pub options: ScaleOptions,
    /// Dataset facts to record (robot, group, joints, task, extra); beta,
    /// seed and counts are filled in.
    pub meta: DatasetMeta,
    /// The robot description to embed.
    pub urdf: Option<&'a str>,
}

/// What [`run_to_file`] / [`run_shard_to_file`] did.
#[derive(Clone, Debug, Serialize)]
pub struct ScaleReport {
    /// Counts (over this run and, when resumed, the runs before it).
    pub progress: ScaleProgress,
    /// Why it stopped.
    pub stop: StopReason,
    /// Kept candidates taken over from the file that was resumed.
    pub resumed_kept: usize,
    /// `S_i` of the accepted set.
    pub s_values: Vec<f64>,
    /// The acceptance threshold `beta * min(S)`.
    pub threshold: f64,
    /// The shard that was run.
    pub shard: ShardSpec,
    /// Its candidate indices (`[first, end)`).
    pub range: [u64; 2],
}

/// Key of the dataset metadata that records a run's state.
pub const SCALE_META_KEY: &str = "scale";

/// Runs `job` and writes `path` atomically (a temporary file renamed when
/// complete). With `resume`, `path` must be a finished file of the same run
/// (same seed, beta, demo and accepted set): its kept candidates are copied
/// and the run continues from the next candidate index it recorded (the
/// budget may be raised). An interrupted run (the `stop` flag) still writes
/// a valid file with everything kept so far.
///
/// The run is shard 1 of 1: see the module docs.
pub fn run_to_file(
    job: &ScaleJob<'_>,
    path: &Path,
    resume: bool,
    stop: &AtomicBool,
    on_progress: impl FnMut(&ScaleProgress),
) -> Result<ScaleReport> {
    run_shard_to_file(job, ShardSpec::WHOLE, path, resume, stop, on_progress)
}

/// Removes a file when dropped (the temporary shard of a whole run).
struct RemoveOnDrop(PathBuf);

impl Drop for RemoveOnDrop {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

/// Runs shard `shard` of `job` into `path` (see the module docs); shard
/// 1 of 1 is the whole run, written through a one-shard merge. With
/// `resume`, `path` must be a file of the same run and shard.
pub fn run_shard_to_file(
    job: &ScaleJob<'_>,
    shard: ShardSpec,
    path: &Path,
    resume: bool,
    stop: &AtomicBool,
    on_progress: impl FnMut(&ScaleProgress),
) -> Result<ScaleReport> {
    let previous = if resume && path.exists() {
        Some(Previous::read(job, shard, path)?)
    } else {
        None
    };
    if !shard.is_whole() {
        return write_shard(job, shard, path, previous, stop, on_progress);
    }
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "scale.mcap".into());
    let tmp = path.with_file_name(format!(".{name}.shard-{}.mcap", std::process::id()));
    let _cleanup = RemoveOnDrop(tmp.clone());
    let report = write_shard(job, shard, &tmp, previous, stop, on_progress)?;
    merge_shards(
        &[tmp.as_path()],
        path,
        &MergeOptions {
            require_all: true,
            allow_incomplete: true,
        },
    )?;
    Ok(report)
}

/// What a resumed file holds.
struct Previous {
    kept: Vec<Demonstration>,
    record: ScaleRecord,
}

impl Previous {
    fn read(job: &ScaleJob<'_>, shard: ShardSpec, path: &Path) -> Result<Self> {
        let (_, _, record) = read_scale_record(path).map_err(|e| {
            invalid(
                path,
                &format!("it has no readable scale-run record ({})", plain(&e)),
            )
        })?;
        let run_id = run_id(job);
        if record.run != run_id {
            return Err(invalid(
                path,
                &format!(
                    "it was written by another run ({}), not this one ({})",
                    serde_json::to_string(&record.run).unwrap_or_default(),
                    serde_json::to_string(&run_id).unwrap_or_default()
                ),
            ));
        }
        if (record.shard.index, record.shard.count) != (shard.index, shard.count) {
            return Err(invalid(
                path,
                &format!(
                    "it is shard {}/{}, not {shard}",
                    record.shard.index, record.shard.count
                ),
            ));
        }
        let range = shard.range(job.options.first_index, job.options.end_index);
        if !shard.is_whole()
            && (record.shard.first_index, record.shard.end_index) != (range.start, range.end)
        {
            return Err(invalid(
                path,
                &format!(
                    "its shard covers candidates {}..{}, this one {}..{} (another candidate budget)",
                    record.shard.first_index, record.shard.end_index, range.start, range.end
                ),
            ));
        }
        if record.shard.first_index != range.start {
            return Err(invalid(
                path,
                &format!(
                    "its run starts at candidate {}, this one at {}",
                    record.shard.first_index, range.start
                ),
            ));
        }
        let mut kept = Vec::new();
        for demo in DatasetReader::open(path)? {
            let demo = demo?;
            if demo.meta.role == EpisodeRole::Scaled {
                kept.push(demo);
            }
        }
        if kept.len() != record.kept_indices.len() {
            return Err(invalid(
                path,
                &format!(
                    "it holds {} scaled episodes but its record lists {} kept candidates",
                    kept.len(),
                    record.kept_indices.len()
                ),
            ));
        }
        Ok(Self { kept, record })
    }
}

fn run_id(job: &ScaleJob<'_>) -> RunId {
    RunId {
        seed: job.options.seed,
        beta: job.beta,
        demo: job.demo.meta.id.clone(),
        accepted: job.accepted.iter().map(|d| d.meta.id.clone()).collect(),
    }
}

/// Writes shard `shard` of `job` (resuming `previous`) into `path`.
fn write_shard(
    job: &ScaleJob<'_>,
    shard: ShardSpec,
    path: &Path,
    previous: Option<Previous>,
    stop: &AtomicBool,
    mut on_progress: impl FnMut(&ScaleProgress),
) -> Result<ScaleReport> {
    let series_data: Vec<Vec<f64>> = job.accepted.iter().map(state_series).collect();
    let dims = job.demo.dof() + 1;
    let mut series = Vec::with_capacity(series_data.len());
    for s in &series_data {
        series.push(Series::new(s, dims)?);
    }
    let validator = Validator::new(&series, job.beta)?;
    let range = shard.range(job.options.first_index, job.options.end_index);
    let mut kept_indices: Vec<u64> = Vec::new();
    let mut failed_indices: BTreeMap<String, Vec<u64>> = BTreeMap::new();
    let mut before = ScaleProgress::default();
    let mut options = job.options.clone();
    options.first_index = range.start;
    options.end_index = range.end;
    let mut previous_kept = Vec::new();
    if let Some(prev) = previous {
        let p = &prev.record.progress;
        before = ScaleProgress {
            tried: p.tried,
            generated: p.generated,
            kept: p.kept,
            rejected: p.rejected,
            failed: p.failed.clone(),
            next_index: p.next_index,
            ..Default::default()
        };
        kept_indices = prev.record.kept_indices;
        failed_indices = prev.record.failed_indices;
        options.first_index = p.next_index.max(range.start);
        previous_kept = prev.kept;
    }
    let resumed_kept = previous_kept.len();
    let mut meta = job.meta.clone();
    meta.beta = Some(job.beta);
    meta.seed = Some(job.options.seed);
    let mut writer = DatasetWriter::create(path, &meta, job.urdf)?;
    let mut original = job.demo.clone();
    original.meta.role = EpisodeRole::Original;
    writer.write_episode(&original)?;
    for a in job.accepted {
        let mut a = a.clone();
        a.meta.role = EpisodeRole::Accepted;
        a.meta.accepted = Some(true);
        writer.write_episode(&a)?;
    }
    for d in &previous_kept {
        writer.write_episode(d)?;
    }
    options.target = job.options.target.saturating_sub(resumed_kept);
    let (mut progress, stop_reason) = if options.target == 0 {
        (ScaleProgress::default(), StopReason::Target)
    } else {
        run_scale_recorded(
            job.generator,
            &validator,
            &options,
            stop,
            |d| {
                if let Some(i) = d.meta.candidate_index {
                    kept_indices.push(i);
                }
                Ok(writer.write_episode(&d)?)
            },
            |i, kind| failed_indices.entry(kind.to_owned()).or_default().push(i),
            |p| {
                let mut total = p.clone();
                total.merge_before(&before);
                on_progress(&total)
            },
        )?
    };
    progress.merge_before(&before);
    if progress.next_index < options.first_index {
        progress.next_index = options.first_index;
    }
    let record = ScaleRecord {
        run: run_id(job),
        first_index: job.options.first_index,
        end_index: job.options.end_index,
        target: job.options.target,
        shard: ShardRange {
            index: shard.index,
            count: shard.count,
            first_index: range.start,
            end_index: range.end,
        },
        progress: RecordedProgress {
            tried: progress.tried,
            generated: progress.generated,
            kept: progress.kept,
            rejected: progress.rejected,
            failed: progress.failed.clone(),
            next_index: progress.next_index,
        },
        stop: stop_reason,
        kept_indices,
        failed_indices,
        threshold: validator.threshold(),
        s_values: validator.s_values().to_vec(),
    };
    let value = serde_json::to_value(&record)
        .map_err(|e| invalid_arg("scale record", format!("cannot serialise it to JSON ({e})")))?;
    let m = writer.meta_mut();
    m.extra.insert(SCALE_META_KEY.into(), value);
    m.extra.insert(
        "counts".into(),
        serde_json::json!({"original": 1, "accepted": job.accepted.len(), "scaled": progress.kept}),
    );
    writer.finish()?;
    Ok(ScaleReport {
        progress,
        stop: stop_reason,
        resumed_kept,
        s_values: validator.s_values().to_vec(),
        threshold: validator.threshold(),
        shard,
        range: [range.start, range.end],
    })
}

/// The reason of a file error without its "in <file>" tail.
fn plain(e: &crate::error::Error) -> String {
    match e {
        crate::error::Error::Core(arcade_core::Error::Dataset { reason, .. }) => reason.clone(),
        other => other.to_string(),
    }
}

fn invalid(path: &Path, reason: &str) -> crate::error::Error {
    crate::error::Error::Core(arcade_core::Error::Dataset {
        reason: format!("cannot resume: {reason}"),
        path: path.to_path_buf(),
    })
}

fn invalid_arg(what: &str, reason: String) -> crate::error::Error {
    crate::error::Error::Core(arcade_core::Error::InvalidArgument {
        what: what.into(),
        reason,
    })
}

impl ScaleProgress {
    /// Adds the counts of an earlier run (this one resumed it).
    fn merge_before(&mut self, before: &ScaleProgress) {
        self.tried += before.tried;
        self.generated += before.generated;
        self.kept += before.kept;
        self.rejected += before.rejected;
        for (k, v) in &before.failed {
            *self.failed.entry(k.clone()).or_default() += v;
        }
        self.generate_s += before.generate_s;
        self.validate_s += before.validate_s;
        self.elapsed_s += before.elapsed_s;
    }
}
