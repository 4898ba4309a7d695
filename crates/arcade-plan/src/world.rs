//! The planning world: one robot group in one scene, with both collision
//! checkers built from the same description.
//!
//! Task objects (the ones the robot pushes, grasps, pours) are left out of
//! the planning scene: the robot is meant to touch and move them. Every other
//! object and the robot itself are obstacles. The allowed-collision matrix is
//! the embedded Fetch's for the embedded robot, otherwise computed by sampling
//! ([`AllowedCollisionMatrix::compute`]) unless one is given (an SRDF).

use std::sync::OnceLock;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use arcade_core::scene::Scene;
use arcade_core::{KinematicChain, Robot};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::collision::EdgePoints;
use crate::collision::fast::{FastChecker, FastOptions};
use crate::collision::spheres::{SphereModel, SphereOptions};
use crate::collision::{AcmOptions, AllowedCollisionMatrix, CollisionError, ExactChecker};
use crate::error::Result;
use crate::planner::{Bounds, PlannerOptions};
use crate::validity::StateValidator;

/// Both checkers of a group in a scene.
pub struct World {
    /// The exact checker (parry3d): re-validates final paths.
    pub exact: ExactChecker,
    /// The fast sphere checker: the planner's inner loop.
    pub fast: FastChecker,
    /// The scene the checkers see (task objects removed).
    pub planning_scene: Scene,
    /// Whether [`World::planning_validator`] asks the spheres first (chosen
    /// on first use, see there).
    spheres_first: OnceLock<bool>,
    /// The checker of the approximate model, built on first use
    /// ([`World::approximate_checker`]; the error as text).
    approximate: OnceLock<std::result::Result<FastChecker, String>>,
    /// What that checker is built from.
    inputs: Inputs,
    /// Both ways timed on sampled motions of the planning validators (see
    /// [`World::planning_validator`]): the default ones and those with
    /// [`Confirmed::with_far_end_first`].
    timing: [MotionTiming; 2],
}

/// The cover the approximate model of [`World::approximate_checker`] is
/// made from: its overshoot bound for primitives and meshes alike (m; the
/// conservative model's are 2 cm and 1 cm, [`SphereOptions::default`]).
pub const APPROXIMATE_COVER_M: f64 = 0.02;

/// How much each sphere of that cover is shrunk ([`SphereModel::shrunk`], m).
pub const APPROXIMATE_SHRINK_M: f64 = 0.01;

/// What [`World::approximate_checker`] is built from.
struct Inputs {
    robot: Robot,
    chain: KinematicChain,
    allowed: Vec<(String, String)>,
    fast_options: FastOptions,
}

impl World {
    /// Builds the world; `acm` overrides the default matrix.
    pub fn new(
        robot: &Robot,
        chain: &KinematicChain,
        scene: &Scene,
        acm: Option<AllowedCollisionMatrix>,
    ) -> Result<Self> {
        Self::with_fast_options(robot, chain, scene, acm, &FastOptions::default())
    }

    /// [`World::new`] with the fast checker's options (its kernel, its own
    /// edge resolution, its padding).
    pub fn with_fast_options(
        robot: &Robot,
        chain: &KinematicChain,
        scene: &Scene,
        acm: Option<AllowedCollisionMatrix>,
        fast_options: &FastOptions,
    ) -> Result<Self> {
        let mut planning_scene = scene.clone();
        planning_scene.objects.retain(|o| !o.task_object);
        let acm = match acm {
            Some(a) => a,
            None if arcade_core::fetch::is_fetch_like(robot) => AllowedCollisionMatrix::fetch()?,
            None => AllowedCollisionMatrix::compute(robot, &AcmOptions::default())?,
        };
        let exact = ExactChecker::new(robot, chain, &planning_scene, acm.clone())?;
        let model = SphereModel::from_robot(robot, &SphereOptions::default())
            .map_err(|e| CollisionError::Invalid(e.to_string()))?;
        let mut allowed: Vec<(String, String)> = acm
            .iter()
            .map(|(a, b, _)| (a.to_owned(), b.to_owned()))
            .collect();
        allowed.extend(
            planning_scene
                .allowed_collisions
                .iter()
                .map(|[a, b]| (a.clone(), b.clone())),
        );
        let fast = FastChecker::new(
            robot,
            chain,
            &model,
            &planning_scene,
            &allowed,
            fast_options,
        )
        .map_err(|e| CollisionError::Invalid(e.to_string()))?;
        Ok(Self {
            exact,
            fast,
            planning_scene,
            spheres_first: OnceLock::new(),
            approximate: OnceLock::new(),
            inputs: Inputs {
                robot: robot.clone(),
                chain: chain.clone(),
                allowed,
                fast_options: *fast_options,
            },
            timing: Default::default(),
        })
    }

