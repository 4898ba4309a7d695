//! The candidate generator (the paper's step 2): one demonstration in, many
//! candidate demonstrations out.
//!
//! For candidate `i` of a run with seed `s`, every random choice comes from
//! one RNG stream, [`candidate_rng`]`(s, i)` (ChaCha8 seeded with `s`, stream
//! `i`), so a candidate is the same whichever thread makes it and however many
//! threads there are:
//!
//! 1. **Waypoints**: [`sample_waypoints`] picks demo steps every `t` steps,
//!    `t ~ U[j, k]`, always including the key poses, the first and the last
//!    step. Key poses keep the demo's exact end-effector pose; other waypoints
//!    move by up to [`GenerateOptions::waypoint_jitter_m`] (uniform in a ball)
//!    so candidates cover more of the workspace than the demo.
//! 2. **IK** per waypoint, seeded from the demo's joints at that step plus
//!    Gaussian noise of [`GenerateOptions::ik_seed_noise_rad`] (a 7-DOF arm
//!    reaches a pose in many ways; the noise makes candidates differ), with
//!    the solver's own restarts. Continuous joints are moved by whole turns
//!    to the value nearest the demo's at that step, so a candidate turns its
//!    continuous joints the way the demo does (never the long way round). A
//!    solution in collision is retried with new noise. The first waypoint is the demo's
//!    own start configuration: every candidate starts where the task starts.
//! 3. **Planning** between consecutive configurations with RRT-Connect on the
//!    planning validator (in the pipeline [`crate::world::Confirmed`]: the fast
//!    sphere checker, with the exact checker deciding the pairs it flags,
//!    every motion at 0.01 rad), then shortcutting within the segment
//!    (waypoints stay vertices of the path, so the candidate passes every
//!    waypoint exactly).
//! 4. **Exact re-validation**: the joined path is checked independently with
//!    [`ExactChecker::check_path`] at the planning validator's motion
//!    resolution (or the exact checker's, if that is finer; see
//!    [`Generator::revalidation_resolution_rad`]), every point again with the
//!    exact geometry; a failure discards the candidate. With
//!    [`crate::world::Confirmed`] it tests the very points planning accepted,
//!    so it cannot reject a path planning accepted unless the sphere model
//!    were not conservative ([`FailureReason::ExactCheck`] counts such cases).
//!    [`Generator::candidate`] and [`Generator::batch`] re-validate every
//!    candidate; [`Generator::candidate_unverified`] leaves it to
//!    [`Generator::verify`], which the scale loop calls on the candidates DTW
//!    accepts only (the only ones it uses: 100 of 8284 in `arcade-cli scale
//!    --beta 0.95`, where re-validating all of them took 10 of the 15
//!    thread-seconds of generation).
//! 5. **Timing**: straight segments with parabolic blends through the
//!    corners ([`parameterize_blended`]), within the joints' velocity and
//!    acceleration limits (scaled by [`GenerateOptions::velocity_scale`]),
//!    resampled at the demo's rate. The arm comes to rest exactly at every key
//!    pose; other waypoints are passed inside a blend (near, not through
//!    them; each blend curve is collision-checked). Where the demo grasps or
//!    releases, the arm rests for [`GenerateOptions::dwell_s`] while the
//!    gripper switches.
//! 6. **Gripper**: between waypoints the gripper keeps the state the demo had
//!    at the last waypoint reached; it switches at the key poses where the
//!    demo switched it.
//!
//! Task objects are not obstacles for the planner (the robot touches and
//! moves them); the scene's other objects and the robot itself are.
//!
//! Failures are counted by [`FailureReason`], never dropped silently.

use std::ops::Range;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use arcade_core::demo::{DemoMeta, DemoSource, Demonstration, EpisodeRole};
use arcade_core::ik::{IkOptions, IkSolver, IkTarget};
use arcade_core::key_poses::{KeyPoseParams, detect_key_poses, unique_indices};
use arcade_core::waypoints::sample_waypoints;
use arcade_core::{KinematicChain, Transform};
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use rayon::prelude::*;
use serde::Serialize;

