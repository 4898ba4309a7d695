//! Merging the shards of a scale run into the file of the unsharded run.
//!
//! A shard file ([`crate::scale::run_shard_to_file`], `arcade-cli scale
//! --shard K/N`) holds the original demo, the accepted set, the candidates it
//! kept, and a [`ScaleRecord`] in its metadata (`extra["scale"]`): the run
//! (seed, beta, demo, accepted set), the candidate budget, the target, the
//! shard and its index range, how far it got, the indices it kept and the
//! indices that failed by reason. [`merge_shards`]:
//!
//! 1. checks that the files are shards of one run: same seed, beta, demo
//!    (id and contents), accepted set (ids and contents), robot (name, group,
//!    joints, held joints, tip link, URDF text), scene (fingerprint), tool
//!    version, candidate budget, target and shard count; no shard twice, none
//!    missing;
//! 2. walks the shards in index order, taking kept candidates until the
//!    target is reached (the cut: the index of the `target`-th kept
//!    candidate), as the unsharded run would stop there; counts (tried,
//!    planned, rejected, failed by reason) are those of the indices up to the
//!    cut, or of the whole budget when the target is not reached;
//! 3. writes the original demo and accepted set of the first shard, then the
//!    kept candidates in index order, with the record of shard 1 of 1.
//!
//! The unsharded run writes its output through this same merge (of its one
//! shard), so the merged file and the unsharded run's file are equal byte for
//! byte (`docs/distributed.md`).
//!
//! The scene is compared through a 64-bit FNV-1a fingerprint of its parsed
//! form (its `Debug` text: exact numbers, independent of the file's path
//! and formatting). FNV-1a is a few lines and only has to catch accidental
//! mismatches between shards of one tool version (the tool version is
//! compared too), so it is written here rather than pulled in as a crate.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use arcade_core::demo::{DatasetMeta, Demonstration, EpisodeRole};
use arcade_core::mcap_io::{DatasetReader, DatasetWriter};
use serde::Serialize;

use crate::error::{Error, Result};
use crate::scale::{
    RecordedProgress, SCALE_META_KEY, ScaleRecord, ShardRange, ShardSpec, StopReason,
};

/// Key of the dataset metadata holding the scene's fingerprint.
pub const SCENE_FINGERPRINT_KEY: &str = "scene_fingerprint";

/// A 64-bit FNV-1a hash of `text`, as `fnv1a64:<16 hex digits>`.
pub fn fingerprint(text: &str) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in text.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    format!("fnv1a64:{h:016x}")
}

/// How strict a merge is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MergeOptions {
    /// Every shard `1..=N` must be given, even those after the cut (the
    /// command line's rule). Without it, shards after the cut may be absent
    /// (the Ray driver does not run them); a missing shard before the cut is
    /// always an error.
    pub require_all: bool,
    /// A shard that stopped early (interrupted) before the cut gives an
    /// interrupted, resumable result instead of an error (the unsharded
    /// run's own one-shard merge).
    pub allow_incomplete: bool,
}

impl Default for MergeOptions {
    fn default() -> Self {
        Self {
            require_all: true,
            allow_incomplete: false,
        }
    }
}

/// What [`merge_shards`] did.
#[derive(Clone, Debug, Serialize)]
pub struct MergeReport {
    /// Number of shards of the run.
    pub shard_count: u64,
    /// Shards whose candidates were taken (all or up to the cut).
    pub used: Vec<u64>,
    /// Shards given but not needed (after the cut).
    pub unneeded: Vec<u64>,
    /// The merged counts.
    pub progress: RecordedProgress,
    /// Why the merged run stopped.
    pub stop: StopReason,
    /// The run's target.
    pub target: usize,
    /// The index of the `target`-th kept candidate, when the target was reached.
    pub cut_index: Option<u64>,
}

/// One input file.
struct Input {
    path: PathBuf,
    meta: DatasetMeta,
    urdf: Option<String>,
    record: ScaleRecord,
}

fn dataset(reason: String, path: &Path) -> Error {
    Error::Core(arcade_core::Error::Dataset {
        reason,
        path: path.to_path_buf(),
    })
}

fn shards_error(reason: String) -> Error {
    Error::Core(arcade_core::Error::InvalidArgument {
        what: "shards".into(),
        reason,
    })
}

