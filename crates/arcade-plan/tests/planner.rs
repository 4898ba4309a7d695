//! Planner tests on toy configuration spaces: boxes and spheres in 2-D, 3-D
//! and 7-D, a narrow passage, an enclosed goal, invalid inputs, determinism,
//! shortcutting, smoothing, and time parameterisation checked numerically.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use std::f64::consts::PI;
use std::time::Duration;

use arcade_core::robot::JointLimits;
use arcade_plan::StateValidator;
use arcade_plan::planner::{
    BlendOptions, Bounds, DynamicDomain, InvalidState, JointPath, LazyPhases, PlanError, PlanStats,
    Planner, PlannerOptions, ShortcutOptions, SmoothOptions, TimingLimits, parameterize_blended,
    parameterize_trapezoidal, remove_redundant_vertices, shortcut, smooth,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A closed obstacle in configuration space.
#[derive(Clone, Debug)]
enum Obstacle {
    Sphere { center: Vec<f64>, radius: f64 },
    Box { lower: Vec<f64>, upper: Vec<f64> },
}

impl Obstacle {
    fn contains(&self, q: &[f64]) -> bool {
        match self {
            Obstacle::Sphere { center, radius } => dist2(q, center) <= radius * radius,
            Obstacle::Box { lower, upper } => q
                .iter()
                .zip(lower.iter().zip(upper))
                .all(|(v, (lo, hi))| v >= lo && v <= hi),
        }
    }

    /// Exact: whether the segment a-b touches the obstacle.
    fn hits_segment(&self, a: &[f64], b: &[f64]) -> bool {
        match self {
            Obstacle::Sphere { center, radius } => {
                let ab: Vec<f64> = a.iter().zip(b).map(|(x, y)| y - x).collect();
                let ac: Vec<f64> = a.iter().zip(center).map(|(x, c)| c - x).collect();
                let l2: f64 = ab.iter().map(|d| d * d).sum();
                let t = if l2 > 0.0 {
                    (ab.iter().zip(&ac).map(|(u, v)| u * v).sum::<f64>() / l2).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                let p: Vec<f64> = a.iter().zip(&ab).map(|(x, d)| x + t * d).collect();
                dist2(&p, center) <= radius * radius
            }
            Obstacle::Box { lower, upper } => {
                let (mut t0, mut t1) = (0.0_f64, 1.0_f64);
                for i in 0..a.len() {
                    let d = b[i] - a[i];
                    if d.abs() < 1e-300 {
                        if a[i] < lower[i] || a[i] > upper[i] {
                            return false;
                        }
                    } else {
                        let (mut u, mut v) = ((lower[i] - a[i]) / d, (upper[i] - a[i]) / d);
                        if u > v {
                            std::mem::swap(&mut u, &mut v);
                        }
                        t0 = t0.max(u);
                        t1 = t1.min(v);
                        if t0 > t1 {
                            return false;
                        }
                    }
                }
                true
            }
        }
    }
}

/// A configuration space with obstacles and exact motion checks.
struct World {
    dof: usize,
    obstacles: Vec<Obstacle>,
}

impl StateValidator for World {
    fn dof(&self) -> usize {
        self.dof
    }
    fn is_valid(&self, q: &[f64]) -> bool {
        !self.obstacles.iter().any(|o| o.contains(q))
    }
    fn is_motion_valid(&self, a: &[f64], b: &[f64]) -> bool {
        !self.obstacles.iter().any(|o| o.hits_segment(a, b))
    }
}

fn dist2(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum()
}

fn cube(dof: usize, half: f64) -> Bounds {
    Bounds::new(vec![-half; dof], vec![half; dof]).unwrap()
}

/// The toy worlds' options: range 0.3 throughout (no opening: at 0.5 the
/// narrow passage's staged plans need more than the first stage's 5000
/// iterations for some seeds).
fn options(seed: u64) -> PlannerOptions {
    PlannerOptions {
        seed,
        range: 0.3,
        opening_iterations: 0,
        time_limit: None,
        ..PlannerOptions::default()
    }
}

/// A wall at x in [-0.1, 0.1] across y in [-1, 1] with a gap at y in
/// [0.4, 0.45].
fn narrow_passage() -> World {
    World {
        dof: 2,
        obstacles: vec![
            Obstacle::Box {
                lower: vec![-0.1, -1.0],
                upper: vec![0.1, 0.4],
            },
            Obstacle::Box {
                lower: vec![-0.1, 0.45],
                upper: vec![0.1, 1.0],
            },
        ],
    }
}

/// Random spheres in [-pi, pi]^dof.
fn spheres(dof: usize, count: usize, radius: f64, seed: u64) -> World {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let obstacles = (0..count)
        .map(|_| Obstacle::Sphere {
            center: (0..dof).map(|_| rng.random_range(-2.5..2.5)).collect(),
            radius,
        })
        .collect();
    World { dof, obstacles }
}

/// A valid start and goal whose direct edge is blocked.
fn blocked_pair(world: &World, bounds: &Bounds, seed: u64) -> (Vec<f64>, Vec<f64>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut sample = || -> Vec<f64> {
        loop {
            let q: Vec<f64> = bounds
                .lower()
                .iter()
                .zip(bounds.upper())
                .map(|(lo, hi)| rng.random_range(*lo..*hi))
                .collect();
            if world.is_valid(&q) {
                return q;
            }
        }
    };
    loop {
        let (a, b) = (sample(), sample());
        if !world.is_motion_valid(&a, &b) {
            return (a, b);
        }
    }
}

/// The independent check of a returned path: exact end points, inside the
/// bounds, every edge collision-free at a fine resolution.
fn assert_path_valid(
    path: &JointPath,
    world: &World,
    bounds: &Bounds,
    start: &[f64],
    goal: &[f64],
) {
    assert!(path.len() >= 2);
    assert_eq!(
        path.first().unwrap(),
        start,
        "the path starts at the start exactly"
    );
    assert_eq!(
        path.last().unwrap(),
        goal,
        "the path ends at the goal exactly"
    );
    for q in path.waypoints() {
        assert!(bounds.contains(q, 1e-9), "waypoint {q:?} out of bounds");
    }
    let resolution = 1e-3;
    for (a, b) in path.waypoints().zip(path.waypoints().skip(1)) {
        let steps = (dist2(a, b).sqrt() / resolution).ceil().max(1.0) as usize;
        for k in 0..=steps {
            let t = k as f64 / steps as f64;
            let q: Vec<f64> = a.iter().zip(b).map(|(x, y)| x + t * (y - x)).collect();
            assert!(
                world.is_valid(&q),
                "edge {a:?} -> {b:?} collides at t = {t}"
            );
        }
    }
}

#[test]
fn free_space_takes_the_direct_edge() {
    let world = World {
        dof: 2,
        obstacles: vec![],
    };
    let bounds = cube(2, 1.0);
    let mut planner = Planner::new(bounds.clone(), options(0)).unwrap();
    let (start, goal) = ([-0.9, -0.9], [0.9, 0.8]);
    let solution = planner.plan(&start, &goal, &world).unwrap();
    assert!(solution.stats.direct);
    assert_eq!(solution.path.as_flat(), &[-0.9, -0.9, 0.9, 0.8]);
    assert_path_valid(&solution.path, &world, &bounds, &start, &goal);
}

#[test]
fn narrow_passage_2d() {
    let world = narrow_passage();
    let bounds = cube(2, 1.0);
    let (start, goal) = ([-0.8, -0.5], [0.8, -0.5]);
    for seed in 0..20 {
        let mut planner = Planner::new(bounds.clone(), options(seed)).unwrap();
        let solution = planner.plan(&start, &goal, &world).unwrap();
        assert!(!solution.stats.direct);
        assert!(solution.stats.iterations > 0);
        assert_path_valid(&solution.path, &world, &bounds, &start, &goal);
        // It went through the gap.
        assert!(solution.path.waypoints().any(|q| q[1] > 0.4));
    }
}

/// Valid configurations between which no motion is valid, recording each
/// motion checked (its two ends).
struct NoMotion {
    motions: std::sync::Mutex<Vec<[f64; 4]>>,
}

impl StateValidator for NoMotion {
    fn dof(&self) -> usize {
        2
    }
    fn is_valid(&self, _: &[f64]) -> bool {
        true
    }
    fn is_motion_valid(&self, a: &[f64], b: &[f64]) -> bool {
        if let Ok(mut m) = self.motions.lock() {
            m.push([a[0], a[1], b[0], b[1]]);
        }
        false
    }
}

/// The motions checked in `iterations` iterations on [`NoMotion`] in the
/// square [-1, 1]^2 from (-0.5, -0.5) to (0.5, 0.5).
fn motions_without_any_valid(
    iterations: usize,
    dynamic_domain: Option<DynamicDomain>,
) -> Vec<[f64; 4]> {
    let validator = NoMotion {
        motions: Vec::new().into(),
    };
    let opts = PlannerOptions {
        max_iterations: iterations,
        dynamic_domain,
        ..options(5)
    };
    let mut planner = Planner::new(cube(2, 1.0), opts).unwrap();
    let err = planner
        .plan(&[-0.5, -0.5], &[0.5, 0.5], &validator)
        .unwrap_err();
    assert!(
        matches!(
            err,
            PlanError::IterationCap {
                start_tree_nodes: 1,
                goal_tree_nodes: 1,
                ..
            }
        ),
        "{err:?}"
    );
    validator.motions.into_inner().unwrap()
}

#[test]
fn dynamic_domains_skip_samples_outside_a_failed_nodes_radius() {
    // Every extension fails, so each tree is its root. Plain RRT-Connect
    // checks one motion per iteration (plus the direct edge), towards
    // samples anywhere in the square. With dynamic domains each root's first
    // failure bounds its domain to a disc of radius 0.05 (alpha 0: it stays
    // so), and after it a motion is only checked towards a sample within the
    // disc; its samples are then drawn in the disc's bounding square, where
    // the disc's share is pi / 4, so nearly every iteration finds one within
    // its 100 tries.
    let n = 4000;
    let length = |m: &[f64; 4]| (m[2] - m[0]).hypot(m[3] - m[1]);
    let plain = motions_without_any_valid(n, None);
    assert_eq!(plain.len(), n + 1);
    assert!(plain.iter().filter(|m| length(m) > 0.05).count() > n * 9 / 10);
    let r = 0.05;
    let dd = DynamicDomain {
        radius: r,
        alpha: 0.0,
        min_radius: r,
    };
    let motions = motions_without_any_valid(n, Some(dd));
    // The direct edge and each root's first extension are the only longer
    // motions.
    let long = motions.iter().filter(|m| length(m) > r).count();
    assert!(long <= 3, "{long} motions longer than the radius");
    let p = std::f64::consts::PI / 4.0;
    let expected = 3.0 + (n - 2) as f64 * (1.0 - (1.0 - p).powi(100));
    assert!(
        (motions.len() as f64 - expected).abs() < 2.0,
        "{} motion checks, {expected:.0} expected",
        motions.len()
    );
    // The targets are uniform within the disc, as uniform samples of the
    // whole square that land in it are: a mean distance of 2r/3 (standard
    // deviation r / sqrt(18) per motion, 2e-4 for the mean of 4000) and a
    // mean offset of zero along each axis (r / 2 per motion: 4e-4).
    let inner: Vec<&[f64; 4]> = motions.iter().filter(|m| length(m) <= r).collect();
    let count = inner.len() as f64;
    assert!(count > (n - 10) as f64);
    let mean = inner.iter().map(|m| length(m)).sum::<f64>() / count;
    assert!((mean - 2.0 * r / 3.0).abs() < 1e-3, "mean distance {mean}");
    for axis in 0..2 {
        let offset = inner.iter().map(|m| m[axis + 2] - m[axis]).sum::<f64>() / count;
        assert!(
            offset.abs() < 2e-3,
            "mean offset {offset} along axis {axis}"
        );
    }
}

#[test]
fn spheres_3d_and_7d() {
    for (dof, count, radius) in [(3, 12, 0.8), (7, 10, 1.4)] {
        let world = spheres(dof, count, radius, dof as u64);
        let bounds = cube(dof, PI);
        let mut planner = Planner::new(bounds.clone(), options(1)).unwrap();
        for problem in 0..10 {
            let (start, goal) = blocked_pair(&world, &bounds, 100 + problem);
            let solution = planner.plan(&start, &goal, &world).unwrap();
            assert!(!solution.stats.direct);
            assert_path_valid(&solution.path, &world, &bounds, &start, &goal);
        }
    }
}

#[test]
fn same_seed_same_path_and_the_planner_is_reusable() {
    let world = spheres(7, 10, 1.4, 7);
    let bounds = cube(7, PI);
    let (start, goal) = blocked_pair(&world, &bounds, 5);
    let mut planner = Planner::new(bounds.clone(), options(42)).unwrap();
    let first = planner.plan(&start, &goal, &world).unwrap();
    // Another problem in between must not leak state into the next plan.
    let (s2, g2) = blocked_pair(&world, &bounds, 6);
    planner.plan(&s2, &g2, &world).unwrap();
    let mut path = JointPath::from_flat(7, vec![]).unwrap();
    let stats = planner.plan_into(&start, &goal, &world, &mut path).unwrap();
    assert_eq!(first.path, path);
    assert_eq!(first.stats.iterations, stats.iterations);
    let mut fresh = Planner::new(bounds.clone(), options(42)).unwrap();
    assert_eq!(fresh.plan(&start, &goal, &world).unwrap().path, first.path);
    // Other seeds give other paths.
    let others: Vec<JointPath> = (0..5)
        .map(|seed| {
            planner.set_seed(1000 + seed);
            planner.plan(&start, &goal, &world).unwrap().path
        })
        .collect();
    assert!(others.iter().any(|p| *p != first.path));
}

/// A 2-D box obstacle.
fn wall(lower: [f64; 2], upper: [f64; 2]) -> Obstacle {
    Obstacle::Box {
        lower: lower.to_vec(),
        upper: upper.to_vec(),
    }
}

/// A goal inside a closed square ring of boxes.
fn enclosed_goal() -> World {
    World {
        dof: 2,
        obstacles: vec![
            wall([0.2, 0.2], [0.8, 0.3]),
            wall([0.2, 0.7], [0.8, 0.8]),
            wall([0.2, 0.2], [0.3, 0.8]),
            wall([0.7, 0.2], [0.8, 0.8]),
        ],
    }
}

#[test]
fn enclosed_goal_hits_the_iteration_cap() {
    let world = enclosed_goal();
    let opts = PlannerOptions {
        max_iterations: 2000,
        ..options(3)
    };
    let mut planner = Planner::new(cube(2, 1.0), opts).unwrap();
    let err = planner
        .plan(&[-0.5, -0.5], &[0.5, 0.5], &world)
        .unwrap_err();
    match err {
        PlanError::IterationCap {
            iterations,
            start_tree_nodes,
            goal_tree_nodes,
            ..
        } => {
            assert_eq!(iterations, 2000);
            // Both trees grew (balanced: the trapped goal tree most).
            assert!(start_tree_nodes > 10, "{start_tree_nodes}");
            assert!(goal_tree_nodes > 10, "{goal_tree_nodes}");
        }
        other => panic!("expected IterationCap, got {other:?}"),
    }
    assert!(err.to_string().contains("2000 iterations"), "{err}");
}

/// Tree sizes when `enclosed_goal` hits a 2000-iteration cap.
fn enclosed_tree_sizes(seed: u64, balance_trees: bool) -> (usize, usize) {
    let opts = PlannerOptions {
        max_iterations: 2000,
        balance_trees,
        ..options(seed)
    };
    let mut planner = Planner::new(cube(2, 1.0), opts).unwrap();
    match planner.plan(&[-0.5, -0.5], &[0.5, 0.5], &enclosed_goal()) {
        Err(PlanError::IterationCap {
            start_tree_nodes,
            goal_tree_nodes,
            ..
        }) => (start_tree_nodes, goal_tree_nodes),
        other => panic!("expected IterationCap, got {other:?}"),
    }
}

#[test]
fn balanced_trees_extend_the_smaller_tree() {
    for seed in 0..5 {
        let (start_turns, goal_turns) = enclosed_tree_sizes(seed, false);
        let (start_balanced, goal_balanced) = enclosed_tree_sizes(seed, true);
        // The trapped goal tree is the smaller one: balanced, it is extended
        // in (nearly) every iteration, not every other one, and the start
        // tree grows only by connecting towards it.
        assert!(goal_turns < start_turns, "seed {seed}");
        assert!(
            goal_balanced > goal_turns,
            "seed {seed}: goal tree {goal_balanced} balanced vs {goal_turns} taking turns"
        );
        assert!(
            start_balanced < start_turns,
            "seed {seed}: start tree {start_balanced} balanced vs {start_turns} taking turns"
        );
    }
}

#[test]
fn enclosed_goal_times_out() {
    let world = enclosed_goal();
    let opts = PlannerOptions {
        max_iterations: usize::MAX,
        time_limit: Some(Duration::from_millis(20)),
        ..options(3)
    };
    let mut planner = Planner::new(cube(2, 1.0), opts).unwrap();
    match planner.plan(&[-0.5, -0.5], &[0.5, 0.5], &world) {
        Err(PlanError::Timeout {
            elapsed,
            iterations,
            start_tree_nodes,
            ..
        }) => {
            assert!(elapsed >= Duration::from_millis(20));
            assert!(iterations > 0);
            assert!(start_tree_nodes > 1);
        }
        other => panic!("expected Timeout, got {other:?}"),
    }
}

#[test]
fn invalid_start_and_goal_are_their_own_errors() {
    let world = narrow_passage();
    let mut planner = Planner::new(cube(2, 1.0), options(0)).unwrap();
    let free = [-0.8, -0.5];
    let in_wall = [0.0, 0.0];
    assert_eq!(
        planner.plan(&in_wall, &free, &world).unwrap_err(),
        PlanError::InvalidStart(InvalidState::InCollision)
    );
    assert_eq!(
        planner.plan(&free, &in_wall, &world).unwrap_err(),
        PlanError::InvalidGoal(InvalidState::InCollision)
    );
    match planner.plan(&[-0.8, 1.5], &free, &world).unwrap_err() {
        PlanError::InvalidStart(InvalidState::OutOfBounds {
            joint,
            value,
            upper,
            ..
        }) => {
            assert_eq!((joint, value, upper), (1, 1.5, 1.0));
        }
        other => panic!("{other:?}"),
    }
    assert!(matches!(
        planner.plan(&free, &[-1.5, 0.0], &world).unwrap_err(),
        PlanError::InvalidGoal(InvalidState::OutOfBounds { joint: 0, .. })
    ));
    // Within the tolerance (MotionBenchMaker overshoots +-pi by 2.5e-6).
    let just_over = [-1.0 - 2.5e-6, -0.5];
    let solution = planner.plan(&just_over, &free, &world).unwrap();
    assert_eq!(solution.path.first().unwrap(), &just_over);
    assert_eq!(
        planner.plan(&[0.0], &free, &world).unwrap_err(),
        PlanError::DimensionMismatch {
            what: "the start configuration",
            expected: 2,
            found: 1
        }
    );
    assert!(matches!(
        planner.plan(&free, &[f64::NAN, 0.0], &world).unwrap_err(),
        PlanError::NonFinite { joint: 0, .. }
    ));
    let world_3d = World {
        dof: 3,
        obstacles: vec![],
    };
    assert!(matches!(
        planner.plan(&free, &free, &world_3d).unwrap_err(),
        PlanError::DimensionMismatch {
            what: "the validator",
            expected: 2,
            found: 3
        }
    ));
}

/// The first `opening_iterations` step by `range * opening_scale`, later
/// ones by `range`: in free space the trees meet within the opening, in
/// edges longer than `range` but none longer than the opening's step;
/// without an opening no edge is longer than `range`.
#[test]
fn the_opening_steps_by_its_own_range() {
    let free = World {
        dof: 2,
        obstacles: vec![],
    };
    let (start, goal) = ([-1.8, -1.8], [1.8, 1.8]);
    let longest = |opening_iterations: usize| {
        let o = PlannerOptions {
            try_direct: false,
            range: 0.3,
            opening_scale: 3.0,
            opening_iterations,
            time_limit: None,
            ..PlannerOptions::default()
        };
        let mut planner = Planner::new(cube(2, 2.0), o).unwrap();
        let sol = planner.plan(&start, &goal, &free).unwrap();
        let w: Vec<&[f64]> = sol.path.waypoints().collect();
        w.windows(2)
            .map(|e| dist2(e[0], e[1]).sqrt())
            .fold(0.0, f64::max)
    };
    let opened = longest(150);
    assert!(opened > 0.3 + 1e-9 && opened <= 0.9 + 1e-9, "{opened}");
    let plain = longest(0);
    assert!(plain <= 0.3 + 1e-9, "{plain}");
}

#[test]
fn bad_options_and_bounds_are_errors() {
    let bad_range = PlannerOptions {
        range: 0.0,
        ..PlannerOptions::default()
    };
    assert!(matches!(
        Planner::new(cube(2, 1.0), bad_range),
        Err(PlanError::InvalidOption { name: "range", .. })
    ));
    for (range, tolerance) in [(1e-5, 0.0), (f64::NAN, 0.0), (0.1, -1.0), (0.1, f64::NAN)] {
        let o = PlannerOptions {
            range,
            bounds_tolerance: tolerance,
            ..PlannerOptions::default()
        };
        assert!(matches!(
            Planner::new(cube(2, 1.0), o),
            Err(PlanError::InvalidOption { .. })
        ));
    }
    for opening_scale in [0.0, -1.0, f64::NAN, f64::INFINITY, 1e-5] {
        let o = PlannerOptions {
            opening_scale,
            ..PlannerOptions::default()
        };
        assert!(matches!(
            Planner::new(cube(2, 1.0), o),
            Err(PlanError::InvalidOption {
                name: "opening_scale",
                ..
            })
        ));
    }
    let mut planner = Planner::new(cube(2, 1.0), PlannerOptions::default()).unwrap();
    let bad = PlannerOptions {
        range: -1.0,
        ..PlannerOptions::default()
    };
    assert!(planner.set_options(bad).is_err());
    assert_eq!(planner.options().range, PlannerOptions::default().range);
    for (radius, alpha, min_radius) in [
        (0.0, 1e-4, 0.0),
        (f64::NAN, 1e-4, 1.0),
        (2.0, -0.1, 1.0),
        (2.0, 1.0, 1.0),
        (2.0, 1e-4, 3.0),
        (2.0, 1e-4, 0.0),
    ] {
        let o = PlannerOptions {
            dynamic_domain: Some(DynamicDomain {
                radius,
                alpha,
                min_radius,
            }),
            ..PlannerOptions::default()
        };
        let err = Planner::new(cube(2, 1.0), o).unwrap_err();
        assert!(
            matches!(err, PlanError::InvalidOption { name, .. } if name.starts_with("dynamic_domain.")),
            "{radius} {alpha} {min_radius}: {err:?}"
        );
    }
    assert!(matches!(
        Bounds::new(vec![0.0, 1.0], vec![1.0, 0.5]),
        Err(PlanError::InvalidBounds { joint: 1, .. })
    ));
    assert!(Bounds::new(vec![], vec![]).is_err());
    assert!(Bounds::new(vec![0.0], vec![f64::INFINITY]).is_err());
}

#[test]
fn continuous_joints_are_bounded_to_pi() {
    let revolute = JointLimits {
        lower: -1.0,
        upper: 2.0,
        velocity: 1.0,
        effort: 1.0,
        acceleration: Some(3.0),
    };
    let continuous = JointLimits {
        lower: f64::NEG_INFINITY,
        upper: f64::INFINITY,
        velocity: 2.0,
        effort: 1.0,
        acceleration: None,
    };
    let bounds = Bounds::from_joint_limits([&revolute, &continuous]).unwrap();
    assert_eq!(bounds.lower(), &[-1.0, -PI]);
    assert_eq!(bounds.upper(), &[2.0, PI]);
    let limits = TimingLimits::from_joint_limits([&revolute, &continuous], 5.0, 0.5).unwrap();
    assert_eq!(limits.max_velocity(), &[0.5, 1.0]);
    assert_eq!(limits.max_acceleration(), &[1.5, 2.5]);
}

#[test]
fn shortcut_shortens_and_keeps_every_edge_valid() {
    for (dof, count, radius) in [(2, 10, 0.5), (7, 10, 1.4)] {
        let world = spheres(dof, count, radius, 11 + dof as u64);
        let bounds = cube(dof, PI);
        let mut planner = Planner::new(bounds.clone(), options(9)).unwrap();
        for problem in 0..5 {
            let (start, goal) = blocked_pair(&world, &bounds, 200 + problem);
            let raw = planner.plan(&start, &goal, &world).unwrap().path;
            let opts = ShortcutOptions {
                attempts: 200,
                seed: problem,
                ..ShortcutOptions::default()
            };
            let mut short = raw.clone();
            shortcut(&mut short, &world, &opts).unwrap();
            assert!(short.length() <= raw.length() + 1e-9);
            assert!(short.len() <= raw.len());
            assert_path_valid(&short, &world, &bounds, &start, &goal);
            // Seeded.
            let mut again = raw.clone();
            shortcut(&mut again, &world, &opts).unwrap();
            assert_eq!(again, short);
            let mut pruned = short.clone();
            remove_redundant_vertices(&mut pruned, &world).unwrap();
            assert_path_valid(&pruned, &world, &bounds, &start, &goal);

            let mut smoothed = short.clone();
            smooth(&mut smoothed, &world, &SmoothOptions::default()).unwrap();
            assert_path_valid(&smoothed, &world, &bounds, &start, &goal);
            assert!(smoothed.length() <= short.length() + 1e-9);
        }
    }
}

#[test]
fn remove_redundant_vertices_on_a_known_path() {
    let world = narrow_passage();
    // A detour through the gap with collinear and removable points.
    let mut path = JointPath::from_waypoints(
        2,
        [
            [-0.8, -0.5],
            [-0.5, 0.0],
            [-0.3, 0.425],
            [0.3, 0.425],
            [0.5, 0.0],
            [0.8, -0.5],
        ],
    )
    .unwrap();
    let removed = remove_redundant_vertices(&mut path, &world).unwrap();
    assert!(removed >= 2, "removed {removed}: {path:?}");
    assert_path_valid(&path, &world, &cube(2, 1.0), &[-0.8, -0.5], &[0.8, -0.5]);
    let wrong = World {
        dof: 3,
        obstacles: vec![],
    };
    assert!(shortcut(&mut path, &wrong, &ShortcutOptions::default()).is_err());
}

/// Distance from `q` to the nearest segment of `path`.
fn distance_to_path(path: &JointPath, q: &[f64]) -> f64 {
    path.waypoints()
        .zip(path.waypoints().skip(1))
        .map(|(a, b)| {
            let ab: Vec<f64> = a.iter().zip(b).map(|(x, y)| y - x).collect();
            let l2: f64 = ab.iter().map(|d| d * d).sum();
            let t = if l2 > 0.0 {
                (ab.iter()
                    .zip(q.iter().zip(a))
                    .map(|(d, (v, x))| d * (v - x))
                    .sum::<f64>()
                    / l2)
                    .clamp(0.0, 1.0)
            } else {
                0.0
            };
            let p: Vec<f64> = a.iter().zip(&ab).map(|(x, d)| x + t * d).collect();
            dist2(&p, q).sqrt()
        })
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn trajectory_respects_the_limits_and_stays_on_the_path() {
    let cases: Vec<(World, Bounds, Vec<f64>, Vec<f64>)> = {
        let np = narrow_passage();
        let s7 = spheres(7, 10, 1.4, 21);
        let b7 = cube(7, PI);
        let (s, g) = blocked_pair(&s7, &b7, 3);
        vec![
            (np, cube(2, 1.0), vec![-0.8, -0.5], vec![0.8, -0.5]),
            (s7, b7, s, g),
        ]
    };
    for (world, bounds, start, goal) in cases {
        let dof = world.dof;
        let mut planner = Planner::new(bounds.clone(), options(5)).unwrap();
        let mut path = planner.plan(&start, &goal, &world).unwrap().path;
        shortcut(&mut path, &world, &ShortcutOptions::default()).unwrap();
        let vmax: Vec<f64> = (0..dof).map(|j| 0.5 + 0.25 * j as f64).collect();
        let amax: Vec<f64> = (0..dof).map(|j| 2.0 - 0.2 * j as f64).collect();
        let limits = TimingLimits::new(vmax.clone(), amax.clone()).unwrap();
        let timed = parameterize_trapezoidal(&path, &limits).unwrap();
        assert!(timed.duration() > 0.0);
        // At rest at every waypoint, exactly on it.
        let (mut p, mut v) = (vec![0.0; dof], vec![0.0; dof]);
        for (t, w) in timed.waypoint_times().zip(path.waypoints()) {
            timed.sample(t, &mut p, &mut v).unwrap();
            for (x, y) in p.iter().zip(w) {
                assert!((x - y).abs() < 1e-9);
            }
            assert!(v.iter().all(|x| x.abs() < 1e-9));
        }

        for rate in [100.0, 33.0] {
            let traj = timed.resample(rate).unwrap();
            let n = traj.len();
            assert!(n >= 3);
            let times = traj.times();
            assert_eq!(times[0], 0.0);
            assert_eq!(times[n - 1], timed.duration());
            assert!(
                times
                    .windows(2)
                    .all(|w| w[1] > w[0] && w[1] - w[0] <= 1.0 / rate + 1e-12)
            );
            assert_eq!(traj.position(0).unwrap(), &start[..]);
            assert_eq!(traj.position(n - 1).unwrap(), &goal[..]);
            for i in 0..n {
                let q = traj.position(i).unwrap();
                assert!(distance_to_path(&path, q) < 1e-9, "sample {i} off the path");
                for (j, vj) in traj.velocity(i).unwrap().iter().enumerate() {
                    assert!(vj.abs() <= vmax[j] * (1.0 + 1e-9), "reported velocity");
                }
            }
            // The straight segments between samples are valid too.
            for i in 1..n {
                assert!(
                    world.is_motion_valid(traj.position(i - 1).unwrap(), traj.position(i).unwrap())
                );
            }
            // Finite differences: velocity and acceleration within limits.
            for i in 1..n {
                let dt = times[i] - times[i - 1];
                let (a, b) = (traj.position(i - 1).unwrap(), traj.position(i).unwrap());
                for j in 0..dof {
                    let fd = (b[j] - a[j]) / dt;
                    assert!(
                        fd.abs() <= vmax[j] * (1.0 + 1e-6) + 1e-9,
                        "velocity {fd} > {}",
                        vmax[j]
                    );
                }
            }
            for i in 1..n - 1 {
                let (t0, t1, t2) = (times[i - 1], times[i], times[i + 1]);
                let (a, b, c) = (
                    traj.position(i - 1).unwrap(),
                    traj.position(i).unwrap(),
                    traj.position(i + 1).unwrap(),
                );
                for j in 0..dof {
                    let acc =
                        2.0 * ((c[j] - b[j]) / (t2 - t1) - (b[j] - a[j]) / (t1 - t0)) / (t2 - t0);
                    assert!(
                        acc.abs() <= amax[j] * (1.0 + 1e-6) + 1e-6,
                        "acceleration {acc} > {}",
                        amax[j]
                    );
                }
                // The reported velocity agrees with the positions.
                for j in 0..dof {
                    let central = (c[j] - a[j]) / (t2 - t0);
                    let reported = traj.velocity(i).unwrap()[j];
                    assert!((central - reported).abs() <= amax[j] * (t2 - t0) + 1e-9);
                }
            }
            // Some joint reaches a limit: the profile is not needlessly slow.
            let peak_ratio = (0..n)
                .flat_map(|i| {
                    let v = traj.velocity(i).unwrap().to_vec();
                    (0..dof).map(move |j| v[j].abs() / (0.5 + 0.25 * j as f64))
                })
                .fold(0.0, f64::max);
            assert!(peak_ratio > 0.5, "peak velocity ratio {peak_ratio}");
        }
    }
}

#[test]
fn time_parameterisation_edge_cases() {
    let limits = TimingLimits::uniform(2, 1.0, 1.0).unwrap();
    let empty = JointPath::from_flat(2, vec![]).unwrap();
    assert_eq!(
        parameterize_trapezoidal(&empty, &limits).unwrap_err(),
        PlanError::EmptyPath
    );
    let still = JointPath::from_flat(2, vec![0.5, 0.5, 0.5, 0.5]).unwrap();
    let timed = parameterize_trapezoidal(&still, &limits).unwrap();
    assert_eq!(timed.duration(), 0.0);
    let traj = timed.resample(10.0).unwrap();
    assert_eq!(traj.len(), 1);
    assert_eq!(traj.position(0).unwrap(), &[0.5, 0.5]);
    let free = World {
        dof: 2,
        obstacles: vec![],
    };
    let single = JointPath::from_flat(2, vec![0.5, 0.5]).unwrap();
    for path in [&still, &single] {
        let blended = parameterize_blended(path, &limits, &free, &BlendOptions::default()).unwrap();
        assert_eq!(blended.duration(), 0.0);
        assert_eq!(blended.waypoint_times().count(), path.len());
        let traj = blended.resample(10.0).unwrap();
        assert_eq!(traj.len(), 1);
        assert_eq!(traj.position(0).unwrap(), &[0.5, 0.5]);
    }
    assert_eq!(
        parameterize_blended(&empty, &limits, &free, &BlendOptions::default()).unwrap_err(),
        PlanError::EmptyPath
    );
    // One time per waypoint, repeated waypoints included.
    let repeated = JointPath::from_flat(2, vec![0.0, 0.0, 1.0, 0.0, 1.0, 0.0, 1.0, 1.0]).unwrap();
    let timed_repeated = parameterize_trapezoidal(&repeated, &limits).unwrap();
    let times: Vec<f64> = timed_repeated.waypoint_times().collect();
    assert_eq!(times.len(), 4);
    assert_eq!(times[1], times[2]);
    assert!((timed_repeated.duration() - 4.0).abs() < 1e-12);
    let one_d = TimingLimits::uniform(1, 1.0, 1.0).unwrap();
    assert!(matches!(
        parameterize_trapezoidal(&still, &one_d),
        Err(PlanError::DimensionMismatch { .. })
    ));
    let (mut p, mut v) = ([0.0; 2], [0.0; 1]);
    assert!(timed.sample(0.0, &mut p, &mut v).is_err());
}

/// Counts this thread's heap allocations, to check that plans do not allocate.
mod counting {
    use std::alloc::{GlobalAlloc, Layout, System};
    use std::cell::Cell;

    thread_local! {
        static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
    }

    pub struct Counting;

    fn count() {
        let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
    }

    // SAFETY: forwards to the system allocator unchanged.
    unsafe impl GlobalAlloc for Counting {
        unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
            count();
            // SAFETY: same contract as the caller's.
            unsafe { System.alloc(layout) }
        }
        unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
            // SAFETY: same contract as the caller's.
            unsafe { System.dealloc(ptr, layout) }
        }
        unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
            count();
            // SAFETY: same contract as the caller's.
            unsafe { System.realloc(ptr, layout, new_size) }
        }
    }

    pub fn allocations() -> usize {
        ALLOCATIONS.with(Cell::get)
    }
}

