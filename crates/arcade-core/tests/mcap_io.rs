//! MCAP datasets and bags: CDR bytes, round trips, streaming, damaged files,
//! atomic writes, rosbag2 joint-state recordings.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use std::borrow::Cow;
use std::collections::BTreeMap;
use std::path::Path;

use arcade_core::demo::{Dataset, DatasetMeta, DemoMeta, DemoSource, Demonstration, EpisodeRole};
use arcade_core::error::Error;
use arcade_core::fetch::{FETCH_ARM_JOINTS, FETCH_URDF};
use arcade_core::mcap_io::messages::{
    BoolMsg, Header, JointState, Point, Pose, PoseStamped, Quaternion, RosMessage, StringMsg, Time,
};
use arcade_core::mcap_io::{
    DatasetReader, DatasetWriter, JointStateSample, StringMessage, read_dataset,
    read_joint_state_bag, write_dataset, write_joint_state_bag,
};
use arcade_core::transform::Transform;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

// ---------------------------------------------------------------- fixtures

fn dataset_meta() -> DatasetMeta {
    let mut extra = serde_json::Map::new();
    extra.insert("accepted".into(), serde_json::json!(12));
    extra.insert(
        "note".into(),
        serde_json::json!({"budget": 300, "ok": true}),
    );
    DatasetMeta {
        robot: "fetch".into(),
        group: "arm".into(),
        joint_names: FETCH_ARM_JOINTS.iter().map(|s| s.to_string()).collect(),
        task: Some("push".into()),
        beta: Some(0.95),
        seed: Some(u64::MAX - 7),
        extra,
    }
}

/// A deterministic episode; `k` varies every value.
fn episode(k: usize, steps: usize, fingers: bool) -> Demonstration {
    let dof = FETCH_ARM_JOINTS.len();
    let times_s: Vec<f64> = (0..steps)
        .map(|i| {
            i as f64 * 0.1 + (k % 3) as f64 * 1e-3 + if i > 0 { 1.0 / 3.0 * 1e-2 } else { 0.0 }
        })
        .collect();
    let joints = (0..steps)
        .map(|i| {
            (0..dof)
                .map(|j| ((i * 7 + j * 3 + k) as f64 * 0.137).sin() * 1.2)
                .collect()
        })
        .collect();
    let ee_poses = (0..steps)
        .map(|i| {
            let s = (i + k) as f64;
            Transform::from_xyz_rpy(
                [0.5 + 0.01 * s, -0.2 + 0.003 * s, 0.8 - 0.002 * s],
                [0.1 * s.sin(), 1.3 + 0.05 * s.cos(), -2.9 + 0.4 * s],
            )
        })
        .collect();
    let gripper_closed = (0..steps).map(|i| i >= steps / 2).collect();
    let finger_opening_m =
        fingers.then(|| (0..steps).map(|i| 0.1 - 0.0123 * (i % 8) as f64).collect());
    Demonstration {
        meta: DemoMeta {
            id: format!("demo-{k}"),
            source: if k == 0 {
                DemoSource::Ar
            } else {
                DemoSource::Generated
            },
            role: if k == 0 {
                EpisodeRole::Original
            } else {
                EpisodeRole::Scaled
            },
            parent: (k > 0).then(|| "demo-0".to_string()),
            seed: (k > 0).then_some(1000 + k as u64),
            candidate_index: (k > 0).then_some(k as u64),
            task: Some("push".into()),
            robot: "fetch".into(),
            group: "arm".into(),
            accepted: k.is_multiple_of(2).then_some(k.is_multiple_of(4)),
            waypoint_indices: vec![0, steps / 2, steps - 1],
            key_pose_indices: vec![steps / 2],
        },
        joint_names: FETCH_ARM_JOINTS.iter().map(|s| s.to_string()).collect(),
        times_s,
        joints,
        ee_poses,
        gripper_closed,
        finger_opening_m,
    }
}

fn assert_same_episode(a: &Demonstration, b: &Demonstration) {
    assert_eq!(a.meta, b.meta);
    assert_eq!(a.joint_names, b.joint_names);
    assert_eq!(a.joints, b.joints, "{}", a.meta.id);
    assert_eq!(a.gripper_closed, b.gripper_closed);
    assert_eq!(a.finger_opening_m, b.finger_opening_m);
    assert_eq!(a.times_s.len(), b.times_s.len());
    for (x, y) in a.times_s.iter().zip(&b.times_s) {
        assert!((x - y).abs() <= 1e-9, "time {x} read back as {y}");
    }
    assert_eq!(a.ee_poses.len(), b.ee_poses.len());
    for (p, q) in a.ee_poses.iter().zip(&b.ee_poses) {
        assert_eq!(p.trans, q.trans);
        assert!(
            (p.rot - q.rot).abs().max() < 1e-14,
            "{} vs {}",
            p.rot,
            q.rot
        );
    }
}

fn dir() -> tempfile::TempDir {
    tempfile::tempdir().unwrap()
}

