//! The browser review of candidates (the paper's step 3): the user watches
//! each candidate replayed on the robot in its scene, next to the original
//! demonstration's end-effector path, and accepts or rejects it.
//!
//! - [`Review`]: the session's data and state: the candidates, the
//!   demonstration, the robot and scene, the decisions. Every decision is
//!   saved at once to a decisions file next to the output
//!   (`<output>.review.json`, written to a temporary file and renamed), so a
//!   crash or a closed tab loses nothing and reopening resumes.
//!   [`Review::finish`] writes the output dataset: the original demonstration
//!   (role `original`) followed by the accepted candidates in their order
//!   (role `accepted`, `accepted = true`), atomically.
//! - [`ReviewServer`]: the local web server of the page. The page, its
//!   scripts and styles are compiled into the binary; link poses are computed
//!   here with the project's forward kinematics and sent as JSON.
//! - [`auto_review`]: the rule-based reviewer applied to a candidates file
//!   without a browser (`arcade-cli review --auto`).
//!
//! The HTTP API (all JSON):
//!
//! | request | answer |
//! |---|---|
//! | `GET /api/session` | robot shapes, scene, demo path and key poses, candidate list with decisions and the rule-based reviewer's verdicts (advice), counts |
//! | `GET /api/candidates/<i>` | candidate `i`: times, link poses per step, end-effector path, key poses, gripper states, decision |
//! | `POST /api/decision` `{"index": i, "decision": "accepted" \| "rejected" \| null}` | counts; saved before the answer |
//! | `POST /api/finish` `{}` | writes the output (409 while any candidate is undecided) and stops the server |

mod auto;
pub(crate) mod payload;
mod server;

use std::path::{Path, PathBuf};

use arcade_core::demo::{DatasetMeta, Demonstration, EpisodeRole};
use arcade_core::mcap_io::{DatasetWriter, read_dataset};
use arcade_core::scene::Scene;
use arcade_core::{KinematicChain, LoadOptions, Robot};
use arcade_plan::pipeline::{DemoContext, fill_key_poses, load_scene};
use arcade_plan::review::{ReviewRules, Reviewer};
use serde_json::{Value, json};

pub use auto::{AutoReport, AutoReview, auto_review};
pub use payload::{LinkPoser, pose7};
pub use server::{ReviewServer, ServeOutcome};

use crate::error::{Error, Result, invalid};

/// What to review.
#[derive(Clone, Debug, Default)]
pub struct ReviewInput {
    /// The candidates (.mcap, e.g. from `arcade-cli generate`).
    pub candidates: PathBuf,
    /// The demonstration they were generated from; `None`: the episode of
    /// role `original` in the candidates file.
    pub demo: Option<PathBuf>,
    /// Episode of `demo`.
    pub demo_episode: usize,
    /// Scene file or embedded scene name; `None`: the task's embedded scene.
    pub scene: Option<String>,
    /// URDF instead of the one in the candidates file.
    pub urdf: Option<PathBuf>,
    /// Where the `package://` mesh URIs of `urdf`, or of the file's URDF,
    /// are looked up.
    pub load: LoadOptions,
}

/// The decision on one candidate.
pub type Decision = Option<bool>;

fn decision_str(d: Decision) -> Value {
    match d {
        Some(true) => json!("accepted"),
        Some(false) => json!("rejected"),
        None => Value::Null,
    }
}

/// The data a review works on (also used by the rule-based reviewer).
#[derive(Clone, Debug)]
pub struct ReviewData {
    /// Robot, group and held joints (from the candidates file).
    pub context: DemoContext,
    /// The original demonstration (key poses filled in).
    pub demo: Demonstration,
    /// Where the demonstration came from, for messages.
    pub demo_origin: String,
    /// The candidates, in file order (episodes other than the original).
    pub candidates: Vec<Demonstration>,
    /// Dataset facts of the candidates file.
    pub meta: DatasetMeta,
    /// The URDF text of the candidates file, when it has one.
    pub urdf: Option<String>,
    /// The scene.
    pub scene: Scene,
    /// The scene, in words.
    pub scene_desc: String,
    /// The candidates file.
    pub candidates_path: PathBuf,
}