    /// The fast checker of a cheaper, **non-covering** sphere model: the
    /// cover at [`APPROXIMATE_COVER_M`] of overshoot, every sphere shrunk by
    /// [`APPROXIMATE_SHRINK_M`] ([`SphereModel::shrunk`]), so that its
    /// boundary lies within about a centimetre of the geometry on either
    /// side, in the same scene with the same allowed pairs and options as
    /// [`World::fast`] (its distance fields of the rigid groups are
    /// the same: they are built from the exact geometry). It may pass a
    /// configuration in contact, so it is for the first stage of lazy plans
    /// alone ([`World::approximate_spheres`]). Built on the first call and
    /// kept: with Fetch's official meshes about 75 ms per world on the
    /// project's 2-core AMD machine (2.6 s in the first world of a process,
    /// which covers the meshes again at the coarser bound and caches them),
    /// against about 135 ms for the whole world. Errors: the model or the
    /// checker cannot be built (every call after gives the same error).
    pub fn approximate_checker(&self) -> Result<&FastChecker> {
        self.approximate
            .get_or_init(|| {
                let i = &self.inputs;
                let t0 = Instant::now();
                let cover = SphereOptions {
                    max_overshoot_m: APPROXIMATE_COVER_M,
                    mesh_overshoot_m: APPROXIMATE_COVER_M,
                    ..SphereOptions::default()
                };
                let model = SphereModel::from_robot(&i.robot, &cover)
                    .and_then(|m| m.shrunk(APPROXIMATE_SHRINK_M))
                    .map_err(|e| e.to_string())?;
                let fast = FastChecker::new(
                    &i.robot,
                    &i.chain,
                    &model,
                    &self.planning_scene,
                    &i.allowed,
                    &i.fast_options,
                )
                .map_err(|e| e.to_string())?;
                tracing::debug!(
                    spheres = model.sphere_count(),
                    ms = t0.elapsed().as_secs_f64() * 1e3,
                    "approximate checker built"
                );
                Ok(fast)
            })
            .as_ref()
            .map_err(|e| {
                CollisionError::Invalid(format!("the approximate sphere model: {e}")).into()
            })
    }

    /// The spheres of [`World::approximate_checker`] alone, at the motion
    /// resolution and in the order (far end first or not) of `like`, a
    /// validator of this world: the first stage of
    /// [`Planner::plan_lazy_staged_into`](crate::planner::Planner::plan_lazy_staged_into),
    /// which checks the path it finds with the conservative model and the
    /// exact checker and re-plans what they reject. Unlike
    /// [`Confirmed::spheres_only`] this validator may pass what `like`
    /// rejects, so it must not be the first stage of a plan that is not
    /// lazy ([`Planner::plan_staged`](crate::planner::Planner::plan_staged)).
    /// Errors as [`World::approximate_checker`].
    pub fn approximate_spheres(&self, like: &Confirmed<'_>) -> Result<SpheresOnly<'_>> {
        Ok(SpheresOnly {
            fast: self.approximate_checker()?,
            exact: &self.exact,
            resolution_rad: like.resolution_rad,
            far_end_first: like.far_end_first,
        })
    }

    /// The validator the generator plans with: the fast checker first; where
    /// it reports a collision, the exact checker decides (see [`Confirmed`]).
    /// Motions are checked at the exact checker's motion resolution
    /// ([`ExactChecker::motion_resolution_rad`], by default
    /// [`DEFAULT_MOTION_RESOLUTION_RAD`](crate::collision::exact::DEFAULT_MOTION_RESOLUTION_RAD),
    /// 0.01 rad), the resolution the generator
    /// re-validates paths at.
    ///
    /// Whether the fast checker is asked first is decided on the first call,
    /// by timing both ways on a few motions of this world (see
    /// [`World::spheres_pay_off`]), and then kept up to date: one motion in
    /// 64 (per thread; sparser as one way leads, so that the samples' double
    /// work stays near 3 % of the checking time) is
    /// checked both ways and timed, and the others go the spheres first
    /// unless the exact checker alone took under half their time on those
    /// samples (a sample favours the way in use, whose data are in the
    /// caches; the validator's own
    /// workload: near a shelf or the torso the spheres flag more than on the
    /// calibration's free-space motions; on one MotionBenchMaker problem the
    /// spheres first took over 1 s where the exact checker alone took
    /// 93 ms, and the timed choice 308 ms). Validators made from this one
    /// ([`Confirmed::with_resolution`], [`Confirmed::with_far_end_first`])
    /// share the timings of this world, those with the far end first apart.
    /// With the official Fetch meshes the spheres long lost (their covers
    /// reached up to a sphere diameter out of the meshes and met the torso's
    /// in 92 % of the free configurations); with tight mesh covers and
    /// distance fields for the rigid torso and base the calibration picks
    /// them in 384-399 of the 400 MotionBenchMaker worlds, and over a table
    /// they are about ten times faster. Both ways give the same answer for
    /// every configuration and motion (see [`Confirmed`]), so the choice
    /// changes the time only, never a plan.
    pub fn planning_validator(&self) -> Confirmed<'_> {
        let spheres = *self.spheres_first.get_or_init(|| self.spheres_pay_off());
        Confirmed {
            timing: Some(&self.timing),
            ..self.validator(spheres)
        }
    }

