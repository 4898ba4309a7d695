//! `arcade-cli keyposes`: the key poses of a demonstration (Algorithm 1) and why
//! each was chosen.

use std::path::PathBuf;

use anyhow::{Result, bail};
use arcade_core::key_poses::{KeyPoseParams, KeyPoseReason, detect_key_poses};
use arcade_core::mcap_io::DatasetReader;
use clap::Args;
use serde_json::json;

/// Arguments of `arcade-cli keyposes`.
#[derive(Args, Debug)]
pub struct KeyPosesArgs {
    /// A demonstration or dataset (.mcap).
    pub input: PathBuf,
    /// Which episode (0-based).
    #[arg(long, default_value_t = 0)]
    pub episode: usize,
    /// Half window w (steps): ComputeAngle and ComputeDensity look w steps either side.
    #[arg(long)]
    pub half_window: Option<usize>,
    /// Sharp-turn threshold (degrees): a step is a sharp turn when its angle is below this.
    #[arg(long)]
    pub angle_deg: Option<f64>,
    /// Dense-region threshold (m): a step is in a dense region when its density is below this.
    #[arg(long)]
    pub dense_m: Option<f64>,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// Runs the subcommand.
pub fn run(args: &KeyPosesArgs) -> Result<()> {
    let mut reader = DatasetReader::open(&args.input)?;
    let count = reader.episode_count();
    if args.episode >= count {
        bail!(
            "episode {} does not exist: {} has {count} episode(s)",
            args.episode,
            args.input.display()
        );
    }
    let demo = match reader.nth(args.episode) {
        Some(d) => d?,
        None => bail!(
            "episode {} could not be read from {}",
            args.episode,
            args.input.display()
        ),
    };
    let mut params = KeyPoseParams::default();
    if let Some(w) = args.half_window {
        params.half_window = w;
    }
    if let Some(a) = args.angle_deg {
        params.sharp_turn_angle_rad = a.to_radians();
    }
    if let Some(d) = args.dense_m {
        params.dense_region_m = d;
    }
    let keys = detect_key_poses(&demo, &params)?;
    if args.json {
        let out = json!({
            "file": args.input.display().to_string(),
            "episode": args.episode,
            "id": demo.meta.id,
            "steps": demo.len(),
            "params": {
                "half_window": params.half_window,
                "sharp_turn_angle_deg": params.sharp_turn_angle_rad.to_degrees(),
                "dense_region_m": params.dense_region_m,
                "min_arm_m": params.min_arm_m,
            },
            "key_poses": keys.iter().map(|k| {
                let p = demo.ee_poses[k.index].trans;
                let mut v = serde_json::to_value(k).unwrap_or_default();
                v["t_s"] = json!(demo.times_s[k.index]);
                v["xyz"] = json!([p.x, p.y, p.z]);
                v
            }).collect::<Vec<_>>(),
        });
        println!("{}", serde_json::to_string_pretty(&out)?);
        return Ok(());
    }
    println!(
        "{}: episode {} '{}', {} steps; w = {}, sharp turn < {:.0} deg, dense < {} m",
        args.input.display(),
        args.episode,
        demo.meta.id,
        demo.len(),
        params.half_window,
        params.sharp_turn_angle_rad.to_degrees(),
        params.dense_region_m
    );
    println!("{:>6} {:>8}  {:<32} why", "index", "t (s)", "position (m)");
    for k in &keys {
        let p = demo.ee_poses[k.index].trans;
        let why = match k.reason {
            KeyPoseReason::Grasp => "grasp: the gripper closes".to_owned(),
            KeyPoseReason::Release => "release: the gripper opens".to_owned(),
            KeyPoseReason::Corner {
                angle_rad,
                density_m,
            } => format!(
                "sharp turn ({:.0} deg) in a dense region ({:.4} m)",
                angle_rad.to_degrees(),
                density_m
            ),
        };
        println!(
            "{:>6} {:>8.3}  {:<32} {why}",
            k.index,
            demo.times_s[k.index],
            format!("({:.3}, {:.3}, {:.3})", p.x, p.y, p.z)
        );
    }
    Ok(())
}