impl ReviewData {
    /// Loads and checks the inputs: the candidates (at least one), the
    /// demonstration (same robot and joints), the scene.
    pub fn load(input: &ReviewInput) -> Result<Self> {
        let path = &input.candidates;
        let data = read_dataset(path)?;
        let mut original = None;
        let mut candidates = Vec::new();
        let mut first_candidate = None;
        for (i, ep) in data.episodes.into_iter().enumerate() {
            if ep.meta.role == EpisodeRole::Original && original.is_none() {
                original = Some(ep);
            } else {
                first_candidate.get_or_insert(i);
                candidates.push(ep);
            }
        }
        let Some(first) = first_candidate else {
            return Err(invalid(
                "candidates",
                format!("there are none to review in {}", path.display()),
            ));
        };
        let context = DemoContext::from_file_with(path, first, input.urdf.as_deref(), &input.load)?;
        let (demo, demo_origin) = match (&input.demo, original) {
            (Some(p), _) => {
                let ctx = DemoContext::from_file_with(
                    p,
                    input.demo_episode,
                    input.urdf.as_deref(),
                    &input.load,
                )?;
                if ctx.robot.name != context.robot.name {
                    return Err(invalid(
                        format!("demonstration {}", p.display()),
                        format!(
                            "it is for robot '{}', the candidates for '{}' ({})",
                            ctx.robot.name,
                            context.robot.name,
                            path.display()
                        ),
                    ));
                }
                (ctx.demo, p.display().to_string())
            }
            (None, Some(mut d)) => {
                fill_key_poses(&mut d)?;
                (d, format!("the original episode of {}", path.display()))
            }
            (None, None) => {
                return Err(invalid(
                    "demonstration",
                    format!(
                        "{} holds only candidates; pass --demo with the demonstration they were generated from",
                        path.display()
                    ),
                ));
            }
        };
        let names = context.chain.joint_names();
        if demo.joint_names != names {
            return Err(invalid(
                format!("demonstration '{}'", demo.meta.id),
                format!(
                    "its joints [{}] are not the candidates' [{}] ({})",
                    demo.joint_names.join(", "),
                    names.join(", "),
                    path.display()
                ),
            ));
        }
        if let Some(c) = candidates.iter().find(|c| c.joint_names != names) {
            return Err(invalid(
                format!("candidate '{}'", c.meta.id),
                format!(
                    "its joints differ from the file's [{}], in {}",
                    names.join(", "),
                    path.display()
                ),
            ));
        }
        for c in &candidates {
            if c.meta.parent.as_deref().is_some_and(|p| p != demo.meta.id) {
                tracing::warn!(
                    candidate = %c.meta.id,
                    parent = ?c.meta.parent,
                    demo = %demo.meta.id,
                    "the candidate names another parent than the demonstration given"
                );
            }
        }
        let task = demo
            .meta
            .task
            .clone()
            .or(data.meta.task.clone())
            .or(context.task());
        let (scene, scene_desc) = load_scene(input.scene.as_deref(), task.as_deref())?;
        Ok(Self {
            context,
            demo,
            demo_origin,
            candidates,
            meta: data.meta,
            urdf: data.urdf,
            scene,
            scene_desc,
            candidates_path: path.clone(),
        })
    }

    /// The robot.
    pub fn robot(&self) -> &Robot {
        &self.context.robot
    }

    /// The group.
    pub fn chain(&self) -> &KinematicChain {
        &self.context.chain
    }