/// The dataset facts, robot description and scale record of `path`.
pub fn read_scale_record(path: &Path) -> Result<(DatasetMeta, Option<String>, ScaleRecord)> {
    let reader = DatasetReader::open(path)?;
    let meta = reader.meta().clone();
    let Some(value) = meta.extra.get(SCALE_META_KEY).cloned() else {
        return Err(dataset(
            "not a scale run: its metadata has no 'scale' record (shards are written by `arcade-cli scale --shard K/N`)".into(),
            path,
        ));
    };
    let record: ScaleRecord = serde_json::from_value(value).map_err(|e| {
        dataset(
            format!("its 'scale' record is not readable ({e}); was it written by another version of arcade?"),
            path,
        )
    })?;
    Ok((meta, reader.urdf().map(str::to_owned), record))
}

fn show(v: Option<&serde_json::Value>) -> String {
    v.map_or_else(|| "none".into(), |v| v.to_string())
}

/// How `b` differs from `a` as shards of one run (empty: they agree).
fn differences(a: &Input, b: &Input) -> Vec<String> {
    let mut d = Vec::new();
    let (ra, rb) = (&a.record, &b.record);
    if ra.run.seed != rb.run.seed {
        d.push(format!("seed {} vs {}", rb.run.seed, ra.run.seed));
    }
    if ra.run.beta.to_bits() != rb.run.beta.to_bits() {
        d.push(format!("beta {} vs {}", rb.run.beta, ra.run.beta));
    }
    if ra.run.demo != rb.run.demo {
        d.push(format!("demo '{}' vs '{}'", rb.run.demo, ra.run.demo));
    }
    if ra.run.accepted != rb.run.accepted {
        d.push(format!(
            "accepted set [{}] vs [{}]",
            rb.run.accepted.join(", "),
            ra.run.accepted.join(", ")
        ));
    } else if ra.threshold.to_bits() != rb.threshold.to_bits() || ra.s_values != rb.s_values {
        d.push(format!(
            "accepted set contents (threshold {} vs {})",
            rb.threshold, ra.threshold
        ));
    }
    let (ma, mb) = (&a.meta, &b.meta);
    if ma.robot != mb.robot {
        d.push(format!("robot '{}' vs '{}'", mb.robot, ma.robot));
    } else if a.urdf != b.urdf {
        d.push(format!(
            "robot description of '{}' (another URDF text)",
            mb.robot
        ));
    }
    if ma.group != mb.group || ma.joint_names != mb.joint_names {
        d.push(format!(
            "group '{}' [{}] vs '{}' [{}]",
            mb.group,
            mb.joint_names.join(", "),
            ma.group,
            ma.joint_names.join(", ")
        ));
    }
    if ma.task != mb.task {
        d.push(format!(
            "task {} vs {}",
            mb.task.as_deref().unwrap_or("none"),
            ma.task.as_deref().unwrap_or("none")
        ));
    }
    for key in ["held_joints", "tip_link", "tool"] {
        if ma.extra.get(key) != mb.extra.get(key) {
            d.push(format!(
                "{key} {} vs {}",
                show(mb.extra.get(key)),
                show(ma.extra.get(key))
            ));
        }
    }
    if ma.extra.get(SCENE_FINGERPRINT_KEY) != mb.extra.get(SCENE_FINGERPRINT_KEY) {
        d.push(format!(
            "scene ({} vs {})",
            show(mb.extra.get("scene")),
            show(ma.extra.get("scene"))
        ));
    }
    if (ra.first_index, ra.end_index) != (rb.first_index, rb.end_index) {
        d.push(format!(
            "candidate budget {}..{} vs {}..{}",
            rb.first_index, rb.end_index, ra.first_index, ra.end_index
        ));
    }
    if ra.target != rb.target {
        d.push(format!("target {} vs {}", rb.target, ra.target));
    }
    if ra.shard.count != rb.shard.count {
        d.push(format!(
            "shard count {} vs {}",
            rb.shard.count, ra.shard.count
        ));
    }
    d
}

/// The original demo and the accepted set at the start of a shard file.
fn leading_episodes(input: &Input) -> Result<Vec<Demonstration>> {
    let want = 1 + input.record.run.accepted.len();
    let mut out = Vec::with_capacity(want);
    for demo in DatasetReader::open(&input.path)? {
        let demo = demo?;
        let expected = if out.is_empty() {
            EpisodeRole::Original
        } else {
            EpisodeRole::Accepted
        };
        if demo.meta.role != expected {
            return Err(dataset(
                format!(
                    "episode {} is '{}' ({:?}), expected the {}",
                    out.len(),
                    demo.meta.id,
                    demo.meta.role,
                    if out.is_empty() {
                        "original demo"
                    } else {
                        "accepted set"
                    }
                ),
                &input.path,
            ));
        }
        out.push(demo);
        if out.len() == want {
            return Ok(out);
        }
    }
    Err(dataset(
        format!(
            "it ends before the original demo and the {} accepted demonstrations",
            want - 1
        ),
        &input.path,
    ))
}