fn dir_entries(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

fn dataset_error_reason(e: &Error, path: &Path) -> String {
    match e {
        Error::Dataset { reason, path: p } => {
            assert_eq!(p, path);
            let line = e.to_string();
            assert!(!line.contains('\n'), "{line}");
            assert!(line.ends_with(&path.display().to_string()), "{line}");
            reason.clone()
        }
        other => panic!("expected a dataset error, got {other:?}"),
    }
}

/// Opens and reads a whole dataset, returning the first error.
fn read_err(path: &Path) -> Error {
    match DatasetReader::open(path) {
        Err(e) => e,
        Ok(reader) => {
            for e in reader {
                if let Err(e) = e {
                    return e;
                }
            }
            panic!("{} read without error", path.display());
        }
    }
}

/// Copies an MCAP file message by message, like another tool would:
/// `edit` may replace (Some) or drop (None) each message; `extra` adds
/// std_msgs/String messages on other topics. Channels are created on their
/// first message; the metadata records are copied.
fn rewrite(
    src: &Path,
    dst: &Path,
    mut edit: impl FnMut(&mcap::Message) -> Option<Vec<u8>>,
    extra: &[(&str, u64)],
) {
    let bytes = std::fs::read(src).unwrap();
    let mut out = mcap::WriteOptions::new()
        .profile("ros2")
        .create(std::io::BufWriter::new(std::fs::File::create(dst).unwrap()))
        .unwrap();
    let mut channels: BTreeMap<u16, u16> = BTreeMap::new();
    let string_schema = out
        .add_schema("std_msgs/msg/String", "ros2msg", b"string data\n")
        .unwrap();
    let mut extra_channels = BTreeMap::new();
    for (topic, _) in extra {
        let id = out
            .add_channel(string_schema, topic, "cdr", &BTreeMap::new())
            .unwrap();
        extra_channels.insert(*topic, id);
    }
    let mut extra_iter = extra.iter().peekable();
    for msg in mcap::MessageStream::new(&bytes).unwrap() {
        let msg = msg.unwrap();
        while let Some((topic, t)) = extra_iter.peek() {
            if *t > msg.log_time {
                break;
            }
            let data = StringMsg {
                data: format!("noise at {t}"),
            }
            .encode()
            .unwrap();
            out.write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id: extra_channels[topic],
                    sequence: 0,
                    log_time: *t,
                    publish_time: *t,
                },
                &data,
            )
            .unwrap();
            extra_iter.next();
        }
        let Some(data) = edit(&msg) else { continue };
        let id = *channels.entry(msg.channel.id).or_insert_with(|| {
            let schema = msg.channel.schema.as_ref().unwrap();
            let sid = out
                .add_schema(&schema.name, &schema.encoding, &schema.data)
                .unwrap();
            out.add_channel(
                sid,
                &msg.channel.topic,
                &msg.channel.message_encoding,
                &msg.channel.metadata,
            )
            .unwrap()
        });
        let copy = mcap::Message {
            channel: msg.channel.clone(),
            sequence: msg.sequence,
            log_time: msg.log_time,
            publish_time: msg.publish_time,
            data: Cow::Owned(data),
        };
        out.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: id,
                sequence: copy.sequence,
                log_time: copy.log_time,
                publish_time: copy.publish_time,
            },
            &copy.data,
        )
        .unwrap();
    }
    if let Some(summary) = mcap::Summary::read(&bytes).unwrap() {
        for index in &summary.metadata_indexes {
            out.write_metadata(&mcap::read::metadata(&bytes, index).unwrap())
                .unwrap();
        }
    }
    out.finish().unwrap();
}

fn sample_dataset(episodes: usize) -> Dataset {
    Dataset {
        meta: dataset_meta(),
        urdf: Some(FETCH_URDF.to_string()),
        episodes: (0..episodes)
            .map(|k| episode(k, 6 + k, k.is_multiple_of(2)))
            .collect(),
    }
}

// ---------------------------------------------------------------- CDR bytes

#[test]
fn joint_state_cdr_matches_hand_computed_bytes() {
    let msg = JointState {
        header: Header {
            stamp: Time { sec: 1, nanosec: 2 },
            frame_id: String::new(),
        },
        name: vec!["a".into()],
        position: vec![1.0],
        velocity: vec![],
        effort: vec![],
    };
    #[rustfmt::skip]
    let expected: Vec<u8> = vec![
        0x00, 0x01, 0x00, 0x00,             // encapsulation: CDR little-endian
        0x01, 0x00, 0x00, 0x00,             // 0: stamp.sec = 1
        0x02, 0x00, 0x00, 0x00,             // 4: stamp.nanosec = 2
        0x01, 0x00, 0x00, 0x00,             // 8: frame_id length 1 (the NUL)
        0x00, 0x00, 0x00, 0x00,             // 12: NUL, 3 bytes of padding to 16
        0x01, 0x00, 0x00, 0x00,             // 16: name: 1 element
        0x02, 0x00, 0x00, 0x00,             // 20: "a" length 2
        b'a', 0x00, 0x00, 0x00,             // 24: 'a', NUL, 2 bytes of padding to 28
        0x01, 0x00, 0x00, 0x00,             // 28: position: 1 element
        0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xf0, 0x3f, // 32 (aligned to 8): 1.0
        0x00, 0x00, 0x00, 0x00,             // 40: velocity: 0 elements
        0x00, 0x00, 0x00, 0x00,             // 44: effort: 0 elements
    ];
    assert_eq!(msg.encode().unwrap(), expected);
    assert_eq!(JointState::decode(&expected).unwrap(), msg);
    for cut in 0..expected.len() {
        assert!(
            JointState::decode(&expected[..cut]).is_err(),
            "cut at {cut}"
        );
    }
}

