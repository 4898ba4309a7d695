//! The pipeline's steps as whole jobs, shared by the CLI, the Python package
//! and distributed shards: load a demonstration with its robot, group and
//! scene; form an accepted set (from a file, or by the rule-based reviewer);
//! generate candidates into a file; scale into a file.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use arcade_core::builtin::{DemoKind, builtin_demo, task_chain};
use arcade_core::demo::{DatasetMeta, Demonstration, EpisodeRole};
use arcade_core::fetch::FETCH_TORSO_JOINT;
use arcade_core::key_poses::{KeyPoseParams, detect_key_poses, unique_indices};
use arcade_core::mcap_io::{DatasetReader, DatasetWriter, read_dataset};
use arcade_core::scene::Scene;
use arcade_core::task::{Task, TaskKind};
use arcade_core::{KinematicChain, LoadOptions, Robot};
use serde::Serialize;
use serde_json::json;

use crate::error::{Error, Result};
use crate::generate::{GenerateOptions, Generator, PhaseSeconds};
use crate::review::{KeyPoseRule, ReviewRules, Reviewer};
use crate::scale::{
    ScaleJob, ScaleOptions, ScaleProgress, ScaleReport, ShardSpec, run_shard_to_file,
};
use crate::world::World;

fn invalid(what: impl Into<String>, reason: impl Into<String>) -> Error {
    Error::Core(arcade_core::Error::InvalidArgument {
        what: what.into(),
        reason: reason.into(),
    })
}

/// A demonstration with the robot, group and held joints it belongs to.
#[derive(Clone, Debug)]
pub struct DemoContext {
    /// The robot.
    pub robot: Robot,
    /// The planning group, with its held joints.
    pub chain: KinematicChain,
    /// Values of the joints the group holds.
    pub held: HashMap<String, f64>,
    /// The demonstration (key poses filled in).
    pub demo: Demonstration,
    /// Dataset facts of the file it came from (or made up for a built-in demo).
    pub meta: DatasetMeta,
    /// Where it came from, for messages.
    pub origin: String,
}

impl DemoContext {
    /// Episode `episode` of `path`; the robot from `urdf`, else the file's
    /// `/robot_description`, else the embedded Fetch; the group and held joints
    /// as the file records them.
    pub fn from_file(path: &Path, episode: usize, urdf: Option<&Path>) -> Result<Self> {
        Self::from_file_with(path, episode, urdf, &LoadOptions::default())
    }

    /// [`DemoContext::from_file`] with the robot's load options (where
    /// `package://` mesh URIs of `urdf` or of the file's URDF are looked up).
    pub fn from_file_with(
        path: &Path,
        episode: usize,
        urdf: Option<&Path>,
        load: &LoadOptions,
    ) -> Result<Self> {
        let mut reader = DatasetReader::open(path)?;
        let meta = reader.meta().clone();
        let robot = match (urdf, reader.urdf()) {
            (Some(u), _) => arcade_core::fetch::load_robot(Some(u), load)?,
            (None, Some(text)) if text == arcade_core::fetch::FETCH_URDF => {
                arcade_core::fetch::fetch()?
            }
            (None, Some(text)) => {
                let mut r = Robot::from_urdf_str(
                    text,
                    &format!("{} (/robot_description)", path.display()),
                    path.parent(),
                    load,
                )?;
                if arcade_core::fetch::is_fetch_like(&r) {
                    arcade_core::fetch::apply_fetch_acceleration_limits(&mut r)?;
                }
                r
            }
            (None, None) => arcade_core::fetch::fetch()?,
        };
        let count = reader.episode_count();
        if episode >= count {
            return Err(invalid(
                format!("episode {episode}"),
                format!("{} has {count} episode(s)", path.display()),
            ));
        }
        let Some(demo) = reader.nth(episode) else {
            return Err(invalid(
                format!("episode {episode}"),
                format!("it could not be read from {}", path.display()),
            ));
        };
        let mut demo = demo?;
        let mut held = HashMap::new();
        if let Some(serde_json::Value::Object(h)) = meta.extra.get("held_joints") {
            for (k, v) in h {
                if let Some(x) = v.as_f64() {
                    held.insert(k.clone(), x);
                }
            }
        }
        let tip = meta.extra.get("tip_link").and_then(|v| v.as_str());
        let chain = arcade_core::group::load_group(&robot, &meta.group, tip, &held)?;
        if chain.joint_names() != demo.joint_names {
            return Err(invalid(
                format!("demonstration '{}'", demo.meta.id),
                format!(
                    "its joints [{}] are not group '{}' [{}], in {}",
                    demo.joint_names.join(", "),
                    chain.name,
                    chain.joint_names().join(", "),
                    path.display()
                ),
            ));
        }
        fill_key_poses(&mut demo)?;
        Ok(Self {
            robot,
            chain,
            held,
            demo,
            meta,
            origin: path.display().to_string(),
        })
    }