#[global_allocator]
static GLOBAL: counting::Counting = counting::Counting;

/// 7-D spheres with a motion check that does not allocate.
struct FlatSpheres {
    centers: Vec<[f64; 7]>,
    radius2: f64,
}

impl StateValidator for FlatSpheres {
    fn dof(&self) -> usize {
        7
    }
    fn is_valid(&self, q: &[f64]) -> bool {
        self.centers.iter().all(|c| dist2(c, q) > self.radius2)
    }
    fn is_motion_valid(&self, a: &[f64], b: &[f64]) -> bool {
        let mut ab = [0.0; 7];
        for j in 0..7 {
            ab[j] = b[j] - a[j];
        }
        let l2: f64 = ab.iter().map(|d| d * d).sum();
        self.centers.iter().all(|c| {
            let dot: f64 = (0..7).map(|j| ab[j] * (c[j] - a[j])).sum();
            let t = if l2 > 0.0 {
                (dot / l2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let d2: f64 = (0..7).map(|j| (a[j] + t * ab[j] - c[j]).powi(2)).sum();
            d2 > self.radius2
        })
    }
}

#[test]
fn plans_do_not_allocate_after_warm_up() {
    let mut rng = ChaCha8Rng::seed_from_u64(17);
    let world = FlatSpheres {
        centers: (0..10)
            .map(|_| std::array::from_fn(|_| rng.random_range(-2.5..2.5)))
            .collect(),
        radius2: 1.4 * 1.4,
    };
    let bounds = cube(7, PI);
    let reference = spheres_as_world(&world);
    let pairs: Vec<_> = (0..5)
        .map(|k| blocked_pair(&reference, &bounds, 300 + k))
        .collect();
    let opts = PlannerOptions {
        initial_tree_capacity: 16,
        ..options(2)
    };
    let mut planner = Planner::new(bounds, opts).unwrap();
    let mut path = JointPath::from_flat(7, vec![]).unwrap();
    for (s, g) in &pairs {
        planner.plan_into(s, g, &world, &mut path).unwrap();
    }
    let probe = counting::allocations();
    std::hint::black_box(vec![0u8; 64]);
    assert!(counting::allocations() > probe, "the counter counts");
    let before = counting::allocations();
    for (s, g) in &pairs {
        planner.plan_into(s, g, &world, &mut path).unwrap();
    }
    assert_eq!(
        counting::allocations() - before,
        0,
        "plans allocated after warm-up"
    );
}

fn spheres_as_world(world: &FlatSpheres) -> World {
    World {
        dof: 7,
        obstacles: world
            .centers
            .iter()
            .map(|c| Obstacle::Sphere {
                center: c.to_vec(),
                radius: world.radius2.sqrt(),
            })
            .collect(),
    }
}

/// The numerical checks of a resampled trajectory: exact ends, limits by
/// finite differences, every sample and every chord between samples valid.
fn assert_trajectory_ok(
    traj: &arcade_plan::planner::Trajectory,
    world: &World,
    start: &[f64],
    goal: &[f64],
    limits: &TimingLimits,
    rate: f64,
) {
    let (vmax, amax) = (limits.max_velocity(), limits.max_acceleration());
    let dof = traj.dof();
    let n = traj.len();
    let times = traj.times();
    assert_eq!(times[0], 0.0);
    assert!(
        times
            .windows(2)
            .all(|w| w[1] > w[0] && w[1] - w[0] <= 1.0 / rate + 1e-12)
    );
    assert_eq!(traj.position(0).unwrap(), start);
    assert_eq!(traj.position(n - 1).unwrap(), goal);
    assert!(traj.velocity(0).unwrap().iter().all(|v| *v == 0.0));
    assert!(traj.velocity(n - 1).unwrap().iter().all(|v| v.abs() < 1e-9));
    for i in 0..n {
        assert!(
            world.is_valid(traj.position(i).unwrap()),
            "sample {i} in collision"
        );
        for (j, vj) in traj.velocity(i).unwrap().iter().enumerate() {
            assert!(vj.abs() <= vmax[j] * (1.0 + 1e-9), "reported velocity");
        }
    }
    for i in 1..n {
        let (a, b) = (traj.position(i - 1).unwrap(), traj.position(i).unwrap());
        assert!(world.is_motion_valid(a, b), "chord {i} in collision");
        let dt = times[i] - times[i - 1];
        for j in 0..dof {
            let fd = (b[j] - a[j]) / dt;
            assert!(
                fd.abs() <= vmax[j] * (1.0 + 1e-6) + 1e-9,
                "velocity {fd} > {}",
                vmax[j]
            );
        }
    }
    for i in 1..n - 1 {
        let (t0, t1, t2) = (times[i - 1], times[i], times[i + 1]);
        let (a, b, c) = (
            traj.position(i - 1).unwrap(),
            traj.position(i).unwrap(),
            traj.position(i + 1).unwrap(),
        );
        for j in 0..dof {
            let acc = 2.0 * ((c[j] - b[j]) / (t2 - t1) - (b[j] - a[j]) / (t1 - t0)) / (t2 - t0);
            assert!(
                acc.abs() <= amax[j] * (1.0 + 1e-6) + 1e-6,
                "acceleration {acc} > {}",
                amax[j]
            );
            let central = (c[j] - a[j]) / (t2 - t0);
            let reported = traj.velocity(i).unwrap()[j];
            assert!((central - reported).abs() <= amax[j] * (t2 - t0) + 1e-9);
        }
    }
}

#[test]
fn blended_trajectory_respects_the_limits_and_beats_rest_to_rest() {
    let np = narrow_passage();
    let s7 = spheres(7, 10, 1.4, 21);
    let b7 = cube(7, PI);
    let (s, g) = blocked_pair(&s7, &b7, 3);
    let cases = vec![
        (np, cube(2, 1.0), vec![-0.8, -0.5], vec![0.8, -0.5]),
        (s7, b7, s, g),
    ];
    for (world, bounds, start, goal) in cases {
        let dof = world.dof;
        let mut improved = 0;
        for seed in 0..4 {
            let mut planner = Planner::new(bounds.clone(), options(seed)).unwrap();
            let mut path = planner.plan(&start, &goal, &world).unwrap().path;
            shortcut(&mut path, &world, &ShortcutOptions::default()).unwrap();
            let vmax: Vec<f64> = (0..dof).map(|j| 0.5 + 0.25 * j as f64).collect();
            let amax: Vec<f64> = (0..dof).map(|j| 2.0 - 0.2 * j as f64).collect();
            let limits = TimingLimits::new(vmax, amax).unwrap();
            let rest = parameterize_trapezoidal(&path, &limits).unwrap();
            let blended =
                parameterize_blended(&path, &limits, &world, &BlendOptions::default()).unwrap();
            assert_eq!(blended.waypoint_times().count(), path.len());
            assert!(blended.duration() <= rest.duration() + 1e-9);
            // Faster wherever a corner could be blended: always in the open
            // 7-D space, in some runs of the narrow passage (where the
            // corners hug the wall and the blends would cut into it).
            if path.len() > 2 && blended.duration() < rest.duration() - 1e-6 {
                improved += 1;
            } else {
                assert!(dof == 2, "7-D corners blend");
            }
            for rate in [100.0, 33.0] {
                let traj = blended.resample(rate).unwrap();
                assert_trajectory_ok(&traj, &world, &start, &goal, &limits, rate);
            }
            // A stop: at rest on the waypoint.
            if path.len() > 2 {
                let stops = BlendOptions {
                    stops: vec![1],
                    ..BlendOptions::default()
                };
                let stopped = parameterize_blended(&path, &limits, &world, &stops).unwrap();
                let t1 = stopped.waypoint_times().nth(1).unwrap();
                let (mut p, mut v) = (vec![0.0; dof], vec![0.0; dof]);
                stopped.sample(t1, &mut p, &mut v).unwrap();
                assert_eq!(p, path.waypoint(1).unwrap());
                assert!(v.iter().all(|x| x.abs() < 1e-9));
                let traj = stopped.resample(50.0).unwrap();
                assert_trajectory_ok(&traj, &world, &start, &goal, &limits, 50.0);
            }
        }
        assert!(improved >= 1, "no run got faster");
    }
}

#[test]
fn a_blend_that_would_collide_becomes_a_stop() {
    // An L around the corner of a box at [0, 1] x [-1, 0]: the blend at the
    // corner waypoint would cut into the box.
    let world = World {
        dof: 2,
        obstacles: vec![Obstacle::Box {
            lower: vec![0.0, -1.0],
            upper: vec![1.0, 0.0],
        }],
    };
    let corner = [-0.001, 0.001];
    let path = JointPath::from_waypoints(2, [[-0.001, -0.9], corner, [0.9, 0.001]]).unwrap();
    let limits = TimingLimits::uniform(2, 1.0, 1.0).unwrap();
    let timed = parameterize_blended(&path, &limits, &world, &BlendOptions::default()).unwrap();
    let t1 = timed.waypoint_times().nth(1).unwrap();
    let (mut p, mut v) = ([0.0; 2], [0.0; 2]);
    timed.sample(t1, &mut p, &mut v).unwrap();
    assert_eq!(p, corner, "it stops at the corner");
    let rest = parameterize_trapezoidal(&path, &limits).unwrap();
    assert!((timed.duration() - rest.duration()).abs() < 1e-9);
    let traj = timed.resample(100.0).unwrap();
    assert_trajectory_ok(
        &traj,
        &world,
        &[-0.001, -0.9],
        &[0.9, 0.001],
        &limits,
        100.0,
    );
    // Far from the box the same corner blends.
    let free = World {
        dof: 2,
        obstacles: vec![],
    };
    let blended = parameterize_blended(&path, &limits, &free, &BlendOptions::default()).unwrap();
    assert!(blended.duration() < rest.duration() - 0.1);
    // Bad options.
    let bad = BlendOptions {
        stops: vec![3],
        ..BlendOptions::default()
    };
    assert!(parameterize_blended(&path, &limits, &free, &bad).is_err());
    let bad = BlendOptions {
        max_chord: 0.0,
        ..BlendOptions::default()
    };
    assert!(parameterize_blended(&path, &limits, &free, &bad).is_err());
    // A repeated waypoint is a rest and gets a time.
    let repeated =
        JointPath::from_waypoints(2, [[0.0, 0.0], [1.0, 0.0], [1.0, 0.0], [1.0, 1.0]]).unwrap();
    let timed = parameterize_blended(&repeated, &limits, &free, &BlendOptions::default()).unwrap();
    let times: Vec<f64> = timed.waypoint_times().collect();
    assert_eq!(times.len(), 4);
    assert_eq!(times[1], times[2]);
    assert!((timed.duration() - 4.0).abs() < 1e-9);
}

/// `world`'s configurations, with motions checked only at points `step`
/// apart (the largest joint step), both ends included: it misses thin
/// obstacles between its points.
struct Sampled<'a> {
    world: &'a World,
    step: f64,
}

impl<'a> Sampled<'a> {
    /// Points 0.25 apart: through 2 cm walls more often than not.
    fn quarter(world: &'a World) -> Self {
        Self { world, step: 0.25 }
    }
}

impl StateValidator for Sampled<'_> {
    fn dof(&self) -> usize {
        self.world.dof
    }
    fn is_valid(&self, q: &[f64]) -> bool {
        self.world.is_valid(q)
    }
    fn is_motion_valid(&self, a: &[f64], b: &[f64]) -> bool {
        let far = a
            .iter()
            .zip(b)
            .fold(0.0f64, |m, (x, y)| m.max((y - x).abs()));
        let n = (far / self.step).ceil().max(1.0) as usize;
        (0..=n).all(|i| {
            let t = i as f64 / n as f64;
            let q: Vec<f64> = a.iter().zip(b).map(|(x, y)| x + (y - x) * t).collect();
            self.world.is_valid(&q)
        })
    }
}

