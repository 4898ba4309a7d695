//! Kinesthetic import: simulated bags of the whole Fetch joint list, split
//! messages, trimming, resampling, gripper hysteresis, bad input.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use std::collections::HashMap;

use arcade_core::builtin::{DemoKind, builtin_demo, task_chain};
use arcade_core::fetch::{FETCH_ARM_JOINTS, FETCH_FINGER_JOINTS, fetch};
use arcade_core::group::load_group;
use arcade_core::kinesthetic::{
    BagImportOptions, import_bag, import_joint_states, kinesthetic_meta,
    simulated_kinesthetic_recording,
};
use arcade_core::mcap_io::{JointStateSample, write_joint_state_bag};
use arcade_core::task::{Task, TaskKind};

fn meta() -> arcade_core::demo::DemoMeta {
    kinesthetic_meta("k", "fetch", "arm", None)
}

fn arm() -> arcade_core::KinematicChain {
    let robot = fetch().unwrap();
    let held = HashMap::from([("torso_lift_joint".to_owned(), 0.15)]);
    load_group(&robot, "arm", None, &held).unwrap()
}

/// A 100 Hz recording where every arm joint j follows `f(j, t)` and the
/// fingers `finger(t)` (each), with the whole joint list per message.
fn synthetic(
    seconds: f64,
    f: impl Fn(usize, f64) -> f64,
    finger: impl Fn(f64) -> f64,
) -> Vec<JointStateSample> {
    let n = (seconds * 100.0) as usize + 1;
    (0..n)
        .map(|k| {
            let t = k as f64 / 100.0;
            let mut names: Vec<String> = vec!["l_wheel_joint".into(), "head_pan_joint".into()];
            let mut position = vec![0.3 * t, 0.0];
            for (j, name) in FETCH_ARM_JOINTS.iter().enumerate().rev() {
                names.push((*name).into());
                position.push(f(j, t));
            }
            for name in FETCH_FINGER_JOINTS {
                names.push(name.into());
                position.push(finger(t));
            }
            JointStateSample {
                time_ns: 5_000_000_000 + k as u64 * 10_000_000,
                names,
                position,
            }
        })
        .collect()
}

#[test]
fn resampling_a_linear_motion_gives_the_line_at_the_new_times() {
    let samples = synthetic(2.0, |j, t| 0.1 * j as f64 + 0.25 * t, |_| 0.05);
    let options = BagImportOptions {
        trim_still: false,
        resample_hz: Some(30.0),
        ..BagImportOptions::default()
    };
    let (demo, report) = import_joint_states(&samples, &arm(), &options, meta(), "test").unwrap();
    assert_eq!(report.steps_in, 201);
    assert_eq!(demo.len(), 61); // 0, 1/30, ..., 2.0
    for (i, (t, q)) in demo.times_s.iter().zip(&demo.joints).enumerate() {
        assert!((t - i as f64 / 30.0).abs() < 1e-12);
        for (j, v) in q.iter().enumerate() {
            assert!((v - (0.1 * j as f64 + 0.25 * t)).abs() < 1e-9, "{i} {j}");
        }
    }
    // Joints are picked by name: the group's order, not the message's (reversed) order.
    assert_eq!(demo.joint_names, FETCH_ARM_JOINTS);
    assert!(report.fingers_found);
    assert!(demo.gripper_closed.iter().all(|&c| !c));
    // The wheel is outside the group and moved: reported.
    let wheel = report
        .held_joint_ranges
        .iter()
        .find(|(n, _)| n == "l_wheel_joint")
        .unwrap();
    assert!((wheel.1 - 0.6).abs() < 1e-9);
}

