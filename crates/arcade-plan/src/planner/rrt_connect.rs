//! RRT-Connect in joint space with preallocated flat trees.

use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng};

use super::{
    Bounds, InvalidState, JointPath, PlanError, check_config, check_validator_dof, distance_squared,
};
use crate::validity::StateValidator;

/// Options of [`Planner`].
#[derive(Clone, Debug, PartialEq)]
pub struct PlannerOptions {
    /// Most iterations (one extend and one connect each; with
    /// [`dynamic_domain`](Self::dynamic_domain), up to 100 samples until one
    /// lies within its nearest node's domain, else no extend; see the
    /// [module docs](super)) before
    /// [`PlanError::IterationCap`]. Default 1 000 000: with
    /// [`time_limit`](Self::time_limit) at its default, the time limit is
    /// the one that binds (100 000 iterations took as little as 0.35 s on
    /// MotionBenchMaker problems where nearly every extension fails).
    pub max_iterations: usize,
    /// Wall-clock limit before [`PlanError::Timeout`]; `None` for no limit.
    /// Default 1 s.
    pub time_limit: Option<Duration>,
    /// Longest single extension step (Euclidean distance in joint space,
    /// radians/metres), at least 1e-4 (a connect takes distance / range
    /// steps). Default 0.75.
    pub range: f64,
    /// Seed of the sampler. Default 0.
    pub seed: u64,
    /// Try the direct edge start -> goal before growing trees. Default true.
    pub try_direct: bool,
    /// How far the start and goal may lie outside the bounds and still be
    /// accepted (they are used as given). Default 1e-5.
    pub bounds_tolerance: f64,
    /// Nodes to preallocate per tree. Trees grow past it if they need to.
    /// Default 4096.
    pub initial_tree_capacity: usize,
    /// Extend the smaller tree each iteration (and connect the larger one
    /// to it) instead of letting the trees take turns; equal sizes take
    /// turns. Default true: see the [module docs](super) for what it
    /// measured.
    pub balance_trees: bool,
    /// Dynamic-domain sampling (Yershova et al., "Dynamic-Domain RRTs",
    /// ICRA 2005, with the adaptive radius of Jaillet et al., IROS 2005):
    /// a sample farther from its nearest node than that node's radius is
    /// skipped before any motion check. `None` for plain RRT-Connect.
    /// Default: [`DynamicDomain::default`].
    pub dynamic_domain: Option<DynamicDomain>,
    /// How many iterations the first validator of a staged plan
    /// ([`Planner::plan_staged_into`], [`Planner::plan_lazy_staged_into`])
    /// grows the trees before the second takes over. Default 5000: see the
    /// [module docs](super) for what it measured.
    pub first_stage_iterations: usize,
    /// The step of the first [`opening_iterations`](Self::opening_iterations)
    /// iterations (extensions and connections), as a multiple of
    /// [`range`](Self::range), finite and positive: where start and goal
    /// see each other through open space the trees meet in fewer, longer
    /// steps; a cluttered problem goes on at `range` after them. Default
    /// 5/3 (1.25 at the default range): see the [module docs](super) for
    /// what it measured. It is tuned on arm problems: in the tests' 2-D
    /// world with a passage 0.05 wide (range 0.3), staged plans with it
    /// needed more than 5000 iterations for some seeds; set
    /// `opening_iterations` to 0 there.
    pub opening_scale: f64,
    /// How many iterations step by `range * opening_scale` (0: none).
    /// Default 150.
    pub opening_iterations: usize,
    /// Batched extensions in the first stage of a staged plan: once
    /// [`BATCH_AFTER`] of the stage's extensions were tried and at least 95 %
    /// of them failed, and the first validator tests configurations
    /// together ([`StateValidator::batches`]), the active tree draws 16
    /// samples at a time and their far ends are tested in one call
    /// ([`StateValidator::are_valid`]); the ones that pass go on to the
    /// rest of their motion one by one, in order, until one adds a node
    /// (the batch's remaining samples are then dropped). Default true: see
    /// the [module docs](super) for what it measured.
    pub batch_extensions: bool,
}

/// The radii of dynamic-domain sampling ([`PlannerOptions::dynamic_domain`]).
///
/// A node's radius starts unbounded. When an extension from it fails, it
/// becomes [`radius`](Self::radius), or, when already bounded, shrinks by the
/// factor `1 - alpha` (not below [`min_radius`](Self::min_radius)); when an
/// extension from a bounded node succeeds, its radius grows by `1 + alpha`.
/// Nodes on an obstacle's boundary thus stop drawing samples from the
/// far side of the obstacle, where every extension fails.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DynamicDomain {
    /// The radius a node gets at its first failed extension. Default 2.0.
    pub radius: f64,
    /// The relative step of the adaptive radius. Default 1e-4.
    pub alpha: f64,
    /// The least radius. Default 1.0.
    pub min_radius: f64,
}

impl Default for DynamicDomain {
    fn default() -> Self {
        Self {
            radius: 2.0,
            alpha: 1e-4,
            min_radius: 1.0,
        }
    }
}

impl Default for PlannerOptions {
    fn default() -> Self {
        Self {
            max_iterations: 1_000_000,
            time_limit: Some(Duration::from_secs(1)),
            range: 0.75,
            seed: 0,
            try_direct: true,
            bounds_tolerance: 1e-5,
            initial_tree_capacity: 4096,
            balance_trees: true,
            dynamic_domain: Some(DynamicDomain::default()),
            first_stage_iterations: 5000,
            opening_scale: 5.0 / 3.0,
            opening_iterations: 150,
            batch_extensions: true,
        }
    }
}

impl PlannerOptions {
    fn check(&self) -> Result<(), PlanError> {
        if !(self.range.is_finite() && self.range >= MIN_RANGE) {
            return Err(PlanError::InvalidOption {
                name: "range",
                value: self.range,
                reason: "must be finite and at least 1e-4",
            });
        }
        let opening = self.range * self.opening_scale;
        if !(opening.is_finite() && opening >= MIN_RANGE && self.opening_scale > 0.0) {
            return Err(PlanError::InvalidOption {
                name: "opening_scale",
                value: self.opening_scale,
                reason: "must be positive, and its step (range times it) finite and at least 1e-4",
            });
        }
        if !(self.bounds_tolerance.is_finite() && self.bounds_tolerance >= 0.0) {
            return Err(PlanError::InvalidOption {
                name: "bounds_tolerance",
                value: self.bounds_tolerance,
                reason: "must be non-negative and finite",
            });
        }
        if let Some(dd) = &self.dynamic_domain {
            for (name, value, ok) in [
                ("dynamic_domain.radius", dd.radius, dd.radius > 0.0),
                (
                    "dynamic_domain.alpha",
                    dd.alpha,
                    (0.0..1.0).contains(&dd.alpha),
                ),
                (
                    "dynamic_domain.min_radius",
                    dd.min_radius,
                    dd.min_radius > 0.0 && dd.min_radius <= dd.radius,
                ),
            ] {
                if !(value.is_finite() && ok) {
                    return Err(PlanError::InvalidOption {
                        name,
                        value,
                        reason: "radius > 0, 0 <= alpha < 1, 0 < min_radius <= radius, all finite",
                    });
                }
            }
        }
        Ok(())
    }
}

/// Samples an iteration draws at most, with dynamic domains, before one
/// lies within the active tree's domain (the iteration ends without an
/// extension after that many).
const DD_TRIES: usize = 100;

/// First-stage extensions tried before batching may start
/// ([`PlannerOptions::batch_extensions`]).
pub const BATCH_AFTER: u64 = 256;