/// Three thin walls (2 cm) across the square, each with a gap somewhere else.
fn thin_walls() -> World {
    let wall = |x: f64, gap: f64| {
        [
            Obstacle::Box {
                lower: vec![x - 0.01, -1.0],
                upper: vec![x + 0.01, gap - 0.08],
            },
            Obstacle::Box {
                lower: vec![x - 0.01, gap + 0.08],
                upper: vec![x + 0.01, 1.0],
            },
        ]
    };
    World {
        dof: 2,
        obstacles: [wall(-0.5, 0.7), wall(0.0, -0.6), wall(0.5, 0.5)].concat(),
    }
}

#[test]
fn lazy_plans_are_valid_for_the_fine_check_and_deterministic() {
    let world = thin_walls();
    let coarse = Sampled::quarter(&world);
    let (start, goal) = ([-0.9, -0.9], [0.9, 0.9]);
    let mut repaired = 0;
    for seed in 0..10 {
        let mut planner = Planner::new(cube(2, 1.0), options(seed)).unwrap();
        // The coarse check alone passes through the walls ...
        let coarse_only = planner.plan(&start, &goal, &coarse).unwrap();
        let crosses = coarse_only
            .path
            .as_flat()
            .chunks(2)
            .zip(coarse_only.path.as_flat().chunks(2).skip(1))
            .any(|(a, b)| !world.is_motion_valid(a, b));
        repaired += usize::from(crosses);
        // ... the lazy plan never does, and is the same every time.
        let lazy = planner.plan_lazy(&start, &goal, &coarse, &world).unwrap();
        let again = planner.plan_lazy(&start, &goal, &coarse, &world).unwrap();
        assert_eq!(lazy.path, again.path, "seed {seed}");
        let w: Vec<&[f64]> = lazy.path.waypoints().collect();
        assert_eq!(w.first(), Some(&&start[..]));
        assert_eq!(w.last(), Some(&&goal[..]));
        for e in w.windows(2) {
            assert!(world.is_motion_valid(e[0], e[1]), "seed {seed}: {e:?}");
        }
    }
    // The direct edge passes the coarse check, so every seed needs repairs.
    assert_eq!(repaired, 10);
}