    /// Writes `accepted` (indices into the candidates) to `output`
    /// atomically: the demonstration (role `original`), then those
    /// candidates in order (role `accepted`, accepted). `how` and
    /// `decisions` are recorded in the dataset facts (`extra.review`).
    pub fn write_accepted(
        &self,
        output: &Path,
        accepted: &[usize],
        how: &str,
        decisions: Value,
    ) -> Result<()> {
        if same_file(output, &self.candidates_path) {
            return Err(invalid(
                "output",
                format!(
                    "it is the candidates file itself; choose another, in {}",
                    output.display()
                ),
            ));
        }
        let mut meta = self.meta.clone();
        meta.extra.insert(
            "review".into(),
            json!({
                "reviewer": how,
                "candidates": self.candidates_path.display().to_string(),
                "reviewed": self.candidates.len(),
                "accepted": accepted.len(),
                "decisions": decisions,
            }),
        );
        meta.extra
            .insert("parent".into(), json!(self.demo.meta.id.clone()));
        let urdf = self
            .urdf
            .clone()
            .unwrap_or_else(|| self.context.robot.urdf.clone());
        let mut writer = DatasetWriter::create(output, &meta, Some(&urdf))?;
        let mut original = self.demo.clone();
        original.meta.role = EpisodeRole::Original;
        writer.write_episode(&original)?;
        for &i in accepted {
            let Some(c) = self.candidates.get(i) else {
                return Err(invalid(
                    format!("candidate {i}"),
                    "there is no such candidate",
                ));
            };
            let mut c = c.clone();
            c.meta.role = EpisodeRole::Accepted;
            c.meta.accepted = Some(true);
            writer.write_episode(&c)?;
        }
        writer.finish()?;
        Ok(())
    }
}

fn same_file(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(x), Ok(y)) => x == y,
        _ => a == b,
    }
}

/// The decisions file of an output: `<output>.review.json` beside it.
pub fn decisions_path(output: &Path) -> PathBuf {
    let mut name = output
        .file_name()
        .map(|n| n.to_os_string())
        .unwrap_or_else(|| "accepted.mcap".into());
    name.push(".review.json");
    output.with_file_name(name)
}

const DECISIONS_FORMAT: &str = "arcade-review-decisions/1";

/// What [`Review::finish`] wrote.
#[derive(Clone, Debug, serde::Serialize)]
pub struct FinishReport {
    /// The output dataset.
    pub output: PathBuf,
    /// Candidates reviewed.
    pub reviewed: usize,
    /// Candidates accepted (written after the original demonstration).
    pub accepted: usize,
}

/// A review session: the data, the decisions and where they are saved.
pub struct Review {
    data: ReviewData,
    output: PathBuf,
    decisions_file: PathBuf,
    decisions: Vec<Decision>,
    session: Value,
    drawn_links: Vec<usize>,
    rules: Vec<Value>,
    notes: Vec<String>,
    finished: Option<FinishReport>,
}

impl std::fmt::Debug for Review {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Review")
            .field("candidates", &self.data.candidates_path)
            .field("output", &self.output)
            .field("decisions", &self.decisions)
            .finish_non_exhaustive()
    }
}

impl Review {
    /// Opens a review of `input` writing `output`; resumes the decisions
    /// saved next to `output` when there are any (they must be for the same
    /// candidates).
    pub fn open(input: &ReviewInput, output: &Path) -> Result<Self> {
        let data = ReviewData::load(input)?;
        Self::from_data(data, output)
    }

    /// A review of already loaded data.
    pub fn from_data(data: ReviewData, output: &Path) -> Result<Self> {
        if same_file(output, &data.candidates_path) {
            return Err(invalid(
                "output",
                format!(
                    "it is the candidates file itself; choose another, in {}",
                    output.display()
                ),
            ));
        }
        let decisions_file = decisions_path(output);
        let ids: Vec<&str> = data.candidates.iter().map(|c| c.meta.id.as_str()).collect();
        let decisions = match std::fs::read(&decisions_file) {
            Ok(bytes) => parse_decisions(&bytes, &ids, &decisions_file)?,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => vec![None; ids.len()],
            Err(source) => {
                return Err(Error::Io {
                    action: "read the review decisions",
                    path: decisions_file,
                    source,
                });
            }
        };
        let mut notes = Vec::new();
        // The rule-based reviewer's verdicts, shown beside each candidate as advice.
        let rules = match Reviewer::new(
            ReviewRules::default(),
            &data.demo,
            data.robot(),
            data.chain(),
            &data.scene,
        ) {
            Ok(r) => data
                .candidates
                .iter()
                .map(|c| {
                    let v = r.review(c);
                    json!({"accepted": v.accepted, "reasons": v.reasons})
                })
                .collect(),
            Err(e) => {
                notes.push(format!("the rule-based check is not shown: {e}"));
                vec![Value::Null; data.candidates.len()]
            }
        };
        let (robot, drawn_links) = payload::robot_json(data.robot(), &mut notes);
        let session = json!({
            "title": data.candidates_path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default(),
            "candidates_file": data.candidates_path.display().to_string(),
            "output": output.display().to_string(),
            "robot": robot,
            "scene": payload::scene_json(&data.scene),
            "scene_desc": data.scene_desc,
            "demo": {
                "id": data.demo.meta.id,
                "origin": data.demo_origin,
                "times_s": data.demo.times_s,
                "ee_path": payload::ee_path(&data.demo),
                "key_poses": data.demo.meta.key_pose_indices,
            },
        });
        Ok(Self {
            data,
            output: output.to_path_buf(),
            decisions_file,
            decisions,
            session,
            drawn_links,
            rules,
            notes,
            finished: None,
        })
    }