/// Samples per batch of extensions (the widest kernel's lanes).
const BATCH: usize = 16;

/// Smallest accepted [`PlannerOptions::range`].
const MIN_RANGE: f64 = 1e-4;

/// Numbers of one successful plan.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlanStats {
    /// Iterations run (0 when the direct edge was valid).
    pub iterations: usize,
    /// Nodes in the start tree when the trees met.
    pub start_tree_nodes: usize,
    /// Nodes in the goal tree when the trees met.
    pub goal_tree_nodes: usize,
    /// Wall-clock planning time.
    pub elapsed: Duration,
    /// Whether the direct edge start -> goal was the answer.
    pub direct: bool,
    /// Where the time of a lazy plan went (all zero for the other plans).
    pub phases: LazyPhases,
}

/// Where the wall-clock time of a lazy plan
/// ([`Planner::plan_lazy_into`], [`Planner::plan_lazy_staged_into`]) went.
/// The phases run one after the other, so their sum is at most
/// [`PlanStats::elapsed`] (the rest is the checks of the arguments).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LazyPhases {
    /// The direct edge start -> goal with the fine validator.
    pub direct: Duration,
    /// Growing the trees: the first stage and the coarse validator.
    pub trees: Duration,
    /// The found path's waypoints and edges with the fine validator.
    pub path_check: Duration,
    /// Re-planning what the fine validator rejected (and, where that
    /// failed, the whole problem with the fine validator).
    pub repair: Duration,
}

/// A path and the numbers of the plan that found it.
#[derive(Clone, Debug, PartialEq)]
pub struct Solution {
    /// The path, from the start to the goal exactly; every edge passed the
    /// validator's motion check.
    pub path: JointPath,
    /// Planning numbers.
    pub stats: PlanStats,
}

/// One tree: flat node coordinates and parent indices, and the same
/// coordinates again in blocks of [`NN_LANES`] nodes stored dimension by
/// dimension for the nearest-neighbour scan.
#[derive(Clone, Debug)]
struct Tree {
    dof: usize,
    nodes: Vec<f64>,
    parents: Vec<usize>,
    /// Block `b` holds nodes `b * NN_LANES ..`: coordinate `k` of its node
    /// `j` at `(b * dof + k) * NN_LANES + j`; lanes past the last node hold
    /// `+inf`, so their distance is `+inf` and never the nearest.
    blocks: Vec<f64>,
    /// Each node's dynamic-domain radius (`+inf` until an extension from it
    /// fails).
    radii: Vec<f64>,
    /// Nodes whose radius is still `+inf`.
    unbounded: usize,
    /// The largest finite radius any node has had since the last reset (at
    /// least every current finite radius).
    radius_max: f64,
    /// The least and greatest coordinate of the nodes, joint by joint.
    low: Vec<f64>,
    high: Vec<f64>,
    /// The nearest-neighbour scan's instruction set (detected once, at
    /// construction).
    scan: Scan,
}

/// Nodes per block of the nearest-neighbour scan: one AVX-512 register of
/// `f64`, two AVX2 ones, four SSE2 ones.
const NN_LANES: usize = 8;

/// Parent of a root.
const ROOT: usize = usize::MAX;

impl Tree {
    fn with_capacity(dof: usize, capacity: usize) -> Self {
        Self {
            dof,
            nodes: Vec::with_capacity(dof * capacity),
            parents: Vec::with_capacity(capacity),
            blocks: Vec::with_capacity(dof * capacity.div_ceil(NN_LANES) * NN_LANES),
            radii: Vec::with_capacity(capacity),
            unbounded: 0,
            radius_max: 0.0,
            low: vec![f64::INFINITY; dof],
            high: vec![f64::NEG_INFINITY; dof],
            scan: Scan::best(),
        }
    }

    fn reset(&mut self, root: &[f64]) {
        self.nodes.clear();
        self.parents.clear();
        self.blocks.clear();
        self.radii.clear();
        self.unbounded = 0;
        self.radius_max = 0.0;
        self.low.fill(f64::INFINITY);
        self.high.fill(f64::NEG_INFINITY);
        self.add(root, ROOT);
    }

    fn len(&self) -> usize {
        self.parents.len()
    }

    #[inline]
    fn node(&self, i: usize) -> &[f64] {
        &self.nodes[i * self.dof..(i + 1) * self.dof]
    }

    #[inline]
    fn add(&mut self, q: &[f64], parent: usize) -> usize {
        let i = self.parents.len();
        self.nodes.extend_from_slice(q);
        self.parents.push(parent);
        self.radii.push(f64::INFINITY);
        self.unbounded += 1;
        for ((low, high), &x) in self.low.iter_mut().zip(&mut self.high).zip(q) {
            *low = low.min(x);
            *high = high.max(x);
        }
        let (block, lane) = (i / NN_LANES, i % NN_LANES);
        if lane == 0 {
            self.blocks
                .resize(self.blocks.len() + self.dof * NN_LANES, f64::INFINITY);
        }
        let base = block * self.dof * NN_LANES + lane;
        for (k, &x) in q.iter().enumerate() {
            self.blocks[base + k * NN_LANES] = x;
        }
        i
    }

    /// Sets node `i`'s dynamic-domain radius (finite: a radius never becomes
    /// `+inf` again).
    #[inline]
    fn set_radius(&mut self, i: usize, radius: f64) {
        if self.radii[i].is_infinite() {
            self.unbounded -= 1;
        }
        self.radii[i] = radius;
        self.radius_max = self.radius_max.max(radius);
    }

    /// The box that dynamic-domain samples are drawn in: `lower..upper`
    /// while a node's radius is unbounded; once every radius is finite, its
    /// intersection with the nodes' bounding box grown by the largest radius
    /// on every side. Every point within some node's radius of that node
    /// lies in it, so a sample outside it lies in no node's domain and is
    /// rejected whatever its nearest node: drawing uniformly in the smaller
    /// box and rejecting as before accepts the same samples with the same
    /// (uniform) distribution, in fewer draws. See the [module docs](super).
    fn domain_box(&self, lower: &[f64], upper: &[f64], box_low: &mut [f64], box_high: &mut [f64]) {
        box_low.copy_from_slice(lower);
        box_high.copy_from_slice(upper);
        if self.unbounded > 0 {
            return;
        }
        let r = self.radius_max;
        for (k, (bl, bh)) in box_low.iter_mut().zip(box_high.iter_mut()).enumerate() {
            *bl = bl.max(self.low[k] - r);
            *bh = bh.min(self.high[k] + r).max(*bl);
        }
    }

    /// Index of and squared distance to the node nearest `q`: a linear scan,
    /// [`NN_LANES`] nodes at a time. Each node's squared distance is summed
    /// over the coordinates in order, as [`distance_squared`] sums it, and
    /// the first node of the smallest distance wins, so the answer is the one
    /// of a node-by-node scan, bit for bit (a unit test compares them).
    #[inline]
    fn nearest(&self, q: &[f64]) -> (usize, f64) {
        self.scan.nearest(&self.blocks, q)
    }
}

/// The instruction set of the nearest-neighbour scan ([`nearest_blocks`]),
/// the widest this CPU has: the same arithmetic in each (no FMA), so the
/// same answer, bit for bit (a unit test compares them). With AVX-512 a
/// block's 8 distances are one register. On a 2-core AMD EPYC
/// (`mbm_bench --repeat 3`, alternating with AVX2 in rounds) it took the
/// bookshelves' plans, whose trees grow to thousands of nodes, from 326.9
/// to 315.2 ms summed on 25 of them (three rounds, median ratio 0.985; the
/// other sets within the noise) and from 474.3 to 462.4 ms on 40 (four
/// rounds, 0.988); an earlier try on another machine found no difference
/// (BENCHMARKS.md).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Scan {
    Portable,
    #[cfg(target_arch = "x86_64")]
    Avx2,
    #[cfg(target_arch = "x86_64")]
    Avx512,
}