#[test]
fn still_periods_are_trimmed_to_one_step_of_rest() {
    // Still for 1 s, moving for 1 s, still for 0.5 s.
    let f = |_: usize, t: f64| 0.4 * (t - 1.0).clamp(0.0, 1.0);
    let samples = synthetic(2.5, f, |_| 0.05);
    let options = BagImportOptions {
        resample_hz: None,
        ..BagImportOptions::default()
    };
    let (demo, report) = import_joint_states(&samples, &arm(), &options, meta(), "t").unwrap();
    // Motion exceeds 2 mrad from rest after 5 ms of motion (0.4 rad/s): at 1.01 s;
    // one still step kept on either side.
    assert!((report.trimmed_start_s - 1.0).abs() < 0.015, "{report:?}");
    assert!((report.trimmed_end_s - 0.5).abs() < 0.015, "{report:?}");
    assert!((demo.times_s.last().unwrap() - 1.0).abs() < 0.03);
    assert_eq!(demo.times_s[0], 0.0);
}

#[test]
fn the_gripper_state_has_hysteresis_and_the_opening_is_the_finger_sum() {
    // Opening (2x finger): 0.10 -> 0.05 (closes), then wobbles 0.072..0.078
    // (between the thresholds: stays closed), then 0.10 (opens).
    let finger = |t: f64| {
        let w = if t < 0.5 {
            0.10
        } else if t < 1.0 {
            0.05
        } else if t < 1.5 {
            0.075 + 0.003 * (t * 40.0).sin()
        } else {
            0.10
        };
        w / 2.0
    };
    let samples = synthetic(2.0, |j, t| 0.01 * j as f64 * t, finger);
    let options = BagImportOptions {
        trim_still: false,
        resample_hz: None,
        ..BagImportOptions::default()
    };
    let (demo, _) = import_joint_states(&samples, &arm(), &options, meta(), "t").unwrap();
    assert_eq!(demo.grasp_indices(), vec![50]);
    assert_eq!(demo.release_indices(), vec![150]);
    let o = demo.finger_opening_m.as_ref().unwrap();
    assert!((o[10] - 0.10).abs() < 1e-12 && (o[60] - 0.05).abs() < 1e-12);
}

#[test]
fn split_messages_give_the_same_demo_as_whole_ones() {
    let whole = synthetic(1.5, |j, t| (t * (j + 1) as f64).sin(), |t| 0.05 - 0.02 * t);
    // The same data as an arm message and a gripper message 1 ms later.
    let mut split = Vec::new();
    for s in &whole {
        let (mut a, mut g) = (s.clone(), s.clone());
        a.names.truncate(9);
        a.position.truncate(9);
        g.names.drain(..9);
        g.position.drain(..9);
        g.time_ns += 1_000_000;
        split.push(a);
        split.push(g);
    }
    let options = BagImportOptions {
        trim_still: false,
        ..BagImportOptions::default()
    };
    let chain = arm();
    let (a, _) = import_joint_states(&whole, &chain, &options, meta(), "t").unwrap();
    let (b, rb) = import_joint_states(&split, &chain, &options, meta(), "t").unwrap();
    assert_eq!(rb.messages, 2 * whole.len());
    assert_eq!(a.len(), b.len());
    for (qa, qb) in a.joints.iter().zip(&b.joints) {
        for (x, y) in qa.iter().zip(qb) {
            assert!((x - y).abs() < 0.02, "{x} {y}");
        }
    }
}

#[test]
fn bad_recordings_are_clear_errors() {
    let chain = arm();
    let o = BagImportOptions::default();
    let good = synthetic(1.0, |j, t| 0.1 * j as f64 * t, |_| 0.05);
    let err = |samples: &[JointStateSample]| {
        import_joint_states(samples, &chain, &o, meta(), "bag.mcap")
            .unwrap_err()
            .to_string()
    };
    let e = err(&[]);
    assert!(
        e.contains("no /joint_states messages") && e.contains("bag.mcap"),
        "{e}"
    );
    let mut missing = good.clone();
    for s in &mut missing {
        let k = s
            .names
            .iter()
            .position(|n| n == "elbow_flex_joint")
            .unwrap();
        s.names.remove(k);
        s.position.remove(k);
    }
    let e = err(&missing);
    assert!(
        e.contains("lack the group's joints elbow_flex_joint"),
        "{e}"
    );
    let mut nan = good.clone();
    nan[7].position[4] = f64::NAN;
    let e = err(&nan);
    assert!(e.contains("is NaN in message 7"), "{e}");
    let mut back = good.clone();
    back[20].time_ns = back[19].time_ns - 1;
    let e = err(&back);
    assert!(e.contains("timestamps do not increase: message 20"), "{e}");
    let mut same = good.clone();
    same[3].time_ns = same[2].time_ns;
    assert!(err(&same).contains("message 3"));
}