use crate::collision::ExactChecker;
use crate::error::{Error, Result};
use crate::planner::{
    BlendOptions, Bounds, JointPath, PlanError, Planner, PlannerOptions, ShortcutOptions,
    TimingLimits, parameterize_blended, shortcut,
};
use crate::validity::StateValidator;

/// The RNG stream of candidate `index` in a run seeded `seed`.
pub fn candidate_rng(seed: u64, index: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(index);
    rng
}

/// Generator settings.
#[derive(Clone, Debug)]
pub struct GenerateOptions {
    /// Shortest waypoint interval j (steps).
    pub min_gap: usize,
    /// Longest waypoint interval k (steps).
    pub max_gap: usize,
    /// Largest displacement of a non-key waypoint (m).
    pub waypoint_jitter_m: f64,
    /// Standard deviation of the IK seed noise (rad).
    pub ik_seed_noise_rad: f64,
    /// IK tries per waypoint (each with fresh seed noise).
    pub ik_tries: usize,
    /// IK settings of each try.
    pub ik: IkOptions,
    /// Planner settings (the seed is replaced per segment).
    pub planner: PlannerOptions,
    /// Shortcut attempts per segment.
    pub shortcut_attempts: usize,
    /// Fraction of the joints' velocity and acceleration limits used.
    pub velocity_scale: f64,
    /// Acceleration limit (rad/s^2) for joints whose URDF gives none.
    pub default_acceleration: f64,
    /// Rest at a grasp or release (s).
    pub dwell_s: f64,
    /// Key-pose detector settings, used when the demo stores no key poses.
    pub key_poses: KeyPoseParams,
}

impl Default for GenerateOptions {
    fn default() -> Self {
        Self {
            min_gap: 10,
            max_gap: 30,
            waypoint_jitter_m: 0.01,
            ik_seed_noise_rad: 0.2,
            ik_tries: 8,
            ik: IkOptions {
                max_attempts: 6,
                ..IkOptions::default()
            },
            // A cap on iterations, not on time: a wall-clock limit would let a candidate fail
            // on a slow or loaded machine and succeed on a fast one, and the same seed must
            // give the same dataset everywhere (shards on other nodes included).
            planner: PlannerOptions {
                max_iterations: 20_000,
                time_limit: None,
                ..PlannerOptions::default()
            },
            shortcut_attempts: 40,
            velocity_scale: 0.8,
            default_acceleration: 1.5,
            dwell_s: 0.3,
            key_poses: KeyPoseParams::default(),
        }
    }
}

/// Why a candidate failed.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "reason", rename_all = "snake_case")]
pub enum FailureReason {
    /// No IK solution for a waypoint.
    Ik {
        /// Demo step of the waypoint.
        waypoint: usize,
        /// The solver's message.
        detail: String,
    },
    /// Every IK solution of a waypoint was in collision.
    WaypointInCollision {
        /// Demo step of the waypoint.
        waypoint: usize,
    },
    /// The planner found no path between two waypoints.
    Plan {
        /// Demo steps of the segment's ends.
        from: usize,
        /// Demo step of the segment's end.
        to: usize,
        /// The planner's message.
        detail: String,
    },
    /// The exact re-check rejected an edge the planning validator accepted
    /// (with [`crate::world::Confirmed`] only a sphere model that is not
    /// conservative could cause it).
    ExactCheck {
        /// Edge index in the joined path.
        edge: usize,
    },
    /// Timing or resampling failed.
    Timing {
        /// The message.
        detail: String,
    },
}

impl FailureReason {
    /// Short name for counting.
    pub fn kind(&self) -> &'static str {
        match self {
            FailureReason::Ik { .. } => "ik",
            FailureReason::WaypointInCollision { .. } => "waypoint_in_collision",
            FailureReason::Plan { .. } => "plan",
            FailureReason::ExactCheck { .. } => "exact_check",
            FailureReason::Timing { .. } => "timing",
        }
    }
}

