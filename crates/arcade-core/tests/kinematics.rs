#![allow(missing_docs, clippy::unwrap_used, clippy::expect_used)]
//! Kinematics against independent expectations: reference poses, finite
//! differences, round trips through IK.

#[path = "data/fk_reference.rs"]
mod fk_reference_data;

use std::collections::HashMap;

use arcade_core::chain::GroupSpec;
use arcade_core::fetch::fetch;
use arcade_core::group::load_group;
use arcade_core::ik::{IkOptions, IkSolver, IkTarget};
use arcade_core::{Error, KinematicChain, LoadOptions, Robot, Transform};
use fk_reference_data::CASES;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn chain_to(robot: &Robot, tip: &str, joints: Option<Vec<String>>) -> KinematicChain {
    let spec = GroupSpec {
        name: format!("to_{tip}"),
        base_link: "base_link".into(),
        tip_link: tip.into(),
        joints,
    };
    KinematicChain::new(robot, &spec, &HashMap::new()).unwrap()
}

fn assert_pose(t: &Transform, xyz: &[f64; 3], r: &[f64; 9], what: &str) {
    for k in 0..3 {
        assert!(
            (t.trans[k] - xyz[k]).abs() < 1e-9,
            "{what}: xyz[{k}] {} vs {}",
            t.trans[k],
            xyz[k]
        );
        for c in 0..3 {
            let e = r[3 * k + c];
            assert!(
                (t.rot[(k, c)] - e).abs() < 1e-9,
                "{what}: R[{k}][{c}] {} vs {e}",
                t.rot[(k, c)]
            );
        }
    }
}

fn check_reference(robot: &Robot) {
    let torso_arm = load_group(robot, "arm_with_torso", None, &HashMap::new()).unwrap();
    let torso_arm_wrist = load_group(
        robot,
        "arm_with_torso",
        Some("wrist_roll_link"),
        &HashMap::new(),
    )
    .unwrap();
    let pan = chain_to(robot, "shoulder_pan_link", None);
    let mut full = vec![0.0; robot.joints.len()];
    let mut poses = vec![Transform::IDENTITY; robot.links.len()];
    for case in CASES {
        for (link, xyz, r) in case.links {
            let t = match *link {
                "gripper_link" => torso_arm.fk(&case.q).unwrap(),
                "wrist_roll_link" => torso_arm_wrist.fk(&case.q).unwrap(),
                _ => pan.fk(&case.q[..2]).unwrap(),
            };
            assert_pose(
                &t,
                xyz,
                r,
                &format!("{} {link} ({})", case.name, robot.origin),
            );
            // The same link through the all-links FK.
            torso_arm
                .link_poses(robot, &case.q, &mut full, &mut poses)
                .unwrap();
            let li = robot.link_index(link).unwrap();
            assert_pose(
                &poses[li],
                xyz,
                r,
                &format!("{} {link} via link_poses", case.name),
            );
        }
        // The arm group with the torso held at the case's height.
        let held = HashMap::from([("torso_lift_joint".to_owned(), case.q[0])]);
        let arm = load_group(robot, "arm", None, &held).unwrap();
        let (xyz, r) = (case.links[2].1, case.links[2].2);
        assert_pose(
            &arm.fk(&case.q[1..]).unwrap(),
            &xyz,
            &r,
            &format!("{} arm group", case.name),
        );
    }
}

#[test]
fn embedded_fetch_matches_reference_poses() {
    check_reference(&fetch().unwrap());
}

/// The same reference poses through the official Fetch URDF. The file is not part
/// of this repository (its licence forbids copying), so the test is opt-in:
/// `ARCADE_OFFICIAL_FETCH_URDF=/path/to/fetch.urdf cargo test -p arcade-core --test kinematics -- --ignored`
#[test]
#[ignore = "needs ARCADE_OFFICIAL_FETCH_URDF: the official Fetch URDF is not shipped"]
fn official_fetch_urdf_matches_reference_poses() {
    let path = std::env::var_os("ARCADE_OFFICIAL_FETCH_URDF")
        .expect("set ARCADE_OFFICIAL_FETCH_URDF to the official fetch.urdf");
    let robot = Robot::from_urdf_file(path, &LoadOptions::default()).unwrap();
    check_reference(&robot);
}