impl Scan {
    fn best() -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f") {
                return Scan::Avx512;
            }
            if std::arch::is_x86_feature_detected!("avx2") {
                return Scan::Avx2;
            }
        }
        Scan::Portable
    }

    /// Every scan this CPU can run (for tests).
    #[cfg(test)]
    fn available() -> Vec<Self> {
        let mut all = vec![Scan::Portable];
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                all.push(Scan::Avx2);
            }
            if std::arch::is_x86_feature_detected!("avx512f") {
                all.push(Scan::Avx512);
            }
        }
        all
    }

    #[inline]
    fn nearest(self, blocks: &[f64], q: &[f64]) -> (usize, f64) {
        match self {
            Scan::Portable => nearest_blocks(blocks, q),
            // SAFETY: `Scan::best` and `Scan::available` give these only
            // where the CPU has the instructions.
            #[cfg(target_arch = "x86_64")]
            Scan::Avx2 => unsafe { nearest_avx2(blocks, q) },
            #[cfg(target_arch = "x86_64")]
            Scan::Avx512 => unsafe { nearest_avx512(blocks, q) },
        }
    }
}

/// [`nearest_blocks`] compiled for AVX2 (the same arithmetic: no FMA).
///
/// # Safety
/// The CPU must have AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn nearest_avx2(blocks: &[f64], q: &[f64]) -> (usize, f64) {
    nearest_blocks(blocks, q)
}

/// [`nearest_blocks`] compiled for AVX-512F (the same arithmetic: no FMA).
///
/// # Safety
/// The CPU must have AVX-512F.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn nearest_avx512(blocks: &[f64], q: &[f64]) -> (usize, f64) {
    nearest_blocks(blocks, q)
}

/// The scan of [`Tree::nearest`] over `blocks` (see [`Tree::blocks`]).
#[inline(always)]
fn nearest_blocks(blocks: &[f64], q: &[f64]) -> (usize, f64) {
    let mut best = 0;
    let mut best_d2 = f64::INFINITY;
    let dof = q.len();
    if dof == 0 {
        return (0, 0.0);
    }
    for (b, block) in blocks.chunks_exact(dof * NN_LANES).enumerate() {
        let mut d2 = [0.0f64; NN_LANES];
        for (column, &x) in block.chunks_exact(NN_LANES).zip(q) {
            for (d, &c) in d2.iter_mut().zip(column) {
                let t = c - x;
                *d += t * t;
            }
        }
        let least = d2.iter().fold(f64::INFINITY, |m, &d| m.min(d));
        if least < best_d2 {
            for (j, &d) in d2.iter().enumerate() {
                if d < best_d2 {
                    best_d2 = d;
                    best = b * NN_LANES + j;
                }
            }
        }
    }
    (best, best_d2)
}

/// Whether the start or the goal tree is the active one.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Side {
    Start,
    Goal,
}

/// RRT-Connect planner; see the [module docs](super).
///
/// Keep one per thread and reuse it: its trees and buffers survive between
/// plans, so later plans do not allocate.
#[derive(Clone, Debug)]
pub struct Planner {
    bounds: Bounds,
    options: PlannerOptions,
    start_tree: Tree,
    goal_tree: Tree,
    sample: Vec<f64>,
    step: Vec<f64>,
    /// The box of the active tree's dynamic-domain samples
    /// ([`Tree::domain_box`]).
    box_low: Vec<f64>,
    box_high: Vec<f64>,
    /// Whether a lazy plan is re-planning an edge (whose own rejected
    /// edges are then re-planned with the fine checks alone).
    repairing: bool,
    /// Each tree's batch of extensions (start, goal).
    batches: [Batch; 2],
}

impl Planner {
    /// A planner over `bounds`.
    ///
    /// Errors: [`PlanError::InvalidOption`] for a range below 1e-4 or not
    /// finite, or a negative or non-finite tolerance.
    pub fn new(bounds: Bounds, options: PlannerOptions) -> Result<Self, PlanError> {
        options.check()?;
        let dof = bounds.dof();
        let cap = options.initial_tree_capacity.max(1);
        Ok(Self {
            start_tree: Tree::with_capacity(dof, cap),
            goal_tree: Tree::with_capacity(dof, cap),
            sample: vec![0.0; dof],
            step: vec![0.0; dof],
            box_low: vec![0.0; dof],
            box_high: vec![0.0; dof],
            repairing: false,
            batches: [Batch::new(dof), Batch::new(dof)],
            bounds,
            options,
        })
    }

    /// Number of joints.
    pub fn dof(&self) -> usize {
        self.bounds.dof()
    }

    /// The bounds the planner samples in.
    pub fn bounds(&self) -> &Bounds {
        &self.bounds
    }

    /// The options.
    pub fn options(&self) -> &PlannerOptions {
        &self.options
    }

    /// Replaces the options (checked as in [`new`](Self::new)).
    pub fn set_options(&mut self, options: PlannerOptions) -> Result<(), PlanError> {
        options.check()?;
        self.options = options;
        Ok(())
    }

    /// Sets the seed of the next plans (e.g. one per candidate and segment).
    pub fn set_seed(&mut self, seed: u64) {
        self.options.seed = seed;
    }

    /// Plans from `start` to `goal`; see [`plan_into`](Self::plan_into).
    pub fn plan<V: StateValidator + ?Sized>(
        &mut self,
        start: &[f64],
        goal: &[f64],
        validator: &V,
    ) -> Result<Solution, PlanError> {
        self.solution(|p, path| p.plan_into(start, goal, validator, path))
    }

    /// Plans from `start` to `goal` and writes the path into `path` (its
    /// previous contents are replaced, its capacity reused). The path begins
    /// with `start` and ends with `goal` exactly, and every edge passed
    /// `validator.is_motion_valid`.
    ///
    /// Errors, in the order they are checked:
    /// [`PlanError::DimensionMismatch`] (start, goal or validator),
    /// [`PlanError::NonFinite`], [`PlanError::InvalidStart`] /
    /// [`PlanError::InvalidGoal`] (out of bounds, then in collision), and
    /// [`PlanError::Timeout`] / [`PlanError::IterationCap`] when the trees do
    /// not meet.
    pub fn plan_into<V: StateValidator + ?Sized>(
        &mut self,
        start: &[f64],
        goal: &[f64],
        validator: &V,
        path: &mut JointPath,
    ) -> Result<PlanStats, PlanError> {
        self.grow(start, goal, None::<(&V, usize)>, validator, path)
    }

    /// Runs `plan` into a new path: the `plan*` methods that return a
    /// [`Solution`].
    fn solution(
        &mut self,
        plan: impl FnOnce(&mut Self, &mut JointPath) -> Result<PlanStats, PlanError>,
    ) -> Result<Solution, PlanError> {
        let mut path = JointPath::with_capacity(self.dof(), 0);
        let stats = plan(self, &mut path)?;
        Ok(Solution { path, stats })
    }

    /// Plans from `start` to `goal` in two stages; see
    /// [`plan_staged_into`](Self::plan_staged_into).
    pub fn plan_staged<A, V>(
        &mut self,
        start: &[f64],
        goal: &[f64],
        first: &A,
        validator: &V,
    ) -> Result<Solution, PlanError>
    where
        A: StateValidator + ?Sized,
        V: StateValidator + ?Sized,
    {
        self.solution(|p, path| p.plan_staged_into(start, goal, first, validator, path))
    }