/// Where one shard's candidates go in the merge.
struct Take {
    input: usize,
    /// Kept candidates taken from it.
    count: usize,
}

/// Merges the shard files `inputs` (any order) into `out` (atomically): see
/// the module docs. Errors name the offending file and what differs.
pub fn merge_shards<P: AsRef<Path>>(
    inputs: &[P],
    out: &Path,
    options: &MergeOptions,
) -> Result<MergeReport> {
    if inputs.is_empty() {
        return Err(shards_error("no shard files given".into()));
    }
    let out_real = out.canonicalize().ok();
    let mut files = Vec::with_capacity(inputs.len());
    for p in inputs {
        let path = p.as_ref().to_path_buf();
        if out_real.is_some() && path.canonicalize().ok() == out_real {
            return Err(dataset(
                "the merge output is one of its shards; write it to another file".into(),
                &path,
            ));
        }
        let (meta, urdf, record) = read_scale_record(&path)?;
        files.push(Input {
            path,
            meta,
            urdf,
            record,
        });
    }
    files.sort_by_key(|f| f.record.shard.index);
    // One run.
    let reference = &files[0];
    for f in &files[1..] {
        let d = differences(reference, f);
        if !d.is_empty() {
            return Err(dataset(
                format!(
                    "cannot merge: shard {}/{} is from another run than shard {}/{} ({}): {}",
                    f.record.shard.index,
                    f.record.shard.count,
                    reference.record.shard.index,
                    reference.record.shard.count,
                    reference.path.display(),
                    d.join("; ")
                ),
                &f.path,
            ));
        }
    }
    let rec = &reference.record;
    let n = rec.shard.count;
    let (first, end, target) = (rec.first_index, rec.end_index, rec.target);
    // Each shard once, with the range its number gives.
    let mut by_index: BTreeMap<u64, usize> = BTreeMap::new();
    for (i, f) in files.iter().enumerate() {
        let s = &f.record.shard;
        let spec = ShardSpec::new(s.index, s.count).map_err(|_| {
            dataset(
                format!("its shard {}/{} is not valid", s.index, s.count),
                &f.path,
            )
        })?;
        let range = spec.range(first, end);
        if (s.first_index, s.end_index) != (range.start, range.end) {
            return Err(dataset(
                format!(
                    "shard {spec} covers candidates {}..{}, but shard {spec} of the budget {first}..{end} is {}..{}",
                    s.first_index, s.end_index, range.start, range.end
                ),
                &f.path,
            ));
        }
        if let Some(&j) = by_index.get(&s.index) {
            return Err(shards_error(format!(
                "shard {spec} is given twice ({} and {})",
                files[j].path.display(),
                f.path.display()
            )));
        }
        by_index.insert(s.index, i);
    }
    let missing: Vec<u64> = (1..=n).filter(|k| !by_index.contains_key(k)).collect();
    let describe = |ks: &[u64]| -> String {
        ks.iter()
            .map(|&k| {
                let r = ShardSpec { index: k, count: n }.range(first, end);
                format!("{k}/{n} (candidates {}..{})", r.start, r.end)
            })
            .collect::<Vec<_>>()
            .join(", ")
    };
    if options.require_all && !missing.is_empty() {
        return Err(shards_error(format!(
            "missing shard(s) {}; give all {n} shards of the run",
            describe(&missing)
        )));
    }
    // The same demo and accepted set, by contents.
    let leading = leading_episodes(reference)?;
    for f in &files[1..] {
        if leading_episodes(f)? != leading {
            return Err(dataset(
                format!(
                    "cannot merge: shard {}/{n} has another original demo or accepted set (same ids, other contents) than {}",
                    f.record.shard.index,
                    reference.path.display()
                ),
                &f.path,
            ));
        }
    }
    // Walk the shards in index order up to the cut.
    let mut kept: Vec<u64> = Vec::new();
    let mut failed: BTreeMap<String, Vec<u64>> = BTreeMap::new();
    let mut takes: Vec<Take> = Vec::new();
    let mut used = Vec::new();
    let mut unneeded = Vec::new();
    let mut cut: Option<u64> = None;
    let mut next_index = first;
    let mut gap: Option<String> = None;
    for k in 1..=n {
        let Some(&i) = by_index.get(&k) else {
            if cut.is_none() && gap.is_none() {
                return Err(shards_error(format!(
                    "missing shard {}, and the target {target} is not reached before it ({} kept)",
                    describe(&[k]),
                    kept.len()
                )));
            }
            continue;
        };
        if cut.is_some() || gap.is_some() {
            unneeded.push(k);
            continue;
        }
        let f = &files[i];
        let r = &f.record;
        let need = target - kept.len();
        if r.kept_indices.len() >= need {
            let c = r.kept_indices[need - 1];
            kept.extend_from_slice(&r.kept_indices[..need]);
            for (kind, ix) in &r.failed_indices {
                let v: Vec<u64> = ix.iter().copied().filter(|&x| x <= c).collect();
                if !v.is_empty() {
                    failed.entry(kind.clone()).or_default().extend(v);
                }
            }
            takes.push(Take {
                input: i,
                count: need,
            });
            used.push(k);
            cut = Some(c);
            next_index = c + 1;
            continue;
        }
        kept.extend_from_slice(&r.kept_indices);
        for (kind, ix) in &r.failed_indices {
            if !ix.is_empty() {
                failed.entry(kind.clone()).or_default().extend(ix);
            }
        }
        takes.push(Take {
            input: i,
            count: r.kept_indices.len(),
        });
        used.push(k);
        next_index = r.progress.next_index;
        if r.progress.next_index < r.shard.end_index {
            gap = Some(format!(
                "shard {k}/{n} stopped ({:?}) at candidate {} of its {}..{}, before the target {target} was reached; finish it with `--resume`",
                r.stop, r.progress.next_index, r.shard.first_index, r.shard.end_index
            ));
            if !options.allow_incomplete {
                return Err(dataset(gap.unwrap_or_default(), &f.path));
            }
        }
    }
    let stop = match (cut, &gap) {
        (Some(_), _) => StopReason::Target,
        (None, Some(_)) => StopReason::Interrupted,
        (None, None) => StopReason::Budget,
    };
    let tried = next_index - first;
    let failed_count: BTreeMap<String, u64> = failed
        .iter()
        .map(|(k, v)| (k.clone(), v.len() as u64))
        .collect();
    let failed_total: u64 = failed_count.values().sum();
    let generated = tried.saturating_sub(failed_total);
    let progress = RecordedProgress {
        tried,
        generated,
        kept: kept.len(),
        rejected: generated.saturating_sub(kept.len() as u64),
        failed: failed_count,
        next_index,
    };
    let record = ScaleRecord {
        run: rec.run.clone(),
        first_index: first,
        end_index: end,
        target,
        shard: ShardRange {
            index: 1,
            count: 1,
            first_index: first,
            end_index: end,
        },
        progress: progress.clone(),
        stop,
        kept_indices: kept.clone(),
        failed_indices: failed,
        threshold: rec.threshold,
        s_values: rec.s_values.clone(),
    };
    let mut meta = reference.meta.clone();
    let value = serde_json::to_value(&record)
        .map_err(|e| shards_error(format!("cannot serialise the merged record ({e})")))?;
    meta.extra.insert(SCALE_META_KEY.into(), value);
    meta.extra.insert(
        "counts".into(),
        serde_json::json!({"original": 1, "accepted": leading.len() - 1, "scaled": kept.len()}),
    );
    let mut writer = DatasetWriter::create(out, &meta, reference.urdf.as_deref())?;
    for d in &leading {
        writer.write_episode(d)?;
    }
    let mut expected = kept.iter();
    for t in &takes {
        let f = &files[t.input];
        let mut written = 0;
        if t.count > 0 {
            for demo in DatasetReader::open(&f.path)? {
                let demo = demo?;
                if demo.meta.role != EpisodeRole::Scaled {
                    continue;
                }
                let want = expected.next().copied();
                if demo.meta.candidate_index != want {
                    return Err(dataset(
                        format!(
                            "its scaled episodes disagree with its record: episode '{}' is candidate {:?}, the record says {:?}",
                            demo.meta.id, demo.meta.candidate_index, want
                        ),
                        &f.path,
                    ));
                }
                writer.write_episode(&demo)?;
                written += 1;
                if written == t.count {
                    break;
                }
            }
        }
        if written != t.count {
            return Err(dataset(
                format!(
                    "it holds {written} scaled episodes, its record lists {}",
                    t.count
                ),
                &f.path,
            ));
        }
    }
    writer.finish()?;
    Ok(MergeReport {
        shard_count: n,
        used,
        unneeded,
        progress,
        stop,
        target,
        cut_index: cut,
    })
}