#[test]
fn position_alignment_depends_on_the_name_lengths() {
    // Names "ab" and "c": the strings end at offset 32, so the position
    // count sits at 32 and the first double at 40 (after 4 bytes of padding).
    let msg = JointState {
        header: Header::default(),
        name: vec!["ab".into(), "c".into()],
        position: vec![-2.5, 0.0],
        ..JointState::default()
    };
    let b = msg.encode().unwrap();
    let payload = &b[4..];
    assert_eq!(&payload[16..20], &[2, 0, 0, 0]); // two names
    assert_eq!(&payload[20..27], &[3, 0, 0, 0, b'a', b'b', 0]);
    assert_eq!(&payload[28..34], &[2, 0, 0, 0, b'c', 0]);
    assert_eq!(&payload[36..40], &[2, 0, 0, 0]); // position count, aligned to 4
    assert_eq!(&payload[40..48], &(-2.5f64).to_le_bytes()); // aligned to 8
    assert_eq!(payload.len(), 40 + 16 + 8);
    assert_eq!(JointState::decode(&b).unwrap(), msg);
}

#[test]
fn small_messages_match_hand_computed_bytes() {
    assert_eq!(BoolMsg { data: true }.encode().unwrap(), [0, 1, 0, 0, 1]);
    assert_eq!(
        BoolMsg::decode(&[0, 1, 0, 0, 0, 0, 0, 0]).unwrap(),
        BoolMsg { data: false }
    );
    assert!(BoolMsg::decode(&[0, 1, 0, 0, 2]).is_err());
    assert_eq!(
        StringMsg { data: "ok".into() }.encode().unwrap(),
        [0, 1, 0, 0, 3, 0, 0, 0, b'o', b'k', 0]
    );
    let pose = PoseStamped {
        header: Header {
            stamp: Time { sec: 0, nanosec: 0 },
            frame_id: "b".into(),
        },
        pose: Pose {
            position: Point {
                x: 1.0,
                y: 2.0,
                z: 3.0,
            },
            orientation: Quaternion::default(),
        },
    };
    let b = pose.encode().unwrap();
    // stamp 8 bytes, frame "b": length at 8, 'b' NUL at 12..14, padding to 16.
    assert_eq!(&b[4 + 8..4 + 16], &[2, 0, 0, 0, b'b', 0, 0, 0]);
    assert_eq!(&b[4 + 16..4 + 24], &1.0f64.to_le_bytes());
    assert_eq!(&b[4 + 64..4 + 72], &1.0f64.to_le_bytes()); // w
    assert_eq!(b.len(), 4 + 72);
}

#[test]
fn garbage_cdr_is_an_error_not_a_panic() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for len in 0..200 {
        let mut bytes: Vec<u8> = (0..len).map(|_| rng.random()).collect();
        if bytes.len() >= 4 {
            bytes[..4].copy_from_slice(&[0, 1, 0, 0]);
        }
        let _ = JointState::decode(&bytes);
        let _ = PoseStamped::decode(&bytes);
        let _ = StringMsg::decode(&bytes);
        let _ = BoolMsg::decode(&bytes);
    }
}

// ---------------------------------------------------------------- round trips

#[test]
fn dataset_round_trip_keeps_every_value() {
    let tmp = dir();
    let path = tmp.path().join("set.mcap");
    let dataset = sample_dataset(4);
    write_dataset(&path, &dataset).unwrap();
    let back = read_dataset(&path).unwrap();
    assert_eq!(back.meta, dataset.meta);
    assert_eq!(back.urdf, dataset.urdf);
    assert_eq!(back.episodes.len(), 4);
    for (a, b) in dataset.episodes.iter().zip(&back.episodes) {
        assert_same_episode(a, b);
    }
    let reader = DatasetReader::open(&path).unwrap();
    assert_eq!(reader.episode_count(), 4);
    assert_eq!(dir_entries(tmp.path()), ["set.mcap"]);
}

