//! Inverse kinematics: damped least squares (Levenberg-Marquardt) with joint
//! limits, a seed, and seeded random restarts.
//!
//! Each attempt iterates `dq = J^T (J J^T + lambda I)^-1 e` in the 6-D task
//! space (3-D for position-only targets), where `e` stacks the position error
//! and the weighted rotation error `log(R_target R^T)`, and `lambda` grows with
//! the squared error (Sugihara's damping, which keeps steps well-behaved near
//! singularities and far from the goal). A step is kept only when it lowers the
//! error; otherwise the damping is raised and the step retried. Joints are
//! clamped into their limits after each step; continuous joints are unbounded
//! and the result is wrapped to lie within pi of the seed.
//!
//! The first attempt starts at the seed, so solutions near the seed are
//! preferred (retargeting and waypoint following need continuity). Later
//! attempts start from configurations drawn by the caller's RNG: first close
//! to the seed, then anywhere within the limits. A target that no attempt
//! reaches within tolerance is an [`Error::IkFailed`] carrying the best
//! residual, never a bad solution.

use nalgebra::{Matrix3, Matrix6, Vector3, Vector6};
use rand::Rng;

use crate::chain::KinematicChain;
use crate::error::{Error, Result, check_finite, check_len};
use crate::robot::JointKind;
use crate::transform::{Transform, rotation_error};

/// What the tip must reach, in the chain's base frame.
#[derive(Clone, Copy, Debug)]
pub enum IkTarget {
    /// Full pose `base_from_tip`.
    Pose(Transform),
    /// Tip position only (m); orientation free.
    Position(Vector3<f64>),
}

/// IK settings.
#[derive(Clone, Copy, Debug)]
pub struct IkOptions {
    /// Position tolerance (m).
    pub position_tolerance_m: f64,
    /// Orientation tolerance (rad), ignored for position-only targets.
    pub rotation_tolerance_rad: f64,
    /// Iterations per attempt.
    pub max_iterations: usize,
    /// Attempts in all: the seed, then random restarts.
    pub max_attempts: usize,
    /// Metres per radian when mixing position and rotation errors.
    pub rotation_weight_m: f64,
    /// Attempts (after the first) that start near the seed before restarts go uniform.
    pub near_seed_attempts: usize,
    /// Half-width (rad or m) of the near-seed restart perturbation.
    pub near_seed_radius: f64,
}

impl Default for IkOptions {
    fn default() -> Self {
        Self {
            position_tolerance_m: 1e-3,
            rotation_tolerance_rad: 1e-2,
            max_iterations: 60,
            max_attempts: 40,
            rotation_weight_m: 0.3,
            near_seed_attempts: 3,
            near_seed_radius: 0.3,
        }
    }
}

/// A configuration that reaches the target within tolerance.
#[derive(Clone, Debug)]
pub struct IkSolution {
    /// Joint values, one per chain variable.
    pub q: Vec<f64>,
    /// Remaining position error (m).
    pub position_error_m: f64,
    /// Remaining orientation error (rad; 0 for position-only targets).
    pub rotation_error_rad: f64,
    /// Attempts used (1 = converged from the seed).
    pub attempts: usize,
    /// Iterations in all attempts.
    pub iterations: usize,
}

/// Reusable IK workspace for one chain (no allocation per solve after creation).
#[derive(Clone, Debug)]
pub struct IkSolver<'a> {
    chain: &'a KinematicChain,
    frames: Vec<Transform>,
    jac: Vec<[f64; 6]>,
    q: Vec<f64>,
    q_try: Vec<f64>,
    dq: Vec<f64>,
    best: Vec<f64>,
    seed: Vec<f64>,
}

struct Residual {
    e: Vector6<f64>,
    pos: f64,
    rot: f64,
}

impl<'a> IkSolver<'a> {
    /// A solver for `chain`.
    pub fn new(chain: &'a KinematicChain) -> Self {
        let n = chain.dof();
        Self {
            chain,
            frames: vec![Transform::IDENTITY; n],
            jac: vec![[0.0; 6]; n],
            q: vec![0.0; n],
            q_try: vec![0.0; n],
            dq: vec![0.0; n],
            best: vec![0.0; n],
            seed: vec![0.0; n],
        }
    }

