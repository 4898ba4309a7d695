#![allow(missing_docs, clippy::unwrap_used, clippy::expect_used)]
//! Motion checks on the embedded Fetch: edge sampling that does not depend
//! on the direction of a segment ([`EdgePoints`]), even on segments that
//! graze a contact, and the planning validator ([`World::planning_validator`])
//! agreeing point for point with the exact re-check
//! ([`ExactChecker::check_path`]) at its resolution, in an embedded task scene
//! and in a cluttered MotionBenchMaker-like scene built here (an open box on a
//! stand, Fetch starting from its tucked arm). Run with `--nocapture` for the
//! counts.

mod common;

use std::collections::HashMap;

use arcade_core::scene::{Scene, SceneObject, SceneShape};
use arcade_core::{KinematicChain, Robot};
use arcade_plan::StateValidator;
use arcade_plan::collision::exact::DEFAULT_MOTION_RESOLUTION_RAD;
use arcade_plan::collision::{AllowedCollisionMatrix, EdgePoints, ExactChecker};
use arcade_plan::generate::{FailureReason, GenerateOptions, Generator};
use arcade_plan::pipeline::DemoContext;
use arcade_plan::planner::{Bounds, Planner, PlannerOptions, ShortcutOptions, shortcut};
use arcade_plan::world::World;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn fetch() -> Robot {
    arcade_core::fetch::fetch().unwrap()
}

/// The `arm` group, torso held at the tasks' 0.15 m.
fn arm(robot: &Robot) -> KinematicChain {
    let held = HashMap::from([("torso_lift_joint".to_owned(), 0.15)]);
    arcade_core::group::load_group(robot, "arm", None, &held).unwrap()
}

/// MotionBenchMaker's group: torso and arm, tip `wrist_roll_link`.
fn arm_with_torso(robot: &Robot) -> KinematicChain {
    arcade_core::group::load_group(
        robot,
        "arm_with_torso",
        Some("wrist_roll_link"),
        &HashMap::new(),
    )
    .unwrap()
}

/// Fetch's tucked arm (torso 0.1 m), where MotionBenchMaker's problems start.
const TUCK: [f64; 8] = [0.1, 1.32, 1.4, -0.2, 1.72, 0.0, 1.66, 0.0];

fn object(name: &str, shape: SceneShape, position: [f64; 3], wxyz: [f64; 4]) -> SceneObject {
    SceneObject {
        name: name.into(),
        shape,
        position,
        orientation_wxyz: wxyz,
        task_object: false,
    }
}

/// An open box on a stand in front of the robot, with a shelf board, a tilted
/// lid, a can inside and a ball beside it (the kind of clutter of
/// MotionBenchMaker's `box` and `bookshelf` sets; our own dimensions).
fn cluttered_scene() -> Scene {
    let up = [1.0, 0.0, 0.0, 0.0];
    let yaw = |a: f64| [(a / 2.0).cos(), 0.0, 0.0, (a / 2.0).sin()];
    let pitch = |a: f64| [(a / 2.0).cos(), 0.0, (a / 2.0).sin(), 0.0];
    let b = |size: [f64; 3]| SceneShape::Box { size };
    Scene {
        name: "cluttered".into(),
        frame: "base_link".into(),
        objects: vec![
            object("stand", b([0.5, 0.6, 0.5]), [0.8, 0.1, 0.27], yaw(0.1)),
            object("floor", b([0.62, 0.8, 0.04]), [0.78, 0.1, 0.54], yaw(0.1)),
            object("back", b([0.04, 0.8, 0.6]), [1.1, 0.13, 0.86], yaw(0.1)),
            object("left", b([0.62, 0.04, 0.6]), [0.8, -0.28, 0.86], yaw(0.1)),
            object("right", b([0.62, 0.04, 0.6]), [0.76, 0.5, 0.86], yaw(0.1)),
            object("front", b([0.04, 0.8, 0.22]), [0.47, 0.08, 0.67], yaw(0.1)),
            object("shelf", b([0.4, 0.8, 0.02]), [0.9, 0.12, 0.9], yaw(0.1)),
            object("lid", b([0.62, 0.8, 0.04]), [0.85, 0.12, 1.36], pitch(0.5)),
            object(
                "can",
                SceneShape::Cylinder {
                    radius: 0.03,
                    length: 0.14,
                },
                [0.72, 0.28, 0.63],
                up,
            ),
            object(
                "ball",
                SceneShape::Sphere { radius: 0.06 },
                [0.45, -0.45, 0.8],
                up,
            ),
        ],
        ..Scene::default()
    }
}