impl std::fmt::Display for FailureReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            FailureReason::Ik { waypoint, detail } => {
                write!(
                    f,
                    "no IK solution for the waypoint at step {waypoint}: {detail}"
                )
            }
            FailureReason::WaypointInCollision { waypoint } => write!(
                f,
                "every IK solution for the waypoint at step {waypoint} is in collision"
            ),
            FailureReason::Plan { from, to, detail } => {
                write!(f, "no path from step {from} to step {to}: {detail}")
            }
            FailureReason::ExactCheck { edge } => {
                write!(f, "the exact checker rejected edge {edge} of the path")
            }
            FailureReason::Timing { detail } => write!(f, "timing failed: {detail}"),
        }
    }
}

/// Makes candidates from one demonstration.
pub struct Generator<'a> {
    chain: &'a KinematicChain,
    demo: &'a Demonstration,
    key_poses: Vec<usize>,
    fast: &'a dyn StateValidator,
    first: Option<&'a dyn StateValidator>,
    exact: &'a ExactChecker,
    revalidation_resolution_rad: f64,
    bounds: Bounds,
    limits: TimingLimits,
    rate_hz: f64,
    options: GenerateOptions,
    times: PhaseTimes,
}

/// Wall-clock time spent in each phase of [`Generator::candidate`], summed
/// over all calls and threads (nanoseconds).
#[derive(Debug, Default)]
struct PhaseTimes {
    ik: AtomicU64,
    plan: AtomicU64,
    exact: AtomicU64,
    timing: AtomicU64,
}

/// Seconds spent per phase of candidate generation, summed over threads.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct PhaseSeconds {
    /// Waypoint sampling and IK.
    pub ik_s: f64,
    /// RRT-Connect and shortcutting.
    pub plan_s: f64,
    /// Exact re-validation of the path.
    pub exact_s: f64,
    /// Time parameterisation, resampling, FK of the samples.
    pub timing_s: f64,
}

fn add_elapsed(counter: &AtomicU64, since: Instant) {
    let ns = u64::try_from(since.elapsed().as_nanos()).unwrap_or(u64::MAX);
    counter.fetch_add(ns, Ordering::Relaxed);
}

/// Moves each continuous joint of `q` by whole turns to the value nearest
/// `reference` (the same physical configuration).
fn unwrap_near(chain: &KinematicChain, q: &mut [f64], reference: &[f64]) {
    for ((v, j), r) in q.iter_mut().zip(chain.joints()).zip(reference) {
        if !j.limits.is_bounded() {
            *v -= std::f64::consts::TAU * ((*v - r) / std::f64::consts::TAU).round();
        }
    }
}