#[test]
fn layout_is_as_documented() {
    let tmp = dir();
    let path = tmp.path().join("set.mcap");
    let dataset = sample_dataset(2);
    write_dataset(&path, &dataset).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let stats = summary.stats.as_ref().unwrap();
    let steps: u64 = dataset.episodes.iter().map(|e| e.len() as u64).sum();
    assert_eq!(stats.message_count, 1 + 2 + 3 * steps);
    assert!(!summary.chunk_indexes.is_empty());
    let mut topics: Vec<(String, String)> = summary
        .channels
        .values()
        .map(|c| {
            assert_eq!(c.message_encoding, "cdr");
            let s = c.schema.as_ref().unwrap();
            assert_eq!(s.encoding, "ros2msg");
            (c.topic.clone(), s.name.clone())
        })
        .collect();
    topics.sort();
    assert_eq!(
        topics,
        [
            ("/arcade/ee_pose", "geometry_msgs/msg/PoseStamped"),
            ("/arcade/episode", "std_msgs/msg/String"),
            ("/arcade/gripper_closed", "std_msgs/msg/Bool"),
            ("/joint_states", "sensor_msgs/msg/JointState"),
            ("/robot_description", "std_msgs/msg/String"),
        ]
        .map(|(a, b)| (a.to_string(), b.to_string()))
    );
    let index = summary
        .metadata_indexes
        .iter()
        .find(|i| i.name == "arcade")
        .unwrap();
    let meta = mcap::read::metadata(&bytes, index).unwrap().metadata;
    assert_eq!(meta["robot"], "\"fetch\"");
    assert_eq!(meta["beta"], "0.95");
    assert_eq!(meta["seed"], (u64::MAX - 7).to_string());
    assert_eq!(meta["format_version"], "1");
    assert_eq!(meta["episodes"], "2");
    assert!(meta["tool"].starts_with("arcade "));

    // Times: episode 0 at 1 s, the next 1 s after the last step.
    let mut episode_times = Vec::new();
    let mut joint_stamps = Vec::new();
    for msg in mcap::MessageStream::new(&bytes).unwrap() {
        let msg = msg.unwrap();
        match msg.channel.topic.as_str() {
            "/arcade/episode" => {
                let json: serde_json::Value =
                    serde_json::from_str(&StringMsg::decode(&msg.data).unwrap().data).unwrap();
                assert_eq!(json["start_time_ns"], msg.log_time);
                assert_eq!(json["base_frame"], "base_link");
                assert_eq!(
                    json["source"],
                    if episode_times.is_empty() {
                        "ar"
                    } else {
                        "generated"
                    }
                );
                episode_times.push(msg.log_time);
            }
            "/joint_states" => {
                let js = JointState::decode(&msg.data).unwrap();
                assert_eq!(js.header.stamp.to_ns(), Some(msg.log_time));
                assert!(js.velocity.is_empty() && js.effort.is_empty());
                if episode_times.len() == 1 {
                    // Episode 0 has the finger opening.
                    assert_eq!(js.name.len(), 9);
                    assert_eq!(js.name[7], "l_gripper_finger_joint");
                    assert_eq!(js.position[7], js.position[8]);
                    joint_stamps.push(msg.log_time);
                } else {
                    assert_eq!(js.name.len(), 7);
                }
            }
            "/arcade/ee_pose" => {
                let p = PoseStamped::decode(&msg.data).unwrap();
                assert_eq!(p.header.frame_id, "base_link");
                assert!(p.pose.orientation.w >= 0.0);
            }
            _ => {}
        }
    }
    let e0 = &dataset.episodes[0];
    assert_eq!(episode_times[0], 1_000_000_000);
    for (stamp, t) in joint_stamps.iter().zip(&e0.times_s) {
        assert_eq!(*stamp, 1_000_000_000 + (t * 1e9).round() as u64);
    }
    assert_eq!(
        episode_times[1],
        joint_stamps.last().unwrap() + 1_000_000_000
    );
}

#[test]
fn two_thousand_episodes_stream_one_at_a_time() {
    let tmp = dir();
    let path = tmp.path().join("many.mcap");
    let n = 2000;
    let mut w = DatasetWriter::create(&path, &dataset_meta(), None).unwrap();
    for k in 0..n {
        w.write_episode(&episode(k, 3 + k % 4, k.is_multiple_of(3)))
            .unwrap();
    }
    assert_eq!(w.episode_count(), n);
    w.finish().unwrap();

    let reader = DatasetReader::open(&path).unwrap();
    assert_eq!(reader.episode_count(), n);
    assert_eq!(reader.urdf(), None);
    assert_eq!(reader.meta(), &dataset_meta());
    let mut count = 0;
    for (k, e) in reader.enumerate() {
        let e = e.unwrap();
        if k.is_multiple_of(97) || k == n - 1 {
            assert_same_episode(&episode(k, 3 + k % 4, k.is_multiple_of(3)), &e);
        }
        assert_eq!(e.meta.id, format!("demo-{k}"));
        count += 1;
    }
    assert_eq!(count, n);
}

#[test]
fn an_empty_dataset_round_trips() {
    let tmp = dir();
    let path = tmp.path().join("empty.mcap");
    let dataset = Dataset {
        meta: dataset_meta(),
        urdf: None,
        episodes: vec![],
    };
    write_dataset(&path, &dataset).unwrap();
    assert_eq!(read_dataset(&path).unwrap(), dataset);
}

#[test]
fn base_frame_comes_from_the_urdf_root_or_the_caller() {
    let tmp = dir();
    let path = tmp.path().join("frame.mcap");
    let urdf = r#"<robot name="r"><link name="world_root"/><link name="tip"/>
        <joint name="j" type="revolute"><parent link="world_root"/><child link="tip"/>
        <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>"#;
    let w = DatasetWriter::create(&path, &dataset_meta(), Some(urdf)).unwrap();
    assert_eq!(w.base_frame(), "world_root");
    drop(w);
    let w = DatasetWriter::create(&path, &dataset_meta(), Some("not xml")).unwrap();
    assert_eq!(w.base_frame(), "base_link");
    drop(w);
    let mut w =
        DatasetWriter::create_with_base_frame(&path, &dataset_meta(), None, "torso_lift_link")
            .unwrap();
    w.write_episode(&episode(1, 4, false)).unwrap();
    w.finish().unwrap();
    let bytes = std::fs::read(&path).unwrap();
    for msg in mcap::MessageStream::new(&bytes).unwrap() {
        let msg = msg.unwrap();
        if msg.channel.topic == "/arcade/ee_pose" {
            assert_eq!(
                PoseStamped::decode(&msg.data).unwrap().header.frame_id,
                "torso_lift_link"
            );
        }
    }
}

