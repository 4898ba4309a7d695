//! Joint-space motion planning: RRT-Connect, shortcutting and smoothing, and
//! time parameterisation within joint velocity and acceleration limits.
//!
//! # Pipeline
//!
//! 1. [`Planner::plan`] runs **RRT-Connect** (Kuffner & LaValle, 2000) between
//!    a start and a goal configuration and returns a piecewise-linear
//!    [`JointPath`] whose every edge passed
//!    [`StateValidator::is_motion_valid`](crate::StateValidator::is_motion_valid).
//!    [`Planner::plan_lazy`] does the same with two validators that accept
//!    the same configurations: the trees' motions are checked with a coarse
//!    one (e.g. [`Confirmed`](crate::world::Confirmed) every 0.1 rad instead
//!    of every 0.01 rad), and only the edges of the path found with the fine
//!    one; an edge that fails it is re-planned between its two ends in the
//!    same way (the fine checks alone for an edge of that re-plan that fails
//!    them), and the whole problem with the fine checks alone if that
//!    fails. Most
//!    motions checked while the trees grow never reach the path, so most
//!    fine points are never checked: on 60 MotionBenchMaker problems with
//!    Fetch's official meshes (`mbm_bench --limit 15`, `--coarse-resolution
//!    off` against 0.08 and 0.12 rad, two runs each), the median plan went
//!    from 61-79 ms to 21-31 ms, every path valid at 0.01 rad. The result's
//!    guarantee is `plan`'s with the fine validator. Re-planning a rejected
//!    edge lazily too, instead of with the fine checks alone (which were 10%
//!    of the planning time in a `perf` profile of 120 of the problems with
//!    staged plans, below), took the summed plan time of the 400 problems
//!    (`mbm_bench --tabletop 0` with the meshes, two alternating runs of the
//!    two builds) from 2876 / 2642 ms to 2243 / 2278 ms and the median from
//!    1.74 / 1.72 ms to 1.68 / 1.62 ms (658 119 iterations against 651 774),
//!    all 400 solved and valid.
//!
//!    [`Planner::plan_staged`] and [`Planner::plan_lazy_staged_into`] grow
//!    the trees with a third, stricter validator first: the spheres alone
//!    ([`SpheresOnly`](crate::world::SpheresOnly)), which pass only what
//!    [`Confirmed`](crate::world::Confirmed) passes without asking the exact
//!    checker about the points they flag. Most of the exact checker's work
//!    while the trees grow is on such false alarms, and most problems have a
//!    solution the spheres alone find. After
//!    [`PlannerOptions::first_stage_iterations`] iterations (5000) the
//!    usual validator takes over, keeping the trees, so that a passage only
//!    the exact checker finds free is still found; where the spheres flag
//!    the start or the goal it grows them from the first iteration. Every
//!    edge passed the usual validator too, so the guarantee is unchanged.
//!    On the 400 MotionBenchMaker problems with the official meshes
//!    (`mbm_bench --tabletop 0 --urdf ... --srdf ...` against
//!    `--first-stage-iterations 0`, same build, one run each), the median
//!    plan went from 3.00 to 1.98 ms, the geometric mean from 3.67 to
//!    2.42 ms and the summed plan time from 3520 to 2572 ms (651 774
//!    iterations against 699 179), all 400 solved, every path valid; the
//!    bookshelves' median from 11.4 to 6.2 ms. In an earlier sweep of the
//!    same problems 2000, 3000, 5000 and 10 000 first-stage iterations gave
//!    medians of 1.71, 1.65, 1.67 and 1.64 ms and summed times of 3315,
//!    3141, 2643 and 3281 ms (3.30 ms and 3856 ms without): 5000 had the
//!    least total. With the spheres alone throughout (no exact checker),
//!    17 of 120 problems were not solved.
//!
//!    The first stage of a *lazy* staged plan need not be conservative,
//!    since the path it finds is checked with the fine validator anyway: a
//!    waypoint that validator rejects is dropped with its edges, and the
//!    run between the nearest waypoints it passes is re-planned
//!    ([`Planner::plan_lazy_staged_into`]). The planning benchmark
//!    (`mbm_bench`) grows that stage with
//!    [`World::approximate_spheres`](crate::world::World::approximate_spheres):
//!    a cover at 2 cm with every sphere shrunk by 1 cm, its boundary within
//!    about a centimetre of the geometry on either side (with the official
//!    Fetch meshes 2689 spheres where the planning model has 6614). In one
//!    binary, alternating with `--conservative-first-stage` (`--repeat 3`,
//!    least time per problem, ratio = median over problems; official
//!    meshes, 2-core AMD EPYC, AVX2): 0.987 on the box and table sets
//!    (`--limit 50`, three rounds; summed 150.0 -> 140.2 ms, iterations
//!    30 279 -> 25 756) and 0.894 on the bookshelves (`--limit 40`, two
//!    rounds; summed 642 -> 593 ms), every path valid. The checker's
//!    batched rate is 1.17-1.32x the planning model's, not more
//!    (`mbm_bench --rates`, two runs: over a table 3.07-3.11 / 4.38-4.57 M
//!    configurations per second mixed / free against 2.38-2.49 /
//!    3.32-3.50, on a bookshelf 1.91-1.96 / 2.79-2.88 against 1.59-1.67 /
//!    2.27-2.32): the distance fields of the rigid torso and base, the same
//!    in both, take most of a check's time. It is not used by the
//!    generator, whose staged plans are not lazy.
//!
//!    Where the first stage's trees are trapped, nearly every extension
//!    fails at its far end (temporary counters, official meshes: 98.5 % of
//!    the first stage's extensions on 30 bookshelves, 81 % on 90 box and
//!    table problems), and each far end is one configuration for the
//!    one-lane kernel. Once [`BATCH_AFTER`] (256) of the stage's
//!    extensions were tried and 95 % of them failed, the active tree draws
//!    16 samples at once, the far ends of their steps go to the widest
//!    kernel in one call ([`crate::StateValidator::are_valid`], the same answers
//!    as one at a time), and they are taken one per iteration in order,
//!    the rest of a motion tested only where its far end passed, until one
//!    adds a node; the batch's other samples are then dropped, since the
//!    grown tree may have nearer nodes for them
//!    ([`PlannerOptions::batch_extensions`]). Plans stay deterministic:
//!    the samples come from the same stream in the same order. Batching
//!    from the first extension, or at 90 % after 32, made the box and
//!    table plans slower (median ratio 1.25 and 1.09 on the box set: a
//!    batch whose samples mostly succeed wastes its lanes); at the
//!    thresholds above those plans are unchanged and the bookshelves'
//!    plans take 0.76-0.85 of their time (BENCHMARKS.md).
//! 2. [`shortcut`] shortens it (random shortcuts, then
//!    [`remove_redundant_vertices`]); [`smooth`] optionally cuts corners.
//!    Both only ever insert edges that the validator's motion check accepted.
//! 3. [`parameterize_blended`] (parabolic blends through the corners) or
//!    [`parameterize_trapezoidal`] (rest at every waypoint) times the path
//!    within per-joint velocity and acceleration limits ([`TimingLimits`]),
//!    giving a [`TimedPath`]; [`TimedPath::resample`] samples it at a fixed
//!    rate (the demonstration's) into a [`Trajectory`] (timestamps,
//!    positions, velocities).
//!
//! # The algorithm
//!
//! Two trees grow, one from the start and one from the goal. Each iteration
//! samples a configuration uniformly within the [`Bounds`], *extends* the
//! active tree one step (at most [`PlannerOptions::range`], Euclidean in joint
//! space) from its nearest node towards the sample, then *connects* the other
//! tree towards the new node by repeated steps until it reaches it (the trees
//! meet: a path) or a motion check fails. The smaller tree is the one that
//! extends next ([`PlannerOptions::balance_trees`], default; trees of equal
//! size, or the option off, take turns as in the original algorithm): a tree
//! trapped in a narrow region, such as the goal tree of a goal inside a
//! shelf, then extends in nearly every iteration while the free one grows
//! only towards it. On the 400 MotionBenchMaker problems with Fetch's
//! official meshes (`mbm_bench --tabletop 0 --urdf ... --srdf ...`, one run
//! each, same build, `--no-balance` for the turns) this took the solved count
//! from 369 to 391 (bookshelves 76 to 91), the median plan from 25 to 17 ms
//! and the 95th percentile from 331 to 158 ms; before it, the start tree of a
//! bookshelf problem that timed out held 11 117 nodes and the goal tree 291.
//!
//! Samples are filtered by **dynamic domains** ([`PlannerOptions::dynamic_domain`],
//! default on; Yershova, Jaillet, Simeon and LaValle, "Dynamic-Domain RRTs",
//! ICRA 2005, with the adaptive radius of Jaillet et al., IROS 2005): a node
//! whose extension failed gets a radius (2.0 by default), and a sample
//! farther than that from its nearest node is skipped without a motion check
//! (an iteration draws up to 100 samples until one lies within its nearest
//! node's domain). RRT-Connect's Voronoi bias otherwise keeps steering the
//! nodes at an obstacle's boundary, whose Voronoi cells are the largest,
//! into the obstacle. With the range raised from 0.5 to 0.75 in the same
//! change, on the 400 MotionBenchMaker problems with the official meshes
//! (`scripts/bench_planning.py ... --tabletop 0`) the median plan went from
//! 10.1 to 3.9 ms and the 95th percentile from 98 to 56 ms with the current
//! sampler (4.2 and 39 ms in a run with the previous one, ChaCha8), all 400
//! solved each time; on 120 of them (`mbm_bench --limit 30`, one run per
//! setting) ranges 0.5-1.0 and radii 1-4 gave medians of 2.9-22 ms, and
//! range 0.75 with radius 2 solved all 120 with two seeds.
//!
//! **The domain box**: once every node of the extending tree has a radius,
//! its samples are drawn in the nodes' bounding box grown by the largest radius
//! on every side (within the bounds): every domain lies in that box, so the
//! accepted samples are the same uniform distribution over the domains that
//! uniform samples within the bounds would give, in fewer draws. Trapped
//! trees are where this counts: on 120 MotionBenchMaker problems with the
//! official meshes (`mbm_bench --limit 30`), 99% of the 13.8 million samples
//! drawn within the bounds were rejected, by trees of 5.4 nodes on average,
//! and drawing and rejecting them was about 40% of the planning time. With
//! the box, 3.1 million samples were drawn (temporary counters; 5.5%
//! accepted: in 8 dimensions a ball fills 1.6% of its bounding cube, so a
//! box cannot do much better),
//! the iterations went from 247 748 to 182 347 (fewer end with 100 rejected
//! samples) and, in two alternating runs of the two builds, the summed plan
//! time from 1195 / 1216 ms to 800 / 790 ms, the geometric mean from 3.86 /
//! 4.05 ms to 3.17 / 3.13 ms, all 120 solved; on the embedded Fetch
//! (`mbm_bench --limit 30`), 2592 / 2200 ms to 1658 / 1654 ms, 89 to 90 of
//! the 120 solved.
//!
//! **The opening**: the first [`PlannerOptions::opening_iterations`] (150)
//! iterations step by the range times [`PlannerOptions::opening_scale`]
//! (5/3: 1.25 instead of 0.75). Most MotionBenchMaker problems over a table or at a box are
//! solved in 100-300 iterations, and there longer steps meet in fewer
//! of them; a cluttered problem (the bookshelves, about 2 600 iterations)
//! goes on at 0.75 once the opening is over, keeping its trees. Range
//! 1.25 throughout was as fast over the tables but took the bookshelves'
//! median from 9.1 to 16.7 ms. Planned in one process with and without
//! the opening, alternating (four plans each, the least time kept; 50
//! problems per set, the official meshes), the median over problems of
//! the time with it over the time without was 0.75 on `box_fetch`, 0.92
//! on `table_pick_fetch`, 0.93 on `table_under_pick_fetch` and 1.02 on
//! `bookshelf_small_fetch` (BENCHMARKS.md, 2026-12-22).
//!
//! Before any of this the start and goal are checked (finite, inside the bounds, valid)
//! and the direct edge start -> goal is tried, which solves many table-top
//! problems without a tree.
//!
//! Each tree is one flat `Vec<f64>` of node coordinates with a parallel
//! `Vec<usize>` of parent indices. Nearest neighbours come from a linear scan
//! over a second copy of the coordinates, in blocks of 8 nodes stored
//! dimension by dimension, so that one pass computes 8 squared distances in
//! SIMD registers (AVX-512F or AVX2 where the CPU has it, detected at run
//! time; the compiler's baseline otherwise). Each distance is summed over the
//! coordinates in the same order as a node-by-node scan and the first node
//! of the least distance wins, so the answer is that scan's, bit for bit (a
//! unit test compares them). Why a scan and not a KD-tree or GNAT: the trees
//! stay small, hundreds of nodes on the hardest MotionBenchMaker problems
//! with balanced trees, where a blocked scan costs well under a microsecond
//! and a tree structure adds bookkeeping to every insertion; in a profile of
//! 12 bookshelf problems (the largest trees) the scan is 2% of the samples.
//! Before the trees were balanced, lazy plans grew trees of 10 000 nodes
//! and more: the scan node by node was about 16% of a profile of 24
//! problems, and the blocked scan still 25% of a bookshelf profile;
//! blocking it cut 10-14% of the total planning time of 39 problems, the
//! same plans (`mbm_bench --limit 15 --sets
//! box_fetch,table_pick_fetch,bookshelf_small_fetch`, two alternating runs).
//! Revisit if trees reach tens of thousands of nodes. The [`Planner`]
//! keeps its trees and scratch buffers between calls, so after the first plan
//! neither iterations nor plans allocate (unless a tree outgrows every
//! earlier one; a test counts allocations), and [`Planner::plan_into`] writes
//! the path into a buffer the caller reuses.
//!
//! **Determinism**: the sampler is a [`rand_xoshiro::Xoshiro256PlusPlus`]
//! seeded from [`PlannerOptions::seed`] at the start of each plan, so the
//! same inputs and seed give the same path on any machine and thread count
//! (its output is specified by the algorithm, not by a `rand` version). It
//! replaced ChaCha8 because dynamic domains draw many samples per iteration
//! (13.8 million samples in 248 000 iterations on 120 MotionBenchMaker
//! problems, `mbm_bench --limit 30` with the meshes), and ChaCha8 took 2.3 ns
//! per `f64` against 1.1 ns (one loop of 5e7 draws each, same run). The time limit is
//! the only source of non-determinism (a plan may time out on a slow machine).
//!
//! # Why our own planner
//!
//! Speed. `scale` plans thousands of candidates of ten-plus segments each.
//! OMPL's RRTConnect (what MoveIt and the paper use) allocates a state per
//! node, calls the checker through several layers of virtual dispatch, and
//! checks motions one state at a time. Here one preallocated tree per side,
//! no allocation and a motion check that is the SIMD sphere checker's "raked"
//! edge test (all lanes test points spread along the edge) keep the loop
//! tight, in the spirit of VAMP. OMPL is the peer this planner is compared
//! against in the benchmark script (see BENCHMARKS.md, section 2).
//!
//! # Motion checks and their resolution
//!
//! The planner only asks the validator; the resolution is the validator's
//! ([`StateValidator::motion_resolution`](crate::StateValidator::motion_resolution)).
//! The generator and the benchmark plan with
//! [`World::planning_validator`](crate::world::World::planning_validator), a
//! [`Confirmed`](crate::world::Confirmed) validator that tests every point of
//! an edge at **0.01 rad** (the exact checker's motion resolution,
//! [`DEFAULT_MOTION_RESOLUTION_RAD`](crate::collision::exact::DEFAULT_MOTION_RESOLUTION_RAD);
//! largest joint step between checked configurations, both ends included)
//! with the sphere checker and asks the exact checker about each point the
//! spheres flag. An edge it accepts is one
//! [`ExactChecker::check_path`](crate::collision::ExactChecker::check_path)
//! accepts at 0.01 rad, point for point, and the answer does not depend on
//! the direction of the edge ([`EdgePoints`](crate::collision::EdgePoints)).
//! The sphere checker alone ([`FastChecker`](crate::collision::fast::FastChecker)
//! as the validator) samples edges at 0.05 rad: faster, but a path it accepts
//! may touch an obstacle between its samples. Neither resolution bounds the
//! distance a link moves between samples in the workspace (0.01 rad at the
//! shoulder moves the gripper about 1 cm).
//!
//! # Continuous joints
//!
//! Continuous (unbounded) joints are **bounded**, not wrapped: [`Bounds`]
//! built from joint limits maps a joint whose limits are not finite to
//! `[-pi, pi]`. Wrapping would make the shortest motion between two angles
//! cross `+-pi`, and the validator's straight-line motion check
//! (`is_motion_valid(a, b)`, linear interpolation of joint values) cannot
//! express that. Bounding loses nothing for a revolute joint (every angle is
//! reachable) and keeps every edge a straight segment that the validator and
//! the time parameterisation see identically. Start and goal may lie outside
//! the bounds by at most [`PlannerOptions::bounds_tolerance`]
//! (MotionBenchMaker joint values overshoot `+-pi` by 2.5e-6).
//!
//! # Time parameterisation
//!
//! Both methods keep every joint within both of its limits at every instant
//! (not only at samples), start and end at rest exactly at the path's end
//! points, and were checked by finite differences of resampled output.
//!
//! - [`parameterize_trapezoidal`]: along each straight segment, a
//!   synchronised trapezoidal (or, for short segments, triangular) profile of
//!   the path parameter, at rest at every waypoint. On a segment with joint
//!   displacement `d`, the parameter `s in [0, 1]` is limited to
//!   `ds/dt <= min_j vmax_j / |d_j|` and `d2s/dt2 <= min_j amax_j / |d_j|`:
//!   the time-optimal rest-to-rest profile for that segment. Every position
//!   lies on a collision-checked edge.
//! - [`parameterize_blended`]: linear segments with parabolic blends (LSPB).
//!   Each segment is crossed at the fastest constant joint velocity its
//!   velocity limits allow (lowered where two blends would overlap); at each
//!   corner the velocity changes linearly from one segment's to the next's
//!   over the shortest time the acceleration limits allow. Velocities in a
//!   blend are convex combinations of the two cruise velocities and the
//!   acceleration is constant, so both limits hold exactly. A blend cuts its
//!   corner (a quadratic Bezier with the waypoint as control point), so its
//!   curve is checked with the validator as short chords; where that fails,
//!   or at requested stops (e.g. gripper switches), the trajectory rests at
//!   the waypoint instead. Typically 15-25% faster than rest-to-rest on the
//!   7-D tests. It is not the full time-optimal solution along the blended
//!   path (Kunz & Stilman's phase-plane method would also speed up through
//!   the blends).
//!
//! # Example
//!
//! ```
//! use arcade_plan::planner::{Bounds, Planner, PlannerOptions};
//! use arcade_plan::StateValidator;
//!
//! /// The square [-1, 1]^2 with nothing in it.
//! struct Free;
//! impl StateValidator for Free {
//!     fn dof(&self) -> usize { 2 }
//!     fn is_valid(&self, _q: &[f64]) -> bool { true }
//!     fn is_motion_valid(&self, _a: &[f64], _b: &[f64]) -> bool { true }
//! }
//!
//! let bounds = Bounds::new(vec![-1.0, -1.0], vec![1.0, 1.0]).unwrap();
//! let mut planner = Planner::new(bounds, PlannerOptions::default()).unwrap();
//! let solution = planner.plan(&[-0.5, -0.5], &[0.5, 0.5], &Free).unwrap();
//! assert_eq!(solution.path.len(), 2); // the direct edge
//! ```