#[test]
fn lazy_plans_report_an_invalid_start_or_goal_of_the_fine_check() {
    let world = thin_walls();
    let coarse = Sampled::quarter(&world);
    let mut planner = Planner::new(cube(2, 1.0), options(0)).unwrap();
    let on_wall = [0.0, -0.9];
    assert!(matches!(
        planner.plan_lazy(&on_wall, &[0.9, 0.9], &coarse, &world),
        Err(PlanError::InvalidStart(InvalidState::InCollision))
    ));
    assert!(matches!(
        planner.plan_lazy(&[-0.9, -0.9], &on_wall, &coarse, &world),
        Err(PlanError::InvalidGoal(InvalidState::InCollision))
    ));
}

#[test]
fn lazy_plans_that_run_out_report_the_whole_plans_numbers() {
    let world = thin_walls();
    let coarse = Sampled::quarter(&world);
    let (start, goal) = ([-0.9, -0.9], [0.9, 0.9]);
    let (mut capped, mut solved) = (0, 0);
    for seed in 0..5 {
        for cap in [
            1, 2, 3, 5, 8, 13, 20, 30, 50, 80, 120, 200, 300, 500, 800, 1200, 2000, 5000,
        ] {
            let opts = PlannerOptions {
                max_iterations: cap,
                ..options(seed)
            };
            let mut planner = Planner::new(cube(2, 1.0), opts).unwrap();
            match planner.plan_lazy(&start, &goal, &coarse, &world) {
                // The cap is the whole plan's (trees, repairs and re-plan
                // together), and so is the count the error carries.
                Err(PlanError::IterationCap { iterations, .. }) => {
                    assert_eq!(iterations, cap, "seed {seed}");
                    capped += 1;
                }
                Ok(s) => {
                    assert!(s.stats.iterations <= cap, "seed {seed}, cap {cap}");
                    solved += 1;
                }
                Err(other) => panic!("seed {seed}, cap {cap}: {other}"),
            }
        }
    }
    assert!(capped > 0 && solved > 0, "{capped} capped, {solved} solved");
}