#[test]
fn files_extended_by_other_tools_still_read() {
    let tmp = dir();
    let path = tmp.path().join("set.mcap");
    let other = tmp.path().join("other.mcap");
    let dataset = sample_dataset(3);
    write_dataset(&path, &dataset).unwrap();
    let extra: Vec<(&str, u64)> = (0..40)
        .map(|i| ("/tf", 900_000_000 + i * 150_000_000))
        .collect();
    rewrite(&path, &other, |m| Some(m.data.to_vec()), &extra);
    let back = read_dataset(&other).unwrap();
    assert_eq!(back.episodes.len(), 3);
    for (a, b) in dataset.episodes.iter().zip(&back.episodes) {
        assert_same_episode(a, b);
    }
    assert_eq!(back.meta, dataset.meta);

    // Without the metadata record, the facts come from the first episode.
    let bare = tmp.path().join("bare.mcap");
    let bytes = std::fs::read(&path).unwrap();
    let mut out = mcap::WriteOptions::new()
        .profile("ros2")
        .create(std::io::BufWriter::new(
            std::fs::File::create(&bare).unwrap(),
        ))
        .unwrap();
    for msg in mcap::MessageStream::new(&bytes).unwrap() {
        out.write(&msg.unwrap()).unwrap();
    }
    out.finish().unwrap();
    drop(out);
    let reader = DatasetReader::open(&bare).unwrap();
    assert_eq!(reader.episode_count(), 3);
    assert_eq!(reader.meta().robot, "fetch");
    assert_eq!(reader.meta().joint_names, dataset.meta.joint_names);
    assert_eq!(reader.collect::<Result<Vec<_>, _>>().unwrap().len(), 3);
}

// ---------------------------------------------------------------- damaged files

#[test]
fn truncated_files_are_errors() {
    let tmp = dir();
    let path = tmp.path().join("set.mcap");
    write_dataset(&path, &sample_dataset(3)).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let len = bytes.len();
    let cut_path = tmp.path().join("cut.mcap");
    let mut cuts = vec![
        0,
        1,
        7,
        8,
        9,
        20,
        100,
        len / 4,
        len / 2,
        len - 30,
        len - 9,
        len - 8,
        len - 1,
    ];
    cuts.extend((0..len).step_by(97));
    for cut in cuts {
        std::fs::write(&cut_path, &bytes[..cut]).unwrap();
        let e = read_err(&cut_path);
        let reason = dataset_error_reason(&e, &cut_path);
        assert!(
            reason.contains("truncated") || reason.contains("not an MCAP file"),
            "cut at {cut}: {reason}"
        );
    }
}

#[test]
fn garbage_and_wrong_magic_are_errors() {
    let tmp = dir();
    let path = tmp.path().join("garbage.mcap");
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let noise: Vec<u8> = (0..5000).map(|_| rng.random()).collect();
    std::fs::write(&path, &noise).unwrap();
    let reason = dataset_error_reason(&read_err(&path), &path);
    assert!(reason.starts_with("not an MCAP file"), "{reason}");

    // MCAP magic at both ends, garbage in between.
    let mut fake = mcap::MAGIC.to_vec();
    fake.extend_from_slice(&noise);
    fake.extend_from_slice(mcap::MAGIC);
    std::fs::write(&path, &fake).unwrap();
    let _ = dataset_error_reason(&read_err(&path), &path);

    std::fs::write(&path, b"").unwrap();
    let _ = dataset_error_reason(&read_err(&path), &path);
    let missing = tmp.path().join("missing.mcap");
    assert!(matches!(
        DatasetReader::open(&missing),
        Err(Error::Io { .. })
    ));
}

#[test]
fn flipped_bytes_never_panic() {
    let tmp = dir();
    let path = tmp.path().join("set.mcap");
    write_dataset(&path, &sample_dataset(2)).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let bad = tmp.path().join("bad.mcap");
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut errors = 0;
    for _ in 0..300 {
        let mut b = bytes.clone();
        for _ in 0..rng.random_range(1..4) {
            let i = rng.random_range(0..b.len());
            b[i] ^= 1 << rng.random_range(0..8);
        }
        std::fs::write(&bad, &b).unwrap();
        let result = DatasetReader::open(&bad).and_then(|r| r.collect::<Result<Vec<_>, _>>());
        if let Err(e) = result {
            assert!(!e.to_string().contains('\n'));
            errors += 1;
        }
    }
    assert!(
        errors > 200,
        "only {errors} of 300 damaged files were rejected"
    );
}

#[test]
fn a_bag_is_not_a_dataset() {
    let tmp = dir();
    let path = tmp.path().join("bag.mcap");
    write_joint_state_bag(&path, &fetch_samples(5, 1), &[]).unwrap();
    let reason = dataset_error_reason(&read_err(&path), &path);
    assert!(reason.contains("not an ARCADE dataset"), "{reason}");
}

