//! The scale loop (the paper's step 4): generate candidates in parallel
//! batches, validate each against the accepted set with DTW (Algorithm 2,
//! [`arcade_dtw::Validator`]), keep the accepted ones, stop at the target.
//!
//! One implementation for the CLI, Python and distributed shards:
//!
//! - Candidates are tried in index order from [`ScaleOptions::first_index`]
//!   up to [`ScaleOptions::end_index`] (a shard's range, or the candidate
//!   budget). Candidate `i` is [`Generator::candidate`]`(seed, i)` and its
//!   left-out index `l` is drawn from `(seed, i)`, so the decision on every
//!   index is the same whatever the batch size and thread count.
//! - Kept candidates are the accepted ones in index order; the run stops at
//!   the first index where [`ScaleOptions::target`] are kept. Batches are
//!   computed in parallel, so a batch may generate candidates past that
//!   index: they are not reported, and the reported counts stop at the index
//!   that completed the target, so the counts too are deterministic.
//! - The DTW compares states: the group's joints followed by the gripper
//!   state (0 open, 1 closed) per step, the learning view's state.
//! - A stop flag (Ctrl-C) is honoured between batches; everything kept so far
//!   is handed to the sink before the loop returns.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use std::path::Path;

use arcade_core::demo::{DatasetMeta, Demonstration, EpisodeRole};
use arcade_core::mcap_io::{DatasetReader, DatasetWriter};
use arcade_dtw::{Series, Validator};
use serde::Serialize;

use crate::error::Result;
use crate::generate::Generator;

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
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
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
    mut on_kept: impl FnMut(Demonstration) -> Result<()>,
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
        let results = generator.batch(options.seed, next..end);
        p.generate_s += tg.elapsed().as_secs_f64();
        let ok: Vec<(u64, &Demonstration)> = results
            .iter()
            .filter_map(|(i, r)| r.as_ref().ok().map(|d| (*i, d)))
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
        for (i, r) in results {
            match r {
                Err(f) => {
                    *p.failed.entry(f.kind().to_owned()).or_default() += 1;
                }
                Ok(mut demo) => {
                    p.generated += 1;
                    if accepted_at.get(&i).copied().unwrap_or(false) {
                        demo.meta.role = EpisodeRole::Scaled;
                        demo.meta.accepted = Some(true);
                        p.kept += 1;
                        on_kept(demo)?;
                    } else {
                        p.rejected += 1;
                    }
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
    /// Loop settings.
    pub options: ScaleOptions,
    /// Dataset facts to record (robot, group, joints, task, extra); beta,
    /// seed and counts are filled in.
    pub meta: DatasetMeta,
    /// The robot description to embed.
    pub urdf: Option<&'a str>,
}

/// What [`run_to_file`] did.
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
}

/// Key of the dataset metadata that records a run's state.
pub const SCALE_META_KEY: &str = "scale";

/// Runs `job` and writes `path` atomically (a temporary file renamed when
/// complete). With `resume`, `path` must be a finished file of the same run
/// (same seed, beta, demo and accepted set): its kept candidates are copied
/// and the run continues from the next candidate index it recorded.
/// An interrupted run (the `stop` flag) still writes a valid file with
/// everything kept so far.
pub fn run_to_file(
    job: &ScaleJob<'_>,
    path: &Path,
    resume: bool,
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
    let run_id = serde_json::json!({
        "seed": job.options.seed,
        "beta": job.beta,
        "demo": job.demo.meta.id,
        "accepted": job.accepted.iter().map(|d| d.meta.id.clone()).collect::<Vec<_>>(),
    });
    // Resume: the kept candidates of the previous file, and where it stopped.
    let mut previous: Vec<Demonstration> = Vec::new();
    let mut options = job.options.clone();
    let mut before = ScaleProgress::default();
    if resume && path.exists() {
        let reader = DatasetReader::open(path)?;
        let state = reader.meta().extra.get(SCALE_META_KEY).cloned();
        let Some(state) = state else {
            return Err(invalid(path, "it has no scale-run record to resume from"));
        };
        if state.get("run") != Some(&run_id) {
            return Err(invalid(
                path,
                &format!(
                    "it was written by another run ({}), not this one ({run_id})",
                    state.get("run").cloned().unwrap_or_default()
                ),
            ));
        }
        if let Ok(p) = serde_json::from_value::<ScaleProgressRecord>(state["progress"].clone()) {
            before = p.into_progress();
        }
        for demo in reader {
            let demo = demo?;
            if demo.meta.role == EpisodeRole::Scaled {
                previous.push(demo);
            }
        }
        options.first_index = before.next_index.max(options.first_index);
    }
    let resumed_kept = previous.len();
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
    for d in &previous {
        writer.write_episode(d)?;
    }
    options.target = job.options.target.saturating_sub(resumed_kept);
    let (mut progress, stop_reason) = run_scale(
        job.generator,
        &validator,
        &options,
        stop,
        |d| Ok(writer.write_episode(&d)?),
        |p| {
            let mut total = p.clone();
            total.merge_before(&before);
            on_progress(&total)
        },
    )?;
    progress.merge_before(&before);
    if progress.next_index < options.first_index {
        progress.next_index = options.first_index;
    }
    let record = serde_json::json!({
        "run": run_id,
        "progress": progress,
        "stop": stop_reason,
        "target": job.options.target,
        "end_index": job.options.end_index,
        "threshold": validator.threshold(),
        "s_values": validator.s_values(),
    });
    let m = writer.meta_mut();
    m.extra.insert(SCALE_META_KEY.into(), record);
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
    })
}

fn invalid(path: &Path, reason: &str) -> crate::error::Error {
    crate::error::Error::Core(arcade_core::Error::Dataset {
        reason: format!("cannot resume: {reason}"),
        path: path.to_path_buf(),
    })
}

#[derive(serde::Deserialize)]
struct ScaleProgressRecord {
    tried: u64,
    generated: u64,
    kept: usize,
    rejected: u64,
    failed: BTreeMap<String, u64>,
    next_index: u64,
    generate_s: f64,
    validate_s: f64,
    elapsed_s: f64,
}

impl ScaleProgressRecord {
    fn into_progress(self) -> ScaleProgress {
        ScaleProgress {
            tried: self.tried,
            generated: self.generated,
            kept: self.kept,
            rejected: self.rejected,
            failed: self.failed,
            next_index: self.next_index,
            generate_s: self.generate_s,
            validate_s: self.validate_s,
            elapsed_s: self.elapsed_s,
        }
    }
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