    /// The built-in demonstration of `task` recorded as `source`.
    pub fn builtin(task: &str, source: &str, seed: u64) -> Result<Self> {
        let kind = TaskKind::parse(task)?;
        let source = DemoKind::parse(source)?;
        let robot = arcade_core::fetch::fetch()?;
        let t = Task::new(kind);
        let chain = task_chain(&robot, &t)?;
        let mut demo = builtin_demo(&robot, kind, source, seed, None)?;
        fill_key_poses(&mut demo)?;
        let held = HashMap::from([(FETCH_TORSO_JOINT.to_owned(), t.torso_height_m)]);
        let meta = DatasetMeta {
            robot: robot.name.clone(),
            group: chain.name.clone(),
            joint_names: chain.joint_names(),
            task: Some(kind.name().into()),
            beta: None,
            seed: Some(seed),
            extra: Default::default(),
        };
        Ok(Self {
            robot,
            chain,
            held,
            demo,
            meta,
            origin: format!("the built-in {} demo of {}", source.as_str(), kind.name()),
        })
    }

    /// The demo's task, from the episode or the file.
    pub fn task(&self) -> Option<String> {
        self.demo.meta.task.clone().or(self.meta.task.clone())
    }

    /// Dataset facts for a file made from this demo.
    pub fn dataset_meta(&self, scene_desc: &str) -> DatasetMeta {
        let mut meta = self.meta.clone();
        meta.task = self.task();
        let mut held: Vec<(&String, &f64)> = self.held.iter().collect();
        held.sort_by(|a, b| a.0.cmp(b.0));
        let held: serde_json::Map<String, serde_json::Value> = held
            .into_iter()
            .map(|(k, v)| (k.clone(), json!(v)))
            .collect();
        meta.extra
            .insert("held_joints".into(), serde_json::Value::Object(held));
        meta.extra
            .insert("tip_link".into(), json!(self.chain.tip_link));
        meta.extra.insert("scene".into(), json!(scene_desc));
        meta.extra.insert("parent".into(), json!(self.demo.meta.id));
        meta.extra.insert(
            "tool".into(),
            json!(concat!("arcade ", env!("CARGO_PKG_VERSION"))),
        );
        meta
    }
}

/// Stores the detector's key poses (default parameters) when the demo has none.
pub fn fill_key_poses(demo: &mut Demonstration) -> Result<()> {
    if demo.meta.key_pose_indices.is_empty() {
        demo.meta.key_pose_indices =
            unique_indices(&detect_key_poses(demo, &KeyPoseParams::default())?);
    }
    Ok(())
}

/// The scene: `scene` (a file, or the name of an embedded task scene), else
/// the embedded scene of `task`, else an empty one. Returns it with a
/// description for output.
pub fn load_scene(scene: Option<&str>, task: Option<&str>) -> Result<(Scene, String)> {
    match (scene, task) {
        (Some(s), _) if Path::new(s).exists() => {
            Ok((Scene::from_file(s)?, format!("scene file {s}")))
        }
        (Some(s), _) => match Scene::embedded(s) {
            Ok(sc) => Ok((sc, format!("embedded scene '{s}'"))),
            Err(_) => Err(invalid(
                format!("scene '{s}'"),
                "no such file, and not an embedded scene (reach, push, pick_and_place, pouring)",
            )),
        },
        (None, Some(t)) => Ok((
            Scene::embedded(t)?,
            format!("embedded scene '{t}' (the demo's task)"),
        )),
        (None, None) => Ok((
            Scene::default(),
            "no scene (robot self-collision only)".into(),
        )),
    }
}