#[test]
fn missing_channels_are_errors() {
    let tmp = dir();
    let path = tmp.path().join("set.mcap");
    write_dataset(&path, &sample_dataset(2)).unwrap();
    let edited = tmp.path().join("edited.mcap");
    for topic in [
        "/arcade/ee_pose",
        "/arcade/gripper_closed",
        "/joint_states",
        "/arcade/episode",
    ] {
        rewrite(
            &path,
            &edited,
            |m| (m.channel.topic != topic).then(|| m.data.to_vec()),
            &[],
        );
        let reason = dataset_error_reason(&read_err(&edited), &edited);
        assert!(
            reason.contains(&format!("missing channel {topic}")),
            "{reason}"
        );
    }
}

#[test]
fn wrong_joint_names_and_nan_are_errors() {
    let tmp = dir();
    let path = tmp.path().join("set.mcap");
    write_dataset(&path, &sample_dataset(2)).unwrap();
    let edited = tmp.path().join("edited.mcap");

    // The third /joint_states message of episode 0 with two joints swapped.
    let mut seen = 0;
    rewrite(
        &path,
        &edited,
        |m| {
            if m.channel.topic == "/joint_states" {
                seen += 1;
                if seen == 3 {
                    let mut js = JointState::decode(&m.data).unwrap();
                    js.name.swap(0, 1);
                    return Some(js.encode().unwrap());
                }
            }
            Some(m.data.to_vec())
        },
        &[],
    );
    let reason = dataset_error_reason(&read_err(&edited), &edited);
    assert!(reason.contains("episode 0 ('demo-0')"), "{reason}");
    assert!(
        reason.contains("step 2 has joints [shoulder_lift_joint, shoulder_pan_joint"),
        "{reason}"
    );

    // A NaN joint value in episode 1.
    let mut seen = 0;
    rewrite(
        &path,
        &edited,
        |m| {
            if m.channel.topic == "/joint_states" {
                seen += 1;
                if seen == 9 {
                    let mut js = JointState::decode(&m.data).unwrap();
                    js.position[4] = f64::NAN;
                    return Some(js.encode().unwrap());
                }
            }
            Some(m.data.to_vec())
        },
        &[],
    );
    let reason = dataset_error_reason(&read_err(&edited), &edited);
    assert!(
        reason.contains("episode 1") && reason.contains("forearm_roll_joint"),
        "{reason}"
    );
    assert!(reason.contains("not finite"), "{reason}");

    // A NaN in a pose.
    rewrite(
        &path,
        &edited,
        |m| {
            if m.channel.topic == "/arcade/ee_pose" {
                let mut p = PoseStamped::decode(&m.data).unwrap();
                p.pose.position.y = f64::NAN;
                return Some(p.encode().unwrap());
            }
            Some(m.data.to_vec())
        },
        &[],
    );
    let reason = dataset_error_reason(&read_err(&edited), &edited);
    assert!(reason.contains("pose at step 0 is not finite"), "{reason}");

    // A dropped step.
    let mut seen = 0;
    rewrite(
        &path,
        &edited,
        |m| {
            if m.channel.topic == "/arcade/gripper_closed" {
                seen += 1;
                if seen == 2 {
                    return None;
                }
            }
            Some(m.data.to_vec())
        },
        &[],
    );
    let reason = dataset_error_reason(&read_err(&edited), &edited);
    assert!(
        reason.contains("5 /arcade/gripper_closed messages, expected its length 6"),
        "{reason}"
    );

    // Garbage in one message.
    rewrite(
        &path,
        &edited,
        |m| {
            (m.channel.topic != "/arcade/ee_pose")
                .then(|| m.data.to_vec())
                .or(Some(vec![0, 1, 0, 0, 9]))
        },
        &[],
    );
    let reason = dataset_error_reason(&read_err(&edited), &edited);
    assert!(
        reason.contains("bad /arcade/ee_pose message") && reason.contains("truncated"),
        "{reason}"
    );
}

#[test]
fn the_writer_rejects_bad_episodes_and_stays_usable() {
    let tmp = dir();
    let path = tmp.path().join("set.mcap");
    let mut w = DatasetWriter::create(&path, &dataset_meta(), None).unwrap();
    let mut nan = episode(0, 4, false);
    nan.joints[1][2] = f64::NAN;
    assert!(matches!(
        w.write_episode(&nan),
        Err(Error::InvalidArgument { .. })
    ));
    let mut negative = episode(0, 4, false);
    negative.times_s[0] = -0.5;
    assert!(w.write_episode(&negative).is_err());
    let mut close = episode(0, 4, false);
    close.times_s[2] = close.times_s[1] + 1e-10;
    let e = w.write_episode(&close).unwrap_err();
    assert!(e.to_string().contains("less than 1 ns apart"), "{e}");
    let mut dup = episode(0, 4, true);
    dup.joint_names[0] = "l_gripper_finger_joint".into();
    assert!(w.write_episode(&dup).is_err());
    w.write_episode(&episode(0, 4, false)).unwrap();
    w.finish().unwrap();
    let back = read_dataset(&path).unwrap();
    assert_eq!(back.episodes.len(), 1);
    assert_same_episode(&episode(0, 4, false), &back.episodes[0]);

    let mut meta = dataset_meta();
    meta.beta = Some(f64::NAN);
    assert!(DatasetWriter::create(tmp.path().join("nan.mcap"), &meta, None).is_err());
    assert_eq!(dir_entries(tmp.path()), ["set.mcap"]);
}