/// A validator that counts the motions it is asked about.
struct CountingMotions<'a, V: StateValidator> {
    inner: &'a V,
    motions: std::sync::atomic::AtomicUsize,
}

impl<'a, V: StateValidator> CountingMotions<'a, V> {
    fn new(inner: &'a V) -> Self {
        Self {
            inner,
            motions: std::sync::atomic::AtomicUsize::new(0),
        }
    }
    fn take(&self) -> usize {
        self.motions.swap(0, std::sync::atomic::Ordering::Relaxed)
    }
}

impl<V: StateValidator> StateValidator for CountingMotions<'_, V> {
    fn dof(&self) -> usize {
        self.inner.dof()
    }
    fn is_valid(&self, q: &[f64]) -> bool {
        self.inner.is_valid(q)
    }
    fn is_motion_valid(&self, a: &[f64], b: &[f64]) -> bool {
        self.motions
            .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        self.inner.is_motion_valid(a, b)
    }
}

/// `world` with more obstacles: it passes only what `world` passes.
fn with_more(world: &World, more: Vec<Obstacle>) -> World {
    World {
        dof: world.dof,
        obstacles: [world.obstacles.clone(), more].concat(),
    }
}

#[test]
fn staged_plans_hand_over_to_the_second_validator_and_stay_valid_for_it() {
    let world = narrow_passage();
    // The first stage sees the gap closed: it can never connect the trees.
    let closed = with_more(
        &world,
        vec![Obstacle::Box {
            lower: vec![-0.1, 0.39],
            upper: vec![0.1, 0.46],
        }],
    );
    let first = CountingMotions::new(&closed);
    let bounds = cube(2, 1.0);
    let (start, goal) = ([-0.8, -0.5], [0.8, -0.5]);
    let k = 50;
    for seed in 0..10 {
        let opts = PlannerOptions {
            first_stage_iterations: k,
            ..options(seed)
        };
        let mut planner = Planner::new(bounds.clone(), opts).unwrap();
        let staged = planner.plan_staged(&start, &goal, &first, &world).unwrap();
        assert!(first.take() > 0, "seed {seed}: the first stage ran");
        assert!(staged.stats.iterations > k, "seed {seed}");
        assert_path_valid(&staged.path, &world, &bounds, &start, &goal);
        assert!(staged.path.waypoints().any(|q| q[1] > 0.4));
        let again = planner.plan_staged(&start, &goal, &first, &world).unwrap();
        assert_eq!(staged.path, again.path, "seed {seed}");
        first.take();
        // With no first stage it is the plain plan of the same seed.
        let mut planner = Planner::new(
            bounds.clone(),
            PlannerOptions {
                first_stage_iterations: 0,
                ..options(seed)
            },
        )
        .unwrap();
        let none = planner.plan_staged(&start, &goal, &first, &world).unwrap();
        assert_eq!(first.take(), 0, "seed {seed}");
        let plain = planner.plan(&start, &goal, &world).unwrap();
        assert_eq!(none.path, plain.path, "seed {seed}");
    }
}