    /// [`plan_into`](Self::plan_into) with the trees grown by `first` in the
    /// first [`PlannerOptions::first_stage_iterations`] iterations and by
    /// `validator` after them (the trees are kept). `first` must pass only
    /// what `validator` passes (the spheres alone,
    /// [`SpheresOnly`](crate::world::SpheresOnly), before the exact checker
    /// decides what they flag, [`Confirmed`](crate::world::Confirmed)), so
    /// that every edge of the path passed `validator` too: the guarantee is
    /// `plan_into`'s with `validator`. Most problems are solved in the first
    /// stage, without the second's cost; a start or goal near an obstacle,
    /// or a passage that only the second finds free, still gets it. The
    /// start, goal and direct edge are checked with `validator`; where
    /// `first` rejects the start or the goal, `validator` grows the trees
    /// from the first iteration. Errors as `plan_into`, and
    /// [`PlanError::DimensionMismatch`] for a `first` of another dimension.
    pub fn plan_staged_into<A, V>(
        &mut self,
        start: &[f64],
        goal: &[f64],
        first: &A,
        validator: &V,
        path: &mut JointPath,
    ) -> Result<PlanStats, PlanError>
    where
        A: StateValidator + ?Sized,
        V: StateValidator + ?Sized,
    {
        let k = self.options.first_stage_iterations;
        self.grow(start, goal, Some((first, k)), validator, path)
    }

    /// [`plan_staged_into`](Self::plan_staged_into), `first` optional.
    fn grow<A, V>(
        &mut self,
        start: &[f64],
        goal: &[f64],
        first: Option<(&A, usize)>,
        validator: &V,
        path: &mut JointPath,
    ) -> Result<PlanStats, PlanError>
    where
        A: StateValidator + ?Sized,
        V: StateValidator + ?Sized,
    {
        let t0 = Instant::now();
        let dof = self.dof();
        check_config(start, dof, "the start configuration")?;
        check_config(goal, dof, "the goal configuration")?;
        check_validator_dof(validator.dof(), dof)?;
        let tol = self.options.bounds_tolerance;
        if let Some(why) = self.bounds.violation(start, tol) {
            return Err(PlanError::InvalidStart(why));
        }
        if let Some(why) = self.bounds.violation(goal, tol) {
            return Err(PlanError::InvalidGoal(why));
        }
        if !validator.is_valid(start) {
            return Err(PlanError::InvalidStart(InvalidState::InCollision));
        }
        if !validator.is_valid(goal) {
            return Err(PlanError::InvalidGoal(InvalidState::InCollision));
        }
        if let Some((f, _)) = first {
            check_validator_dof(f.dof(), dof)?;
        }

        path.reset(dof);
        if self.options.try_direct && validator.is_motion_valid(start, goal) {
            path.push(start);
            path.push(goal);
            return Ok(PlanStats {
                iterations: 0,
                start_tree_nodes: 0,
                goal_tree_nodes: 0,
                elapsed: t0.elapsed(),
                direct: true,
                phases: LazyPhases::default(),
            });
        }
        // The first stage only where it runs at all, and only past the
        // direct edge (which most generator segments take).
        let first = first.filter(|&(f, k)| k > 0 && f.is_valid(start) && f.is_valid(goal));

        let Self {
            bounds,
            options,
            start_tree,
            goal_tree,
            sample,
            step,
            box_low,
            box_high,
            repairing: _,
            batches,
        } = self;
        start_tree.reset(start);
        goal_tree.reset(goal);
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(options.seed);
        let mut side = Side::Start;
        for b in batches.iter_mut() {
            b.clear();
        }
        // The first stage's extensions tried and failed (for batching).
        let (mut tried, mut failed) = (0u64, 0u64);
        let may_batch = options.batch_extensions && first.is_some_and(|(f, _)| f.batches());

        for iteration in 0..options.max_iterations {
            let range = if iteration < options.opening_iterations {
                options.range * options.opening_scale
            } else {
                options.range
            };
            if let Some(limit) = options.time_limit {
                let elapsed = t0.elapsed();
                if elapsed > limit {
                    return Err(PlanError::Timeout {
                        elapsed,
                        iterations: iteration,
                        start_tree_nodes: start_tree.len(),
                        goal_tree_nodes: goal_tree.len(),
                    });
                }
            }
            // The smaller tree extends (balanced); equal sizes, or
            // `balance_trees` off: the trees take turns.
            let forward = if options.balance_trees && start_tree.len() != goal_tree.len() {
                start_tree.len() < goal_tree.len()
            } else {
                side == Side::Start
            };
            let (active, other) = if forward {
                (&mut *start_tree, &mut *goal_tree)
            } else {
                (&mut *goal_tree, &mut *start_tree)
            };
            side = if forward { Side::Goal } else { Side::Start };

            // Extend the active tree one step towards a sample: with
            // dynamic domains, the first of up to `DD_TRIES` samples, drawn
            // in the tree's domain box, that lies within its nearest node's
            // domain.
            let dd = options.dynamic_domain.as_ref();
            let mut extension = Extension::Outside;
            let in_first = first.filter(|&(_, k)| iteration < k).map(|(f, _)| f);
            let batching = may_batch && tried >= BATCH_AFTER && failed * 20 >= tried * 19;
            match in_first {
                Some(f) if batching => {
                    let batch = &mut batches[usize::from(!forward)];
                    // A sample whose node's domain shrank since it was drawn
                    // is skipped; so are up to `DD_TRIES` of them.
                    for _ in 0..DD_TRIES {
                        if batch.is_spent(active) {
                            set_box(active, bounds, dd, box_low, box_high);
                            let draw = Draw {
                                low: box_low,
                                high: box_high,
                                range,
                                dd,
                            };
                            batch.fill(active, &mut rng, &draw, f);
                        }
                        extension = batch.next(active, dd, f);
                        if !matches!(extension, Extension::Outside) {
                            break;
                        }
                    }
                }
                _ => {
                    set_box(active, bounds, dd, box_low, box_high);
                    for _ in 0..if dd.is_some() { DD_TRIES } else { 1 } {
                        for ((s, lo), hi) in sample.iter_mut().zip(&*box_low).zip(&*box_high) {
                            *s = lo + rng.random::<f64>() * (hi - lo);
                        }
                        extension = match in_first {
                            Some(f) => extend(active, sample, step, range, dd, f),
                            None => extend(active, sample, step, range, dd, validator),
                        };
                        if !matches!(extension, Extension::Outside) {
                            break;
                        }
                    }
                }
            }
            if in_first.is_some() && !matches!(extension, Extension::Outside) {
                tried += 1;
                failed += u64::from(matches!(extension, Extension::Failed));
            }
            let Extension::Added(new) = extension else {
                continue;
            };
            // Connect the other tree to the new node.
            let target = active.node(new);
            let meet = match first {
                Some((f, k)) if iteration < k => connect(other, target, step, range, f),
                _ => connect(other, target, step, range, validator),
            };
            let Some(meet) = meet else {
                continue;
            };
            let (start_end, goal_end) = if forward { (new, meet) } else { (meet, new) };
            write_path(start_tree, start_end, goal_tree, goal_end, path);
            let stats = PlanStats {
                iterations: iteration + 1,
                start_tree_nodes: start_tree.len(),
                goal_tree_nodes: goal_tree.len(),
                elapsed: t0.elapsed(),
                direct: false,
                phases: LazyPhases::default(),
            };
            tracing::trace!(?stats, waypoints = path.len(), "rrt-connect solved");
            return Ok(stats);
        }
        tracing::debug!(
            iterations = options.max_iterations,
            start_tree_nodes = start_tree.len(),
            goal_tree_nodes = goal_tree.len(),
            "rrt-connect hit the iteration cap"
        );
        Err(PlanError::IterationCap {
            iterations: options.max_iterations,
            elapsed: t0.elapsed(),
            start_tree_nodes: start_tree.len(),
            goal_tree_nodes: goal_tree.len(),
        })
    }
}