// ---------------------------------------------------------------- atomic writes

#[test]
fn a_dropped_writer_leaves_nothing() {
    let tmp = dir();
    let path = tmp.path().join("out.mcap");
    let mut w = DatasetWriter::create(&path, &dataset_meta(), Some(FETCH_URDF)).unwrap();
    w.write_episode(&episode(0, 10, true)).unwrap();
    let entries = dir_entries(tmp.path());
    assert_eq!(entries.len(), 1);
    assert!(entries[0].starts_with(".out.mcap.tmp-"), "{entries:?}");
    assert!(!path.exists());
    drop(w);
    assert!(dir_entries(tmp.path()).is_empty());

    // An older file stays untouched until finish replaces it.
    write_dataset(&path, &sample_dataset(1)).unwrap();
    let before = std::fs::read(&path).unwrap();
    let mut w = DatasetWriter::create(&path, &dataset_meta(), None).unwrap();
    w.write_episode(&episode(5, 7, false)).unwrap();
    drop(w);
    assert_eq!(std::fs::read(&path).unwrap(), before);
    let mut w = DatasetWriter::create(&path, &dataset_meta(), None).unwrap();
    w.write_episode(&episode(5, 7, false)).unwrap();
    w.finish().unwrap();
    assert_eq!(read_dataset(&path).unwrap().episodes.len(), 1);
    assert_eq!(read_dataset(&path).unwrap().episodes[0].meta.id, "demo-5");
    assert_eq!(dir_entries(tmp.path()), ["out.mcap"]);

    // A panic mid-way leaves nothing either.
    let path2 = tmp.path().join("panic.mcap");
    let p2 = path2.clone();
    let result = std::panic::catch_unwind(move || {
        let mut w = DatasetWriter::create(&p2, &dataset_meta(), None).unwrap();
        w.write_episode(&episode(0, 3, false)).unwrap();
        panic!("interrupted");
    });
    assert!(result.is_err());
    assert_eq!(dir_entries(tmp.path()), ["out.mcap"]);
    assert!(!path2.exists());
}

#[test]
fn a_path_without_a_file_name_is_an_error() {
    assert!(DatasetWriter::create("/", &dataset_meta(), None).is_err());
    let tmp = dir();
    let nowhere = tmp.path().join("no/such/dir/out.mcap");
    assert!(matches!(
        DatasetWriter::create(&nowhere, &dataset_meta(), None),
        Err(Error::Io { .. })
    ));
}

// ---------------------------------------------------------------- bags

/// The whole Fetch joint list, as a real robot publishes it.
const FETCH_ALL_JOINTS: [&str; 15] = [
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

/// Samples at 100 Hz from a wall-clock-like start, the joint order shuffled
/// per message.
fn fetch_samples(n: usize, seed: u64) -> Vec<JointStateSample> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|i| {
            let mut names: Vec<String> = FETCH_ALL_JOINTS.iter().map(|s| s.to_string()).collect();
            names.shuffle(&mut rng);
            let position = names.iter().map(|_| rng.random_range(-2.0..2.0)).collect();
            JointStateSample {
                time_ns: 1_700_000_000_123_456_789 + i as u64 * 10_000_000,
                names,
                position,
            }
        })
        .collect()
}

