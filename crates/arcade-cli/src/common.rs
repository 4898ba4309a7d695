//! Helpers shared by the subcommands: robot arguments, held joints, writing a
//! one-episode demo file.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use arcade_core::demo::{Dataset, DatasetMeta, Demonstration};
use arcade_core::mcap_io::write_dataset;
use arcade_core::{KinematicChain, Robot};
use clap::Args;
use serde_json::json;

/// Which robot and group.
#[derive(Args, Debug, Clone)]
pub struct RobotSel {
    /// A URDF file (default: the embedded Fetch).
    #[arg(long)]
    pub urdf: Option<PathBuf>,
    /// A directory that holds ROS packages, for `package://` mesh URIs (repeatable). NAME=DIR maps one package.
    #[arg(long = "package-dir", value_name = "DIR|NAME=DIR")]
    pub package_dirs: Vec<String>,
    /// Planning group.
    #[arg(long, default_value = "arm")]
    pub group: String,
    /// Hold a joint outside the group at a value: NAME=VALUE (repeatable).
    #[arg(long = "hold", value_name = "NAME=VALUE")]
    pub hold: Vec<String>,
}

impl RobotSel {
    /// Loads the robot.
    pub fn robot(&self) -> Result<Robot> {
        crate::robot_cmd::load_robot(self.urdf.as_ref(), &self.package_dirs)
    }

    /// `--hold` values.
    pub fn held(&self) -> Result<HashMap<String, f64>> {
        parse_hold(&self.hold)
    }
}

/// A calibration JSON file (see `arcade_core::retarget::Calibration`), or the identity.
pub fn load_calibration(path: Option<&Path>) -> Result<arcade_core::retarget::Calibration> {
    match path {
        Some(p) => {
            let text = std::fs::read_to_string(p)
                .with_context(|| format!("cannot read calibration {}", p.display()))?;
            serde_json::from_str(&text)
                .with_context(|| format!("malformed calibration {}", p.display()))
        }
        None => Ok(Default::default()),
    }
}

/// Parses NAME=VALUE pairs.
pub fn parse_hold(items: &[String]) -> Result<HashMap<String, f64>> {
    let mut held = HashMap::new();
    for h in items {
        let (name, value) = h
            .split_once('=')
            .with_context(|| format!("--hold '{h}': expected NAME=VALUE"))?;
        let value: f64 = value
            .trim()
            .parse()
            .with_context(|| format!("--hold '{h}': '{value}' is not a number"))?;
        if !value.is_finite() {
            anyhow::bail!("--hold '{h}': the value is not finite");
        }
        held.insert(name.trim().to_owned(), value);
    }
    Ok(held)
}

/// Values of the joints `chain` holds fixed (non-zero template entries are
/// not exposed, so the caller passes what it held).
pub fn held_json(held: &HashMap<String, f64>) -> serde_json::Value {
    let mut keys: Vec<&String> = held.keys().collect();
    keys.sort();
    let map: serde_json::Map<String, serde_json::Value> = keys
        .into_iter()
        .map(|k| (k.clone(), json!(held[k])))
        .collect();
    serde_json::Value::Object(map)
}

/// Fills in the default key poses of `demo` when it has none.
pub fn with_key_poses(demo: &mut Demonstration) -> Result<()> {
    Ok(arcade_plan::pipeline::fill_key_poses(demo)?)
}

/// Writes a one-episode dataset (atomically).
pub fn write_demo(
    path: &Path,
    demo: &Demonstration,
    robot: &Robot,
    chain: &KinematicChain,
    held: &HashMap<String, f64>,
) -> Result<()> {
    let mut extra = serde_json::Map::new();
    extra.insert("held_joints".into(), held_json(held));
    extra.insert("tip_link".into(), json!(chain.tip_link));
    extra.insert(
        "tool".into(),
        json!(concat!("arcade-cli ", env!("CARGO_PKG_VERSION"))),
    );
    let dataset = Dataset {
        meta: DatasetMeta {
            robot: robot.name.clone(),
            group: chain.name.clone(),
            joint_names: chain.joint_names(),
            task: demo.meta.task.clone(),
            beta: None,
            seed: demo.meta.seed,
            extra,
        },
        urdf: Some(robot.urdf.clone()),
        episodes: vec![demo.clone()],
    };
    write_dataset(path, &dataset)?;
    Ok(())
}

/// A progress bar on stderr (hidden when stderr is not a terminal).
pub fn progress_bar(len: u64, what: &str) -> indicatif::ProgressBar {
    let pb = indicatif::ProgressBar::new(len);
    let style = indicatif::ProgressStyle::with_template(&format!(
        "{what} {{bar:30}} {{pos}}/{{len}} [{{elapsed_precise}}] {{msg}}"
    ))
    .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar());
    pb.set_style(style);
    pb
}
