//! Hand-tracking retargeting: a recording made from a known arm motion comes back as that motion.
#![allow(missing_docs, clippy::unwrap_used)]

use std::collections::HashMap;
use std::path::Path;

use arcade_core::fetch::fetch;
use arcade_core::group::load_group;
use arcade_core::retarget::{
    Calibration, HandFrame, RetargetOptions, ar_meta, hand_recording_csv, parse_hand_recording,
    retarget,
};

fn recording(n: usize) -> (Vec<HandFrame>, Vec<Vec<f64>>) {
    let robot = fetch().unwrap();
    let arm = load_group(&robot, "arm", None, &HashMap::new()).unwrap();
    let mut frames = Vec::new();
    let mut qs = Vec::new();
    for i in 0..n {
        let s = i as f64 / (n - 1) as f64;
        let q = vec![
            0.2 + 0.6 * s,
            -0.3 + 0.4 * s,
            0.1,
            1.0 - 0.5 * s,
            0.0,
            0.8,
            0.2 * s,
        ];
        let tip = arm.fk(&q).unwrap().to_isometry();
        // Pinch closes between 40% and 70% of the motion, with chatter near the thresholds.
        let pinch = if (0.4..0.7).contains(&s) {
            0.02 + 0.015 * ((i % 2) as f64)
        } else {
            0.08
        };
        frames.push(HandFrame {
            t: i as f64 / 30.0,
            palm: tip,
            pinch_m: pinch,
            confidence: 1.0,
        });
        qs.push(q);
    }
    (frames, qs)
}

#[test]
fn retargeting_follows_the_hand_and_drives_the_gripper_with_hysteresis() {
    let robot = fetch().unwrap();
    let arm = load_group(&robot, "arm", None, &HashMap::new()).unwrap();
    let (frames, qs) = recording(90);
    let options = RetargetOptions {
        initial_q: Some(qs[0].clone()),
        ..RetargetOptions::default()
    };
    let (demo, report) = retarget(
        &frames,
        &arm,
        &options,
        ar_meta("d", "fetch", "arm", None),
        "test",
    )
    .unwrap();
    assert_eq!(demo.len(), 90);
    for (p, f) in demo.ee_poses.iter().zip(&frames) {
        assert!((p.trans - f.palm.translation.vector).norm() < 1e-3);
    }
    assert!(report.max_joint_step < 0.05, "{report:?}");
    // Closed from the first pinch below 3 cm until it rises above 5 cm; the
    // 2.0 / 3.5 cm chatter does not reopen it.
    let closed: Vec<usize> = (0..90).filter(|&i| demo.gripper_closed[i]).collect();
    let first = (0..90).find(|&i| frames[i].pinch_m < 0.03).unwrap();
    let last = (0..90).rev().find(|&i| frames[i].pinch_m < 0.05).unwrap();
    assert_eq!(closed, (first..=last).collect::<Vec<_>>());
    assert_eq!(demo.grasp_indices(), vec![first]);
}

#[test]
fn lost_frames_are_bridged_and_long_gaps_rejected() {
    let robot = fetch().unwrap();
    let arm = load_group(&robot, "arm", None, &HashMap::new()).unwrap();
    let (mut frames, qs) = recording(90);
    for f in &mut frames[40..45] {
        f.confidence = 0.1;
    }
    let options = RetargetOptions {
        initial_q: Some(qs[0].clone()),
        ..RetargetOptions::default()
    };
    let (demo, report) = retarget(
        &frames,
        &arm,
        &options,
        ar_meta("d", "fetch", "arm", None),
        "test",
    )
    .unwrap();
    assert_eq!(report.bridged_frames, 5);
    assert!((report.longest_gap_s - 6.0 / 30.0).abs() < 1e-9);
    assert!(report.max_joint_step < 0.05);
    assert_eq!(demo.len(), 90);
    for f in &mut frames[20..60] {
        f.confidence = 0.0;
    }
    let e = retarget(
        &frames,
        &arm,
        &options,
        ar_meta("d", "fetch", "arm", None),
        "rec.csv",
    )
    .unwrap_err();
    assert!(
        e.to_string().contains("tracking was lost") && e.to_string().ends_with("rec.csv"),
        "{e}"
    );
}

