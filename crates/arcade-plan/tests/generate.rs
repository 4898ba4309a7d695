//! The candidate generator and the scale loop on the built-in demonstrations:
//! candidates are collision-free by the exact checker, keep the demo's key
//! poses and gripper switches, respect the joint limits, differ from each
//! other, and are the same for any thread count; the scale loop keeps the
//! first accepted candidates in index order whatever the batch size,
//! re-validates exactly the ones DTW accepts, and a resumed run equals an
//! uninterrupted one.

#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use std::sync::atomic::AtomicBool;

use arcade_core::builtin::{DemoKind, builtin_demo, task_chain};
use arcade_core::demo::{Demonstration, EpisodeRole};
use arcade_core::fetch::fetch;
use arcade_core::key_poses::{KeyPoseParams, detect_key_poses, unique_indices};
use arcade_core::mcap_io::read_dataset;
use arcade_core::scene::{Scene, SceneObject, SceneShape};
use arcade_core::task::{Task, TaskKind};
use arcade_core::{KinematicChain, Robot};
use arcade_dtw::{Series, Validator};
use arcade_plan::StateValidator;
use arcade_plan::collision::ExactChecker;
use arcade_plan::generate::{FailureReason, GenerateOptions, Generator};
use arcade_plan::review::KeyPoseRule;
use arcade_plan::scale::{
    ScaleJob, ScaleOptions, StopReason, run_scale, run_to_file, state_series,
};
use arcade_plan::world::World;

struct Setup {
    robot: Robot,
    chain: KinematicChain,
    demo: Demonstration,
    scene: Scene,
}

fn setup(kind: TaskKind) -> Setup {
    let robot = fetch().unwrap();
    let task = Task::new(kind);
    let chain = task_chain(&robot, &task).unwrap();
    let mut demo = builtin_demo(&robot, kind, DemoKind::Ar, 0, None).unwrap();
    demo.meta.key_pose_indices =
        unique_indices(&detect_key_poses(&demo, &KeyPoseParams::default()).unwrap());
    Setup {
        robot,
        chain,
        demo,
        scene: task.scene(),
    }
}

#[test]
fn candidates_are_valid_keep_the_key_poses_and_respect_the_limits() {
    for kind in [TaskKind::PickAndPlace, TaskKind::Push] {
        let s = setup(kind);
        let world = World::new(&s.robot, &s.chain, &s.scene, None).unwrap();
        let planning = world.planning_validator();
        let options = GenerateOptions::default();
        let generator =
            Generator::new(&s.chain, &s.demo, &planning, &world.exact, options.clone()).unwrap();
        let batch = generator.batch(7, 0..6);
        let ok: Vec<&Demonstration> = batch.iter().filter_map(|(_, r)| r.as_ref().ok()).collect();
        assert!(
            ok.len() >= 4,
            "{kind:?}: {:?}",
            batch
                .iter()
                .map(|(_, r)| r.as_ref().err())
                .collect::<Vec<_>>()
        );
        for c in &ok {
            c.validate().unwrap();
            // Exact, independent re-validation of the sampled trajectory.
            world.exact.check_path(&c.joints, 0.005).unwrap();
            // Starts where the demo starts.
            assert_eq!(c.joints[0], s.demo.joints[0]);
            // Every key pose of the demo is reached within the IK tolerance.
            assert_eq!(
                c.meta.key_pose_indices.len(),
                s.demo.meta.key_pose_indices.len()
            );
            for (&d, &k) in s
                .demo
                .meta
                .key_pose_indices
                .iter()
                .zip(&c.meta.key_pose_indices)
            {
                let err = (s.demo.ee_poses[d].trans - c.ee_poses[k].trans).norm();
                assert!(err < 1.5e-3, "{kind:?}: key pose {d} missed by {err}");
                assert_eq!(
                    c.gripper_closed[k], s.demo.gripper_closed[d],
                    "{kind:?} at {d}"
                );
            }
            // The gripper switches as often as the demo's, at its key poses.
            assert_eq!(c.grasp_indices().len(), s.demo.grasp_indices().len());
            assert_eq!(c.release_indices().len(), s.demo.release_indices().len());
            for g in c.grasp_indices().iter().chain(&c.release_indices()) {
                assert!(
                    c.meta.key_pose_indices.contains(g),
                    "{kind:?}: switch at {g}"
                );
            }
            // Velocity and acceleration within the scaled limits (finite differences).
            let dt = c.times_s[1] - c.times_s[0];
            assert!((dt - 1.0 / 30.0).abs() < 1e-9);
            for (j, joint) in s.chain.joints().iter().enumerate() {
                let vmax = joint.limits.velocity * options.velocity_scale;
                let amax = joint
                    .limits
                    .acceleration
                    .unwrap_or(options.default_acceleration)
                    * options.velocity_scale;
                for w in c.joints.windows(2).zip(c.times_s.windows(2)) {
                    let v = (w.0[1][j] - w.0[0][j]) / (w.1[1] - w.1[0]);
                    assert!(
                        v.abs() <= vmax * 1.001 + 1e-9,
                        "{kind:?} {} v {v}",
                        joint.name
                    );
                }
                for w in c.joints.windows(3) {
                    let a = (w[2][j] - 2.0 * w[1][j] + w[0][j]) / (dt * dt);
                    // Central differences of a piecewise-quadratic profile: up to
                    // the limit, plus the jump where two parabolas meet.
                    assert!(
                        a.abs() <= amax * 1.001 + 1e-6,
                        "{kind:?} {} a {a}",
                        joint.name
                    );
                }
            }
        }
        // Candidates differ from each other and cover more joint space than the demo.
        for i in 0..ok.len() {
            for k in i + 1..ok.len() {
                let n = ok[i].len().min(ok[k].len());
                let diff = (0..n)
                    .map(|t| {
                        ok[i].joints[t]
                            .iter()
                            .zip(&ok[k].joints[t])
                            .map(|(a, b)| (a - b).abs())
                            .fold(0.0, f64::max)
                    })
                    .fold(0.0, f64::max);
                assert!(diff > 0.02, "{kind:?}: candidates {i} and {k} are the same");
            }
        }
        let spread = |demos: &[&Demonstration]| -> f64 {
            (0..s.chain.dof())
                .map(|j| {
                    let vals = demos
                        .iter()
                        .flat_map(|d| d.joints.iter().map(move |q| q[j]));
                    let (mn, mx) = vals.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                        (a.min(v), b.max(v))
                    });
                    mx - mn
                })
                .sum()
        };
        assert!(
            spread(&ok) > spread(&[&s.demo]),
            "{kind:?}: no wider coverage"
        );
    }
}