/// Checks that the demo starts collision-free in `world` (exact checker).
pub fn check_start(ctx: &DemoContext, world: &World, scene_desc: &str) -> Result<()> {
    if let Some((a, b)) = world.exact.first_contact(&ctx.demo.joints[0]) {
        return Err(invalid(
            format!("demonstration '{}'", ctx.demo.meta.id),
            format!(
                "its first configuration is in collision in {scene_desc}: '{a}' touches '{b}', in {}",
                ctx.origin
            ),
        ));
    }
    Ok(())
}

/// The accepted set of a file: its episodes not marked rejected (and not
/// the original demonstration, which a review output holds first), checked
/// against the demo (robot, joints, at least two).
pub fn accepted_from_file(path: &Path, ctx: &DemoContext) -> Result<Vec<Demonstration>> {
    let data = read_dataset(path)?;
    let bad = |reason: String| invalid("accepted set", format!("{reason}, in {}", path.display()));
    if data.meta.robot != ctx.robot.name {
        return Err(bad(format!(
            "it is for robot '{}', the demo for '{}'",
            data.meta.robot, ctx.robot.name
        )));
    }
    if data.meta.joint_names != ctx.demo.joint_names {
        return Err(bad(format!(
            "the accepted set has joints [{}], the demo [{}]",
            data.meta.joint_names.join(", "),
            ctx.demo.joint_names.join(", ")
        )));
    }
    let accepted: Vec<Demonstration> = data
        .episodes
        .into_iter()
        .filter(|d| d.meta.accepted != Some(false) && d.meta.role != EpisodeRole::Original)
        .collect();
    if accepted.len() < 2 {
        return Err(bad(format!(
            "{} accepted demonstration(s); Algorithm 2 needs at least 2",
            accepted.len()
        )));
    }
    Ok(accepted)
}

/// The accepted set chosen by the rule-based reviewer
/// ([`Reviewer`]: task, natural motion, clearance
/// in `scene`, closeness to the demo) among candidates `0..count`, with
/// `rule` as its key-pose rule and the other thresholds at their defaults:
/// (accepted, one line per rejection or failure).
pub fn accepted_by_rule(
    generator: &Generator<'_>,
    ctx: &DemoContext,
    scene: &Scene,
    seed: u64,
    count: u64,
    rule: &KeyPoseRule,
) -> Result<(Vec<Demonstration>, Vec<String>)> {
    let reviewer = Reviewer::new(
        ReviewRules::from(*rule),
        &ctx.demo,
        &ctx.robot,
        &ctx.chain,
        scene,
    )?;
    let mut acc = Vec::new();
    let mut notes = Vec::new();
    for (i, r) in generator.batch(seed, 0..count) {
        match r {
            Ok(mut c) => {
                let verdict = reviewer.review(&c);
                if verdict.accepted {
                    c.meta.accepted = Some(true);
                    acc.push(c);
                } else {
                    notes.push(format!(
                        "candidate {i} rejected: {}",
                        verdict.reasons.join("; ")
                    ));
                }
            }
            Err(f) => notes.push(format!("candidate {i} failed: {f}")),
        }
    }
    Ok((acc, notes))
}

/// What [`generate_to_file`] did.
#[derive(Clone, Debug, Serialize)]
pub struct GenerateReport {
    /// Candidate indices tried.
    pub tried: u64,
    /// Candidates written.
    pub planned: u64,
    /// Failures by reason.
    pub failed: std::collections::BTreeMap<String, u64>,
    /// One example message per failure reason.
    pub examples: std::collections::BTreeMap<String, String>,
    /// Wall-clock seconds.
    pub seconds: f64,
    /// Time per phase (all threads).
    pub phases: PhaseSeconds,
}

/// A generation request: candidates `first_index .. first_index + count` of
/// the run seeded `seed`.
#[derive(Clone, Debug)]
pub struct GenerateRequest {
    /// Generator settings.
    pub options: GenerateOptions,
    /// Seed of the run.
    pub seed: u64,
    /// First candidate index.
    pub first_index: u64,
    /// Number of candidate indices.
    pub count: u64,
}