    /// The data under review.
    pub fn data(&self) -> &ReviewData {
        &self.data
    }

    /// The output dataset.
    pub fn output(&self) -> &Path {
        &self.output
    }

    /// The decisions file.
    pub fn decisions_file(&self) -> &Path {
        &self.decisions_file
    }

    /// The decision on each candidate.
    pub fn decisions(&self) -> &[Decision] {
        &self.decisions
    }

    /// (candidates, decided, accepted).
    pub fn counts(&self) -> (usize, usize, usize) {
        let decided = self.decisions.iter().filter(|d| d.is_some()).count();
        let accepted = self.decisions.iter().filter(|d| **d == Some(true)).count();
        (self.decisions.len(), decided, accepted)
    }

    /// Whether every candidate is decided.
    pub fn all_decided(&self) -> bool {
        self.decisions.iter().all(|d| d.is_some())
    }

    /// What was written, once [`finish`](Self::finish) succeeded.
    pub fn finished(&self) -> Option<&FinishReport> {
        self.finished.as_ref()
    }

    /// Things the page cannot show (e.g. meshes it could not read).
    pub fn notes(&self) -> &[String] {
        &self.notes
    }

    fn counts_json(&self) -> Value {
        let (total, decided, accepted) = self.counts();
        json!({"total": total, "decided": decided, "accepted": accepted})
    }

    /// The session description the page starts from.
    pub fn session_json(&self) -> Value {
        let mut v = self.session.clone();
        let candidates: Vec<Value> = self
            .data
            .candidates
            .iter()
            .zip(&self.decisions)
            .zip(&self.rules)
            .enumerate()
            .map(|(i, ((c, d), rules))| {
                json!({
                    "index": i,
                    "id": c.meta.id,
                    "candidate_index": c.meta.candidate_index,
                    "steps": c.len(),
                    "duration_s": c.times_s.last().copied().unwrap_or(0.0),
                    "decision": decision_str(*d),
                    "rules": rules,
                })
            })
            .collect();
        if let Value::Object(m) = &mut v {
            m.insert("candidates".into(), json!(candidates));
            m.insert("counts".into(), self.counts_json());
            m.insert("notes".into(), json!(self.notes));
            m.insert("finished".into(), json!(self.finished));
        }
        v
    }

    /// Candidate `index` for drawing: link poses per step (from FK), path,
    /// key poses, gripper states, decision.
    pub fn candidate_json(&self, index: usize) -> Result<Value> {
        let Some(c) = self.data.candidates.get(index) else {
            return Err(invalid(
                format!("candidate {index}"),
                format!("there are {} candidates", self.data.candidates.len()),
            ));
        };
        let poser = LinkPoser::new(self.data.robot(), self.data.chain(), &self.drawn_links)?;
        let poses = poser.poses(c)?;
        Ok(json!({
            "index": index,
            "id": c.meta.id,
            "candidate_index": c.meta.candidate_index,
            "times_s": c.times_s,
            "poses": poses,
            "ee_path": payload::ee_path(c),
            "key_poses": c.meta.key_pose_indices,
            "gripper_closed": c.gripper_closed,
            "decision": decision_str(self.decisions.get(index).copied().flatten()),
        }))
    }

    /// Records the decision on candidate `index` and saves all decisions
    /// (atomically) before returning. On a failed save the decision is not
    /// recorded.
    pub fn decide(&mut self, index: usize, decision: Decision) -> Result<()> {
        let n = self.decisions.len();
        let Some(slot) = self.decisions.get_mut(index) else {
            return Err(invalid(
                format!("candidate {index}"),
                format!("there are {n} candidates"),
            ));
        };
        let before = std::mem::replace(slot, decision);
        if let Err(e) = self.save() {
            self.decisions[index] = before;
            return Err(e);
        }
        Ok(())
    }