#[test]
fn candidates_are_the_same_for_any_thread_count() {
    let s = setup(TaskKind::Reach);
    let world = World::new(&s.robot, &s.chain, &s.scene, None).unwrap();
    let planning = world.planning_validator();
    let generator = default_generator(&s, &planning, &world.exact);
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| generator.batch(3, 10..16))
    };
    let one = run(1);
    let two = run(2);
    assert_eq!(one.len(), 6);
    for ((i, a), (k, b)) in one.iter().zip(&two) {
        assert_eq!(i, k);
        assert_eq!(a, b, "candidate {i}");
    }
    // A candidate alone is the one of the batch.
    assert_eq!(&generator.candidate(3, 12), &one[2].1);
}

#[test]
fn a_blocked_waypoint_is_a_counted_failure_with_its_reason() {
    let mut s = setup(TaskKind::PickAndPlace);
    // An obstacle (not a task object) where the cube is grasped.
    let grasp = s.demo.grasp_indices()[0];
    let p = s.demo.ee_poses[grasp].trans;
    s.scene.objects.push(SceneObject {
        name: "block".into(),
        shape: SceneShape::Box {
            size: [0.12, 0.12, 0.12],
        },
        position: [p.x, p.y, p.z],
        orientation_wxyz: [1.0, 0.0, 0.0, 0.0],
        task_object: false,
    });
    let world = World::new(&s.robot, &s.chain, &s.scene, None).unwrap();
    let planning = world.planning_validator();
    let generator = default_generator(&s, &planning, &world.exact);
    for (_, r) in generator.batch(0, 0..3) {
        match r {
            Err(FailureReason::WaypointInCollision { waypoint }) => {
                // The grasp, or a waypoint just before it (inside the block too).
                let q = s.demo.ee_poses[waypoint].trans;
                assert!((q - p).amax() < 0.06 + 0.01, "waypoint {waypoint} at {q:?}");
            }
            other => panic!("expected a blocked waypoint, got {other:?}"),
        }
    }
}

/// The generator of `s` with the default options.
fn default_generator<'a>(
    s: &'a Setup,
    planning: &'a dyn StateValidator,
    exact: &'a ExactChecker,
) -> Generator<'a> {
    Generator::new(
        &s.chain,
        &s.demo,
        planning,
        exact,
        GenerateOptions::default(),
    )
    .unwrap()
}

fn accepted_and_validator(
    generator: &Generator<'_>,
    demo: &Demonstration,
) -> (Vec<Demonstration>, Validator) {
    let rule = KeyPoseRule::default();
    let accepted: Vec<Demonstration> = generator
        .batch(0, 0..8)
        .into_iter()
        .filter_map(|(_, r)| r.ok())
        .filter(|c| rule.review(demo, c).is_ok())
        .collect();
    assert!(accepted.len() >= 3, "{}", accepted.len());
    let data: Vec<Vec<f64>> = accepted.iter().map(state_series).collect();
    let series: Vec<Series<'_>> = data
        .iter()
        .map(|d| Series::new(d, demo.dof() + 1).unwrap())
        .collect();
    let validator = Validator::new(&series, 1.1).unwrap();
    (accepted, validator)
}