#[test]
fn bag_round_trip_with_shuffled_joint_order() {
    let tmp = dir();
    let path = tmp.path().join("bag.mcap");
    let samples = fetch_samples(250, 5);
    let extra: Vec<StringMessage> = (0..30u64)
        .map(|i| StringMessage {
            topic: if i.is_multiple_of(2) {
                "/rosout_text".into()
            } else {
                "/diagnostics_text".into()
            },
            log_time_ns: 1_700_000_000_000_000_000 + i * 80_000_000,
            data: format!("message {i}"),
        })
        .collect();
    write_joint_state_bag(&path, &samples, &extra).unwrap();
    assert_eq!(read_joint_state_bag(&path).unwrap(), samples);
    assert_eq!(dir_entries(tmp.path()), ["bag.mcap"]);

    let bytes = std::fs::read(&path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    assert_eq!(summary.stats.as_ref().unwrap().message_count, 280);
    // The header says ros2.
    let header = mcap::read::LinearReader::new(&bytes)
        .unwrap()
        .next()
        .unwrap()
        .unwrap();
    assert!(matches!(header, mcap::records::Record::Header(h) if h.profile == "ros2"));
}

#[test]
fn bag_stamps_fall_back_to_log_time() {
    let tmp = dir();
    let src = tmp.path().join("bag.mcap");
    let zeroed = tmp.path().join("zeroed.mcap");
    let samples = fetch_samples(10, 2);
    write_joint_state_bag(&src, &samples, &[]).unwrap();
    rewrite(
        &src,
        &zeroed,
        |m| {
            let mut js = JointState::decode(&m.data).unwrap();
            js.header.stamp = Time::default();
            Some(js.encode().unwrap())
        },
        &[],
    );
    let back = read_joint_state_bag(&zeroed).unwrap();
    assert_eq!(back, samples);
}

#[test]
fn a_bag_without_joint_states_is_an_error() {
    let tmp = dir();
    let path = tmp.path().join("bag.mcap");
    let extra = [StringMessage {
        topic: "/odom_text".into(),
        log_time_ns: 5,
        data: "x".into(),
    }];
    write_joint_state_bag(&path, &[], &extra).unwrap();
    let e = read_joint_state_bag(&path).unwrap_err();
    let reason = dataset_error_reason(&e, &path);
    assert_eq!(reason, "no /joint_states channel (topics: /odom_text)");

    // A /joint_states channel of another type.
    let wrong = tmp.path().join("wrong.mcap");
    let mut out = mcap::WriteOptions::new()
        .profile("ros2")
        .create(std::io::BufWriter::new(
            std::fs::File::create(&wrong).unwrap(),
        ))
        .unwrap();
    let schema = out
        .add_schema("std_msgs/msg/String", "ros2msg", b"string data\n")
        .unwrap();
    let ch = out
        .add_channel(schema, "/joint_states", "cdr", &BTreeMap::new())
        .unwrap();
    let data = StringMsg { data: "hi".into() }.encode().unwrap();
    out.write_to_known_channel(
        &mcap::records::MessageHeader {
            channel_id: ch,
            sequence: 0,
            log_time: 1,
            publish_time: 1,
        },
        &data,
    )
    .unwrap();
    out.finish().unwrap();
    drop(out);
    let reason = dataset_error_reason(&read_joint_state_bag(&wrong).unwrap_err(), &wrong);
    assert!(
        reason.contains("has type 'std_msgs/msg/String', expected sensor_msgs/msg/JointState"),
        "{reason}"
    );

    // Damaged bags.
    let bytes = std::fs::read(&path).unwrap();
    std::fs::write(&wrong, &bytes[..bytes.len() / 2]).unwrap();
    let reason = dataset_error_reason(&read_joint_state_bag(&wrong).unwrap_err(), &wrong);
    assert!(reason.contains("truncated"), "{reason}");
}

#[test]
fn a_dataset_reads_as_a_joint_state_bag() {
    let tmp = dir();
    let path = tmp.path().join("set.mcap");
    let dataset = sample_dataset(2);
    write_dataset(&path, &dataset).unwrap();
    let samples = read_joint_state_bag(&path).unwrap();
    assert_eq!(
        samples.len(),
        dataset
            .episodes
            .iter()
            .map(Demonstration::len)
            .sum::<usize>()
    );
    assert_eq!(samples[0].time_ns, 1_000_000_000);
    assert_eq!(samples[0].names.len(), 9);
    assert_eq!(samples[0].position[..7], dataset.episodes[0].joints[0][..]);
}

#[test]
fn the_bag_writer_rejects_bad_samples() {
    let tmp = dir();
    let path = tmp.path().join("bag.mcap");
    let mut samples = fetch_samples(3, 1);
    samples[1].position.pop();
    assert!(matches!(
        write_joint_state_bag(&path, &samples, &[]),
        Err(Error::InvalidArgument { .. })
    ));
    let mut samples = fetch_samples(3, 1);
    samples[2].time_ns = u64::MAX;
    assert!(write_joint_state_bag(&path, &samples, &[]).is_err());
    assert!(dir_entries(tmp.path()).is_empty());
}

#[test]
fn episode_json_from_other_writers_may_omit_optional_fields() {
    let tmp = dir();
    let path = tmp.path().join("set.mcap");
    let edited = tmp.path().join("edited.mcap");
    // Episodes without the finger opening, so has_finger_opening may go too.
    let dataset = Dataset {
        meta: dataset_meta(),
        urdf: None,
        episodes: (0..3).map(|k| episode(k, 5, false)).collect(),
    };
    write_dataset(&path, &dataset).unwrap();
    rewrite(
        &path,
        &edited,
        |m| {
            if m.channel.topic == "/arcade/episode" {
                let text = StringMsg::decode(&m.data).unwrap().data;
                let mut json: serde_json::Value = serde_json::from_str(&text).unwrap();
                let obj = json.as_object_mut().unwrap();
                for key in [
                    "start_time_ns",
                    "base_frame",
                    "has_finger_opening",
                    "role",
                    "parent",
                ] {
                    obj.remove(key);
                }
                return Some(
                    StringMsg {
                        data: json.to_string(),
                    }
                    .encode()
                    .unwrap(),
                );
            }
            Some(m.data.to_vec())
        },
        &[],
    );
    let back = read_dataset(&edited).unwrap();
    for (a, b) in dataset.episodes.iter().zip(&back.episodes) {
        assert_eq!(b.meta.role, EpisodeRole::Demo);
        assert_eq!(b.meta.parent, None);
        let mut b = b.clone();
        b.meta.role = a.meta.role;
        b.meta.parent = a.meta.parent.clone();
        assert_same_episode(a, &b);
    }
}

#[test]
fn readers_and_writers_can_move_between_threads() {
    fn assert_send<T: Send>() {}
    assert_send::<DatasetReader>();
    assert_send::<DatasetWriter>();
}