/// `q + d`, clamped into the joint limits.
fn step_within_limits(chain: &KinematicChain, q: &[f64], d: &[f64]) -> Vec<f64> {
    q.iter()
        .zip(d)
        .zip(chain.joints())
        .map(|((x, dx), j)| (x + dx).clamp(j.limits.lower, j.limits.upper))
        .collect()
}

fn random_offset(dof: usize, max_abs: f64, rng: &mut ChaCha8Rng) -> Vec<f64> {
    (0..dof)
        .map(|_| rng.random_range(-max_abs..=max_abs))
        .collect()
}

/// Bisects the segment from `free` (valid) to `hit` (invalid) until the two
/// are neighbouring doubles: a configuration on either side of a contact.
fn bisect(valid: &dyn Fn(&[f64]) -> bool, free: &[f64], hit: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let (mut f, mut h) = (free.to_vec(), hit.to_vec());
    for _ in 0..2000 {
        let m: Vec<f64> = f.iter().zip(&h).map(|(x, y)| x + (y - x) * 0.5).collect();
        if m == f || m == h {
            break;
        }
        if valid(&m) {
            f = m;
        } else {
            h = m;
        }
    }
    (f, h)
}

/// Segments `c - w -> c + 2 w` whose point at a third, `c`, lies on a contact
/// boundary of `valid` (either side of it, by bisection) and whose ends are
/// both valid: with `max |w| = 0.95 * resolution` a motion check at
/// `resolution` tests the ends and the points at 1/3 and 2/3, so the answer
/// hinges on a grazing contact at `c`.
fn grazing_segments(
    chain: &KinematicChain,
    valid: &dyn Fn(&[f64]) -> bool,
    resolution: f64,
    count: usize,
    seed: u64,
) -> Vec<(Vec<f64>, Vec<f64>)> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = Vec::new();
    let mut tries = 0;
    while out.len() < count && tries < 2000 * count {
        tries += 1;
        let q0 = common::random_q(chain, &mut rng);
        let q1 = step_within_limits(chain, &q0, &random_offset(chain.dof(), 0.6, &mut rng));
        if !valid(&q0) || valid(&q1) {
            continue;
        }
        let (f, h) = bisect(valid, &q0, &q1);
        let c = if rng.random_bool(0.5) { f } else { h };
        // Across the segment that crossed the boundary (about along it).
        let u: Vec<f64> = q1.iter().zip(&q0).map(|(x, y)| x - y).collect();
        let uu: f64 = u.iter().map(|x| x * x).sum();
        let mut w = random_offset(chain.dof(), 1.0, &mut rng);
        let wu: f64 = w.iter().zip(&u).map(|(x, y)| x * y).sum();
        for (x, y) in w.iter_mut().zip(&u) {
            *x -= wu / uu * y;
        }
        let norm = w.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        let w: Vec<f64> = w.iter().map(|x| x / norm * 0.95 * resolution).collect();
        let a: Vec<f64> = c.iter().zip(&w).map(|(x, y)| x - y).collect();
        let b: Vec<f64> = c.iter().zip(&w).map(|(x, y)| x + 2.0 * y).collect();
        let inside = |q: &[f64]| {
            q.iter()
                .zip(chain.joints())
                .all(|(v, j)| j.limits.contains(*v))
        };
        if inside(&a) && inside(&b) && valid(&a) && valid(&b) {
            out.push((a, b));
        }
    }
    assert_eq!(out.len(), count, "only {} grazing segments", out.len());
    out
}