impl Planner {
    /// Plans from `start` to `goal` with `coarse` growing the trees, then
    /// makes the path valid for `fine`; see [`plan_lazy_into`](Self::plan_lazy_into).
    pub fn plan_lazy<C, F>(
        &mut self,
        start: &[f64],
        goal: &[f64],
        coarse: &C,
        fine: &F,
    ) -> Result<Solution, PlanError>
    where
        C: StateValidator + ?Sized,
        F: StateValidator + ?Sized,
    {
        self.solution(|p, path| p.plan_lazy_into(start, goal, coarse, fine, path))
    }

    /// Lazy motion checks: the direct edge (when
    /// [`PlannerOptions::try_direct`]) is checked with `fine`; then the trees grow with `coarse` (the same
    /// configurations as `fine` but its motions checked at a coarser step,
    /// e.g. [`Confirmed`](crate::world::Confirmed) at 3x the resolution),
    /// and only the edges of the path found are checked with `fine`. An edge
    /// `fine` rejects (it grazes something between the coarse points) is
    /// re-planned between its two ends (between the nearest waypoints on
    /// either side that `fine` passes, where it rejects a waypoint too:
    /// possible only with a first stage that is not conservative, see
    /// [`plan_lazy_staged_into`](Self::plan_lazy_staged_into)) in the same way (trees with `coarse`,
    /// their path's edges with `fine`, and an edge `fine` rejects there
    /// re-planned with `fine` alone), and the sub-path spliced in; if that
    /// fails, the whole problem is planned again with `fine` alone, in the
    /// time left. Either way every edge of the result passed
    /// `fine.is_motion_valid`, as with [`plan_into`](Self::plan_into) on
    /// `fine`; most motions a planner checks are tree edges that never reach
    /// the path, so most of the fine points are never checked.
    ///
    /// Seeded and deterministic like `plan_into` (a re-planned edge, or run
    /// of edges, from waypoint `k` uses the seed `seed + k + 1`). The time limit and iteration cap apply to
    /// the whole call; the stats count the coarse plan's iterations plus the
    /// re-plans', and [`PlanStats::phases`] says where the time went (the
    /// direct edge, the trees, the path's fine checks, the re-plans).
    /// Errors as `plan_into` with `coarse`, which must accept
    /// the same configurations as `fine` (`is_valid`: only its motion step
    /// differs), so the start and goal are checked once; the fine motion
    /// checks of the path test them again, ends included.
    pub fn plan_lazy_into<C, F>(
        &mut self,
        start: &[f64],
        goal: &[f64],
        coarse: &C,
        fine: &F,
        path: &mut JointPath,
    ) -> Result<PlanStats, PlanError>
    where
        C: StateValidator + ?Sized,
        F: StateValidator + ?Sized,
    {
        self.lazy(start, goal, None::<(&C, usize)>, coarse, fine, path)
    }

    /// Plans lazily in two stages; see
    /// [`plan_lazy_staged_into`](Self::plan_lazy_staged_into).
    pub fn plan_lazy_staged<A, C, F>(
        &mut self,
        start: &[f64],
        goal: &[f64],
        first: &A,
        coarse: &C,
        fine: &F,
    ) -> Result<Solution, PlanError>
    where
        A: StateValidator + ?Sized,
        C: StateValidator + ?Sized,
        F: StateValidator + ?Sized,
    {
        self.solution(|p, path| p.plan_lazy_staged_into(start, goal, first, coarse, fine, path))
    }

    /// [`plan_lazy_into`](Self::plan_lazy_into) with the trees grown first
    /// by `first`, then by `coarse`, as
    /// [`plan_staged_into`](Self::plan_staged_into) does; the path's edges
    /// are then checked, and re-planned, with `fine` as in `plan_lazy_into`.
    /// Unlike `plan_staged_into`, `first` may pass what `coarse` and `fine`
    /// reject (the approximate sphere model of
    /// [`World::approximate_spheres`](crate::world::World::approximate_spheres),
    /// which is cheaper than the conservative one): the trees may then hold
    /// nodes in contact, and the path through them edges and waypoints
    /// `fine` rejects, which are re-planned between the nearest waypoints
    /// `fine` passes. Every edge of the result passed `fine` either way.
    pub fn plan_lazy_staged_into<A, C, F>(
        &mut self,
        start: &[f64],
        goal: &[f64],
        first: &A,
        coarse: &C,
        fine: &F,
        path: &mut JointPath,
    ) -> Result<PlanStats, PlanError>
    where
        A: StateValidator + ?Sized,
        C: StateValidator + ?Sized,
        F: StateValidator + ?Sized,
    {
        let k = self.options.first_stage_iterations;
        self.lazy(start, goal, Some((first, k)), coarse, fine, path)
    }

    /// [`plan_lazy_staged_into`](Self::plan_lazy_staged_into), `first`
    /// optional.
    fn lazy<A, C, F>(
        &mut self,
        start: &[f64],
        goal: &[f64],
        first: Option<(&A, usize)>,
        coarse: &C,
        fine: &F,
        path: &mut JointPath,
    ) -> Result<PlanStats, PlanError>
    where
        A: StateValidator + ?Sized,
        C: StateValidator + ?Sized,
        F: StateValidator + ?Sized,
    {
        let t0 = Instant::now();
        check_validator_dof(fine.dof(), self.dof())?;
        let saved = self.options.clone();
        let mut phases = LazyPhases::default();
        if saved.try_direct {
            // The direct edge with the fine checks at once (it is the
            // answer for most table-top problems): the start and goal
            // checks, the edge, and no iterations.
            self.options.max_iterations = 0;
            let t = Instant::now();
            let direct = self.plan_into(start, goal, fine, path);
            phases.direct = t.elapsed();
            self.options.max_iterations = saved.max_iterations;
            match direct {
                Ok(mut stats) => {
                    stats.phases = phases;
                    stats.elapsed = t0.elapsed();
                    return Ok(stats);
                }
                Err(PlanError::IterationCap { .. }) => {}
                Err(e) => return Err(e),
            }
            self.options.try_direct = false;
        }
        let t = Instant::now();
        let coarse_plan = self.grow(start, goal, first, coarse, path);
        phases.trees = t.elapsed();
        self.options = saved.clone();
        let mut stats = coarse_plan?;
        let t = Instant::now();
        let bad = rejected_runs(path, fine);
        phases.path_check = t.elapsed();
        stats.phases = phases;
        if bad.is_empty() {
            stats.elapsed = t0.elapsed();
            return Ok(stats);
        }
        let t = Instant::now();
        tracing::debug!(
            runs = bad.len(),
            "lazy plan: re-planning the runs the fine check rejects"
        );
        let result = self.repair(path, &bad, first, coarse, fine, t0, &mut stats);
        let result = match result {
            Ok(()) => Ok(()),
            Err(_) => {
                // The whole problem with the fine checks, in the time left.
                self.options = saved.clone();
                self.options.time_limit = saved.time_limit.map(|l| l.saturating_sub(t0.elapsed()));
                self.options.max_iterations = saved.max_iterations.saturating_sub(stats.iterations);
                let before = stats.iterations;
                self.plan_into(start, goal, fine, path)
                    .map(|s| {
                        stats.iterations += s.iterations;
                        stats.start_tree_nodes = s.start_tree_nodes;
                        stats.goal_tree_nodes = s.goal_tree_nodes;
                        stats.direct = s.direct;
                    })
                    .map_err(|e| whole_plan(e, t0, before))
            }
        };
        self.options = saved;
        result?;
        stats.phases.repair = t.elapsed();
        stats.elapsed = t0.elapsed();
        Ok(stats)
    }