#[test]
fn fetch_groups_have_the_right_joints() {
    let robot = fetch().unwrap();
    let arm = load_group(&robot, "arm", None, &HashMap::new()).unwrap();
    assert_eq!(arm.dof(), 7);
    assert_eq!(arm.joints()[0].name, "shoulder_pan_joint");
    assert_eq!(arm.joints()[6].name, "wrist_roll_joint");
    let with_torso = load_group(&robot, "arm_with_torso", None, &HashMap::new()).unwrap();
    assert_eq!(with_torso.dof(), 8);
    assert_eq!(with_torso.joints()[0].name, "torso_lift_joint");
    // Continuous joints are unbounded; revolute ones keep the published limits.
    let roll = &arm.joints()[2];
    assert_eq!(roll.name, "upperarm_roll_joint");
    assert!(roll.limits.lower.is_infinite() && roll.limits.upper.is_infinite());
    let pan = &arm.joints()[0];
    assert_eq!((pan.limits.lower, pan.limits.upper), (-1.6056, 1.6056));
    assert_eq!(pan.limits.velocity, 1.256);
    assert_eq!(pan.limits.acceleration, Some(1.5));
    assert_eq!(with_torso.joints()[0].limits.upper, 0.38615);
}

fn random_q(chain: &KinematicChain, rng: &mut ChaCha8Rng) -> Vec<f64> {
    chain
        .joints()
        .iter()
        .map(|j| {
            if j.limits.is_bounded() {
                rng.random_range(j.limits.lower..=j.limits.upper)
            } else {
                rng.random_range(-std::f64::consts::PI..std::f64::consts::PI)
            }
        })
        .collect()
}