#[test]
fn edge_points_are_the_same_both_ways_and_stay_between_the_ends() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for case in 0..500 {
        let dof = 1 + case % 8;
        let scale = [1e-3, 0.3, 3.0, 1e3][case % 4];
        let a: Vec<f64> = (0..dof).map(|_| rng.random_range(-scale..scale)).collect();
        let mut b: Vec<f64> = (0..dof).map(|_| rng.random_range(-scale..scale)).collect();
        if case % 5 == 0 {
            b[0] = a[0]; // ties in the first coordinate
        }
        let res = rng.random_range(0.001..0.2) * scale;
        let ab = EdgePoints::new(&a, &b, res).unwrap();
        let ba = EdgePoints::new(&b, &a, res).unwrap();
        let span = a
            .iter()
            .zip(&b)
            .map(|(x, y)| (y - x).abs())
            .fold(0.0f64, f64::max);
        assert_eq!(ab.steps(), ((span / res).ceil() as usize).max(1));
        assert_eq!(ab.steps(), ba.steps());
        assert_eq!(ab.len(), ab.steps() + 1);
        let n = ab.steps();
        let (mut p, mut q) = (vec![0.0; dof], vec![0.0; dof]);
        for i in 0..=n {
            ab.point(i, &mut p);
            ba.point(n - i, &mut q);
            assert!(
                p.iter().zip(&q).all(|(x, y)| x.to_bits() == y.to_bits()),
                "case {case}, point {i}: {p:?} vs {q:?}"
            );
            for ((v, x), y) in p.iter().zip(&a).zip(&b) {
                assert!(*v >= x.min(*y) && *v <= x.max(*y), "case {case}");
            }
            if i > 0 && i < n {
                let t = i as f64 / n as f64;
                for ((v, x), y) in p.iter().zip(&a).zip(&b) {
                    assert!(
                        (v - (x + (y - x) * t)).abs() <= 1e-12 * scale,
                        "case {case}"
                    );
                }
            }
        }
        ab.point(0, &mut p);
        assert_eq!(p, a);
        ab.point(n, &mut p);
        assert_eq!(p, b);
        assert_eq!(ab.fraction(0), 0.0);
        assert_eq!(ab.fraction(n), 1.0);
    }
    let a = [0.0, 1.0];
    assert!(EdgePoints::new(&a, &[f64::NAN, 0.0], 0.1).is_none());
    assert!(EdgePoints::new(&a, &[0.0], 0.1).is_none());
    assert!(EdgePoints::new(&a, &a, 0.0).is_none());
    assert!(EdgePoints::new(&a, &a, f64::NAN).is_none());
    assert!(EdgePoints::new(&a, &[0.0, 1e12], 1e-3).is_none()); // 1e15 steps
    assert_eq!(EdgePoints::new(&a, &a, 0.1).unwrap().steps(), 1);
}

/// Both orders of an edge's points visit every point exactly once; the
/// first `spread` of either are the same points, spread along the whole
/// edge (no gap between them wider than `ceil(len / spread)` steps, both
/// ends within that of `a` and `b`), and `spread_first` then takes the rest
/// in order from `a`.
#[test]
fn the_orders_of_an_edge_visit_every_point_once_spread_first() {
    for steps in 1..200usize {
        let end = [steps as f64];
        let e = EdgePoints::new(&[0.0], &end, 1.0).unwrap();
        assert_eq!(e.steps(), steps);
        let points = e.len();
        for spread in [1, 2, 3, 4, 7, 8, 16, 300] {
            let every = points.div_ceil(spread);
            let raked: Vec<usize> = e.raked(spread).collect();
            let first: Vec<usize> = e.spread_first(spread).collect();
            for order in [&raked, &first] {
                let mut sorted = order.to_vec();
                sorted.sort_unstable();
                assert_eq!(sorted, (0..points).collect::<Vec<_>>(), "{steps} {spread}");
            }
            let head = points.div_ceil(every);
            assert_eq!(raked[..head], first[..head], "{steps} {spread}");
            assert_eq!(first[0], 0);
            assert!(first[head - 1] + every >= points, "{steps} {spread}");
            assert!(first[..head].windows(2).all(|w| w[1] - w[0] == every));
            assert!(first[head..].windows(2).all(|w| w[0] < w[1]));
            assert!(first[head..].iter().all(|i| i % every != 0));
        }
    }
}

/// Counts of one grazing run, for the report.
#[derive(Debug, Default)]
struct Grazing {
    valid: usize,
    invalid: usize,
    /// Segments where `a + (b - a) (1/3)` and `b + (a - b) (2/3)` (the point
    /// at a third, computed from either end) differ in a bit.
    naive_points_differ: usize,
    /// Segments where the checker's answers at those two points differ.
    naive_answers_differ: usize,
}