/// Generates the candidates of `request` from `ctx` in `scene` and writes
/// them to `out` (atomically), in index order, after the demonstration itself
/// (role `original`). `on_progress(done, planned)`
/// is called after each batch.
pub fn generate_to_file(
    ctx: &DemoContext,
    scene: &Scene,
    scene_desc: &str,
    request: &GenerateRequest,
    out: &Path,
    mut on_progress: impl FnMut(u64, u64),
) -> Result<GenerateReport> {
    let (seed, first_index, count) = (request.seed, request.first_index, request.count);
    let options = request.options.clone();
    if count == 0 {
        return Err(invalid("candidate count", "must be at least 1"));
    }
    let world = World::new(&ctx.robot, &ctx.chain, scene, None)?;
    check_start(ctx, &world, scene_desc)?;
    let planning = world.planning_validator();
    let first = planning.spheres_only();
    let generator = Generator::new(&ctx.chain, &ctx.demo, &planning, &world.exact, options)?
        .with_first_stage(&first)?;
    let mut meta = ctx.dataset_meta(scene_desc);
    meta.seed = Some(seed);
    meta.extra.insert("first_index".into(), json!(first_index));
    let mut writer = DatasetWriter::create(out, &meta, Some(&ctx.robot.urdf))?;
    // The demonstration comes first (role `original`), so the file is self-contained: the
    // review draws it next to each candidate, and later steps know what it came from.
    let mut original = ctx.demo.clone();
    original.meta.role = EpisodeRole::Original;
    writer.write_episode(&original)?;
    let t0 = Instant::now();
    let mut report = GenerateReport {
        tried: count,
        planned: 0,
        failed: Default::default(),
        examples: Default::default(),
        seconds: 0.0,
        phases: PhaseSeconds::default(),
    };
    let end = first_index.saturating_add(count);
    let batch = (rayon::current_num_threads() as u64 * 4).max(1);
    let mut next = first_index;
    while next < end {
        let stop = next.saturating_add(batch).min(end);
        for (i, r) in generator.batch(seed, next..stop) {
            match r {
                Ok(demo) => {
                    writer.write_episode(&demo)?;
                    report.planned += 1;
                }
                Err(f) => {
                    *report.failed.entry(f.kind().to_owned()).or_default() += 1;
                    report
                        .examples
                        .entry(f.kind().to_owned())
                        .or_insert_with(|| format!("candidate {i}: {f}"));
                }
            }
        }
        next = stop;
        on_progress(next - first_index, report.planned);
    }
    report.seconds = t0.elapsed().as_secs_f64();
    report.phases = generator.phase_seconds();
    writer.meta_mut().extra.insert(
        "generation".into(),
        json!({"tried": count, "planned": report.planned, "failed": report.failed, "seconds": report.seconds}),
    );
    if report.planned == 0 {
        // Nothing worth a file: drop the writer (the temporary file goes).
        drop(writer);
        let why = report.examples.values().next().cloned().unwrap_or_default();
        return Err(invalid(
            format!("generation from '{}'", ctx.demo.meta.id),
            format!(
                "no candidate could be planned (e.g. {why}), in {}",
                ctx.origin
            ),
        ));
    }
    writer.finish()?;
    Ok(report)
}

/// Where a scale run's accepted set comes from.
#[derive(Clone, Debug)]
pub enum AcceptedSource {
    /// A dataset file (e.g. written by the review).
    File(PathBuf),
    /// The rule-based reviewer on candidates `0..count`.
    Rule {
        /// Candidates judged.
        count: u64,
        /// The rule.
        rule: KeyPoseRule,
    },
}

/// A scale request.
#[derive(Clone, Debug)]
pub struct ScaleRequest {
    /// Algorithm 2's beta.
    pub beta: f64,
    /// Kept candidates to stop at.
    pub target: usize,
    /// Candidate indices to try at most.
    pub max_candidates: u64,
    /// Seed of the run.
    pub seed: u64,
    /// Candidates per parallel batch (`None`: 64 per thread).
    pub batch_size: Option<usize>,
    /// The accepted set.
    pub accepted: AcceptedSource,
    /// Continue the run that wrote the output.
    pub resume: bool,
    /// The share of the candidate budget to try ([`ShardSpec::WHOLE`]: all).
    pub shard: ShardSpec,
}

/// What [`scale_to_file`] did, for printing.
#[derive(Clone, Debug, Serialize)]
pub struct ScaleSummary {
    /// The loop's report.
    pub report: ScaleReport,
    /// How the accepted set was formed.
    pub accepted_desc: String,
    /// Accepted demonstrations.
    pub accepted: usize,
    /// The reviewer's notes (rejections and failures), when it formed the set.
    pub review_notes: Vec<String>,
    /// The scene.
    pub scene_desc: String,
    /// Time per generation phase (all threads).
    pub phases: PhaseSeconds,
}