mod bounds;
mod parabolic_blend;
mod path;
mod rrt_connect;
mod shortcut;
mod time_parameterization;

use std::time::Duration;

use thiserror::Error;

pub use bounds::Bounds;
pub use parabolic_blend::{BlendOptions, parameterize_blended};
pub use path::JointPath;
pub use rrt_connect::{
    BATCH_AFTER, DynamicDomain, LazyPhases, PlanStats, Planner, PlannerOptions, Solution,
};
pub use shortcut::{ShortcutOptions, SmoothOptions, remove_redundant_vertices, shortcut, smooth};
pub use time_parameterization::{TimedPath, TimingLimits, Trajectory, parameterize_trapezoidal};

/// Why a start or goal configuration was rejected.
#[derive(Clone, Debug, PartialEq, Error)]
#[non_exhaustive]
pub enum InvalidState {
    /// A joint value lies outside the planner's bounds (beyond the tolerance).
    #[error("joint {joint} is {value}, outside its bounds [{lower}, {upper}]")]
    OutOfBounds {
        /// Index of the joint.
        joint: usize,
        /// Its value.
        value: f64,
        /// Lower bound.
        lower: f64,
        /// Upper bound.
        upper: f64,
    },
    /// The validator reports the configuration in collision.
    #[error("the configuration is in collision")]
    InCollision,
}