fn grazing_check(
    label: &str,
    segments: &[(Vec<f64>, Vec<f64>)],
    point_valid: &dyn Fn(&[f64]) -> bool,
    motion_valid: &dyn Fn(&[f64], &[f64]) -> bool,
) -> Grazing {
    let mut g = Grazing::default();
    for (i, (a, b)) in segments.iter().enumerate() {
        let forward = motion_valid(a, b);
        assert_eq!(
            forward,
            motion_valid(b, a),
            "{label}: segment {i} answers differently in the two directions"
        );
        if forward {
            g.valid += 1;
        } else {
            g.invalid += 1;
        }
        let (t1, t2) = (1.0 / 3.0, 2.0 / 3.0);
        let m_ab: Vec<f64> = a.iter().zip(b).map(|(x, y)| x + (y - x) * t1).collect();
        let m_ba: Vec<f64> = b.iter().zip(a).map(|(x, y)| x + (y - x) * t2).collect();
        if m_ab != m_ba {
            g.naive_points_differ += 1;
            if point_valid(&m_ab) != point_valid(&m_ba) {
                g.naive_answers_differ += 1;
            }
        }
    }
    println!("{label}: {g:?}");
    // The points at a third sit on a contact boundary, on either side of it.
    assert!(g.valid > 0 && g.invalid > 0, "{label}: {g:?}");
    // Round-off separates the two directions' naive points on these segments.
    assert!(g.naive_points_differ > 0, "{label}: {g:?}");
    g
}

#[test]
fn grazing_segments_give_the_same_answer_in_both_directions() {
    let robot = fetch();
    let chain = arm(&robot);
    let scene = Scene::embedded("pick_and_place").unwrap();
    let world = World::new(&robot, &chain, &scene, None).unwrap();
    let confirmed = world.validator(true);
    let exact = &world.exact;
    let fast = &world.fast;
    let res = exact.motion_resolution_rad();
    let exact_valid = |q: &[f64]| exact.is_valid(q);
    let segments = grazing_segments(&chain, &exact_valid, res, 40, 21);
    grazing_check("exact", &segments, &exact_valid, &|a, b| {
        exact.is_motion_valid(a, b)
    });
    grazing_check("exact check_path", &segments, &exact_valid, &|a, b| {
        exact.check_path(&[a.to_vec(), b.to_vec()], res).is_ok()
    });
    // Near an exact contact the spheres flag the points; the exact checker decides.
    grazing_check("confirmed", &segments, &exact_valid, &|a, b| {
        confirmed.is_motion_valid(a, b)
    });
    for (a, b) in &segments {
        assert_eq!(
            confirmed.is_motion_valid(a, b),
            exact.check_path(&[a.clone(), b.clone()], res).is_ok()
        );
    }
    // The fast checker's own boundary, at its own resolution.
    let fast_valid = |q: &[f64]| fast.is_valid(q);
    let segments = grazing_segments(&chain, &fast_valid, fast.resolution_rad(), 40, 22);
    grazing_check("fast", &segments, &fast_valid, &|a, b| {
        fast.is_motion_valid(a, b)
    });
}