    /// The planning validator with the fast checker always asked first
    /// (`spheres`) or never (the exact checker alone, at the same resolution).
    pub fn validator(&self, spheres: bool) -> Confirmed<'_> {
        Confirmed {
            fast: &self.fast,
            exact: &self.exact,
            resolution_rad: self.exact.motion_resolution_rad(),
            spheres,
            far_end_first: false,
            timing: None,
        }
    }

    /// Whether motion checks are faster with the spheres first than with the
    /// exact checker alone, timed (best of two) on 12 motions of 0.5 rad
    /// (RRT-Connect's default step) from collision-free configurations drawn with a
    /// fixed seed. True when fewer than 4 such configurations turn up in 200
    /// draws. Takes a few milliseconds in a release build.
    pub fn spheres_pay_off(&self) -> bool {
        let edges = self.calibration_edges(12, 200);
        if edges.len() < 4 {
            return true;
        }
        let time = |v: &Confirmed<'_>| {
            let t = Instant::now();
            let valid = edges
                .iter()
                .filter(|(a, b)| v.is_motion_valid(a, b))
                .count();
            std::hint::black_box(valid);
            t.elapsed()
        };
        let (spheres, exact) = (self.validator(true), self.validator(false));
        let (mut ts, mut te) = (Duration::MAX, Duration::MAX);
        for _ in 0..2 {
            ts = ts.min(time(&spheres));
            te = te.min(time(&exact));
        }
        tracing::debug!(
            spheres_us = ts.as_secs_f64() * 1e6,
            exact_us = te.as_secs_f64() * 1e6,
            "planning validator timed"
        );
        ts <= te
    }

    /// Up to `count` motions of RRT-Connect's default step
    /// ([`PlannerOptions::range`], joint-space length) from collision-free
    /// configurations, in `tries` seeded draws within the planner's bounds
    /// ([`Bounds::from_joint_limits`]: continuous joints within +-pi).
    fn calibration_edges(&self, count: usize, tries: usize) -> Vec<(Vec<f64>, Vec<f64>)> {
        let limits = self.exact.chain().joints().iter().map(|j| &j.limits);
        let Ok(bounds) = Bounds::from_joint_limits(limits) else {
            return Vec::new();
        };
        let (lower, upper) = (bounds.lower(), bounds.upper());
        let step = PlannerOptions::default().range;
        let mut rng = ChaCha8Rng::seed_from_u64(0x0ca1_1b7a);
        let mut edges = Vec::new();
        for _ in 0..tries {
            if edges.len() >= count {
                break;
            }
            let a: Vec<f64> = lower
                .iter()
                .zip(upper)
                .map(|(&lo, &hi)| {
                    if hi > lo {
                        rng.random_range(lo..=hi)
                    } else {
                        lo
                    }
                })
                .collect();
            if !self.exact.is_valid(&a) {
                continue;
            }
            let dir: Vec<f64> = a.iter().map(|_| rng.random_range(-1.0..1.0)).collect();
            let norm = dir.iter().map(|d| d * d).sum::<f64>().sqrt().max(1e-9);
            let b: Vec<f64> = a
                .iter()
                .zip(&dir)
                .zip(lower.iter().zip(upper))
                .map(|((x, d), (&lo, &hi))| (x + step * d / norm).clamp(lo, hi))
                .collect();
            edges.push((a, b));
        }
        edges
    }

    /// Why `q` is in collision, or `None` when both checkers find it free:
    /// the exact checker's first contact, else the fast checker's (which is
    /// conservative: it may report contact a few millimetres early).
    pub fn explain(&self, q: &[f64]) -> Option<String> {
        if let Some((a, b)) = self.exact.first_contact(q) {
            return Some(format!("'{a}' touches '{b}'"));
        }
        match self.fast.collisions(q) {
            Ok(c) if !c.is_empty() => Some(format!(
                "the sphere model of '{}' touches '{}' (within the fast checker's margin; the exact geometry is free)",
                c[0].link, c[0].other
            )),
            _ => None,
        }
    }
}