/// Planning errors: bad input, and the ways a plan can fail.
#[derive(Clone, Debug, PartialEq, Error)]
#[non_exhaustive]
pub enum PlanError {
    /// A configuration, path, limit list or validator has the wrong number of
    /// joints.
    #[error("{what} has {found} values, expected {expected}")]
    DimensionMismatch {
        /// What had the wrong length.
        what: &'static str,
        /// The number of joints expected.
        expected: usize,
        /// The number found.
        found: usize,
    },
    /// A configuration or path holds a NaN or an infinity.
    #[error("{what} has the non-finite value {value} at joint {joint}")]
    NonFinite {
        /// What held the value.
        what: &'static str,
        /// Index of the joint (within a waypoint).
        joint: usize,
        /// The value.
        value: f64,
    },
    /// The start configuration is out of bounds or in collision.
    #[error("invalid start configuration: {0}")]
    InvalidStart(InvalidState),
    /// The goal configuration is out of bounds or in collision.
    #[error("invalid goal configuration: {0}")]
    InvalidGoal(InvalidState),
    /// The time limit passed before the trees met.
    #[error(
        "no path within the time limit: {elapsed:?} elapsed, {iterations} iterations, \
         trees of {start_tree_nodes} (start) and {goal_tree_nodes} (goal) nodes"
    )]
    Timeout {
        /// Time spent.
        elapsed: Duration,
        /// Iterations run.
        iterations: usize,
        /// Nodes in the start tree.
        start_tree_nodes: usize,
        /// Nodes in the goal tree.
        goal_tree_nodes: usize,
    },
    /// The iteration cap was reached before the trees met (for example
    /// because the goal is enclosed by obstacles).
    #[error(
        "no path within {iterations} iterations ({elapsed:?}), \
         trees of {start_tree_nodes} (start) and {goal_tree_nodes} (goal) nodes"
    )]
    IterationCap {
        /// Iterations run (the cap).
        iterations: usize,
        /// Time spent.
        elapsed: Duration,
        /// Nodes in the start tree.
        start_tree_nodes: usize,
        /// Nodes in the goal tree.
        goal_tree_nodes: usize,
    },
    /// Joint bounds with a lower bound above the upper one, or a NaN.
    #[error("joint {joint} has invalid bounds [{lower}, {upper}]")]
    InvalidBounds {
        /// Index of the joint.
        joint: usize,
        /// Lower bound.
        lower: f64,
        /// Upper bound.
        upper: f64,
    },
    /// A velocity or acceleration limit that is not positive and finite.
    #[error("joint {joint} has an invalid {what} limit {value} (must be positive and finite)")]
    InvalidLimit {
        /// Index of the joint.
        joint: usize,
        /// `"velocity"` or `"acceleration"`.
        what: &'static str,
        /// The value.
        value: f64,
    },
    /// An option outside its allowed range.
    #[error("invalid option {name} = {value}: {reason}")]
    InvalidOption {
        /// The option's name.
        name: &'static str,
        /// Its value.
        value: f64,
        /// What it must be.
        reason: &'static str,
    },
    /// A path with no waypoints where one is needed.
    #[error("the path has no waypoints")]
    EmptyPath,
}