/// Edges in `world`: from random valid configurations (and from `extra`
/// starts) by random steps of up to 0.5 rad per joint (the planner's range),
/// plus some between random configurations. Checks that the planning
/// validator accepts an edge exactly when the exact re-check at its
/// resolution does, in both directions; returns (accepted, rejected,
/// accepted although the spheres flagged a point).
fn agreement(
    label: &str,
    world: &World,
    chain: &KinematicChain,
    extra: &[Vec<f64>],
    edges: usize,
    seed: u64,
) -> (usize, usize, usize) {
    // The spheres first, whatever `planning_validator` would choose; the
    // exact checker alone must answer the same.
    let confirmed = world.validator(true);
    let exact_alone = world.validator(false);
    assert!(confirmed.spheres_first() && !exact_alone.spheres_first());
    let chosen = world.planning_validator().spheres_first();
    assert_eq!(
        world.planning_validator().spheres_first(),
        chosen,
        "the choice is kept"
    );
    let res = confirmed.resolution_rad();
    assert_eq!(res, DEFAULT_MOTION_RESOLUTION_RAD);
    assert_eq!(confirmed.motion_resolution(), Some(res));
    assert_eq!(exact_alone.motion_resolution(), Some(res));
    let exact: &ExactChecker = &world.exact;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (mut accepted, mut rejected, mut via_exact) = (0, 0, 0);
    for i in 0..edges {
        let a = if !extra.is_empty() && i % 4 == 0 {
            extra[i / 4 % extra.len()].clone()
        } else {
            let mut q = common::random_q(chain, &mut rng);
            for _ in 0..50 {
                if exact.is_valid(&q) {
                    break;
                }
                q = common::random_q(chain, &mut rng);
            }
            q
        };
        let b = if i % 10 == 9 {
            common::random_q(chain, &mut rng)
        } else {
            let d = random_offset(chain.dof(), 0.5, &mut rng);
            step_within_limits(chain, &a, &d)
        };
        let ok = confirmed.is_motion_valid(&a, &b);
        let reference = exact.check_path(&[a.clone(), b.clone()], res);
        assert_eq!(
            ok,
            reference.is_ok(),
            "{label}: edge {i}: the planning validator says {ok}, the exact re-check {reference:?}"
        );
        assert_eq!(ok, confirmed.is_motion_valid(&b, &a), "{label}: edge {i}");
        assert_eq!(
            ok,
            exact_alone.is_motion_valid(&a, &b),
            "{label}: edge {i}, exact alone"
        );
        // The planning validator (which times both ways on every 64th motion of a thread and
        // goes the faster way) and the far-end-first variants answer the same.
        for (name, v) in [
            ("planning", world.planning_validator()),
            (
                "planning, far end first",
                world.planning_validator().with_far_end_first(true),
            ),
            ("spheres, far end first", confirmed.with_far_end_first(true)),
        ] {
            assert_eq!(ok, v.is_motion_valid(&a, &b), "{label}: edge {i}, {name}");
            assert_eq!(
                ok,
                v.is_motion_valid(&b, &a),
                "{label}: edge {i}, {name}, reversed"
            );
        }
        // The spheres alone (the first stage of staged plans) answer the
        // same with the far end first, which leaves the far end out of the
        // raked check: every point at the resolution passes the spheres.
        let spheres = confirmed.spheres_only();
        let far_first = confirmed.with_far_end_first(true);
        let spheres_far = far_first.spheres_only();
        let edge = EdgePoints::new(&a, &b, res).unwrap();
        let mut q = vec![0.0; a.len()];
        let pointwise = (0..edge.len()).all(|k| {
            edge.point(k, &mut q);
            spheres.is_valid(&q)
        });
        for (x, y) in [(&a, &b), (&b, &a)] {
            assert_eq!(
                spheres.is_motion_valid(x, y),
                pointwise,
                "{label}: edge {i}"
            );
            assert_eq!(
                spheres_far.is_motion_valid(x, y),
                pointwise,
                "{label}: edge {i}"
            );
        }
        // Batched checks (the planner's batched extensions) answer as one
        // configuration at a time, and a motion to a valid far end as the
        // whole motion.
        let dof = a.len();
        let mut points = Vec::with_capacity(edge.len() * dof);
        for k in 0..edge.len() {
            edge.point(k, &mut q);
            points.extend_from_slice(&q);
        }
        for v in [&spheres, &spheres_far] {
            assert!(v.batches() || world.fast.kernel().lanes() == 1);
            let mut out = vec![!pointwise; edge.len()];
            v.are_valid(&points, &mut out);
            for (k, o) in out.iter().enumerate() {
                let p = &points[k * dof..(k + 1) * dof];
                assert_eq!(*o, v.is_valid(p), "{label}: edge {i}, point {k}");
            }
            for (x, y) in [(&a, &b), (&b, &a)] {
                if v.is_valid(y) {
                    assert_eq!(
                        v.is_motion_valid_to_valid(x, y),
                        v.is_motion_valid(x, y),
                        "{label}: edge {i}"
                    );
                }
            }
        }
        for q in [&a, &b] {
            assert_eq!(
                confirmed.is_valid(q),
                exact_alone.is_valid(q),
                "{label}: edge {i}, end {q:?}"
            );
        }
        if ok {
            accepted += 1;
            let spheres_alone = world
                .fast
                .is_motion_valid_confirmed(&a, &b, res, &mut |_| false);
            via_exact += usize::from(!spheres_alone);
        } else {
            rejected += 1;
        }
    }
    println!(
        "{label}: {accepted} accepted ({via_exact} with points the spheres flagged), {rejected} rejected"
    );
    (accepted, rejected, via_exact)
}

