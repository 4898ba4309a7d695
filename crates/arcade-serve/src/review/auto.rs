//! The rule-based review of a candidates file, without a browser
//! (`arcade-cli review --auto`): every candidate goes through
//! [`arcade_plan::review::Reviewer`] and the accepted ones are written like
//! the browser review writes them.

use std::path::{Path, PathBuf};

use arcade_plan::review::{ReviewRules, Reviewer, Verdict};
use serde::Serialize;
use serde_json::json;

use super::{ReviewData, ReviewInput};
use crate::error::Result;

/// The verdict on one candidate.
#[derive(Clone, Debug, Serialize)]
pub struct AutoReview {
    /// Position in the candidates file (among the candidates).
    pub index: usize,
    /// Episode id.
    pub id: String,
    /// The verdict, with every reason for a rejection.
    pub verdict: Verdict,
}

/// What [`auto_review`] did.
#[derive(Clone, Debug, Serialize)]
pub struct AutoReport {
    /// The output dataset.
    pub output: PathBuf,
    /// The rules, in words.
    pub rules: String,
    /// The scene the clearance was checked in.
    pub scene: String,
    /// Candidates reviewed.
    pub reviewed: usize,
    /// Candidates accepted.
    pub accepted: usize,
    /// One verdict per candidate, in order.
    pub verdicts: Vec<AutoReview>,
}

/// Reviews the candidates of `input` by `rules` and writes the accepted ones
/// (after the original demonstration) to `output`, atomically.
pub fn auto_review(input: &ReviewInput, rules: &ReviewRules, output: &Path) -> Result<AutoReport> {
    let data = ReviewData::load(input)?;
    let reviewer = Reviewer::new(*rules, &data.demo, data.robot(), data.chain(), &data.scene)?;
    tracing::info!(demo = ?reviewer.demo_metrics(), "the demo's metrics");
    let verdicts: Vec<AutoReview> = data
        .candidates
        .iter()
        .enumerate()
        .map(|(index, c)| {
            let verdict = reviewer.review(c);
            tracing::info!(index, metrics = ?verdict.metrics, intent_m = verdict.intent_distance_m, "reviewed");
            AutoReview {
                index,
                id: c.meta.id.clone(),
                verdict,
            }
        })
        .collect();
    let accepted: Vec<usize> = verdicts
        .iter()
        .filter(|v| v.verdict.accepted)
        .map(|v| v.index)
        .collect();
    let decisions: Vec<serde_json::Value> = verdicts
        .iter()
        .map(|v| json!({"id": v.id, "accepted": v.verdict.accepted, "reasons": v.verdict.reasons}))
        .collect();
    data.write_accepted(output, &accepted, &reviewer.describe(), json!(decisions))?;
    Ok(AutoReport {
        output: output.to_path_buf(),
        rules: reviewer.describe(),
        scene: data.scene_desc.clone(),
        reviewed: verdicts.len(),
        accepted: accepted.len(),
        verdicts,
    })
}