/// Points spread along a motion per round when the exact checker alone
/// checks it ([`EdgePoints::raked`]).
const EXACT_RAKE: usize = 16;

/// The planning validator: the fast sphere checker, with the exact checker
/// deciding every configuration the spheres flag (testing only the pairs of
/// link and obstacle, or of two links, that the spheres flag there: a pair
/// whose spheres are apart is apart for the exact geometry too); or, where that is slower
/// ([`World::planning_validator`] times both), the exact checker alone on
/// the same points ([`Confirmed::spheres_first`] false), with the same
/// answers. The rest of this description is of the spheres-first way.
///
/// The sphere model covers every link with some margin, so near a surface
/// (the gripper a few centimetres above the table, which is where table-top
/// tasks happen, or Fetch's tucked arm) it reports contacts the exact
/// geometry does not have.
///
/// - **Configurations** ([`StateValidator::is_valid`]): inside the joint
///   limits, and free for the fast checker or, failing that, for the exact
///   one on the pairs the fast checker flags. A contact the exact checker
///   finds at every configuration ([`ExactChecker::static_contact`]: a fixed
///   link in the scene, two links that move together) makes every
///   configuration and motion invalid.
/// - **Motions** ([`StateValidator::is_motion_valid`]): the segment's
///   [`EdgePoints`] at **one** stated resolution,
///   [`resolution_rad`](Self::resolution_rad) (by default the exact checker's
///   motion resolution, [`DEFAULT_MOTION_RESOLUTION_RAD`](crate::collision::exact::DEFAULT_MOTION_RESOLUTION_RAD) = 0.01 rad), both
///   ends included: with [`Confirmed::with_far_end_first`] the far end
///   (`b`) first, then every other point by the fast checker (raked, SIMD lanes; see
///   [`FastChecker::is_motion_valid_confirmed`]), and only the points it
///   flags are checked exactly, on the pairs it flags. Of each round of
///   flagged points, the fast checker's inscribed spheres first try to
///   prove a contact at every one (a proven contact ends the motion check),
///   and only then does the exact checker confirm them one by one: a blocked
///   motion then stops at a proven point without confirming the free points
///   flagged before it (on 120 MotionBenchMaker problems with the official
///   meshes, `mbm_bench --limit 30`, two alternating runs, the summed plan
///   time went from 760 / 736 ms to 692 / 667 ms, the same 182 347
///   iterations; on the embedded Fetch from 1632 / 1598 to 1485 / 1541 ms).
///   The fast checker's own, coarser edge resolution (0.05 rad) is not used
///   here.
///
/// Because the sphere model is conservative (a point it passes is free of
/// the exact geometry too), an edge is accepted exactly when every one of
/// its points at the resolution is exact-valid: the answer is that of
/// [`ExactChecker::check_path`] at the same resolution, point for point, so
/// the final exact re-check of a planned path at that resolution cannot
/// disagree with planning. The ends must also lie within the joint limits
/// (the points between them then do too). Answers do not depend on the
/// direction of the segment.
#[derive(Clone, Copy)]
pub struct Confirmed<'a> {
    fast: &'a FastChecker,
    exact: &'a ExactChecker,
    resolution_rad: f64,
    /// Whether the fast checker is asked first (false: the exact checker
    /// alone tests every point, with the same answers).
    spheres: bool,
    /// Whether the far end of a motion goes to the exact checker first.
    far_end_first: bool,
    /// Where both ways are timed on sampled motions (the planning validator
    /// only; see [`World::planning_validator`]).
    timing: Option<&'a [MotionTiming; 2]>,
}

/// Time spent by both ways of checking on the motions sampled by
/// [`World::planning_validator`]'s validators (nanoseconds).
#[derive(Debug, Default)]
struct MotionTiming {
    spheres_ns: AtomicU64,
    exact_ns: AtomicU64,
}

/// One motion in this many (per thread) is checked both ways and timed
/// while either way has no samples yet, and at least this often after.
const ADAPT_EVERY: u32 = 64;
/// Once both ways have samples, one motion in `r * ADAPT_BUDGET` (rounded
/// up to a power of two, within [`ADAPT_EVERY`] and [`ADAPT_EVERY_MAX`]) is
/// sampled, `r` the ratio of the slower way's time to the faster's: a
/// sample costs the slower way's time on top of the motion, about `r`
/// motions' worth, so the samples cost about `1 / ADAPT_BUDGET` (3 %) of
/// the checking time whatever the ratio.
const ADAPT_BUDGET: f64 = 32.0;
/// The sparsest sampling (a world whose slower way takes 500 times the
/// faster's).
const ADAPT_EVERY_MAX: u32 = 16384;

