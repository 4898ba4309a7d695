//! Writes a small ARCADE dataset (or, with `--bag`, a rosbag2-style
//! `/joint_states` recording) with known values, and a JSON sidecar
//! `<OUT>.expected.json` listing every value as the official readers should
//! see it. `python/tests/test_mcap_official_readers.py` reads both.
//!
//! `cargo run -q -p arcade-core --example write_sample_dataset -- OUT [--bag]`
//!
//! The expected values are computed here from the layout rules in
//! `docs/mcap_layout.md` (times, finger joints, metadata encoding), not by
//! asking the writer, so the test checks the documented layout.

use std::error::Error;
use std::path::PathBuf;

use arcade_core::demo::{Dataset, DatasetMeta, DemoMeta, DemoSource, Demonstration, EpisodeRole};
use arcade_core::fetch::{FETCH_ARM_JOINTS, FETCH_URDF};
use arcade_core::mcap_io::{JointStateSample, write_dataset, write_joint_state_bag};
use arcade_core::transform::Transform;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::{Value, json};

const FINGERS: [&str; 2] = ["l_gripper_finger_joint", "r_gripper_finger_joint"];

fn dataset_meta() -> DatasetMeta {
    let mut extra = serde_json::Map::new();
    extra.insert("accepted".into(), json!(2));
    extra.insert("candidates".into(), json!({"budget": 300, "generated": 41}));
    DatasetMeta {
        robot: "fetch".into(),
        group: "arm".into(),
        joint_names: FETCH_ARM_JOINTS.iter().map(|s| s.to_string()).collect(),
        task: Some("pick_and_place".into()),
        beta: Some(0.95),
        seed: Some(18_446_744_073_709_551_000),
        extra,
    }
}

fn episode(k: usize) -> Demonstration {
    let steps = 5 + 3 * k;
    let dof = FETCH_ARM_JOINTS.len();
    let times_s = (0..steps)
        .map(|i| i as f64 / 30.0 + 0.25 * k as f64)
        .collect();
    let joints = (0..steps)
        .map(|i| {
            (0..dof)
                .map(|j| ((i + 2 * j + 5 * k) as f64 * 0.21).cos() - 0.1 * j as f64)
                .collect()
        })
        .collect();
    let ee_poses = (0..steps)
        .map(|i| {
            let s = i as f64 + k as f64 * 0.5;
            Transform::from_xyz_rpy(
                [0.6 + 0.01 * s, 0.1 - 0.02 * s, 0.9],
                [0.0, 0.3 * s, -1.0 + 0.2 * s],
            )
        })
        .collect();
    Demonstration {
        meta: DemoMeta {
            id: format!("episode-{k}"),
            source: [
                DemoSource::Ar,
                DemoSource::Generated,
                DemoSource::Kinesthetic,
            ][k % 3],
            role: [
                EpisodeRole::Original,
                EpisodeRole::Accepted,
                EpisodeRole::Demo,
            ][k % 3],
            parent: (k == 1).then(|| "episode-0".to_string()),
            seed: (k == 1).then_some(77),
            candidate_index: (k == 1).then_some(3),
            task: Some("pick_and_place".into()),
            robot: "fetch".into(),
            group: "arm".into(),
            accepted: (k == 1).then_some(true),
            waypoint_indices: if k == 1 { vec![0, 3, 7] } else { vec![] },
            key_pose_indices: vec![1, steps - 2],
        },
        joint_names: FETCH_ARM_JOINTS.iter().map(|s| s.to_string()).collect(),
        times_s,
        joints,
        ee_poses,
        gripper_closed: (0..steps).map(|i| (i + k) % 4 >= 2).collect(),
        finger_opening_m: (k != 1).then(|| (0..steps).map(|i| 0.1 - 0.01 * i as f64).collect()),
    }
}