#[test]
fn the_scale_loop_keeps_the_first_accepted_in_index_order_for_any_batch_size() {
    let s = setup(TaskKind::Reach);
    let world = World::new(&s.robot, &s.chain, &s.scene, None).unwrap();
    let planning = world.planning_validator();
    let generator = default_generator(&s, &planning, &world.exact);
    let (_, validator) = accepted_and_validator(&generator, &s.demo);
    let stop = AtomicBool::new(false);
    let run = |batch: usize, target: usize| {
        let options = ScaleOptions {
            seed: 0,
            target,
            first_index: 8,
            end_index: 48,
            batch_size: batch,
        };
        let mut kept = Vec::new();
        let (p, why) = run_scale(
            &generator,
            &validator,
            &options,
            &stop,
            |d| {
                kept.push(d);
                Ok(())
            },
            |_| {},
        )
        .unwrap();
        (kept, p, why)
    };
    let (all, p_all, why) = run(40, usize::MAX);
    assert_eq!(why, StopReason::Budget);
    assert_eq!(p_all.tried, 40);
    assert!(all.len() >= 2, "beta 1.1 keeps a few: {}", all.len());
    assert!(all.len() < 40, "and rejects some");
    let idx: Vec<u64> = all
        .iter()
        .map(|d| d.meta.candidate_index.unwrap())
        .collect();
    assert!(idx.windows(2).all(|w| w[0] < w[1]));
    assert!(
        all.iter()
            .all(|d| d.meta.role == EpisodeRole::Scaled && d.meta.accepted == Some(true))
    );
    // Stop at the target: the first two accepted, whatever the batch size; the
    // counts stop at the candidate that completed the target.
    for batch in [1, 3, 16] {
        let (kept, p, why) = run(batch, 2);
        assert_eq!(why, StopReason::Target);
        assert_eq!(kept, all[..2].to_vec(), "batch {batch}");
        assert_eq!(p.next_index, idx[1] + 1);
        assert_eq!(p.tried, idx[1] + 1 - 8);
    }
}

#[test]
fn an_interrupted_then_resumed_run_equals_one_run() {
    let s = setup(TaskKind::Reach);
    let world = World::new(&s.robot, &s.chain, &s.scene, None).unwrap();
    let planning = world.planning_validator();
    let generator = default_generator(&s, &planning, &world.exact);
    let (accepted, _) = accepted_and_validator(&generator, &s.demo);
    let meta = arcade_core::demo::DatasetMeta {
        robot: s.robot.name.clone(),
        group: s.chain.name.clone(),
        joint_names: s.chain.joint_names(),
        task: Some("reach".into()),
        beta: None,
        seed: None,
        extra: Default::default(),
    };
    let job = |end_index: u64| ScaleJob {
        generator: &generator,
        demo: &s.demo,
        accepted: &accepted,
        beta: 1.1,
        options: ScaleOptions {
            seed: 0,
            target: 1000,
            first_index: 8,
            end_index,
            batch_size: 4,
        },
        meta: meta.clone(),
        urdf: None,
    };
    let dir = tempfile::tempdir().unwrap();
    let one = dir.path().join("one.mcap");
    let never = AtomicBool::new(false);
    let r1 = run_to_file(&job(40), &one, false, &never, |_| {}).unwrap();
    assert_eq!(r1.stop, StopReason::Budget);
    // Interrupted before the first batch: a valid file with the original and
    // the accepted set, then resumed to the end.
    let two = dir.path().join("two.mcap");
    let raised = AtomicBool::new(true);
    let r2 = run_to_file(&job(40), &two, false, &raised, |_| {}).unwrap();
    assert_eq!(r2.stop, StopReason::Interrupted);
    let partial = read_dataset(&two).unwrap();
    assert_eq!(partial.episodes.len(), 1 + accepted.len());
    // A run stopped half way (budget 24), resumed with the full budget.
    let r3 = run_to_file(&job(24), &two, false, &never, |_| {}).unwrap();
    let r4 = run_to_file(&job(40), &two, true, &never, |_| {}).unwrap();
    assert_eq!(r4.resumed_kept, r3.progress.kept);
    let a = read_dataset(&one).unwrap();
    let b = read_dataset(&two).unwrap();
    assert_eq!(a.episodes.len(), b.episodes.len());
    for (x, y) in a.episodes.iter().zip(&b.episodes) {
        assert_eq!(x.meta, y.meta);
        assert_eq!(x.times_s, y.times_s);
        assert_eq!(x.joints, y.joints);
        assert_eq!(x.gripper_closed, y.gripper_closed);
        // Resumed episodes went through one more quaternion round trip.
        for (p, q) in x.ee_poses.iter().zip(&y.ee_poses) {
            assert!((p.trans - q.trans).amax() < 1e-12 && (p.rot - q.rot).amax() < 1e-12);
        }
    }
    assert_eq!(r4.progress.kept, r1.progress.kept);
    assert_eq!(r4.progress.tried, r1.progress.tried);
    let roles: Vec<EpisodeRole> = a.episodes.iter().map(|d| d.meta.role).collect();
    assert_eq!(roles[0], EpisodeRole::Original);
    assert!(
        roles[1..=accepted.len()]
            .iter()
            .all(|r| *r == EpisodeRole::Accepted)
    );
    assert!(
        roles[accepted.len() + 1..]
            .iter()
            .all(|r| *r == EpisodeRole::Scaled)
    );
    // Resuming with another run's settings is refused.
    let mut other = job(40);
    other.beta = 0.9;
    let e = run_to_file(&other, &two, true, &never, |_| {})
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("another run"), "{e}");
}