/// The exact checker alone takes over only where the samples show the
/// spheres first taking more than this many times its time. A sample runs
/// the way in use with its data in the caches and the other way without,
/// which favours the way in use: with the faster way on the plain sums
/// (a factor of 1), the exact checker alone kept
/// `bookshelf_small_fetch/0060` (official meshes) for all 118 samples and
/// took 95.8 ms, where the spheres first throughout took 38.0 ms; its
/// samples summed to 1.98 ms with the spheres first against 1.55 ms.
const EXACT_LEAD: u64 = 2;

/// How often motions are sampled with `ts` and `te` nanoseconds of samples
/// so far (see [`ADAPT_BUDGET`]).
fn adapt_every(ts: u64, te: u64) -> u32 {
    let (lo, hi) = (ts.min(te), ts.max(te));
    if lo == 0 {
        return ADAPT_EVERY;
    }
    let wanted = (hi as f64 / lo as f64 * ADAPT_BUDGET).ceil();
    if wanted >= f64::from(ADAPT_EVERY_MAX) {
        return ADAPT_EVERY_MAX;
    }
    (wanted as u32)
        .next_power_of_two()
        .clamp(ADAPT_EVERY, ADAPT_EVERY_MAX)
}

thread_local! {
    static ADAPT_COUNTER: std::cell::Cell<u32> = const { std::cell::Cell::new(0) };
}

impl<'a> Confirmed<'a> {
    /// The validator of `fast` confirmed by `exact` (the same robot, group
    /// and scene), checking motions at `resolution_rad`.
    pub fn new(
        fast: &'a FastChecker,
        exact: &'a ExactChecker,
        resolution_rad: f64,
    ) -> Result<Self> {
        if !(resolution_rad.is_finite() && resolution_rad > 0.0) {
            return Err(CollisionError::Invalid(format!(
                "motion resolution {resolution_rad} must be positive"
            ))
            .into());
        }
        if fast.dof() != exact.dof() {
            return Err(CollisionError::Invalid(format!(
                "the fast checker has {} joints, the exact one {}",
                fast.dof(),
                exact.dof()
            ))
            .into());
        }
        Ok(Self {
            fast,
            exact,
            resolution_rad,
            spheres: true,
            far_end_first: false,
            timing: None,
        })
    }

    /// The same validator checking motions at `resolution_rad` instead
    /// (e.g. a coarser one for [`Planner::plan_lazy`](crate::planner::Planner::plan_lazy)).
    pub fn with_resolution(self, resolution_rad: f64) -> Result<Self> {
        if !(resolution_rad.is_finite() && resolution_rad > 0.0) {
            return Err(CollisionError::Invalid(format!(
                "motion resolution {resolution_rad} must be positive"
            ))
            .into());
        }
        Ok(Self {
            resolution_rad,
            ..self
        })
    }

    /// The same validator testing the far end of each motion (the spheres,
    /// then the exact checker on the pairs they flag) before any other point
    /// (when the spheres are asked first; the exact checker alone always
    /// starts there). Meant for the
    /// trees of RRT-Connect ([`Planner::plan_lazy`](crate::planner::Planner::plan_lazy)'s
    /// coarse validator): an extension towards a sample is most often blocked
    /// at its far end (on 60 official-mesh MotionBenchMaker problems
    /// three in four motions were blocked; see BENCHMARKS.md), where a
    /// raked check of all points in lanes finds it only after a round. Motions that
    /// are mostly free (a path's edges, shortcuts, the blends of time
    /// parameterisation) are faster without it. The answers are the same
    /// either way.
    pub fn with_far_end_first(self, on: bool) -> Self {
        Self {
            far_end_first: on,
            ..self
        }
    }