/// The spheres-first validator hands only the pairs the spheres flag to the
/// exact checker: on configurations the spheres flag (free ones near the
/// clutter and the tuck, and ones in contact) it answers as the exact checker
/// testing every pair does.
#[test]
fn only_the_pairs_the_spheres_flag_go_to_the_exact_checker_with_the_same_answers() {
    let robot = fetch();
    for (label, chain, scene) in [
        (
            "pick_and_place, arm",
            arm(&robot),
            Scene::embedded("pick_and_place").unwrap(),
        ),
        (
            "cluttered, arm_with_torso",
            arm_with_torso(&robot),
            cluttered_scene(),
        ),
    ] {
        let world = World::new(&robot, &chain, &scene, None).unwrap();
        let confirmed = world.validator(true);
        let mut rng = ChaCha8Rng::seed_from_u64(77);
        let (mut flagged_free, mut flagged_contact) = (0, 0);
        let mut q = common::random_q(&chain, &mut rng);
        for i in 0..4000 {
            // Random configurations, and small steps from them (near the last one).
            q = if i % 2 == 0 {
                common::random_q(&chain, &mut rng)
            } else {
                step_within_limits(&chain, &q, &random_offset(chain.dof(), 0.2, &mut rng))
            };
            let exact = world.exact.is_valid(&q);
            assert_eq!(confirmed.is_valid(&q), exact, "{label}: {q:?}");
            if !world.fast.is_valid(&q) {
                if exact {
                    flagged_free += 1;
                } else {
                    flagged_contact += 1;
                }
            }
        }
        println!("{label}: {flagged_free} flagged and free, {flagged_contact} flagged in contact");
        assert!(
            flagged_free >= 20 && flagged_contact >= 200,
            "{label}: {flagged_free} {flagged_contact}"
        );
    }
}

#[test]
fn the_planning_validator_accepts_exactly_what_the_exact_recheck_accepts() {
    let robot = fetch();
    // An embedded task scene, the `arm` group.
    let chain = arm(&robot);
    let scene = Scene::embedded("pick_and_place").unwrap();
    let world = World::new(&robot, &chain, &scene, None).unwrap();
    let (acc, rej, via) = agreement("pick_and_place, arm", &world, &chain, &[], 240, 31);
    assert!(acc >= 40 && rej >= 40 && via >= 5, "{acc} {rej} {via}");
    // The cluttered scene, `arm_with_torso`, a quarter of the edges from the tuck.
    let chain = arm_with_torso(&robot);
    let world = World::new(&robot, &chain, &cluttered_scene(), None).unwrap();
    let tuck = TUCK.to_vec();
    let starts: Vec<Vec<f64>> = if world.exact.is_valid(&tuck) {
        vec![tuck.clone()]
    } else {
        println!("the tuck is exact-invalid here: {:?}", world.explain(&tuck));
        Vec::new()
    };
    let (acc, rej, via) = agreement(
        "cluttered, arm_with_torso",
        &world,
        &chain,
        &starts,
        240,
        32,
    );
    assert!(acc >= 40 && rej >= 40 && via >= 5, "{acc} {rej} {via}");
}