    fn residual(target: &IkTarget, tip: &Transform, w: f64) -> Residual {
        match target {
            IkTarget::Pose(t) => {
                let dp = t.trans - tip.trans;
                let dr = rotation_error(&t.rot, &tip.rot);
                Residual {
                    e: Vector6::new(dp.x, dp.y, dp.z, w * dr.x, w * dr.y, w * dr.z),
                    pos: dp.norm(),
                    rot: dr.norm(),
                }
            }
            IkTarget::Position(p) => {
                let dp = p - tip.trans;
                Residual {
                    e: Vector6::new(dp.x, dp.y, dp.z, 0.0, 0.0, 0.0),
                    pos: dp.norm(),
                    rot: 0.0,
                }
            }
        }
    }

    fn clamp_into_limits(&self, q: &mut [f64]) {
        for (v, j) in q.iter_mut().zip(self.chain.joints()) {
            *v = v.clamp(j.limits.lower, j.limits.upper);
        }
    }

    /// One attempt from `self.q`; returns (position error, rotation error, iterations).
    fn attempt(&mut self, target: &IkTarget, o: &IkOptions) -> (f64, f64, usize) {
        let w = o.rotation_weight_m;
        let position_only = matches!(target, IkTarget::Position(_));
        let rows = if position_only { 3 } else { 6 };
        let tip = self
            .chain
            .jacobian_into(&self.q, &mut self.frames, &mut self.jac);
        let mut r = Self::residual(target, &tip, w);
        let mut mu = 1.0;
        let mut iterations = 0;
        let tight_p = o.position_tolerance_m * 1e-3;
        let tight_r = o.rotation_tolerance_rad * 1e-3;
        while iterations < o.max_iterations {
            iterations += 1;
            if r.pos <= tight_p && r.rot <= tight_r {
                break;
            }
            // A = J_w J_w^T + lambda I, with the rotation rows weighted by w.
            let err2 = r.e.norm_squared();
            let lambda = mu * err2 + 1e-9;
            let mut a = Matrix6::<f64>::zeros();
            for col in &self.jac {
                let c = Vector6::new(col[0], col[1], col[2], w * col[3], w * col[4], w * col[5]);
                a += c * c.transpose();
            }
            let x: Vector6<f64> = if position_only {
                let mut a3: Matrix3<f64> = a.fixed_view::<3, 3>(0, 0).into_owned();
                for k in 0..3 {
                    a3[(k, k)] += lambda;
                }
                let b = Vector3::new(r.e[0], r.e[1], r.e[2]);
                match a3.cholesky() {
                    Some(ch) => {
                        let s = ch.solve(&b);
                        Vector6::new(s.x, s.y, s.z, 0.0, 0.0, 0.0)
                    }
                    None => break,
                }
            } else {
                for k in 0..rows {
                    a[(k, k)] += lambda;
                }
                match a.cholesky() {
                    Some(ch) => ch.solve(&r.e),
                    None => break,
                }
            };
            let mut max_step: f64 = 0.0;
            for (d, col) in self.dq.iter_mut().zip(&self.jac) {
                *d = col[0] * x[0]
                    + col[1] * x[1]
                    + col[2] * x[2]
                    + w * (col[3] * x[3] + col[4] * x[4] + col[5] * x[5]);
                max_step = max_step.max(d.abs());
            }
            let scale = if max_step > 0.5 { 0.5 / max_step } else { 1.0 };
            for ((t, q), d) in self.q_try.iter_mut().zip(&self.q).zip(&self.dq) {
                *t = q + scale * d;
            }
            let mut q_try = std::mem::take(&mut self.q_try);
            self.clamp_into_limits(&mut q_try);
            self.q_try = q_try;
            let tip_try = self.chain.fk_unchecked(&self.q_try);
            let r_try = Self::residual(target, &tip_try, w);
            if r_try.e.norm_squared() < err2 {
                std::mem::swap(&mut self.q, &mut self.q_try);
                self.chain
                    .jacobian_into(&self.q, &mut self.frames, &mut self.jac);
                r = r_try;
                mu = (mu * 0.5).max(1e-6);
            } else {
                mu *= 10.0;
                if mu > 1e8 {
                    break;
                }
            }
        }
        (r.pos, r.rot, iterations)
    }