    /// The spheres alone at this validator's resolution (see
    /// [`SpheresOnly`]).
    pub fn spheres_only(&self) -> SpheresOnly<'a> {
        SpheresOnly {
            fast: self.fast,
            exact: self.exact,
            resolution_rad: self.resolution_rad,
            far_end_first: self.far_end_first,
        }
    }

    /// Whether the fast checker is asked first (see [`World::planning_validator`]).
    pub fn spheres_first(&self) -> bool {
        self.spheres
    }

    /// The joint-space resolution of motion checks (rad, or m for prismatic
    /// joints).
    pub fn resolution_rad(&self) -> f64 {
        self.resolution_rad
    }

    /// The fast checker.
    pub fn fast(&self) -> &'a FastChecker {
        self.fast
    }

    /// The exact checker.
    pub fn exact(&self) -> &'a ExactChecker {
        self.exact
    }

    /// A motion (ends within limits) by the exact checker alone, on the same
    /// points: the far end first (where an extension towards a sample is
    /// most often blocked), then the others in the raked order. The order
    /// changes how soon a blocked motion is found, not the answer.
    fn motion_exact_alone(&self, a: &[f64], b: &[f64]) -> bool {
        let Some(edge) = EdgePoints::new(a, b, self.resolution_rad) else {
            return false;
        };
        let last = edge.steps();
        self.exact_points(
            &edge,
            std::iter::once(last).chain(edge.raked(EXACT_RAKE).filter(|&i| i != last)),
        )
    }

    /// Whether the exact checker passes the points `indices` of `edge`, in
    /// that order (stopping at the first it does not).
    fn exact_points(
        &self,
        edge: &EdgePoints<'_>,
        mut indices: impl Iterator<Item = usize>,
    ) -> bool {
        let mut stack = [0.0f64; 16];
        let mut heap = Vec::new();
        let q: &mut [f64] = if edge.dof() <= stack.len() {
            &mut stack[..edge.dof()]
        } else {
            heap.resize(edge.dof(), 0.0);
            &mut heap
        };
        indices.all(|i| {
            edge.point(i, q);
            self.exact.is_valid(q)
        })
    }

    /// A motion (ends within limits) with the spheres first: with
    /// `far_end_first` the far end first (see
    /// [`Confirmed::with_far_end_first`]), then the fast checker on every
    /// point, the exact one deciding the pairs it flags.
    fn motion_spheres_first(&self, a: &[f64], b: &[f64]) -> bool {
        if self.far_end_first && !self.exact_flagged(b) {
            return false;
        }
        // A far end found valid is not tested again.
        self.fast.is_motion_valid_proving(
            a,
            b,
            self.resolution_rad,
            self.far_end_first,
            &mut |q, tried| self.exact_flagged_with(q, !tried),
        )
    }

    /// Whether configuration `q` is free of the exact geometry (limits not
    /// checked), the spheres first. Only the pairs the spheres flag
    /// go to the exact checker ([`FastChecker::flagged_pairs`],
    /// [`ExactChecker::contact_among`]): a pair they pass is free of the
    /// exact geometry too, so the answer is the exact checker's on every
    /// pair; none go when the fast checker's inscribed spheres prove a
    /// contact the exact checker would find. Where the two checkers were not built from the same robot,
    /// group and scene, or the fixed links touch the scene, every pair is
    /// checked ([`ExactChecker::is_valid`]).
    fn exact_flagged(&self, q: &[f64]) -> bool {
        self.exact_flagged_with(q, true)
    }

    /// [`exact_flagged`](Self::exact_flagged), the fast checker's contact
    /// proof tried only with `try_proof`.
    ///
    /// The thread's last [`CONFIRMED_KEPT`] answers are remembered by the
    /// exact checker's id and the configuration's bits, and a configuration
    /// asked again gets the remembered answer (the same one: it is this
    /// checker's): a lazy plan's start and goal are confirmed by their own
    /// checks, by the direct edge and by the path's check, and each waypoint
    /// of a path by both its edges. On 100 MBM problems with the official
    /// meshes (`mbm_bench --repeat 1`, three runs each way, least time per
    /// problem) it took plans to 0.964 of their time (median ratio; geometric
    /// mean 0.972).
    fn exact_flagged_with(&self, q: &[f64], try_proof: bool) -> bool {
        let id = self.exact.id();
        if let Some(known) = CONFIRMED.with(|c| c.borrow().get(id, q)) {
            return known;
        }
        let free = self.exact_flagged_uncached(q, try_proof);
        CONFIRMED.with(|c| c.borrow_mut().put(id, q, free));
        free
    }

    /// [`exact_flagged_with`](Self::exact_flagged_with) without the
    /// remembered answers.
    fn exact_flagged_uncached(&self, q: &[f64], try_proof: bool) -> bool {
        if self.fast.pairs_key() == self.exact.pairs_key() {
            let contact = self.exact.contact_among(q, |touches| {
                self.fast.flagged_pairs(q, try_proof, &mut |link, others| {
                    others.iter().any(|&other| touches(link, other))
                })
            });
            if let Some(Some(contact)) = contact {
                return !contact;
            }
        }
        self.exact.is_valid(q)
    }
}

/// How many exact confirmations each thread remembers.
const CONFIRMED_KEPT: usize = 8;
/// Joints of the configurations remembered (longer ones are not).
const CONFIRMED_DOF: usize = 16;