    /// Re-plans the edges `bad` of `path` (see
    /// [`plan_lazy_into`](Self::plan_lazy_into)): lazily again, with the
    /// same validators, and with `fine` alone within such a re-plan. The
    /// options are restored by the caller.
    #[allow(clippy::too_many_arguments)]
    fn repair<A, C, F>(
        &mut self,
        path: &mut JointPath,
        bad: &[(usize, usize)],
        first: Option<(&A, usize)>,
        coarse: &C,
        fine: &F,
        t0: Instant,
        stats: &mut PlanStats,
    ) -> Result<(), PlanError>
    where
        A: StateValidator + ?Sized,
        C: StateValidator + ?Sized,
        F: StateValidator + ?Sized,
    {
        let saved = self.options.clone();
        let dof = self.dof();
        let mut out = JointPath::with_capacity(dof, path.len());
        let mut sub = JointPath::with_capacity(dof, 0);
        let mut next_bad = bad.iter().copied().peekable();
        let mut k = 0;
        while k < path.len() {
            let Some(a) = path.waypoint(k) else { break };
            let Some((_, j)) = next_bad.next_if(|&(i, _)| i == k) else {
                out.push(a);
                k += 1;
                continue;
            };
            let Some(b) = path.waypoint(j) else { break };
            self.options.seed = saved.seed.wrapping_add(k as u64 + 1);
            self.options.try_direct = false;
            self.options.time_limit = saved.time_limit.map(|l| l.saturating_sub(t0.elapsed()));
            self.options.max_iterations = saved.max_iterations.saturating_sub(stats.iterations);
            let replan = if self.repairing {
                self.plan_into(a, b, fine, &mut sub)
            } else {
                self.repairing = true;
                let r = self.lazy(a, b, first, coarse, fine, &mut sub);
                self.repairing = false;
                r
            };
            let s = match replan {
                Ok(s) => s,
                Err(e) => {
                    // What the failed re-plan used counts against the budget
                    // of the whole plan.
                    if let PlanError::Timeout { iterations, .. }
                    | PlanError::IterationCap { iterations, .. } = e
                    {
                        stats.iterations += iterations;
                    }
                    return Err(e);
                }
            };
            stats.iterations += s.iterations;
            // The sub-path from a up to (not including) b, which comes next.
            for w in sub.waypoints().take(sub.len().saturating_sub(1)) {
                out.push(w);
            }
            k = j;
        }
        *path = out;
        Ok(())
    }
}

/// The parts of `path` that `fine` rejects, as runs `(i, j)` of waypoint
/// indices (`i < j`, in order, not overlapping): every edge `fine` rejects
/// lies in a run, and so does every waypoint it rejects (with both its
/// edges), while the ends of every run pass `fine`, so a run can be
/// re-planned between them. A waypoint a rejected edge reaches is tested on
/// its own; the others passed as an end of the motion check of an edge
/// (the path's first waypoint is taken as valid: the plan's start). A
/// first stage that is not conservative
/// ([`World::approximate_spheres`](crate::world::World::approximate_spheres))
/// leaves tree nodes in contact on the path.
fn rejected_runs<F: StateValidator + ?Sized>(path: &JointPath, fine: &F) -> Vec<(usize, usize)> {
    let n = path.len();
    let mut runs = Vec::new();
    let mut k = 0;
    while k + 1 < n {
        let (a, b) = (path.waypoint(k), path.waypoint(k + 1));
        if a.zip(b).is_some_and(|(a, b)| fine.is_motion_valid(a, b)) {
            k += 1;
            continue;
        }
        // The run goes on through the waypoints `fine` rejects; the last
        // waypoint is the plan's goal.
        let mut j = k + 1;
        while j + 1 < n && path.waypoint(j).is_none_or(|w| !fine.is_valid(w)) {
            j += 1;
        }
        runs.push((k, j));
        k = j;
    }
    runs
}

/// `e`, from a re-plan after `before` iterations of a lazy plan that began
/// at `t0`, with the whole plan's elapsed time and iterations when it ran out
/// of either.
fn whole_plan(e: PlanError, t0: Instant, before: usize) -> PlanError {
    match e {
        PlanError::Timeout {
            iterations,
            start_tree_nodes,
            goal_tree_nodes,
            ..
        } => PlanError::Timeout {
            elapsed: t0.elapsed(),
            iterations: before.saturating_add(iterations),
            start_tree_nodes,
            goal_tree_nodes,
        },
        PlanError::IterationCap {
            iterations,
            start_tree_nodes,
            goal_tree_nodes,
            ..
        } => PlanError::IterationCap {
            iterations: before.saturating_add(iterations),
            elapsed: t0.elapsed(),
            start_tree_nodes,
            goal_tree_nodes,
        },
        other => other,
    }
}

/// What [`extend`] did.
enum Extension {
    /// The new node's index.
    Added(usize),
    /// The motion was invalid (or the target is a node already).
    Failed,
    /// The target lies outside the nearest node's dynamic domain: nothing
    /// was checked.
    Outside,
}

/// Steps from `tree`'s node nearest `target` towards it by at most `range`
/// and adds the new node if the motion is valid. With `dd`, a target beyond
/// the nearest node's radius is skipped (no motion check) and the radius
/// adapts to the outcome ([`DynamicDomain`]).
#[inline]
fn extend<V: StateValidator + ?Sized>(
    tree: &mut Tree,
    target: &[f64],
    step: &mut [f64],
    range: f64,
    dd: Option<&DynamicDomain>,
    validator: &V,
) -> Extension {
    let near = match toward(tree, target, range, dd, step) {
        Toward::Outside => return Extension::Outside,
        Toward::Node => return Extension::Failed,
        Toward::Step { near, .. } => near,
    };
    let radius = tree.radii[near];
    let valid = validator.is_motion_valid(tree.node(near), step);
    settle(tree, near, radius, valid.then_some(step), dd)
}

/// Where a step of `tree` towards `target` goes.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Toward {
    /// `target` lies outside its nearest node's dynamic domain.
    Outside,
    /// `target` is a node already.
    Node,
    /// From node `near` (squared distance `d2` from `target`) to the step's
    /// far end.
    Step { near: usize, d2: f64 },
}

/// The step from `tree`'s node nearest `target` towards it, at most
/// `range` long, its far end written to `far` (`target` itself when it is
/// within `range`); nothing written when it is [`Toward::Outside`] the
/// node's domain (with `dd`) or a [`Toward::Node`].
#[inline]
fn toward(
    tree: &Tree,
    target: &[f64],
    range: f64,
    dd: Option<&DynamicDomain>,
    far: &mut [f64],
) -> Toward {
    let (near, d2) = tree.nearest(target);
    let radius = tree.radii[near];
    if dd.is_some() && d2 > radius * radius {
        return Toward::Outside;
    }
    if d2 == 0.0 {
        return Toward::Node;
    }
    if d2 <= range * range {
        far.copy_from_slice(target);
    } else {
        super::interpolate(tree.node(near), target, range / d2.sqrt(), far);
    }
    Toward::Step { near, d2 }
}