impl<'a> Generator<'a> {
    /// A generator for `demo` on `chain`, planning with `fast` (any
    /// validator; in the pipeline [`crate::world::Confirmed`]) and
    /// re-validating with `exact` (both for the same robot, group and scene)
    /// at [`revalidation_resolution_rad`](Self::revalidation_resolution_rad).
    ///
    /// Errors: a demo of another group, fewer than two steps, a start in
    /// collision, options out of range.
    pub fn new(
        chain: &'a KinematicChain,
        demo: &'a Demonstration,
        fast: &'a dyn StateValidator,
        exact: &'a ExactChecker,
        options: GenerateOptions,
    ) -> Result<Self> {
        demo.validate()?;
        let invalid = |reason: String| {
            Error::Core(arcade_core::Error::InvalidArgument {
                what: format!("generation from demonstration '{}'", demo.meta.id),
                reason,
            })
        };
        if demo.joint_names != chain.joint_names() {
            return Err(invalid(format!(
                "its joints [{}] are not the group's [{}]",
                demo.joint_names.join(", "),
                chain.joint_names().join(", ")
            )));
        }
        if fast.dof() != chain.dof() || exact.dof() != chain.dof() {
            return Err(invalid(
                "the collision checkers are for another group".into(),
            ));
        }
        if demo.len() < 2 {
            return Err(invalid("it has fewer than two steps".into()));
        }
        if !(options.velocity_scale > 0.0 && options.velocity_scale <= 1.0) {
            return Err(invalid(format!(
                "velocity scale {} must be in (0, 1]",
                options.velocity_scale
            )));
        }
        for (what, v) in [
            ("waypoint jitter", options.waypoint_jitter_m),
            ("IK seed noise", options.ik_seed_noise_rad),
            ("dwell", options.dwell_s),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(invalid(format!("{what} {v} must be >= 0")));
            }
        }
        let start = demo.joints[0].clone();
        if !fast.is_valid(&start) || !exact.is_valid(&start) {
            return Err(invalid(
                "its first configuration is in collision with the scene or the robot".into(),
            ));
        }
        let mut key_poses = if demo.meta.key_pose_indices.is_empty() {
            unique_indices(&detect_key_poses(demo, &options.key_poses)?)
        } else {
            demo.meta.key_pose_indices.clone()
        };
        key_poses.sort_unstable();
        key_poses.dedup();
        if let Some(&bad) = key_poses.iter().find(|&&k| k >= demo.len()) {
            return Err(invalid(format!(
                "key pose {bad} is past its last step {}",
                demo.len() - 1
            )));
        }
        // Continuous joints: the demo's range plus half a turn either side
        // (the planner needs bounds; see the planner's module docs).
        let mut lower = Vec::with_capacity(chain.dof());
        let mut upper = Vec::with_capacity(chain.dof());
        for (k, j) in chain.joints().iter().enumerate() {
            if j.limits.is_bounded() {
                lower.push(j.limits.lower);
                upper.push(j.limits.upper);
            } else {
                let (mn, mx) = demo
                    .joints
                    .iter()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), q| {
                        (a.min(q[k]), b.max(q[k]))
                    });
                lower.push(mn - std::f64::consts::PI);
                upper.push(mx + std::f64::consts::PI);
            }
        }
        let bounds = Bounds::new(lower, upper)?;
        let limits = TimingLimits::from_joint_limits(
            chain.joints().iter().map(|j| &j.limits),
            options.default_acceleration,
            options.velocity_scale,
        )?;
        let dt: Vec<f64> = demo.times_s.windows(2).map(|w| w[1] - w[0]).collect();
        let mut sorted = dt.clone();
        sorted.sort_by(f64::total_cmp);
        let median_dt = sorted[sorted.len() / 2];
        let revalidation_resolution_rad = fast
            .motion_resolution()
            .filter(|r| r.is_finite() && *r > 0.0)
            .map_or(exact.motion_resolution_rad(), |r| {
                r.min(exact.motion_resolution_rad())
            });
        Ok(Self {
            chain,
            demo,
            key_poses,
            fast,
            first: None,
            exact,
            revalidation_resolution_rad,
            bounds,
            limits,
            rate_hz: 1.0 / median_dt,
            options,
            times: PhaseTimes::default(),
        })
    }

    /// Plans each segment in two stages ([`Planner::plan_staged`]): `first`
    /// grows the trees for the first
    /// [`PlannerOptions::first_stage_iterations`](crate::planner::PlannerOptions::first_stage_iterations)
    /// iterations, the planning validator after them. `first` must pass
    /// only what the planning validator passes; in the pipeline it is
    /// [`crate::world::Confirmed::spheres_only`] of the planning validator.
    /// Errors: a `first` for another group.
    pub fn with_first_stage(mut self, first: &'a dyn StateValidator) -> Result<Self> {
        if first.dof() != self.chain.dof() {
            return Err(Error::Core(arcade_core::Error::InvalidArgument {
                what: format!("generation from demonstration '{}'", self.demo.meta.id),
                reason: "the first-stage validator is for another group".into(),
            }));
        }
        self.first = Some(first);
        Ok(self)
    }

    /// The joint-space resolution of the exact re-validation of every path
    /// (rad): the planning validator's motion resolution
    /// ([`StateValidator::motion_resolution`]), or the exact checker's
    /// ([`ExactChecker::motion_resolution_rad`]) when that is finer or the
    /// validator states none. With [`crate::world::Confirmed`] from
    /// [`crate::world::World::planning_validator`] both are 0.01 rad.
    pub fn revalidation_resolution_rad(&self) -> f64 {
        self.revalidation_resolution_rad
    }

    /// The key poses candidates keep (demo steps).
    pub fn key_poses(&self) -> &[usize] {
        &self.key_poses
    }

    /// Time spent per phase so far (all threads together).
    pub fn phase_seconds(&self) -> PhaseSeconds {
        let s = |c: &AtomicU64| c.load(Ordering::Relaxed) as f64 * 1e-9;
        PhaseSeconds {
            ik_s: s(&self.times.ik),
            plan_s: s(&self.times.plan),
            exact_s: s(&self.times.exact),
            timing_s: s(&self.times.timing),
        }
    }

    /// The rate candidates are sampled at (Hz): the demo's.
    pub fn rate_hz(&self) -> f64 {
        self.rate_hz
    }

    /// Candidates `range` of the run seeded `seed`, in index order, made in
    /// parallel (rayon); the same for any number of threads.
    pub fn batch(
        &self,
        seed: u64,
        range: Range<u64>,
    ) -> Vec<(u64, std::result::Result<Demonstration, FailureReason>)> {
        range
            .into_par_iter()
            .map(|i| (i, self.candidate(seed, i)))
            .collect()
    }

    /// Candidate `index` of the run seeded `seed`, its path re-validated
    /// exactly ([`verify`](Self::verify)).
    pub fn candidate(
        &self,
        seed: u64,
        index: u64,
    ) -> std::result::Result<Demonstration, FailureReason> {
        let candidate = self.candidate_unverified(seed, index)?;
        self.verify(&candidate)?;
        Ok(candidate.demo)
    }

    /// [`batch`](Self::batch) without the exact re-validation: the caller
    /// [`verify`](Self::verify)s the candidates it uses.
    pub fn batch_unverified(
        &self,
        seed: u64,
        range: Range<u64>,
    ) -> Vec<(u64, std::result::Result<Unverified, FailureReason>)> {
        range
            .into_par_iter()
            .map(|i| (i, self.candidate_unverified(seed, i)))
            .collect()
    }

    /// Step 4 (module docs): the exact re-validation of a candidate's path
    /// with [`ExactChecker::check_path`] at
    /// [`revalidation_resolution_rad`](Self::revalidation_resolution_rad).
    /// Errors: [`FailureReason::ExactCheck`] with the first failing edge.
    pub fn verify(&self, candidate: &Unverified) -> std::result::Result<(), FailureReason> {
        let t_exact = Instant::now();
        let verts: Vec<Vec<f64>> = candidate.path.waypoints().map(<[f64]>::to_vec).collect();
        let checked = self
            .exact
            .check_path(&verts, self.revalidation_resolution_rad);
        add_elapsed(&self.times.exact, t_exact);
        checked.map_err(|e| FailureReason::ExactCheck { edge: e.segment })
    }

    /// Candidate `index` of the run seeded `seed` before the exact
    /// re-validation of its path: steps 1-3 and 5-6 of the module docs.
    pub fn candidate_unverified(
        &self,
        seed: u64,
        index: u64,
    ) -> std::result::Result<Unverified, FailureReason> {
        let mut rng = candidate_rng(seed, index);
        let t_ik = Instant::now();
        let demo = self.demo;
        let o = &self.options;
        let n = demo.len();
        let waypoints = sample_waypoints(n, &self.key_poses, o.min_gap, o.max_gap, &mut rng)
            .map_err(|e| FailureReason::Timing {
                detail: e.to_string(),
            })?;
        // 2. IK per waypoint.
        let mut solver = IkSolver::new(self.chain);
        let noise = Normal::new(0.0, o.ik_seed_noise_rad.max(1e-12)).map_err(|e| {
            FailureReason::Timing {
                detail: e.to_string(),
            }
        })?;
        let mut configs: Vec<Vec<f64>> = Vec::with_capacity(waypoints.len());
        for (k, &w) in waypoints.iter().enumerate() {
            if k == 0 {
                configs.push(demo.joints[0].clone());
                continue;
            }
            let mut target: Transform = demo.ee_poses[w];
            if !self.key_poses.contains(&w) && w != n - 1 && o.waypoint_jitter_m > 0.0 {
                target.trans += random_in_ball(&mut rng) * o.waypoint_jitter_m;
            }
            let mut found = None;
            let mut last_err = String::new();
            let mut any_solution = false;
            for _ in 0..o.ik_tries.max(1) {
                let seed_q: Vec<f64> = demo.joints[w]
                    .iter()
                    .zip(self.chain.joints())
                    .map(|(v, j)| {
                        let x = v + noise.sample(&mut rng);
                        if j.limits.is_bounded() {
                            x.clamp(j.limits.lower, j.limits.upper)
                        } else {
                            x
                        }
                    })
                    .collect();
                match solver.solve(&IkTarget::Pose(target), Some(&seed_q), &o.ik, &mut rng) {
                    Ok(sol) => {
                        any_solution = true;
                        let mut q = sol.q;
                        unwrap_near(self.chain, &mut q, &demo.joints[w]);
                        if self.fast.is_valid(&q) {
                            found = Some(q);
                            break;
                        }
                    }
                    Err(e) => last_err = e.to_string(),
                }
            }
            match found {
                Some(q) => configs.push(q),
                None if any_solution => {
                    return Err(FailureReason::WaypointInCollision { waypoint: w });
                }
                None => {
                    return Err(FailureReason::Ik {
                        waypoint: w,
                        detail: last_err,
                    });
                }
            }
        }
        add_elapsed(&self.times.ik, t_ik);
        // 3. Plan each segment; waypoints stay vertices.
        let t_plan = Instant::now();
        let dof = self.chain.dof();
        let mut planner = Planner::new(self.bounds.clone(), o.planner.clone()).map_err(|e| {
            FailureReason::Timing {
                detail: e.to_string(),
            }
        })?;
        let mut joined: Vec<f64> = Vec::with_capacity(dof * waypoints.len() * 4);
        let mut waypoint_vertex: Vec<usize> = Vec::with_capacity(waypoints.len());
        joined.extend_from_slice(&configs[0]);
        waypoint_vertex.push(0);
        for k in 1..configs.len() {
            planner.set_seed(rng.random());
            let plan_err = |e: PlanError| FailureReason::Plan {
                from: waypoints[k - 1],
                to: waypoints[k],
                detail: e.to_string(),
            };
            let (a, b) = (&configs[k - 1], &configs[k]);
            let mut sol = match self.first {
                Some(first) => planner.plan_staged(a, b, first, self.fast),
                None => planner.plan(a, b, self.fast),
            }
            .map_err(plan_err)?;
            if sol.path.len() > 2 {
                let sc = ShortcutOptions {
                    attempts: o.shortcut_attempts,
                    seed: rng.random(),
                    remove_redundant: true,
                };
                shortcut(&mut sol.path, self.fast, &sc).map_err(plan_err)?;
            }
            for v in sol.path.waypoints().skip(1) {
                joined.extend_from_slice(v);
            }
            waypoint_vertex.push(joined.len() / dof - 1);
        }
        let path = JointPath::from_flat(dof, joined).map_err(|e| FailureReason::Timing {
            detail: e.to_string(),
        })?;
        add_elapsed(&self.times.plan, t_plan);
        // 4. The exact re-validation of the whole path is `verify`'s.
        // 5. Timing, with rests where the gripper switches.
        let t_timing = Instant::now();
        let stops: Vec<usize> = waypoints
            .iter()
            .zip(&waypoint_vertex)
            .filter(|(w, _)| self.key_poses.contains(w))
            .map(|(_, &v)| v)
            .collect();
        let blend = BlendOptions {
            stops,
            ..BlendOptions::default()
        };
        let timed = parameterize_blended(&path, &self.limits, self.fast, &blend).map_err(|e| {
            FailureReason::Timing {
                detail: e.to_string(),
            }
        })?;
        let vertex_times: Vec<f64> = timed.waypoint_times().collect();
        let wp_time: Vec<f64> = waypoint_vertex.iter().map(|&v| vertex_times[v]).collect();
        let toggles: Vec<bool> = waypoints
            .iter()
            .map(|&w| w > 0 && demo.gripper_closed[w] != demo.gripper_closed[w - 1])
            .collect();
        // Output time = path time + the rests of the toggles reached so far.
        let mut rest_start = Vec::new(); // (output time the rest starts, path time)
        let mut added = 0.0;
        for (k, &t) in wp_time.iter().enumerate() {
            if toggles[k] {
                rest_start.push((t + added, t));
                added += o.dwell_s;
            }
        }
        let total = timed.duration() + added;
        let steps = (total * self.rate_hz).floor() as usize + 1;
        let mut times_s = Vec::with_capacity(steps + 1);
        for s in 0..steps {
            times_s.push(s as f64 / self.rate_hz);
        }
        if total - times_s[times_s.len() - 1] > 1e-9 {
            times_s.push(total);
        }
        let mut joints = Vec::with_capacity(times_s.len());
        let mut gripper_closed = Vec::with_capacity(times_s.len());
        let mut pos = vec![0.0; dof];
        let mut vel = vec![0.0; dof];
        let eps = 1e-9;
        for &t in &times_s {
            // Map output time to path time.
            let mut shift = 0.0;
            let mut path_t = t;
            for &(out_t, p_t) in &rest_start {
                if t >= out_t + o.dwell_s {
                    shift += o.dwell_s;
                } else if t >= out_t {
                    path_t = p_t;
                    shift = f64::NAN;
                    break;
                }
            }
            if shift.is_finite() {
                path_t = (t - shift).min(timed.duration());
            }
            timed
                .sample(path_t, &mut pos, &mut vel)
                .map_err(|e| FailureReason::Timing {
                    detail: e.to_string(),
                })?;
            // The gripper state of the last waypoint reached (a toggle switches
            // at the start of its rest).
            let reached = wp_time
                .iter()
                .rposition(|&wt| wt <= path_t + eps)
                .unwrap_or(0);
            gripper_closed.push(demo.gripper_closed[waypoints[reached]]);
            joints.push(pos.clone());
        }
        // Key poses of the candidate: the first sample at each key-pose waypoint
        // (for a grasp or release, the start of its rest).
        let mut key_pose_indices = Vec::new();
        let mut rests_before = 0.0;
        for (k, &w) in waypoints.iter().enumerate() {
            let out_t = wp_time[k] + rests_before;
            if toggles[k] {
                rests_before += o.dwell_s;
            }
            if self.key_poses.contains(&w)
                && let Some(i) = times_s.iter().position(|&t| t + eps >= out_t)
            {
                key_pose_indices.push(i);
            }
        }
        let ee_poses = joints.iter().map(|q| self.chain.fk_unchecked(q)).collect();
        add_elapsed(&self.times.timing, t_timing);
        let meta = DemoMeta {
            id: format!("{}-cand{index:06}", demo.meta.id),
            source: DemoSource::Generated,
            role: EpisodeRole::Demo,
            parent: Some(demo.meta.id.clone()),
            seed: Some(seed),
            candidate_index: Some(index),
            task: demo.meta.task.clone(),
            robot: demo.meta.robot.clone(),
            group: demo.meta.group.clone(),
            accepted: None,
            waypoint_indices: waypoints,
            key_pose_indices,
        };
        Ok(Unverified {
            demo: Demonstration {
                meta,
                joint_names: demo.joint_names.clone(),
                times_s,
                joints,
                ee_poses,
                gripper_closed,
                finger_opening_m: None,
            },
            path,
        })
    }
}

/// A candidate whose path has not been re-validated exactly yet
/// ([`Generator::candidate_unverified`]); use it only after
/// [`Generator::verify`] accepted it.
#[derive(Clone, Debug)]
pub struct Unverified {
    /// The candidate demonstration.
    pub demo: Demonstration,
    /// The joint path it was timed from (every waypoint a vertex).
    pub path: JointPath,
}

fn random_in_ball<R: Rng + ?Sized>(rng: &mut R) -> Vector3<f64> {
    loop {
        let v = Vector3::new(
            rng.random_range(-1.0..=1.0),
            rng.random_range(-1.0..=1.0),
            rng.random_range(-1.0..=1.0),
        );
        if v.norm_squared() <= 1.0 {
            return v;
        }
    }
}