#[test]
fn planned_paths_pass_the_exact_recheck_at_the_planning_resolution() {
    let robot = fetch();
    let chain = arm_with_torso(&robot);
    let world = World::new(&robot, &chain, &cluttered_scene(), None).unwrap();
    let confirmed = world.planning_validator();
    let res = confirmed.resolution_rad();
    let bounds = Bounds::from_joint_limits(chain.joints().iter().map(|j| &j.limits)).unwrap();
    let options = PlannerOptions {
        max_iterations: 3000,
        time_limit: None,
        ..PlannerOptions::default()
    };
    let mut planner = Planner::new(bounds, options).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(41);
    let tuck = TUCK.to_vec();
    let start = if confirmed.is_valid(&tuck) {
        tuck
    } else {
        loop {
            let q = common::random_q(&chain, &mut rng);
            if confirmed.is_valid(&q) {
                break q;
            }
        }
    };
    // Lazily too: the trees grow with motions checked every 0.1 rad.
    let coarse = confirmed.with_resolution(0.1).unwrap();
    let mut solved = 0;
    for k in 0..8u64 {
        let goal = loop {
            let q = common::random_q(&chain, &mut rng);
            if confirmed.is_valid(&q) {
                break q;
            }
        };
        planner.set_seed(k);
        // Plain, lazy, and both with the spheres alone growing the trees first.
        let result = match k % 4 {
            0 => planner.plan(&start, &goal, &confirmed),
            1 => planner.plan_lazy(&start, &goal, &coarse, &confirmed),
            2 => planner.plan_staged(&start, &goal, &confirmed.spheres_only(), &confirmed),
            _ => {
                planner.plan_lazy_staged(&start, &goal, &coarse.spheres_only(), &coarse, &confirmed)
            }
        };
        let Ok(mut sol) = result else {
            continue;
        };
        shortcut(
            &mut sol.path,
            &confirmed,
            &ShortcutOptions {
                seed: k,
                ..ShortcutOptions::default()
            },
        )
        .unwrap();
        let path: Vec<Vec<f64>> = sol.path.waypoints().map(<[f64]>::to_vec).collect();
        assert_eq!(path.first(), Some(&start));
        assert_eq!(path.last(), Some(&goal));
        if let Err(e) = world.exact.check_path(&path, res) {
            panic!("plan {k}: {e}");
        }
        let reversed: Vec<Vec<f64>> = path.iter().rev().cloned().collect();
        assert!(world.exact.check_path(&reversed, res).is_ok(), "plan {k}");
        solved += 1;
    }
    assert!(solved >= 4, "{solved} of 8 solved");
}

#[test]
fn the_spheres_alone_pass_only_what_the_planning_validator_passes() {
    let robot = fetch();
    let chain = arm_with_torso(&robot);
    let world = World::new(&robot, &chain, &cluttered_scene(), None).unwrap();
    let confirmed = world.planning_validator();
    let spheres = confirmed.spheres_only();
    let res = confirmed.resolution_rad();
    let mut rng = ChaCha8Rng::seed_from_u64(43);
    let (mut states, mut states_flagged, mut motions, mut motions_flagged) = (0, 0, 0, 0);
    for _ in 0..400 {
        let q = common::random_q(&chain, &mut rng);
        if spheres.is_valid(&q) {
            assert!(confirmed.is_valid(&q), "{q:?}");
            assert!(world.exact.is_valid(&q), "{q:?}");
            states += 1;
        } else if confirmed.is_valid(&q) {
            states_flagged += 1;
        }
        if !confirmed.is_valid(&q) {
            continue;
        }
        for _ in 0..3 {
            let b = step_within_limits(&chain, &q, &random_offset(chain.dof(), 0.4, &mut rng));
            if spheres.is_motion_valid(&q, &b) {
                assert!(confirmed.is_motion_valid(&q, &b), "{q:?} -> {b:?}");
                assert!(
                    world.exact.check_path(&[q.clone(), b.clone()], res).is_ok(),
                    "{q:?} -> {b:?}"
                );
                motions += 1;
            } else if confirmed.is_motion_valid(&q, &b) {
                motions_flagged += 1;
            }
        }
    }
    println!(
        "spheres alone: {states} states and {motions} motions passed; {states_flagged} states and \
         {motions_flagged} motions only the exact checker passes"
    );
    assert!(states >= 40 && motions >= 40, "{states} {motions}");
}

