//! Bindings of candidate generation and `scale`: whole jobs from
//! `arcade_plan::pipeline`, run on the module's fork-safe rayon pool with the
//! GIL released. Reports come back as JSON text (the Python wrapper parses it).

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};

use arcade_plan::generate::GenerateOptions;
use arcade_plan::merge::{MergeOptions, merge_shards};
use arcade_plan::pipeline::{
    AcceptedSource, DemoContext, GenerateRequest, ScaleRequest, generate_to_file, load_scene,
    scale_to_file,
};
use arcade_plan::review::KeyPoseRule;
use arcade_plan::scale::{ScaleProgress, ShardSpec};
use pyo3::prelude::*;

use crate::errors::{PlanningError, chain_message, core_error, dtw_error};
use crate::parallel;

/// Maps an `arcade-plan` error to its Python exception.
pub fn plan_error(e: arcade_plan::Error) -> PyErr {
    match e {
        arcade_plan::Error::Core(c) => core_error(c),
        arcade_plan::Error::Dtw(d) => dtw_error(d),
        other => PlanningError::new_err(chain_message(&other)),
    }
}

fn context(
    demo: Option<PathBuf>,
    task: &str,
    source: &str,
    seed: u64,
) -> arcade_plan::Result<DemoContext> {
    match demo {
        Some(p) => DemoContext::from_file(&p, 0, None),
        None => DemoContext::builtin(task, source, seed),
    }
}

/// Generates candidates `first_index .. first_index + count` from episode 0
/// of `demo` into `output`; returns the report as JSON.
#[pyfunction]
#[pyo3(signature = (demo, output, count = 15, seed = 0, first_index = 0, scene = None, min_gap = 10, max_gap = 30))]
#[allow(clippy::too_many_arguments)]
fn generate_json(
    py: Python<'_>,
    demo: PathBuf,
    output: PathBuf,
    count: u64,
    seed: u64,
    first_index: u64,
    scene: Option<String>,
    min_gap: usize,
    max_gap: usize,
) -> PyResult<String> {
    py.detach(|| {
        parallel::install(|| -> arcade_plan::Result<String> {
            let ctx = DemoContext::from_file(&demo, 0, None)?;
            let (sc, desc) = load_scene(scene.as_deref(), ctx.task().as_deref())?;
            let request = GenerateRequest {
                options: GenerateOptions {
                    min_gap,
                    max_gap,
                    ..GenerateOptions::default()
                },
                seed,
                first_index,
                count,
            };
            let report = generate_to_file(&ctx, &sc, &desc, &request, &output, |_, _| {})?;
            Ok(serde_json::to_string(&report).unwrap_or_default())
        })
    })
    .map_err(plan_error)
}

/// Runs `scale` (or shard `shard = (K, N)` of it) into `output`; returns
/// the summary as JSON. `progress`, when given, is called with the counts
/// (JSON text) after each batch, with the GIL held; an exception it raises
/// (or a pending signal such as Ctrl-C) stops the run after that batch, the
/// file is still written, and the exception is raised afterwards.
#[pyfunction]
#[pyo3(signature = (output, beta = 0.95, demo = None, accepted = None, target = 100, max_candidates = 20000, seed = 0, task = "pick_and_place".to_owned(), source = "ar".to_owned(), review_count = 12, scene = None, resume = false, shard = None, batch_size = None, progress = None))]
#[allow(clippy::too_many_arguments)]
fn scale_json(
    py: Python<'_>,
    output: PathBuf,
    beta: f64,
    demo: Option<PathBuf>,
    accepted: Option<PathBuf>,
    target: usize,
    max_candidates: u64,
    seed: u64,
    task: String,
    source: String,
    review_count: u64,
    scene: Option<String>,
    resume: bool,
    shard: Option<(u64, u64)>,
    batch_size: Option<usize>,
    progress: Option<Py<PyAny>>,
) -> PyResult<String> {
    let shard = match shard {
        Some((k, n)) => ShardSpec::new(k, n).map_err(plan_error)?,
        None => ShardSpec::WHOLE,
    };
    let stop = AtomicBool::new(false);
    let mut raised: Option<PyErr> = None;
    let result = py.detach(|| {
        parallel::install(|| -> arcade_plan::Result<String> {
            let ctx = context(demo, &task, &source, seed)?;
            let (sc, desc) = load_scene(scene.as_deref(), ctx.task().as_deref())?;
            let request = ScaleRequest {
                beta,
                target,
                max_candidates,
                seed,
                batch_size,
                accepted: match accepted {
                    Some(p) => AcceptedSource::File(p),
                    None => AcceptedSource::Rule {
                        count: review_count,
                        rule: KeyPoseRule::default(),
                    },
                },
                resume,
                shard,
            };
            let on_progress = |p: &ScaleProgress| {
                let Some(cb) = progress.as_ref() else {
                    return;
                };
                let text = serde_json::to_string(p).unwrap_or_default();
                Python::attach(|py| {
                    let outcome = py.check_signals().and_then(|()| cb.call1(py, (text,)));
                    if let Err(e) = outcome {
                        raised.get_or_insert(e);
                        stop.store(true, Ordering::SeqCst);
                    }
                });
            };
            let summary = scale_to_file(&ctx, &sc, &desc, &request, &output, &stop, on_progress)?;
            Ok(serde_json::to_string(&summary).unwrap_or_default())
        })
    });
    if let Some(e) = raised {
        return Err(e);
    }
    result.map_err(plan_error)
}

/// Merges the shard files `shards` of one scale run into `output`; returns
/// the report as JSON. With `require_all = False`, shards after the cut
/// (the `target`-th kept candidate) may be absent.
#[pyfunction]
#[pyo3(signature = (shards, output, require_all = true))]
fn merge_json(
    py: Python<'_>,
    shards: Vec<PathBuf>,
    output: PathBuf,
    require_all: bool,
) -> PyResult<String> {
    py.detach(|| -> arcade_plan::Result<String> {
        let options = MergeOptions {
            require_all,
            allow_incomplete: false,
        };
        let report = merge_shards(&shards, &output, &options)?;
        Ok(serde_json::to_string(&report).unwrap_or_default())
    })
    .map_err(plan_error)
}

/// Adds the functions to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(generate_json, m)?)?;
    m.add_function(wrap_pyfunction!(scale_json, m)?)?;
    m.add_function(wrap_pyfunction!(merge_json, m)?)?;
    Ok(())
}
