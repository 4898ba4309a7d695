//! `arcade-cli inspect`: what a dataset file holds.

use std::collections::BTreeMap;
use std::path::PathBuf;

use anyhow::Result;
use arcade_core::mcap_io::DatasetReader;
use clap::Args;
use serde_json::json;

/// Arguments of `arcade-cli inspect`.
#[derive(Args, Debug)]
pub struct InspectArgs {
    /// A dataset or demonstration (.mcap).
    pub input: PathBuf,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Runs the subcommand (streams the episodes: one in memory at a time).
pub fn run(args: &InspectArgs) -> Result<()> {
    let reader = DatasetReader::open(&args.input)?;
    let meta = reader.meta().clone();
    let has_urdf = reader.urdf().is_some();
    let count = reader.episode_count();
    let mut episodes = Vec::with_capacity(count);
    let mut by_source: BTreeMap<String, usize> = BTreeMap::new();
    let mut by_role: BTreeMap<String, usize> = BTreeMap::new();
    let mut steps_total = 0;
    for demo in reader {
        let demo = demo?;
        *by_source
            .entry(demo.meta.source.as_str().to_owned())
            .or_default() += 1;
        let role = serde_json::to_value(demo.meta.role)?
            .as_str()
            .unwrap_or("demo")
            .to_owned();
        *by_role.entry(role.clone()).or_default() += 1;
        steps_total += demo.len();
        episodes.push(json!({
            "id": demo.meta.id,
            "source": demo.meta.source.as_str(),
            "role": role,
            "steps": demo.len(),
            "duration_s": demo.times_s.last().copied().unwrap_or(0.0),
            "parent": demo.meta.parent,
            "seed": demo.meta.seed,
            "candidate_index": demo.meta.candidate_index,
            "accepted": demo.meta.accepted,
            "key_poses": demo.meta.key_pose_indices.len(),
            "waypoints": demo.meta.waypoint_indices.len(),
            "grasps": demo.grasp_indices().len(),
            "releases": demo.release_indices().len(),
        }));
    }
    if args.json {
        let out = json!({
            "file": args.input.display().to_string(),
            "meta": meta,
            "robot_description": has_urdf,
            "episodes": episodes,
            "steps": steps_total,
            "by_source": by_source,
            "by_role": by_role,
        });
        println!("{}", serde_json::to_string_pretty(&out)?);
        return Ok(());
    }
    println!("{}", args.input.display());
    println!(
        "  robot {} (URDF {}), group {}, task {}",
        meta.robot,
        if has_urdf { "embedded" } else { "absent" },
        meta.group,
        meta.task.as_deref().unwrap_or("-")
    );
    println!("  joints: {}", meta.joint_names.join(", "));
    if let Some(b) = meta.beta {
        println!("  beta {b}");
    }
    if let Some(s) = meta.seed {
        println!("  seed {s}");
    }
    for (k, v) in &meta.extra {
        println!("  {k}: {v}");
    }
    let fmt = |m: &BTreeMap<String, usize>| {
        m.iter()
            .map(|(k, v)| format!("{k} {v}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    println!(
        "  {} episodes, {steps_total} steps; sources: {}; roles: {}",
        episodes.len(),
        fmt(&by_source),
        fmt(&by_role)
    );
    println!(
        "  {:>5} {:<28} {:<12} {:<9} {:>6} {:>8} {:>5} {:>5}",
        "#", "id", "source", "role", "steps", "secs", "keys", "wps"
    );
    for (i, e) in episodes.iter().enumerate() {
        println!(
            "  {:>5} {:<28} {:<12} {:<9} {:>6} {:>8.2} {:>5} {:>5}",
            i,
            e["id"].as_str().unwrap_or(""),
            e["source"].as_str().unwrap_or(""),
            e["role"].as_str().unwrap_or(""),
            e["steps"],
            e["duration_s"].as_f64().unwrap_or(0.0),
            e["key_poses"],
            e["waypoints"]
        );
    }
    Ok(())
}