#[test]
fn calibration_moves_the_headset_frame_into_the_base_frame() {
    let robot = fetch().unwrap();
    let arm = load_group(&robot, "arm", None, &HashMap::new()).unwrap();
    let (mut frames, qs) = recording(30);
    // Express the palm in a headset frame 1 m behind the robot and turned 90 degrees about z.
    let rot = nalgebra::UnitQuaternion::from_axis_angle(
        &nalgebra::Vector3::z_axis(),
        std::f64::consts::FRAC_PI_2,
    );
    let base_from_headset =
        nalgebra::Isometry3::from_parts(nalgebra::Translation3::new(-1.0, 0.0, 0.0), rot);
    for f in &mut frames {
        f.palm = base_from_headset.inverse() * f.palm;
    }
    let calibration = Calibration {
        base_from_headset_xyz: [-1.0, 0.0, 0.0],
        base_from_headset_wxyz: [rot.w, rot.i, rot.j, rot.k],
        ..Calibration::default()
    };
    let options = RetargetOptions {
        calibration,
        initial_q: Some(qs[0].clone()),
        ..RetargetOptions::default()
    };
    let (demo, _) = retarget(
        &frames,
        &arm,
        &options,
        ar_meta("d", "fetch", "arm", None),
        "test",
    )
    .unwrap();
    let expected = arm.fk(&qs[29]).unwrap();
    assert!((demo.ee_poses[29].trans - expected.trans).norm() < 1e-3);
}

#[test]
fn recordings_parse_from_csv_and_json_lines_and_bad_ones_are_errors() {
    let (frames, _) = recording(10);
    let csv = hand_recording_csv(&frames);
    let back = parse_hand_recording(&csv, Path::new("r.csv")).unwrap();
    assert_eq!(back.len(), 10);
    assert!((back[3].palm.translation.vector - frames[3].palm.translation.vector).norm() < 1e-12);
    let jsonl = "{\"t\":0,\"palm_x\":0.5,\"palm_y\":0,\"palm_z\":0.9,\"palm_qw\":1,\"palm_qx\":0,\"palm_qy\":0,\"palm_qz\":0,\
        \"thumb_x\":0,\"thumb_y\":0,\"thumb_z\":0,\"index_x\":0.03,\"index_y\":0.04,\"index_z\":0}\n";
    let j = parse_hand_recording(jsonl, Path::new("r.jsonl")).unwrap();
    assert!((j[0].pinch_m - 0.05).abs() < 1e-12);
    let header = "t,palm_x,palm_y,palm_z,palm_qw,palm_qx,palm_qy,palm_qz,pinch_m\n";
    let backwards = format!("{header}0.1,0.5,0,0.9,1,0,0,0,0.08\n0.05,0.5,0,0.9,1,0,0,0,0.08\n");
    let e = parse_hand_recording(&backwards, Path::new("r.csv")).unwrap_err();
    assert!(
        e.to_string().contains("not increasing") && e.to_string().contains("line 3"),
        "{e}"
    );
    let e = parse_hand_recording("t,palm_x\n0,abc\n", Path::new("r.csv")).unwrap_err();
    assert!(
        e.to_string().contains("is not a number") && e.to_string().ends_with("r.csv"),
        "{e}"
    );
    let e = parse_hand_recording("", Path::new("empty.csv")).unwrap_err();
    assert!(e.to_string().contains("empty"), "{e}");
    let e = parse_hand_recording("t,palm_x\n0,1\n", Path::new("r.csv")).unwrap_err();
    assert!(e.to_string().contains("missing field 'palm_y'"), "{e}");
    let short = format!("{header}0.1,0.5,0,0.9\n");
    let e = parse_hand_recording(&short, Path::new("r.csv")).unwrap_err();
    assert!(e.to_string().contains("4 fields, the header has 9"), "{e}");
}
