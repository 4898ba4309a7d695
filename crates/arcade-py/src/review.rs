//! Bindings of the review (`arcade_serve::review`): the browser review as a
//! session object whose `serve` releases the GIL in short slices (so Ctrl-C
//! reaches Python between them), and the rule-based review of a file.

use std::net::IpAddr;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use arcade_core::LoadOptions;
use arcade_plan::review::ReviewRules;
use arcade_serve::review::{Review, ReviewInput, ReviewServer, ServeOutcome, auto_review};
use pyo3::prelude::*;

use crate::errors::{DatasetError, FileError, InputError, chain_message, core_error};
use crate::plan::plan_error;

/// Maps an `arcade-serve` error to its Python exception.
fn serve_error(e: arcade_serve::Error) -> PyErr {
    use arcade_serve::Error as E;
    let msg = chain_message(&e);
    match e {
        E::Core(c) => core_error(c),
        E::Plan(p) => plan_error(p),
        E::Io { .. } => FileError::new_err(msg),
        E::Decisions { .. } => DatasetError::new_err(msg),
        _ => InputError::new_err(msg),
    }
}

fn input(
    candidates: PathBuf,
    demo: Option<PathBuf>,
    episode: usize,
    scene: Option<String>,
    urdf: Option<PathBuf>,
    package_dirs: Option<Vec<String>>,
) -> ReviewInput {
    ReviewInput {
        candidates,
        demo,
        demo_episode: episode,
        scene,
        urdf,
        // Where `package://` URIs resolve: each of `package_dirs` is `DIR` (a
        // folder of packages, searched) or `NAME=DIR` (package `NAME` is
        // `DIR`), as `arcade-cli`'s `--package-dir`; ROS_PACKAGE_PATH is
        // searched after them.
        load: LoadOptions::from_package_entries(package_dirs.unwrap_or_default()),
    }
}

/// A browser review: the candidates, the decisions saved next to the
/// output, and the local server of the page.
#[pyclass(module = "arcade._native")]
pub struct ReviewSession {
    review: Review,
    server: ReviewServer,
}

#[pymethods]
impl ReviewSession {
    #[new]
    #[pyo3(signature = (candidates, output, demo = None, episode = 0, scene = None, urdf = None, host = "127.0.0.1".to_owned(), port = 0, allow_remote = false, package_dirs = None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        candidates: PathBuf,
        output: PathBuf,
        demo: Option<PathBuf>,
        episode: usize,
        scene: Option<String>,
        urdf: Option<PathBuf>,
        host: String,
        port: u16,
        allow_remote: bool,
        package_dirs: Option<Vec<String>>,
    ) -> PyResult<Self> {
        let ip: IpAddr = host
            .parse()
            .map_err(|_| InputError::new_err(format!("host '{host}' is not an IP address")))?;
        py.detach(|| {
            let input = input(candidates, demo, episode, scene, urdf, package_dirs);
            let review = Review::open(&input, &output)?;
            let server = ReviewServer::bind(ip, port, allow_remote)?;
            Ok(Self { review, server })
        })
        .map_err(serve_error)
    }

    /// The page's URL.
    #[getter]
    fn url(&self) -> String {
        self.server.url()
    }

    /// A warning to show (listening beyond this machine), or None.
    #[getter]
    fn warning(&self) -> Option<String> {
        self.server.warning().map(str::to_owned)
    }

    /// The decisions file next to the output.
    #[getter]
    fn decisions_file(&self) -> PathBuf {
        self.review.decisions_file().to_path_buf()
    }

    /// Things the page cannot show.
    #[getter]
    fn notes(&self) -> Vec<String> {
        self.review.notes().to_vec()
    }

    /// (candidates, decided, accepted).
    fn counts(&self) -> (usize, usize, usize) {
        self.review.counts()
    }

    /// Serves requests for up to `timeout_s` seconds, without the GIL.
    /// Returns the finish report as JSON once the page has finished the
    /// review, else None.
    fn serve(&mut self, py: Python<'_>, timeout_s: f64) -> PyResult<Option<String>> {
        if !(timeout_s.is_finite() && timeout_s > 0.0) {
            return Err(InputError::new_err(format!(
                "timeout_s {timeout_s} must be a finite number > 0"
            )));
        }
        let stop = AtomicBool::new(false);
        let (server, review) = (&self.server, &mut self.review);
        let out = py
            .detach(|| server.serve(review, &stop, Some(Duration::from_secs_f64(timeout_s))))
            .map_err(serve_error)?;
        Ok(match out {
            ServeOutcome::Finished(r) => Some(serde_json::to_string(&r).unwrap_or_default()),
            ServeOutcome::Stopped | ServeOutcome::TimedOut => None,
        })
    }

    /// Writes the output (every candidate must be decided); returns the report as JSON.
    fn finish(&mut self, py: Python<'_>) -> PyResult<String> {
        let review = &mut self.review;
        let report = py.detach(|| review.finish()).map_err(serve_error)?;
        Ok(serde_json::to_string(&report).unwrap_or_default())
    }
}

/// The rule-based review of `candidates` into `output`; `rules_json` is the
/// serde form of `ReviewRules` (missing fields at their defaults). Returns
/// the report as JSON.
#[pyfunction]
#[pyo3(signature = (candidates, output, demo = None, episode = 0, scene = None, urdf = None, rules_json = None, package_dirs = None))]
#[allow(clippy::too_many_arguments)]
fn review_auto_json(
    py: Python<'_>,
    candidates: PathBuf,
    output: PathBuf,
    demo: Option<PathBuf>,
    episode: usize,
    scene: Option<String>,
    urdf: Option<PathBuf>,
    rules_json: Option<String>,
    package_dirs: Option<Vec<String>>,
) -> PyResult<String> {
    let rules: ReviewRules = match rules_json {
        Some(text) => serde_json::from_str(&text)
            .map_err(|e| InputError::new_err(format!("review rules: {e}")))?,
        None => ReviewRules::default(),
    };
    py.detach(|| {
        let report = auto_review(
            &input(candidates, demo, episode, scene, urdf, package_dirs),
            &rules,
            &output,
        )?;
        Ok(serde_json::to_string(&report).unwrap_or_default())
    })
    .map_err(serve_error)
}

/// The default rules, as JSON.
#[pyfunction]
fn review_rules_json() -> String {
    serde_json::to_string(&ReviewRules::default()).unwrap_or_default()
}

/// Adds the class and functions to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<ReviewSession>()?;
    m.add_function(wrap_pyfunction!(review_auto_json, m)?)?;
    m.add_function(wrap_pyfunction!(review_rules_json, m)?)?;
    Ok(())
}
