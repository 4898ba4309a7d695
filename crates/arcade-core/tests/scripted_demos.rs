//! The built-in scripted demonstrations: simulated hand recordings retargeted like real ones.
#![allow(missing_docs, clippy::unwrap_used)]

use std::collections::HashMap;

use arcade_core::fetch::fetch;
use arcade_core::group::load_group;
use arcade_core::key_poses::{KeyPoseParams, KeyPoseReason, detect_key_poses};
use arcade_core::retarget::{RetargetOptions, ar_meta, retarget};
use arcade_core::task::{Task, TaskKind};

#[test]
fn every_task_retargets_smoothly_with_the_expected_key_poses() {
    let robot = fetch().unwrap();
    for kind in TaskKind::ALL {
        let task = Task::new(kind);
        let held = HashMap::from([("torso_lift_joint".to_owned(), task.torso_height_m)]);
        let arm = load_group(&robot, "arm", None, &held).unwrap();
        let frames = task.scripted_hand_recording(30.0, 0.002, 7).unwrap();
        let options = RetargetOptions {
            initial_q: Some(task.start_q.clone()),
            ..RetargetOptions::default()
        };
        let (demo, report) = retarget(
            &frames,
            &arm,
            &options,
            ar_meta("d", "fetch", "arm", Some(kind.name())),
            kind.name(),
        )
        .unwrap();
        assert_eq!(demo.len(), frames.len());
        assert!(report.max_joint_step < 0.15, "{kind:?}: {report:?}");
        assert!(report.max_position_error_m <= 1e-3, "{kind:?}: {report:?}");
        for (p, f) in demo.ee_poses.iter().zip(&frames) {
            assert!(
                (p.trans - f.palm.translation.vector).norm() <= 1e-3 + 1e-9,
                "{kind:?}"
            );
        }
        let keys = detect_key_poses(&demo, &KeyPoseParams::default()).unwrap();
        let grasps = keys
            .iter()
            .filter(|k| k.reason == KeyPoseReason::Grasp)
            .count();
        let releases = keys
            .iter()
            .filter(|k| k.reason == KeyPoseReason::Release)
            .count();
        let corners: Vec<usize> = keys
            .iter()
            .filter(|k| matches!(k.reason, KeyPoseReason::Corner { .. }))
            .map(|k| k.index)
            .collect();
        match kind {
            TaskKind::PickAndPlace | TaskKind::Pouring => {
                assert_eq!((grasps, releases), (1, 1), "{kind:?} {keys:?}")
            }
            TaskKind::Push | TaskKind::Reach => {
                assert_eq!((grasps, releases), (0, 0), "{kind:?} {keys:?}")
            }
        }
        if kind == TaskKind::Reach {
            // Each of the three waypoints is a paused corner: one key pose near each.
            for g in &task.goals {
                let near = corners.iter().any(|&i| {
                    let p = demo.ee_poses[i].trans;
                    ((p.x - g[0]).powi(2) + (p.y - g[1]).powi(2) + (p.z - g[2]).powi(2)).sqrt()
                        < 0.03
                });
                assert!(near, "no key pose near waypoint {g:?}: {corners:?}");
            }
        }
    }
}

#[test]
fn scripted_recordings_are_deterministic_per_seed() {
    let task = Task::new(TaskKind::Push);
    let a = task.scripted_hand_recording(30.0, 0.003, 1).unwrap();
    let b = task.scripted_hand_recording(30.0, 0.003, 1).unwrap();
    let c = task.scripted_hand_recording(30.0, 0.003, 2).unwrap();
    assert_eq!(a, b);
    assert_ne!(a, c);
    assert!(task.scripted_hand_recording(0.0, 0.003, 1).is_err());
    assert!(TaskKind::parse("pick-and-place").is_ok());
    assert!(TaskKind::parse("juggle").is_err());
}