#[test]
fn the_simulated_bag_of_every_task_imports_to_its_teacher_motion() {
    let robot = fetch().unwrap();
    let dir = tempfile::tempdir().unwrap();
    for kind in TaskKind::ALL {
        let task = Task::new(kind);
        let chain = task_chain(&robot, &task).unwrap();
        let samples = simulated_kinesthetic_recording(&task, &robot, &chain, 3).unwrap();
        // The whole movable joint list, in varying order.
        let movable = robot.joints.iter().filter(|j| j.kind.is_movable()).count();
        assert!(samples.iter().all(|s| s.names.len() == movable));
        assert_ne!(samples[0].names, samples[1].names);
        let path = dir.path().join(format!("{}.mcap", kind.name()));
        write_joint_state_bag(&path, &samples, &[]).unwrap();
        let (demo, report) =
            import_bag(&path, &chain, &BagImportOptions::default(), meta()).unwrap();
        // One second of rest was recorded at either end; the minimum-jerk start
        // and stop add up to ~0.2 s in which the arm moves less than 2 mrad.
        for trimmed in [report.trimmed_start_s, report.trimmed_end_s] {
            assert!((0.99..1.25).contains(&trimmed), "{kind:?} {report:?}");
        }
        // The imported end-effector path is the teacher's hand path (FK of the
        // imported joints against the noise-free scripted hand): every step lies
        // on it, and the demo covers all of it.
        let hand: Vec<[f64; 3]> = task
            .scripted_hand_recording(100.0, 0.0, 3)
            .unwrap()
            .iter()
            .map(|f| f.palm.translation.vector.into())
            .collect();
        let ee = demo.ee_positions();
        let dist = |a: [f64; 3], b: [f64; 3]| {
            ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
        };
        let far = |from: &[[f64; 3]], to: &[[f64; 3]]| {
            from.iter()
                .map(|&p| to.iter().map(|&q| dist(p, q)).fold(f64::INFINITY, f64::min))
                .fold(0.0, f64::max)
        };
        assert!(far(&ee, &hand) < 3e-3, "{kind:?}: {}", far(&ee, &hand));
        assert!(far(&hand, &ee) < 1e-2, "{kind:?}: {}", far(&hand, &ee));
        let expected = match kind {
            TaskKind::PickAndPlace | TaskKind::Pouring => (1, 1),
            TaskKind::Push | TaskKind::Reach => (0, 0),
        };
        assert_eq!(
            (demo.grasp_indices().len(), demo.release_indices().len()),
            expected,
            "{kind:?}"
        );
        if kind == TaskKind::Push {
            assert!(
                demo.gripper_closed.iter().all(|&c| c),
                "push keeps the gripper closed"
            );
        }
    }
}

#[test]
fn builtin_demos_of_both_sources_exist_for_every_task() {
    let robot = fetch().unwrap();
    for kind in TaskKind::ALL {
        for source in [DemoKind::Ar, DemoKind::Kinesthetic] {
            let d = builtin_demo(&robot, kind, source, 0, None).unwrap();
            d.validate().unwrap();
            assert!(d.len() > 150, "{kind:?} {source:?}: {}", d.len());
            let dt = d.times_s[1] - d.times_s[0];
            assert!((dt - 1.0 / 30.0).abs() < 1e-9);
            assert_eq!(d.meta.source.as_str(), source.as_str());
        }
    }
}