/// The last exact answers of a thread ([`Confirmed::exact_flagged_with`]):
/// (the exact checker's id, the configuration, free), replaced oldest first;
/// an entry not yet written has the id [`NO_CHECKER`]. Only the first
/// `q.len()` values of a configuration are compared: one checker's
/// configurations all have its number of joints.
/// Keyed by the checker's id, never by a fingerprint of its inputs, so that
/// one checker's answer is never given for another's; the answer given is
/// the one the checker gave, so plans are the same with or without it, on
/// any number of threads.
struct ConfirmCache {
    entries: [(u64, [f64; CONFIRMED_DOF], bool); CONFIRMED_KEPT],
    next: usize,
}

/// The id of no checker (ids count up from 0, one per checker built).
const NO_CHECKER: u64 = u64::MAX;

impl ConfirmCache {
    fn get(&self, id: u64, q: &[f64]) -> Option<bool> {
        if q.len() > CONFIRMED_DOF {
            return None;
        }
        self.entries.iter().find_map(|(i, c, free)| {
            (*i == id && q.iter().zip(c).all(|(a, b)| a.to_bits() == b.to_bits())).then_some(*free)
        })
    }

    fn put(&mut self, id: u64, q: &[f64], free: bool) {
        if q.len() > CONFIRMED_DOF {
            return;
        }
        let e = &mut self.entries[self.next];
        e.0 = id;
        e.1[..q.len()].copy_from_slice(q);
        e.2 = free;
        self.next = (self.next + 1) % CONFIRMED_KEPT;
    }
}

thread_local! {
    static CONFIRMED: std::cell::RefCell<ConfirmCache> = const {
        std::cell::RefCell::new(ConfirmCache {
            entries: [(NO_CHECKER, [0.0; CONFIRMED_DOF], false); CONFIRMED_KEPT],
            next: 0,
        })
    };
}

/// The fast checker alone, with the joint limits and fixed-link contacts
/// of a [`Confirmed`] validator. From [`Confirmed::spheres_only`] it passes
/// only what the spheres pass, a subset of what `Confirmed` passes (the
/// sphere model is conservative), without asking the exact checker about
/// what they flag; from [`World::approximate_spheres`] it tests the
/// approximate model instead, and may pass what `Confirmed` rejects.
#[derive(Clone, Copy)]
pub struct SpheresOnly<'a> {
    fast: &'a FastChecker,
    exact: &'a ExactChecker,
    resolution_rad: f64,
    far_end_first: bool,
}

impl StateValidator for SpheresOnly<'_> {
    fn dof(&self) -> usize {
        self.fast.dof()
    }

    fn is_valid(&self, q: &[f64]) -> bool {
        self.exact.static_contact().is_none()
            && self.exact.within_limits(q)
            && self.fast.is_valid(q)
    }

    fn is_motion_valid(&self, a: &[f64], b: &[f64]) -> bool {
        let exact = self.exact;
        exact.static_contact().is_none()
            && exact.within_limits(a)
            && exact.within_limits(b)
            && if self.far_end_first {
                self.fast.is_valid(b)
                    && self
                        .fast
                        .is_motion_valid_at_far_passed(a, b, self.resolution_rad)
            } else {
                self.fast.is_motion_valid_at(a, b, self.resolution_rad)
            }
    }

    fn motion_resolution(&self) -> Option<f64> {
        Some(self.resolution_rad)
    }

    /// The fast checker's widest kernel over the batch (the same answers as
    /// one at a time: the kernels agree lane by lane).
    fn are_valid(&self, qs: &[f64], out: &mut [bool]) {
        let dof = self.fast.dof();
        if self.exact.static_contact().is_some() || self.fast.check_batch(qs, out).is_err() {
            out.iter_mut().for_each(|o| *o = false);
            return;
        }
        for (o, q) in out.iter_mut().zip(qs.chunks_exact(dof.max(1))) {
            *o = *o && self.exact.within_limits(q);
        }
    }

    fn batches(&self) -> bool {
        self.fast.kernel().lanes() > 1
    }

    fn is_motion_valid_to_valid(&self, a: &[f64], b: &[f64]) -> bool {
        let exact = self.exact;
        exact.static_contact().is_none()
            && exact.within_limits(a)
            && exact.within_limits(b)
            && self
                .fast
                .is_motion_valid_at_far_passed(a, b, self.resolution_rad)
    }
}