#[test]
fn jacobian_matches_finite_differences() {
    let robot = fetch().unwrap();
    let chain = load_group(&robot, "arm_with_torso", None, &HashMap::new()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for _ in 0..20 {
        let q = random_q(&chain, &mut rng);
        let jac = chain.jacobian(&q).unwrap();
        let t0 = chain.fk(&q).unwrap();
        let h = 1e-6;
        for k in 0..chain.dof() {
            let mut qp = q.clone();
            qp[k] += h;
            let mut qm = q.clone();
            qm[k] -= h;
            let (tp, tm) = (chain.fk(&qp).unwrap(), chain.fk(&qm).unwrap());
            let v = (tp.trans - tm.trans) / (2.0 * h);
            // Angular velocity from (R+ - R-) R0^T / 2h, a skew matrix.
            let w = (tp.rot - tm.rot) / (2.0 * h) * t0.rot.transpose();
            let wv = [w[(2, 1)], w[(0, 2)], w[(1, 0)]];
            for a in 0..3 {
                assert!((jac[k][a] - v[a]).abs() < 1e-6, "linear {k},{a}");
                assert!((jac[k][3 + a] - wv[a]).abs() < 1e-6, "angular {k},{a}");
            }
        }
    }
}

#[test]
fn batch_fk_equals_single_fk() {
    let robot = fetch().unwrap();
    let chain = load_group(&robot, "arm", None, &HashMap::new()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let qs: Vec<f64> = (0..50).flat_map(|_| random_q(&chain, &mut rng)).collect();
    let mut out = vec![Transform::IDENTITY; 50];
    chain.fk_batch(&qs, &mut out).unwrap();
    for (q, t) in qs.chunks(7).zip(&out) {
        assert_eq!(*t, chain.fk(q).unwrap());
    }
    assert!(matches!(
        chain.fk_batch(&qs[..13], &mut out),
        Err(Error::DimensionMismatch { .. })
    ));
}

fn ik_round_trips(group: &str, position_only: bool, n: usize) -> f64 {
    let robot = fetch().unwrap();
    let chain = load_group(&robot, group, None, &HashMap::new()).unwrap();
    let mut solver = IkSolver::new(&chain);
    let mut rng = ChaCha8Rng::seed_from_u64(42);
    let options = IkOptions::default();
    let mut ok = 0;
    for _ in 0..n {
        let q = random_q(&chain, &mut rng);
        let goal = chain.fk(&q).unwrap();
        let target = if position_only {
            IkTarget::Position(goal.trans)
        } else {
            IkTarget::Pose(goal)
        };
        if let Ok(sol) = solver.solve(&target, None, &options, &mut rng) {
            // Independent check of the claim: FK of the answer, limits.
            let t = chain.fk(&sol.q).unwrap();
            assert!((t.trans - goal.trans).norm() <= options.position_tolerance_m);
            if !position_only {
                let err = arcade_core::transform::rotation_error(&goal.rot, &t.rot).norm();
                assert!(
                    err <= options.rotation_tolerance_rad,
                    "rotation error {err}"
                );
            }
            chain.check_configuration(&sol.q).unwrap();
            ok += 1;
        }
    }
    ok as f64 / n as f64
}

#[test]
fn ik_solves_random_reachable_poses() {
    let rate = ik_round_trips("arm", false, 300);
    assert!(rate >= 0.99, "success rate {rate}");
    let rate = ik_round_trips("arm_with_torso", false, 200);
    assert!(rate >= 0.99, "success rate {rate}");
}

#[test]
fn ik_solves_position_only_targets() {
    let rate = ik_round_trips("arm", true, 200);
    assert!(rate >= 0.99, "success rate {rate}");
}

#[test]
fn ik_prefers_the_seed_for_nearby_targets() {
    let robot = fetch().unwrap();
    let chain = load_group(&robot, "arm", None, &HashMap::new()).unwrap();
    let mut solver = IkSolver::new(&chain);
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let q0 = vec![0.3, -0.4, 0.5, 1.2, -0.2, 0.9, 0.1];
    let mut q_prev = q0.clone();
    // Follow a slowly moving target: each answer stays close to the previous one.
    for k in 1..50 {
        let mut q_goal = q0.clone();
        q_goal[0] += 0.004 * k as f64;
        q_goal[3] -= 0.003 * k as f64;
        let goal = chain.fk(&q_goal).unwrap();
        let sol = solver
            .solve(
                &IkTarget::Pose(goal),
                Some(&q_prev),
                &IkOptions::default(),
                &mut rng,
            )
            .unwrap();
        assert_eq!(sol.attempts, 1);
        let step = sol
            .q
            .iter()
            .zip(&q_prev)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(step < 0.05, "joint jump {step} at step {k}");
        q_prev = sol.q;
    }
}

#[test]
fn ik_reports_unreachable_targets_with_the_residual() {
    let robot = fetch().unwrap();
    let chain = load_group(&robot, "arm", None, &HashMap::new()).unwrap();
    let mut solver = IkSolver::new(&chain);
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let target = IkTarget::Position(nalgebra::Vector3::new(3.0, 0.0, 0.8));
    let options = IkOptions {
        max_attempts: 5,
        ..IkOptions::default()
    };
    match solver.solve(&target, None, &options, &mut rng) {
        Err(Error::IkFailed {
            position_residual_m,
            attempts,
            ..
        }) => {
            assert_eq!(attempts, 5);
            // The arm reaches about 1.1 m from the shoulder: at least 1.5 m short.
            assert!(position_residual_m > 1.5, "{position_residual_m}");
        }
        other => panic!("expected IkFailed, got {other:?}"),
    }
    let nan = IkTarget::Position(nalgebra::Vector3::new(f64::NAN, 0.0, 0.8));
    assert!(matches!(
        solver.solve(&nan, None, &options, &mut rng),
        Err(Error::NonFinite { .. })
    ));
}

const TWO_LINK: &str = r#"<robot name="two">
  <link name="base"/><link name="a"/><link name="b"/>
  <joint name="j1" type="JTYPE">
    <parent link="base"/><child link="a"/><origin xyz="0 0 1" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/>MIMIC
  </joint>
  <joint name="j2" type="prismatic">
    <parent link="a"/><child link="b"/><origin xyz="1 0 0" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="0" upper="0.5" effort="1" velocity="1"/>
  </joint>
</robot>"#;

fn two_link(jtype: &str, mimic: &str) -> arcade_core::Result<Robot> {
    let text = TWO_LINK.replace("JTYPE", jtype).replace("MIMIC", mimic);
    Robot::from_urdf_str(&text, "two.urdf", None, &LoadOptions::default())
}

#[test]
fn generic_urdf_joint_types_and_groups() {
    let robot = two_link("revolute", "").unwrap();
    let groups = arcade_core::group::planning_groups(&robot);
    assert_eq!(groups.len(), 1);
    assert_eq!(groups[0].tip_link, "b");
    let chain = load_group(&robot, "chain", None, &HashMap::new()).unwrap();
    let t = chain.fk(&[std::f64::consts::FRAC_PI_2, 0.25]).unwrap();
    // Rotating by 90 degrees about z turns the 1.25 m x offset into y.
    assert!((t.trans - nalgebra::Vector3::new(0.0, 1.25, 1.0)).norm() < 1e-12);
    let cont = two_link("continuous", "").unwrap();
    let j = &cont.joints[cont.joint_index("j1").unwrap()];
    assert!(j.limits.lower.is_infinite() && j.limits.upper.is_infinite());
}

#[test]
fn bad_robots_are_clear_errors() {
    let e = two_link("revolute", r#"<mimic joint="j2"/>"#).unwrap_err();
    assert!(matches!(e, Error::MimicJoint { .. }), "{e}");
    let e = two_link("floating", "").unwrap_err();
    assert!(e.to_string().contains("unsupported type 'floating'"), "{e}");
    let e = Robot::from_urdf_str(
        "<robot name='x'><link name='a'>",
        "bad.urdf",
        None,
        &LoadOptions::default(),
    )
    .unwrap_err();
    assert!(
        matches!(e, Error::UrdfParse { .. }) && e.to_string().ends_with("bad.urdf"),
        "{e}"
    );
    let e = Robot::from_urdf_file("/nonexistent/robot.urdf", &LoadOptions::default()).unwrap_err();
    assert!(matches!(e, Error::Io { .. }), "{e}");
    let robot = fetch().unwrap();
    let spec = GroupSpec {
        name: "g".into(),
        base_link: "gripper_link".into(),
        tip_link: "head_tilt_link".into(),
        joints: None,
    };
    assert!(matches!(
        KinematicChain::new(&robot, &spec, &HashMap::new()),
        Err(Error::NoPath { .. })
    ));
    let e = load_group(&robot, "legs", None, &HashMap::new()).unwrap_err();
    assert!(e.to_string().contains("arm, arm_with_torso"), "{e}");
    let chain = load_group(&robot, "arm", None, &HashMap::new()).unwrap();
    assert!(matches!(
        chain.fk(&[0.0; 6]),
        Err(Error::DimensionMismatch { .. })
    ));
    assert!(matches!(
        chain.fk(&[0.0, f64::NAN, 0.0, 0.0, 0.0, 0.0, 0.0]),
        Err(Error::NonFinite { index: 1, .. })
    ));
    assert!(matches!(
        chain.variable_index("elbow"),
        Err(Error::UnknownJoint { .. })
    ));
    let held = HashMap::from([("torso_lift_joint".to_owned(), 2.0)]);
    assert!(matches!(
        load_group(&robot, "arm", None, &held),
        Err(Error::OutOfLimits { .. })
    ));
}