    fn save(&self) -> Result<()> {
        let ids: Vec<&str> = self
            .data
            .candidates
            .iter()
            .map(|c| c.meta.id.as_str())
            .collect();
        let doc = json!({
            "format": DECISIONS_FORMAT,
            "candidates_file": self.data.candidates_path.display().to_string(),
            "output": self.output.display().to_string(),
            "episodes": ids,
            "decisions": self.decisions.iter().map(|d| decision_str(*d)).collect::<Vec<_>>(),
        });
        let text = serde_json::to_vec_pretty(&doc).unwrap_or_default();
        write_atomic(&self.decisions_file, &text)
    }

    /// Writes the output (see the module docs). Every candidate must be decided.
    pub fn finish(&mut self) -> Result<FinishReport> {
        let (total, decided, _) = self.counts();
        if decided < total {
            return Err(invalid(
                "review",
                format!(
                    "{} of {total} candidates are undecided; decide them before finishing",
                    total - decided
                ),
            ));
        }
        let accepted: Vec<usize> = self
            .decisions
            .iter()
            .enumerate()
            .filter(|(_, d)| **d == Some(true))
            .map(|(i, _)| i)
            .collect();
        let decisions: Vec<Value> = self.decisions.iter().map(|d| decision_str(*d)).collect();
        self.data.write_accepted(
            &self.output,
            &accepted,
            "user (browser review)",
            json!(decisions),
        )?;
        let report = FinishReport {
            output: self.output.clone(),
            reviewed: total,
            accepted: accepted.len(),
        };
        self.finished = Some(report.clone());
        Ok(report)
    }
}

fn parse_decisions(bytes: &[u8], ids: &[&str], path: &Path) -> Result<Vec<Decision>> {
    let bad = |reason: String| Error::Decisions {
        path: path.to_path_buf(),
        reason,
    };
    let doc: Value = serde_json::from_slice(bytes).map_err(|e| {
        bad(format!(
            "not a decisions file ({e}); remove it to start over"
        ))
    })?;
    if doc.get("format").and_then(Value::as_str) != Some(DECISIONS_FORMAT) {
        return Err(bad(format!(
            "not a decisions file (no \"format\": \"{DECISIONS_FORMAT}\"); remove it to start over"
        )));
    }
    let episodes: Vec<&str> = doc
        .get("episodes")
        .and_then(Value::as_array)
        .map(|a| a.iter().filter_map(Value::as_str).collect())
        .unwrap_or_default();
    if episodes != ids {
        return Err(bad(
            "it was written for other candidates; remove it to start over, or choose another output"
                .into(),
        ));
    }
    let Some(values) = doc.get("decisions").and_then(Value::as_array) else {
        return Err(bad("it has no decisions list".into()));
    };
    if values.len() != ids.len() {
        return Err(bad(format!(
            "{} decisions for {} candidates",
            values.len(),
            ids.len()
        )));
    }
    values
        .iter()
        .enumerate()
        .map(|(i, v)| match v {
            Value::Null => Ok(None),
            Value::String(s) if s == "accepted" => Ok(Some(true)),
            Value::String(s) if s == "rejected" => Ok(Some(false)),
            other => Err(bad(format!(
                "decision {i} is {other}, not \"accepted\", \"rejected\" or null"
            ))),
        })
        .collect()
}

/// Writes `bytes` to `path` through a temporary file in the same directory,
/// synced and renamed over `path`.
pub(crate) fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    use std::io::Write;
    let io = |source| Error::Io {
        action: "write the review decisions",
        path: path.to_path_buf(),
        source,
    };
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let mut tmp = tempfile::Builder::new()
        .prefix(".arcade-review-")
        .suffix(".tmp")
        .tempfile_in(&dir)
        .map_err(io)?;
    tmp.write_all(bytes).map_err(io)?;
    tmp.as_file().sync_all().map_err(io)?;
    tmp.persist(path).map_err(|e| io(e.error))?;
    if let Ok(d) = std::fs::File::open(&dir) {
        let _ = d.sync_all();
    }
    Ok(())
}