impl StateValidator for Confirmed<'_> {
    fn dof(&self) -> usize {
        self.fast.dof()
    }

    fn is_valid(&self, q: &[f64]) -> bool {
        // A contact at every configuration (a fixed link in the scene, two
        // links that move together) is the exact checker's to know.
        self.exact.static_contact().is_none()
            && self.exact.within_limits(q)
            && if self.spheres {
                self.exact_flagged(q)
            } else {
                self.exact.is_valid(q)
            }
    }

    fn is_motion_valid(&self, a: &[f64], b: &[f64]) -> bool {
        let exact = self.exact;
        if exact.static_contact().is_some() || !(exact.within_limits(a) && exact.within_limits(b)) {
            return false;
        }
        // Mostly blocked (far end first) and mostly free motions are timed apart.
        let Some(timing) = self.timing.map(|t| &t[usize::from(self.far_end_first)]) else {
            return if self.spheres {
                self.motion_spheres_first(a, b)
            } else {
                self.motion_exact_alone(a, b)
            };
        };
        // Every `adapt_every`-th motion of a thread (sparser as one way
        // leads) is checked both ways, timed (in turn which
        // way first); the others go the spheres first unless the exact
        // checker alone took under 1 / EXACT_LEAD of their time over those
        // samples so far (until there are some: the choice of
        // `World::planning_validator`). Both ways give the same answer.
        let n = ADAPT_COUNTER.with(|c| {
            let v = c.get().wrapping_add(1);
            c.set(v);
            v
        });
        let (ts, te) = (
            timing.spheres_ns.load(Ordering::Relaxed),
            timing.exact_ns.load(Ordering::Relaxed),
        );
        let every = adapt_every(ts, te);
        if n.is_multiple_of(every) {
            let spheres_then_exact = (n / every).is_multiple_of(2);
            let t0 = Instant::now();
            let first = if spheres_then_exact {
                self.motion_spheres_first(a, b)
            } else {
                self.motion_exact_alone(a, b)
            };
            let t1 = Instant::now();
            let second = if spheres_then_exact {
                self.motion_exact_alone(a, b)
            } else {
                self.motion_spheres_first(a, b)
            };
            let t2 = Instant::now();
            let (ts, te) = if spheres_then_exact {
                (t1 - t0, t2 - t1)
            } else {
                (t2 - t1, t1 - t0)
            };
            timing
                .spheres_ns
                .fetch_add(ts.as_nanos() as u64, Ordering::Relaxed);
            timing
                .exact_ns
                .fetch_add(te.as_nanos() as u64, Ordering::Relaxed);
            debug_assert_eq!(first, second);
            return first && second;
        }
        let spheres = if ts == 0 && te == 0 {
            self.spheres
        } else {
            ts <= te.saturating_mul(EXACT_LEAD)
        };
        if spheres {
            self.motion_spheres_first(a, b)
        } else {
            self.motion_exact_alone(a, b)
        }
    }

    fn motion_resolution(&self) -> Option<f64> {
        Some(self.resolution_rad)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sampling_thins_with_the_lead_and_keeps_the_double_work_near_its_budget() {
        // No samples of one way yet: the densest sampling.
        assert_eq!(adapt_every(0, 0), ADAPT_EVERY);
        assert_eq!(adapt_every(0, 5_000), ADAPT_EVERY);
        assert_eq!(adapt_every(7_000, 0), ADAPT_EVERY);
        let mut last = 0;
        for ratio in [
            1.0, 1.5, 2.0, 3.9, 4.0, 10.0, 33.3, 100.0, 499.0, 2_000.0, 1e6,
        ] {
            let (fast, slow) = (1_000u64, (1_000.0 * ratio) as u64);
            let every = adapt_every(fast, slow);
            // Symmetric in which way leads.
            assert_eq!(every, adapt_every(slow, fast), "ratio {ratio}");
            assert!(every.is_power_of_two(), "ratio {ratio}: {every}");
            assert!((ADAPT_EVERY..=ADAPT_EVERY_MAX).contains(&every));
            assert!(every >= last, "ratio {ratio}: {every} after {last}");
            last = every;
            // A sample costs about `ratio` motions: their share of the
            // checking time is at most the budget's (below the sparsest
            // sampling), and not below half of it unless the interval is
            // at a bound.
            let share = ratio / f64::from(every);
            if every < ADAPT_EVERY_MAX {
                assert!(
                    share <= 1.0 / ADAPT_BUDGET + 1e-12,
                    "ratio {ratio}: {share}"
                );
            }
            if every > ADAPT_EVERY && every < ADAPT_EVERY_MAX {
                assert!(share > 0.5 / ADAPT_BUDGET, "ratio {ratio}: {share}");
            }
        }
        assert_eq!(adapt_every(1, u64::MAX), ADAPT_EVERY_MAX);
    }
}