/// The box the active tree's samples are drawn in: its dynamic domains'
/// ([`Tree::domain_box`]) or the bounds.
fn set_box(
    tree: &Tree,
    bounds: &Bounds,
    dd: Option<&DynamicDomain>,
    box_low: &mut [f64],
    box_high: &mut [f64],
) {
    if dd.is_some() {
        tree.domain_box(bounds.lower(), bounds.upper(), box_low, box_high);
    } else {
        box_low.copy_from_slice(bounds.lower());
        box_high.copy_from_slice(bounds.upper());
    }
}

/// How a batch draws its samples: the box, the step, the domains.
struct Draw<'a> {
    low: &'a [f64],
    high: &'a [f64],
    range: f64,
    dd: Option<&'a DynamicDomain>,
}

/// What one sample of a [`Batch`] became.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Drawn {
    /// No sample of `DD_TRIES` fell in its nearest node's domain.
    Outside,
    /// The sample is a node already.
    Node,
    /// A far end to test: its index among the batch's far ends.
    FarEnd(usize),
}

/// A tree's batch of extensions ([`PlannerOptions::batch_extensions`]):
/// [`BATCH`] samples drawn at once, each with its nearest node and the
/// far end of the step towards it, the far ends tested in one call, then
/// taken one per iteration, in order, while the tree is unchanged. Its
/// buffers are the planner's, kept between plans.
#[derive(Clone, Debug)]
struct Batch {
    far: Vec<f64>,
    sample: Vec<f64>,
    drawn: [Drawn; BATCH],
    near: [usize; BATCH],
    d2: [f64; BATCH],
    valid: [bool; BATCH],
    /// The next sample to take.
    next: usize,
    /// The tree's size when the batch was drawn.
    tree_len: usize,
}

impl Batch {
    fn new(dof: usize) -> Self {
        Self {
            far: vec![0.0; BATCH * dof],
            sample: vec![0.0; dof],
            drawn: [Drawn::Outside; BATCH],
            near: [0; BATCH],
            d2: [0.0; BATCH],
            valid: [false; BATCH],
            next: BATCH,
            tree_len: 0,
        }
    }

    /// Empties the batch (a new plan).
    fn clear(&mut self) {
        self.next = BATCH;
    }

    /// Whether every sample was taken, or `tree` grew since they were drawn
    /// (their nearest nodes may have changed).
    fn is_spent(&self, tree: &Tree) -> bool {
        self.next >= BATCH || self.tree_len != tree.len()
    }

    /// Draws [`BATCH`] samples for `tree` as [`extend`] would, each the
    /// first of up to `DD_TRIES` within its nearest node's domain, and tests
    /// their far ends together.
    fn fill<V: StateValidator + ?Sized>(
        &mut self,
        tree: &Tree,
        rng: &mut rand_xoshiro::Xoshiro256PlusPlus,
        draw: &Draw<'_>,
        validator: &V,
    ) {
        let dof = tree.dof;
        self.next = 0;
        self.tree_len = tree.len();
        let mut ends = 0;
        for j in 0..BATCH {
            self.drawn[j] = Drawn::Outside;
            for _ in 0..if draw.dd.is_some() { DD_TRIES } else { 1 } {
                for ((s, lo), hi) in self.sample.iter_mut().zip(draw.low).zip(draw.high) {
                    *s = lo + rng.random::<f64>() * (hi - lo);
                }
                let far = &mut self.far[ends * dof..(ends + 1) * dof];
                match toward(tree, &self.sample, draw.range, draw.dd, far) {
                    Toward::Outside => continue,
                    Toward::Node => self.drawn[j] = Drawn::Node,
                    Toward::Step { near, d2 } => {
                        self.drawn[j] = Drawn::FarEnd(ends);
                        self.near[j] = near;
                        self.d2[j] = d2;
                        ends += 1;
                    }
                }
                break;
            }
        }
        validator.are_valid(&self.far[..ends * dof], &mut self.valid[..ends]);
    }

    /// The next sample's extension, as [`extend`] makes it (the motion's
    /// far end already tested), the domains adapting the same way.
    fn next<V: StateValidator + ?Sized>(
        &mut self,
        tree: &mut Tree,
        dd: Option<&DynamicDomain>,
        validator: &V,
    ) -> Extension {
        let j = self.next;
        self.next += 1;
        let dof = tree.dof;
        let end = match self.drawn[j] {
            Drawn::Outside => return Extension::Outside,
            Drawn::Node => return Extension::Failed,
            Drawn::FarEnd(end) => end,
        };
        let near = self.near[j];
        let radius = tree.radii[near];
        if dd.is_some() && self.d2[j] > radius * radius {
            return Extension::Outside;
        }
        let far = &self.far[end * dof..(end + 1) * dof];
        let valid = self.valid[end] && validator.is_motion_valid_to_valid(tree.node(near), far);
        settle(tree, near, radius, valid.then_some(far), dd)
    }
}

/// The end of an extension from node `near` (radius `radius` before it):
/// the node added at `to` when the motion was valid (`Some`), the node's
/// dynamic domain adapted either way.
fn settle(
    tree: &mut Tree,
    near: usize,
    radius: f64,
    to: Option<&[f64]>,
    dd: Option<&DynamicDomain>,
) -> Extension {
    if let Some(dd) = dd {
        match (to.is_some(), radius.is_finite()) {
            (true, true) => tree.set_radius(near, radius * (1.0 + dd.alpha)),
            (true, false) => {}
            (false, true) => tree.set_radius(near, (radius * (1.0 - dd.alpha)).max(dd.min_radius)),
            (false, false) => tree.set_radius(near, dd.radius),
        }
    }
    match to {
        Some(q) => Extension::Added(tree.add(q, near)),
        None => Extension::Failed,
    }
}

/// Grows `tree` from its node nearest `target` towards it in steps of at most
/// `range` while the motions are valid. Returns the node joined to `target`
/// by a valid edge (the trees meet there), or `None` when a step fails.
#[inline]
fn connect<V: StateValidator + ?Sized>(
    tree: &mut Tree,
    target: &[f64],
    step: &mut [f64],
    range: f64,
    validator: &V,
) -> Option<usize> {
    let (mut near, mut d2) = tree.nearest(target);
    loop {
        let from = tree.node(near);
        if d2 <= range * range {
            return (d2 == 0.0 || validator.is_motion_valid(from, target)).then_some(near);
        }
        super::interpolate(from, target, range / d2.sqrt(), step);
        if !validator.is_motion_valid(from, step) {
            return None;
        }
        near = tree.add(step, near);
        let next = distance_squared(step, target);
        if !(next < d2) {
            return None; // no progress (rounding): give up rather than loop
        }
        d2 = next;
    }
}

/// Writes root(start) .. `start_end`, then `goal_end` .. root(goal) into
/// `path`. When the two ends coincide (a connect that landed exactly on the
/// node), the duplicate is written once.
fn write_path(start: &Tree, start_end: usize, goal: &Tree, goal_end: usize, path: &mut JointPath) {
    let dof = start.dof;
    // Start side: walk to the root, then reverse in place.
    let mut i = start_end;
    while i != ROOT {
        path.push(start.node(i));
        i = start.parents[i];
    }
    let flat = path.flat_mut();
    let n = flat.len() / dof;
    for k in 0..n / 2 {
        for j in 0..dof {
            flat.swap(k * dof + j, (n - 1 - k) * dof + j);
        }
    }
    // Goal side: already in order from the meeting node to the root.
    let mut i = goal_end;
    if goal.node(i) == start.node(start_end) {
        i = goal.parents[i];
    }
    while i != ROOT {
        path.push(goal.node(i));
        i = goal.parents[i];
    }
    // At least two waypoints: the extended tree's new node is never its root.
}