/// `inner` as a first stage that tests configurations in batches (one at a
/// time underneath), counting its batches.
struct Batched<'a> {
    inner: &'a World,
    batches: std::sync::atomic::AtomicUsize,
}

impl StateValidator for Batched<'_> {
    fn dof(&self) -> usize {
        self.inner.dof()
    }
    fn is_valid(&self, q: &[f64]) -> bool {
        self.inner.is_valid(q)
    }
    fn is_motion_valid(&self, a: &[f64], b: &[f64]) -> bool {
        self.inner.is_motion_valid(a, b)
    }
    fn batches(&self) -> bool {
        true
    }
    fn are_valid(&self, qs: &[f64], out: &mut [bool]) {
        self.batches
            .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        assert_eq!(qs.len(), out.len() * self.dof());
        for (o, q) in out.iter_mut().zip(qs.chunks_exact(self.dof())) {
            *o = self.inner.is_valid(q);
        }
    }
}

#[test]
fn staged_plans_batch_the_extensions_of_a_trapped_tree_and_stay_valid_and_deterministic() {
    // The start and the goal in small rooms with a gap 0.02 wide in one
    // wall each: nearly every extension of either tree hits a wall.
    let world = World {
        dof: 2,
        obstacles: vec![
            wall([0.2, 0.2], [0.8, 0.3]),
            wall([0.2, 0.7], [0.8, 0.8]),
            wall([0.2, 0.2], [0.3, 0.49]),
            wall([0.2, 0.51], [0.3, 0.8]),
            wall([0.7, 0.2], [0.8, 0.8]),
            // The start in the same room mirrored, its gap in its right wall.
            wall([-0.8, -0.3], [-0.2, -0.2]),
            wall([-0.8, -0.8], [-0.2, -0.7]),
            wall([-0.3, -0.49], [-0.2, -0.2]),
            wall([-0.3, -0.8], [-0.2, -0.51]),
            wall([-0.8, -0.8], [-0.7, -0.2]),
        ],
    };
    let first = Batched {
        inner: &world,
        batches: std::sync::atomic::AtomicUsize::new(0),
    };
    let take = || first.batches.swap(0, std::sync::atomic::Ordering::Relaxed);
    let bounds = cube(2, 1.0);
    let (start, goal) = ([-0.65, -0.35], [0.65, 0.35]);
    let mut batched_plans = 0;
    for seed in 0..6 {
        let opts = PlannerOptions {
            max_iterations: 200_000,
            ..options(seed)
        };
        let mut planner = Planner::new(bounds.clone(), opts.clone()).unwrap();
        let plan = planner.plan_staged(&start, &goal, &first, &world).unwrap();
        let batches = take();
        batched_plans += usize::from(batches > 0);
        assert_path_valid(&plan.path, &world, &bounds, &start, &goal);
        // The same seed, the same plan: again, and from a new planner.
        let again = planner.plan_staged(&start, &goal, &first, &world).unwrap();
        assert_eq!(plan.path, again.path, "seed {seed}");
        assert_eq!(take(), batches, "seed {seed}");
        let mut fresh = Planner::new(bounds.clone(), opts.clone()).unwrap();
        let fresh = fresh.plan_staged(&start, &goal, &first, &world).unwrap();
        assert_eq!(plan.path, fresh.path, "seed {seed}");
        take();
        // Without batching, no batch is asked for.
        let mut single = Planner::new(
            bounds.clone(),
            PlannerOptions {
                batch_extensions: false,
                ..opts
            },
        )
        .unwrap();
        let single = single.plan_staged(&start, &goal, &first, &world).unwrap();
        assert_eq!(take(), 0, "seed {seed}");
        assert_path_valid(&single.path, &world, &bounds, &start, &goal);
    }
    assert!(batched_plans >= 3, "{batched_plans} of 6 plans batched");
}