/// Checks that `q` has `expected` finite values.
pub(crate) fn check_config(
    q: &[f64],
    expected: usize,
    what: &'static str,
) -> Result<(), PlanError> {
    if q.len() != expected {
        return Err(PlanError::DimensionMismatch {
            what,
            expected,
            found: q.len(),
        });
    }
    check_finite(q, what)
}

/// Checks that every value of `values` is finite (`joint` is the index modulo
/// nothing: callers pass one waypoint at a time).
pub(crate) fn check_finite(values: &[f64], what: &'static str) -> Result<(), PlanError> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(joint) => Err(PlanError::NonFinite {
            what,
            joint,
            value: values[joint],
        }),
        None => Ok(()),
    }
}

/// Checks that the validator plans in `expected` dimensions.
pub(crate) fn check_validator_dof(found: usize, expected: usize) -> Result<(), PlanError> {
    if found != expected {
        return Err(PlanError::DimensionMismatch {
            what: "the validator",
            expected,
            found,
        });
    }
    Ok(())
}

/// Squared Euclidean distance.
#[inline]
pub(crate) fn distance_squared(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| {
            let d = x - y;
            d * d
        })
        .sum()
}

/// Writes `a + t (b - a)` into `out`.
#[inline]
pub(crate) fn interpolate(a: &[f64], b: &[f64], t: f64, out: &mut [f64]) {
    for ((o, x), y) in out.iter_mut().zip(a).zip(b) {
        *o = x + t * (y - x);
    }
}