    /// Solves for `target`. `seed` (one value per variable) is where the first
    /// attempt starts; `None` starts at the middle of the joint ranges. `rng`
    /// draws the restarts.
    pub fn solve<R: Rng + ?Sized>(
        &mut self,
        target: &IkTarget,
        seed: Option<&[f64]>,
        options: &IkOptions,
        rng: &mut R,
    ) -> Result<IkSolution> {
        let n = self.chain.dof();
        match target {
            IkTarget::Pose(t) => {
                check_finite("IK target position", t.trans.as_slice())?;
                check_finite("IK target rotation", t.rot.as_slice())?;
            }
            IkTarget::Position(p) => check_finite("IK target position", p.as_slice())?,
        }
        if !(options.position_tolerance_m > 0.0 && options.rotation_tolerance_rad > 0.0) {
            return Err(Error::InvalidArgument {
                what: "IK tolerance".into(),
                reason: "tolerances must be positive".into(),
            });
        }
        match seed {
            Some(s) => {
                check_len("IK seed", n, s.len())?;
                check_finite("IK seed", s)?;
                self.seed.copy_from_slice(s);
            }
            None => {
                let mid = self.chain.mid_configuration();
                self.seed.copy_from_slice(&mid);
            }
        }
        let mut best = (f64::INFINITY, f64::INFINITY);
        let mut iterations = 0;
        let attempts = options.max_attempts.max(1);
        for attempt in 0..attempts {
            if attempt == 0 {
                self.q.copy_from_slice(&self.seed);
            } else {
                let near = attempt <= options.near_seed_attempts;
                for (k, j) in self.chain.joints().iter().enumerate() {
                    let s = self.seed[k];
                    let (lo, hi) = if near {
                        let r = options.near_seed_radius;
                        (s - r, s + r)
                    } else if j.limits.is_bounded() {
                        (j.limits.lower, j.limits.upper)
                    } else {
                        (s - std::f64::consts::PI, s + std::f64::consts::PI)
                    };
                    self.q[k] = rng.random_range(lo..=hi);
                }
            }
            let mut q = std::mem::take(&mut self.q);
            self.clamp_into_limits(&mut q);
            self.q = q;
            let (p, r, it) = self.attempt(target, options);
            iterations += it;
            let converged =
                p <= options.position_tolerance_m && r <= options.rotation_tolerance_rad;
            let better = p / options.position_tolerance_m + r / options.rotation_tolerance_rad
                < best.0 / options.position_tolerance_m + best.1 / options.rotation_tolerance_rad;
            if better || converged {
                best = (p, r);
                self.best.copy_from_slice(&self.q);
            }
            if converged {
                let mut q = self.best.clone();
                // Continuous joints: the equivalent angle nearest the seed.
                for ((v, j), s) in q.iter_mut().zip(self.chain.joints()).zip(&self.seed) {
                    if j.kind == JointKind::Continuous {
                        let tau = std::f64::consts::TAU;
                        *v = s + (*v - s + std::f64::consts::PI).rem_euclid(tau)
                            - std::f64::consts::PI;
                    }
                }
                return Ok(IkSolution {
                    q,
                    position_error_m: best.0,
                    rotation_error_rad: best.1,
                    attempts: attempt + 1,
                    iterations,
                });
            }
        }
        Err(Error::IkFailed {
            attempts,
            position_residual_m: best.0,
            rotation_residual_rad: best.1,
            position_tolerance_m: options.position_tolerance_m,
            rotation_tolerance_rad: options.rotation_tolerance_rad,
        })
    }
}