#[test]
fn the_generator_revalidates_at_the_planning_resolution_and_never_disagrees() {
    let ctx = DemoContext::builtin("pick_and_place", "ar", 0).unwrap();
    let scene = Scene::embedded("pick_and_place").unwrap();
    let world = World::new(&ctx.robot, &ctx.chain, &scene, None).unwrap();
    let planning = world.planning_validator();
    let new_generator = || {
        Generator::new(
            &ctx.chain,
            &ctx.demo,
            &planning,
            &world.exact,
            GenerateOptions::default(),
        )
        .unwrap()
    };
    let generator = new_generator();
    assert_eq!(
        generator.revalidation_resolution_rad(),
        planning.resolution_rad()
    );
    let batch = generator.batch(5, 0..8);
    let ok = batch.iter().filter(|(_, r)| r.is_ok()).count();
    let failures: Vec<(u64, &FailureReason)> = batch
        .iter()
        .filter_map(|(i, r)| r.as_ref().err().map(|e| (*i, e)))
        .collect();
    assert!(ok >= 4, "{failures:?}");
    for (i, e) in &failures {
        assert!(
            !matches!(e, FailureReason::ExactCheck { .. }),
            "candidate {i}: {e}"
        );
    }
    // The same with the spheres alone growing each segment's trees first.
    let first = planning.spheres_only();
    let staged = new_generator().with_first_stage(&first).unwrap();
    let batch = staged.batch(5, 0..8);
    assert!(batch.iter().filter(|(_, r)| r.is_ok()).count() >= 4);
    for (i, r) in &batch {
        if let Err(e) = r {
            assert!(
                !matches!(e, FailureReason::ExactCheck { .. }),
                "staged candidate {i}: {e}"
            );
        }
    }
    // A first stage for another group is an error.
    let torso = arm_with_torso(&ctx.robot);
    let other = World::new(&ctx.robot, &torso, &scene, None).unwrap();
    let other_planning = other.planning_validator();
    let other_first = other_planning.spheres_only();
    let err = new_generator()
        .with_first_stage(&other_first)
        .err()
        .unwrap();
    assert!(err.to_string().contains("another group"), "{err}");
    // A coarser planning validator (the spheres alone at 0.05 rad) is
    // re-validated at the exact checker's finer resolution, not its own.
    let coarse = Generator::new(
        &ctx.chain,
        &ctx.demo,
        &world.fast,
        &world.exact,
        GenerateOptions::default(),
    )
    .unwrap();
    assert_eq!(
        coarse.revalidation_resolution_rad(),
        world.exact.motion_resolution_rad()
    );
}

/// The exact checker remembers, per thread, the axes along which GJK found
/// each pair of shapes apart, and tries them first at the next
/// configuration. Those are hints: along walks of 0.005 rad steps through
/// contacts in the cluttered scene (and at bisected contact boundaries, each
/// side checked right after the other), `first_contact` answers as
/// `contacts`, which remembers nothing, and as a fresh thread checking the
/// same configurations in reverse order.
#[test]
fn remembered_separating_axes_never_change_an_answer() {
    let robot = fetch();
    let chain = arm_with_torso(&robot);
    let scene = cluttered_scene();
    let exact = ExactChecker::new(
        &robot,
        &chain,
        &scene,
        AllowedCollisionMatrix::fetch().unwrap(),
    )
    .unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(17);
    let mut sequence: Vec<Vec<f64>> = Vec::new();
    let (mut free, mut contact, mut boundaries) = (0, 0, 0);
    for walk in 0..60 {
        let start = if walk % 3 == 0 {
            TUCK.to_vec()
        } else {
            common::random_q(&chain, &mut rng)
        };
        let d = random_offset(chain.dof(), 0.005, &mut rng);
        let mut q = start;
        let mut last: Option<(Vec<f64>, bool)> = None;
        for _ in 0..200 {
            let hit = exact.first_contact(&q).is_some();
            assert_eq!(hit, !exact.contacts(&q).is_empty(), "walk {walk} at {q:?}");
            sequence.push(q.clone());
            if hit {
                contact += 1
            } else {
                free += 1
            }
            if let Some((p, was)) = &last
                && *was != hit
            {
                let valid = |x: &[f64]| exact.contacts(x).is_empty();
                let (f, h) = if hit {
                    bisect(&valid, p, &q)
                } else {
                    bisect(&valid, &q, p)
                };
                for x in [&f, &h, &f, &h] {
                    assert_eq!(
                        exact.first_contact(x).is_some(),
                        !valid(x),
                        "boundary {x:?}"
                    );
                    sequence.push(x.to_vec());
                }
                boundaries += 1;
            }
            last = Some((q.clone(), hit));
            q = step_within_limits(&chain, &q, &d);
        }
    }
    println!("axes: {free} free, {contact} in contact, {boundaries} boundaries");
    assert!(free > 1000 && contact > 1000 && boundaries > 20);
    let here: Vec<bool> = sequence.iter().map(|q| exact.is_valid(q)).collect();
    let there: Vec<bool> = std::thread::scope(|s| {
        s.spawn(|| {
            let mut v: Vec<bool> = sequence.iter().rev().map(|q| exact.is_valid(q)).collect();
            v.reverse();
            v
        })
        .join()
        .unwrap()
    });
    assert_eq!(here, there);
}