/// The values the readers must see, from the documented layout.
fn expected_dataset(dataset: &Dataset) -> Result<Value, Box<dyn Error>> {
    let mut metadata = serde_json::Map::new();
    if let Value::Object(fields) = serde_json::to_value(&dataset.meta)? {
        for (k, v) in fields {
            metadata.insert(k, Value::String(v.to_string()));
        }
    }
    metadata.insert("format_version".into(), json!("1"));
    metadata.insert(
        "tool".into(),
        json!(format!("arcade {}", env!("CARGO_PKG_VERSION"))),
    );
    metadata.insert("episodes".into(), json!(dataset.episodes.len().to_string()));

    let mut start_ns: u64 = 1_000_000_000;
    let mut episodes = Vec::new();
    let mut steps_total = 0;
    for (index, e) in dataset.episodes.iter().enumerate() {
        let stamps: Vec<u64> = e
            .times_s
            .iter()
            .map(|t| start_ns + (t * 1e9).round() as u64)
            .collect();
        let mut names = e.joint_names.clone();
        if e.finger_opening_m.is_some() {
            names.extend(FINGERS.iter().map(|s| s.to_string()));
        }
        let positions: Vec<Vec<f64>> = (0..e.len())
            .map(|i| {
                let mut row = e.joints[i].clone();
                if let Some(f) = &e.finger_opening_m {
                    row.extend([f[i] / 2.0, f[i] / 2.0]);
                }
                row
            })
            .collect();
        let poses: Vec<Value> = e
            .ee_poses
            .iter()
            .map(|p| {
                let [w, x, y, z] = p.quat_wxyz();
                json!({"position": [p.trans.x, p.trans.y, p.trans.z], "orientation": [x, y, z, w]})
            })
            .collect();
        let mut info = serde_json::to_value(&e.meta)?;
        if let Value::Object(m) = &mut info {
            m.insert("joint_names".into(), json!(e.joint_names));
            m.insert("length".into(), json!(e.len()));
            m.insert("index".into(), json!(index));
            m.insert(
                "has_finger_opening".into(),
                json!(e.finger_opening_m.is_some()),
            );
            m.insert("base_frame".into(), json!("base_link"));
            m.insert("start_time_ns".into(), json!(start_ns));
        }
        episodes.push(json!({
            "info": info,
            "start_ns": start_ns,
            "names": names,
            "stamps_ns": stamps,
            "positions": positions,
            "poses": poses,
            "gripper_closed": e.gripper_closed,
            "times_s": e.times_s,
        }));
        steps_total += e.len();
        start_ns = stamps.last().copied().unwrap_or(start_ns) + 1_000_000_000;
    }
    let n = dataset.episodes.len();
    Ok(json!({
        "kind": "dataset",
        "profile": "ros2",
        "urdf": dataset.urdf,
        "urdf_log_time_ns": 1_000_000_000u64,
        "base_frame": "base_link",
        "metadata": metadata,
        "episodes": episodes,
        "message_count": 1 + n + 3 * steps_total,
        "channel_message_counts": {
            "/robot_description": 1,
            "/arcade/episode": n,
            "/joint_states": steps_total,
            "/arcade/ee_pose": steps_total,
            "/arcade/gripper_closed": steps_total,
        },
        "schemas": {
            "/robot_description": "std_msgs/msg/String",
            "/arcade/episode": "std_msgs/msg/String",
            "/joint_states": "sensor_msgs/msg/JointState",
            "/arcade/ee_pose": "geometry_msgs/msg/PoseStamped",
            "/arcade/gripper_closed": "std_msgs/msg/Bool",
        },
    }))
}

/// A simulated kinesthetic recording: the whole Fetch joint list in a
/// different order in every message, at 50 Hz from a wall-clock start.
fn bag_samples() -> Vec<JointStateSample> {
    let all = [
        "l_wheel_joint",
        "r_wheel_joint",
        "torso_lift_joint",
        "bellows_joint",
        "head_pan_joint",
        "head_tilt_joint",
        "shoulder_pan_joint",
        "shoulder_lift_joint",
        "upperarm_roll_joint",
        "elbow_flex_joint",
        "forearm_roll_joint",
        "wrist_flex_joint",
        "wrist_roll_joint",
        "l_gripper_finger_joint",
        "r_gripper_finger_joint",
    ];
    let mut rng = ChaCha8Rng::seed_from_u64(42);
    (0..60)
        .map(|i| {
            let mut names: Vec<String> = all.iter().map(|s| s.to_string()).collect();
            names.shuffle(&mut rng);
            let position = names.iter().map(|_| rng.random_range(-1.5..1.5)).collect();
            JointStateSample {
                time_ns: 1_718_000_000_000_000_000 + i * 20_000_000 + 123,
                names,
                position,
            }
        })
        .collect()
}

fn main() -> Result<(), Box<dyn Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let bag = args.iter().any(|a| a == "--bag");
    let Some(out) = args
        .iter()
        .find(|a| !a.starts_with("--"))
        .map(PathBuf::from)
    else {
        return Err("usage: write_sample_dataset OUT [--bag]".into());
    };
    let expected = if bag {
        let samples = bag_samples();
        write_joint_state_bag(&out, &samples, &[])?;
        json!({
            "kind": "bag",
            "profile": "ros2",
            "samples": samples
                .iter()
                .map(|s| json!({"time_ns": s.time_ns, "names": s.names, "position": s.position}))
                .collect::<Vec<_>>(),
        })
    } else {
        let dataset = Dataset {
            meta: dataset_meta(),
            urdf: Some(FETCH_URDF.to_string()),
            episodes: (0..3).map(episode).collect(),
        };
        write_dataset(&out, &dataset)?;
        expected_dataset(&dataset)?
    };
    let mut sidecar = out.clone().into_os_string();
    sidecar.push(".expected.json");
    std::fs::write(&sidecar, serde_json::to_string_pretty(&expected)?)?;
    Ok(())
}