#[test]
fn the_scale_loop_re_validates_the_accepted_candidates_exactly() {
    let s = setup(TaskKind::Reach);
    let world = World::new(&s.robot, &s.chain, &s.scene, None).unwrap();
    let planning = world.planning_validator();
    let generator = default_generator(&s, &planning, &world.exact);
    let (_, validator) = accepted_and_validator(&generator, &s.demo);
    let options = ScaleOptions {
        seed: 0,
        target: usize::MAX,
        first_index: 8,
        end_index: 40,
        batch_size: 8,
    };
    let stop = AtomicBool::new(false);
    let scale = |generator: &Generator<'_>| {
        let mut kept = Vec::new();
        let (p, _) = run_scale(
            generator,
            &validator,
            &options,
            &stop,
            |d| {
                kept.push(d.meta.candidate_index.unwrap());
                Ok(())
            },
            |_| {},
        )
        .unwrap();
        (kept, p)
    };
    // The expectation: every candidate re-validated first (`batch`), then DTW.
    let verified: Vec<(u64, Demonstration)> = generator
        .batch(0, 8..40)
        .into_iter()
        .filter_map(|(i, r)| r.ok().map(|d| (i, d)))
        .collect();
    let data: Vec<Vec<f64>> = verified.iter().map(|(_, d)| state_series(d)).collect();
    let series: Vec<Series<'_>> = data
        .iter()
        .map(|d| Series::new(d, s.demo.dof() + 1).unwrap())
        .collect();
    let indices: Vec<u64> = verified.iter().map(|(i, _)| *i).collect();
    let accepted: Vec<u64> = validator
        .validate_indexed(&series, 0, &indices)
        .unwrap()
        .into_iter()
        .filter(|d| d.accepted)
        .map(|d| d.index)
        .collect();
    assert!(!accepted.is_empty() && accepted.len() < indices.len());
    let (kept, p) = scale(&generator);
    assert_eq!(kept, accepted);
    assert_eq!(p.generated, verified.len() as u64);

    // The same candidates, re-validated against a scene where a box sits
    // where the reach goes farthest from its start: every accepted one
    // fails the exact check and is
    // counted, none is kept; the rejected ones are not re-validated.
    let mut blocked = s.scene.clone();
    let start = s.demo.ee_poses[0].trans;
    let end = s
        .demo
        .ee_poses
        .iter()
        .map(|p| p.trans)
        .max_by(|a, b| (a - start).norm().total_cmp(&(b - start).norm()))
        .unwrap();
    blocked.objects.push(SceneObject {
        name: "block".into(),
        shape: SceneShape::Box {
            size: [0.1, 0.1, 0.1],
        },
        position: [end.x, end.y, end.z],
        orientation_wxyz: [1.0, 0.0, 0.0, 0.0],
        task_object: false,
    });
    let blocked_world = World::new(&s.robot, &s.chain, &blocked, None).unwrap();
    let checked_elsewhere = default_generator(&s, &planning, &blocked_world.exact);
    let unverified = generator.candidate_unverified(0, accepted[0]).unwrap();
    assert!(generator.verify(&unverified).is_ok());
    assert!(matches!(
        checked_elsewhere.verify(&unverified),
        Err(FailureReason::ExactCheck { .. })
    ));
    let (kept, p) = scale(&checked_elsewhere);
    assert!(kept.is_empty());
    assert_eq!(
        p.failed.get("exact_check").copied(),
        Some(accepted.len() as u64)
    );
    assert_eq!(p.rejected, (verified.len() - accepted.len()) as u64);
}