#[cfg(test)]
#[allow(clippy::expect_used)]
mod tests {
    use super::*;

    /// The node-by-node scan the blocked one replaces.
    fn nearest_one_by_one(tree: &Tree, q: &[f64]) -> (usize, f64) {
        let mut best = (0, f64::INFINITY);
        for i in 0..tree.len() {
            let d2 = distance_squared(tree.node(i), q);
            if d2 < best.1 {
                best = (i, d2);
            }
        }
        best
    }

    #[test]
    fn the_domain_box_holds_every_domain_and_is_the_bounds_while_a_radius_is_unbounded() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let (lower, upper) = (vec![-3.0, -0.5, 0.0], vec![3.0, 0.5, 0.4]);
        let (mut low, mut high) = (vec![0.0; 3], vec![0.0; 3]);
        let mut tree = Tree::with_capacity(3, 4);
        tree.reset(&[0.0, 0.0, 0.2]);
        for n in 1..40 {
            // A tree around its root, as a trapped tree is.
            let q: Vec<f64> = [0.0, 0.0, 0.2]
                .iter()
                .map(|x| x + rng.random_range(-0.3..0.3))
                .collect();
            tree.add(&q, n - 1);
            tree.domain_box(&lower, &upper, &mut low, &mut high);
            // A node whose radius is still unbounded: the whole bounds.
            assert_eq!((&low, &high), (&lower, &upper));
        }
        // Bound every radius, as failed extensions do, then grow and shrink
        // some of them.
        for i in 0..tree.len() {
            tree.set_radius(i, rng.random_range(0.05..0.3));
            if i + 1 < tree.len() {
                tree.domain_box(&lower, &upper, &mut low, &mut high);
                assert_eq!(
                    (&low, &high),
                    (&lower, &upper),
                    "{} unbounded",
                    tree.unbounded
                );
            }
        }
        for _ in 0..100 {
            let i = rng.random_range(0..tree.len());
            let r = tree.radii[i] * rng.random_range(0.9..1.1);
            tree.set_radius(i, r);
        }
        tree.domain_box(&lower, &upper, &mut low, &mut high);
        assert!(
            (0..3).any(|k| low[k] > lower[k] || high[k] < upper[k]),
            "the box shrank"
        );
        // Points of each node's domain: inside the box, or outside the bounds.
        for i in 0..tree.len() {
            let (node, r) = (tree.node(i).to_vec(), tree.radii[i]);
            for _ in 0..200 {
                let dir: Vec<f64> = (0..3).map(|_| rng.random_range(-1.0..1.0)).collect();
                let norm = dir.iter().map(|x| x * x).sum::<f64>().sqrt().max(1e-12);
                let t = r * rng.random_range(0.0..=1.0) / norm;
                let p: Vec<f64> = node.iter().zip(&dir).map(|(x, d)| x + t * d).collect();
                assert!(distance_squared(&p, &node) <= r * r * (1.0 + 1e-12));
                let in_bounds = (0..3).all(|k| (lower[k]..=upper[k]).contains(&p[k]));
                let in_box = (0..3).all(|k| (low[k]..=high[k]).contains(&p[k]));
                assert!(
                    in_box || !in_bounds,
                    "node {i}, point {p:?}, box {low:?}..{high:?}"
                );
            }
        }
    }

    #[test]
    fn blocked_nearest_is_the_node_by_node_nearest_bit_for_bit() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        for dof in [1, 3, 7, 8, 9] {
            let mut tree = Tree::with_capacity(dof, 4);
            let root: Vec<f64> = (0..dof).map(|_| rng.random_range(-3.0..3.0)).collect();
            tree.reset(&root);
            for n in 1..70 {
                // Coarse values make ties (equal distances) common.
                let q: Vec<f64> = (0..dof)
                    .map(|_| f64::from(rng.random_range(-4i8..4)) * 0.5)
                    .collect();
                let node: Vec<f64> = if n % 5 == 0 {
                    tree.node(n / 2).to_vec() // duplicates: exact ties
                } else {
                    (0..dof)
                        .map(|_| f64::from(rng.random_range(-4i8..4)) * 0.5)
                        .collect()
                };
                tree.add(&node, n - 1);
                let (i, d2) = tree.nearest(&q);
                let (j, e2) = nearest_one_by_one(&tree, &q);
                assert_eq!((i, d2.to_bits()), (j, e2.to_bits()), "dof {dof}, {n} nodes");
                for scan in Scan::available() {
                    let (k, f2) = scan.nearest(&tree.blocks, &q);
                    assert_eq!((k, f2.to_bits()), (j, e2.to_bits()), "{scan:?}");
                }
            }
        }
    }

    /// A 1-D world whose configurations in `(lo, hi)` are in contact; a
    /// motion is valid when it does not meet that interval.
    struct Gap {
        lo: f64,
        hi: f64,
    }

    impl StateValidator for Gap {
        fn dof(&self) -> usize {
            1
        }
        fn is_valid(&self, q: &[f64]) -> bool {
            !(q[0] > self.lo && q[0] < self.hi)
        }
        fn is_motion_valid(&self, a: &[f64], b: &[f64]) -> bool {
            let (x, y) = (a[0].min(b[0]), a[0].max(b[0]));
            self.is_valid(a) && self.is_valid(b) && !(x < self.hi && y > self.lo)
        }
    }

    #[test]
    fn rejected_runs_go_between_waypoints_that_pass() {
        let runs = |points: &[f64], gap: &Gap| {
            let path = JointPath::from_flat(1, points.to_vec()).expect("a 1-D path");
            rejected_runs(&path, gap)
        };
        let gap = Gap { lo: 1.0, hi: 2.0 };
        // Nothing rejected.
        assert_eq!(
            runs(&[0.0, 0.5, 0.9, 3.0, 2.5], &Gap { lo: 5.0, hi: 6.0 }),
            []
        );
        // One edge across the gap, its ends outside it.
        assert_eq!(runs(&[0.0, 0.5, 2.5, 3.0], &gap), [(1, 2)]);
        // Waypoints in the gap: the run goes on to the next one outside it.
        assert_eq!(runs(&[0.0, 0.5, 1.2, 1.8, 2.5, 3.0], &gap), [(1, 4)]);
        // Two runs, the second ending at the last waypoint.
        assert_eq!(
            runs(&[0.0, 1.5, 2.5, 3.0, 2.5, 1.5, 0.5], &gap),
            [(0, 2), (4, 6)]
        );
        // A run ends where the next begins: each is re-planned on its own.
        assert_eq!(runs(&[0.0, 1.5, 2.5, 1.5, 0.0], &gap), [(0, 2), (2, 4)]);
        // Every run's ends pass, and every rejected edge and waypoint lies in a run.
        let points = [0.0, 1.1, 1.9, 0.2, 3.0, 2.1, 1.01, 4.0, 0.0];
        let found = runs(&points, &gap);
        for &(i, j) in &found {
            assert!(i < j && gap.is_valid(&[points[i]]) && gap.is_valid(&[points[j]]));
        }
        for k in 0..points.len() - 1 {
            if !gap.is_motion_valid(&[points[k]], &[points[k + 1]]) {
                assert!(found.iter().any(|&(i, j)| i <= k && k < j), "edge {k}");
            }
        }
        assert!(found.windows(2).all(|w| w[0].1 <= w[1].0));
    }
}