/// Runs a scale job (or one shard of it) from `ctx` into `out` (see
/// [`run_shard_to_file`]).
/// Bad requests (beta <= 0, a target of 0, an accepted set of another robot
/// or other joints, a demo in collision) are errors before any work starts.
pub fn scale_to_file(
    ctx: &DemoContext,
    scene: &Scene,
    scene_desc: &str,
    request: &ScaleRequest,
    out: &Path,
    stop: &AtomicBool,
    on_progress: impl FnMut(&ScaleProgress),
) -> Result<ScaleSummary> {
    if !(request.beta.is_finite() && request.beta > 0.0) {
        return Err(invalid(
            "beta",
            format!("{} must be a finite number > 0", request.beta),
        ));
    }
    if request.target == 0 {
        return Err(invalid("target", "must be at least 1"));
    }
    if request.max_candidates == 0 {
        return Err(invalid("candidate budget", "must be at least 1"));
    }
    let preloaded = match &request.accepted {
        AcceptedSource::File(p) => Some(accepted_from_file(p, ctx)?),
        AcceptedSource::Rule { .. } => None,
    };
    let world = World::new(&ctx.robot, &ctx.chain, scene, None)?;
    check_start(ctx, &world, scene_desc)?;
    let planning = world.planning_validator();
    let first = planning.spheres_only();
    let generator = Generator::new(
        &ctx.chain,
        &ctx.demo,
        &planning,
        &world.exact,
        GenerateOptions::default(),
    )?
    .with_first_stage(&first)?;
    let (accepted, accepted_desc, first_index, notes) = match (&request.accepted, preloaded) {
        (AcceptedSource::File(p), Some(acc)) => {
            let first = acc
                .iter()
                .filter(|d| d.meta.seed == Some(request.seed))
                .filter_map(|d| d.meta.candidate_index)
                .max()
                .map_or(0, |m| m + 1);
            let desc = format!("{} accepted demonstrations from {}", acc.len(), p.display());
            (acc, desc, first, Vec::new())
        }
        (AcceptedSource::Rule { count, rule }, _) => {
            let (acc, notes) =
                accepted_by_rule(&generator, ctx, scene, request.seed, *count, rule)?;
            if acc.len() < 2 {
                return Err(invalid(
                    "accepted set",
                    format!(
                        "the rule-based reviewer accepted {} of {count} candidates; Algorithm 2 needs at least 2 (judge more candidates){}",
                        acc.len(),
                        notes
                            .first()
                            .map(|n| format!("; e.g. {n}"))
                            .unwrap_or_default()
                    ),
                ));
            }
            let desc = format!(
                "{} of candidates 0..{count} accepted by the {}",
                acc.len(),
                ReviewRules::from(*rule).describe()
            );
            (acc, desc, *count, notes)
        }
        (AcceptedSource::File(_), None) => {
            return Err(invalid("accepted set", "could not be read"));
        }
    };
    let threads = rayon::current_num_threads();
    let mut meta = ctx.dataset_meta(scene_desc);
    meta.extra
        .insert("accepted_set".into(), json!(accepted_desc));
    meta.extra.insert(
        crate::merge::SCENE_FINGERPRINT_KEY.into(),
        json!(crate::merge::fingerprint(&format!("{scene:?}"))),
    );
    let job = ScaleJob {
        generator: &generator,
        demo: &ctx.demo,
        accepted: &accepted,
        beta: request.beta,
        options: ScaleOptions {
            seed: request.seed,
            target: request.target,
            first_index,
            end_index: first_index.saturating_add(request.max_candidates),
            batch_size: request.batch_size.unwrap_or(64 * threads).max(1),
        },
        meta,
        urdf: Some(&ctx.robot.urdf),
    };
    let report = run_shard_to_file(&job, request.shard, out, request.resume, stop, on_progress)?;
    Ok(ScaleSummary {
        report,
        accepted_desc,
        accepted: accepted.len(),
        review_notes: notes,
        scene_desc: scene_desc.to_owned(),
        phases: generator.phase_seconds(),
    })
}