#[test]
fn staged_plans_solved_in_the_first_stage_avoid_its_obstacles() {
    let world = narrow_passage();
    // The first stage also sees a ball on the way to the gap.
    let ball = Obstacle::Sphere {
        center: vec![-0.4, 0.0],
        radius: 0.2,
    };
    let stricter = with_more(&world, vec![ball]);
    let bounds = cube(2, 1.0);
    let (start, goal) = ([-0.8, -0.5], [0.8, -0.5]);
    let mut touched = 0;
    for seed in 0..20 {
        let mut planner = Planner::new(bounds.clone(), options(seed)).unwrap();
        let staged = planner
            .plan_staged(&start, &goal, &stricter, &world)
            .unwrap();
        assert!(
            staged.stats.iterations <= PlannerOptions::default().first_stage_iterations,
            "seed {seed}"
        );
        // Every edge passed the first stage's check, so the path is valid
        // for the stricter world too.
        assert_path_valid(&staged.path, &stricter, &bounds, &start, &goal);
        // Whereas the plain plan may cross the ball.
        let plain = planner.plan(&start, &goal, &world).unwrap();
        let w: Vec<&[f64]> = plain.path.waypoints().collect();
        touched += usize::from(w.windows(2).any(|e| !stricter.is_motion_valid(e[0], e[1])));
    }
    assert!(touched > 0, "some plain plan crosses the ball");
}

#[test]
fn staged_plans_whose_first_validator_rejects_an_end_are_plain_plans() {
    let world = narrow_passage();
    let bounds = cube(2, 1.0);
    let (start, goal) = ([-0.8, -0.5], [0.8, -0.5]);
    for (name, at) in [("start", start), ("goal", goal)] {
        let rejecting = with_more(
            &world,
            vec![Obstacle::Sphere {
                center: at.to_vec(),
                radius: 0.05,
            }],
        );
        let first = CountingMotions::new(&rejecting);
        for seed in 0..5 {
            let mut planner = Planner::new(bounds.clone(), options(seed)).unwrap();
            let staged = planner.plan_staged(&start, &goal, &first, &world).unwrap();
            assert_eq!(first.take(), 0, "{name}, seed {seed}");
            let plain = planner.plan(&start, &goal, &world).unwrap();
            assert_eq!(staged.path, plain.path, "{name}, seed {seed}");
        }
    }
    // A first validator of another dimension is an error.
    let three = World {
        dof: 3,
        obstacles: vec![],
    };
    let mut planner = Planner::new(bounds, options(0)).unwrap();
    assert!(matches!(
        planner.plan_staged(&start, &goal, &three, &world),
        Err(PlanError::DimensionMismatch { .. })
    ));
}

#[test]
fn lazy_staged_plans_repair_a_first_stage_that_misses_obstacles() {
    // The first stage sees the walls but not the two balls between them
    // (as the approximate sphere model may miss a contact): its trees hold
    // nodes in the balls, and paths through them.
    let walls = thin_walls();
    let ball = |x: f64, y: f64| Obstacle::Sphere {
        center: vec![x, y],
        radius: 0.15,
    };
    let world = with_more(&walls, vec![ball(-0.25, 0.05), ball(0.25, -0.05)]);
    let first = Sampled::quarter(&walls);
    let coarse = Sampled::quarter(&world);
    let bounds = cube(2, 1.0);
    let (start, goal) = ([-0.9, -0.9], [0.9, 0.9]);
    let in_a_ball = |path: &JointPath| path.waypoints().any(|q| !world.is_valid(q));
    let mut through = 0;
    for seed in 0..20 {
        let mut planner = Planner::new(bounds.clone(), options(seed)).unwrap();
        let own = planner.plan(&start, &goal, &first).unwrap();
        through += usize::from(in_a_ball(&own.path));
        let lazy = planner
            .plan_lazy_staged(&start, &goal, &first, &coarse, &world)
            .unwrap();
        assert_path_valid(&lazy.path, &world, &bounds, &start, &goal);
        let again = planner
            .plan_lazy_staged(&start, &goal, &first, &coarse, &world)
            .unwrap();
        assert_eq!(lazy.path, again.path, "seed {seed}");
    }
    assert!(
        through >= 5,
        "{through} of the first stage's own plans have a waypoint in a ball"
    );
}

/// A lazy plan's phases run one after the other within its time.
fn assert_phases_within_elapsed(stats: &PlanStats) {
    let p = stats.phases;
    let sum = p.direct + p.trees + p.path_check + p.repair;
    assert!(sum <= stats.elapsed, "{p:?} against {:?}", stats.elapsed);
}

#[test]
fn lazy_plans_report_where_their_time_went() {
    let bounds = cube(2, 1.0);
    let (start, goal) = ([-0.9, -0.9], [0.9, 0.9]);
    // Free space: the direct edge alone.
    let free = World {
        dof: 2,
        obstacles: vec![],
    };
    let mut planner = Planner::new(bounds.clone(), options(0)).unwrap();
    let direct = planner
        .plan_lazy_staged(&start, &goal, &free, &free, &free)
        .unwrap();
    assert!(direct.stats.direct);
    let p = direct.stats.phases;
    assert!(p.direct > Duration::ZERO);
    assert_eq!(
        (p.trees, p.path_check, p.repair),
        (Duration::ZERO, Duration::ZERO, Duration::ZERO)
    );
    assert_phases_within_elapsed(&direct.stats);
    // Plans that are not lazy have no phases.
    let plain = planner.plan(&start, &goal, &free).unwrap();
    assert_eq!(plain.stats.phases, LazyPhases::default());
    // Walls: trees and the path check; with balls the first stage does not
    // see, a repair wherever the first stage's path went through one.
    let walls = thin_walls();
    let ball = |x: f64, y: f64| Obstacle::Sphere {
        center: vec![x, y],
        radius: 0.15,
    };
    let world = with_more(&walls, vec![ball(-0.25, 0.05), ball(0.25, -0.05)]);
    let (first, coarse) = (Sampled::quarter(&walls), Sampled::quarter(&world));
    let mut repaired = 0;
    for seed in 0..20 {
        let mut planner = Planner::new(bounds.clone(), options(seed)).unwrap();
        let own = planner.plan(&start, &goal, &first).unwrap();
        let lazy = planner
            .plan_lazy_staged(&start, &goal, &first, &coarse, &world)
            .unwrap();
        let p = lazy.stats.phases;
        assert!(!lazy.stats.direct, "seed {seed}");
        assert!(p.direct > Duration::ZERO, "seed {seed}: {p:?}");
        assert!(p.trees > Duration::ZERO, "seed {seed}: {p:?}");
        assert!(p.path_check > Duration::ZERO, "seed {seed}: {p:?}");
        // The first stage's own path (the same trees) in a ball: the fine
        // check rejects it and the plan repairs it.
        let through = own.path.waypoints().any(|q| !world.is_valid(q));
        if through {
            assert!(p.repair > Duration::ZERO, "seed {seed}: {p:?}");
            repaired += 1;
        }
        assert_phases_within_elapsed(&lazy.stats);
    }
    assert!(repaired >= 5, "{repaired} of 20 plans repaired");
}

#[test]
fn lazy_staged_plans_are_valid_for_the_fine_check_and_deterministic() {
    let world = thin_walls();
    let coarse = Sampled::quarter(&world);
    // The same samples of a world with one more ball: a subset of `coarse`.
    let stricter = with_more(
        &world,
        vec![Obstacle::Sphere {
            center: vec![0.25, 0.0],
            radius: 0.1,
        }],
    );
    let first = Sampled::quarter(&stricter);
    let (start, goal) = ([-0.9, -0.9], [0.9, 0.9]);
    for seed in 0..10 {
        let mut planner = Planner::new(cube(2, 1.0), options(seed)).unwrap();
        let mut path = JointPath::with_capacity(2, 0);
        planner
            .plan_lazy_staged_into(&start, &goal, &first, &coarse, &world, &mut path)
            .unwrap();
        let mut again = JointPath::with_capacity(2, 0);
        planner
            .plan_lazy_staged_into(&start, &goal, &first, &coarse, &world, &mut again)
            .unwrap();
        assert_eq!(path, again, "seed {seed}");
        let w: Vec<&[f64]> = path.waypoints().collect();
        assert_eq!(w.first(), Some(&&start[..]));
        assert_eq!(w.last(), Some(&&goal[..]));
        for e in w.windows(2) {
            assert!(world.is_motion_valid(e[0], e[1]), "seed {seed}: {e:?}");
        }
    }
}
