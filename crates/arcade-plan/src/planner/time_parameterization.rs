//! Time parameterisation of piecewise-linear paths within joint velocity and
//! acceleration limits, and resampling at a fixed rate.

use arcade_core::robot::JointLimits;

use super::{JointPath, PlanError, check_finite};

/// At most this many samples from one [`TimedPath::resample`].
const MAX_SAMPLES: f64 = 1e8;

/// Per-joint velocity and acceleration limits (rad/s and rad/s^2, or m/s and
/// m/s^2 for prismatic joints).
#[derive(Clone, Debug, PartialEq)]
pub struct TimingLimits {
    max_velocity: Vec<f64>,
    max_acceleration: Vec<f64>,
}

impl TimingLimits {
    /// Limits from per-joint maxima.
    ///
    /// Errors: [`PlanError::DimensionMismatch`] for lists of different or zero
    /// length, [`PlanError::InvalidLimit`] for a limit that is not positive
    /// and finite.
    pub fn new(max_velocity: Vec<f64>, max_acceleration: Vec<f64>) -> Result<Self, PlanError> {
        if max_velocity.len() != max_acceleration.len() || max_velocity.is_empty() {
            return Err(PlanError::DimensionMismatch {
                what: "the acceleration limits",
                expected: max_velocity.len().max(1),
                found: max_acceleration.len(),
            });
        }
        for (what, list) in [
            ("velocity", &max_velocity),
            ("acceleration", &max_acceleration),
        ] {
            if let Some(joint) = list.iter().position(|v| !(v.is_finite() && *v > 0.0)) {
                return Err(PlanError::InvalidLimit {
                    joint,
                    what,
                    value: list[joint],
                });
            }
        }
        Ok(Self {
            max_velocity,
            max_acceleration,
        })
    }

    /// The same limits for each of `dof` joints.
    pub fn uniform(
        dof: usize,
        max_velocity: f64,
        max_acceleration: f64,
    ) -> Result<Self, PlanError> {
        Self::new(vec![max_velocity; dof], vec![max_acceleration; dof])
    }

    /// Limits from URDF joint limits: each joint's velocity limit, and its
    /// acceleration limit where known, else `default_acceleration`. Both are
    /// scaled by `scale` (in `(0, 1]`, e.g. 0.5 for half speed).
    ///
    /// Errors as [`new`](Self::new) (a URDF velocity of 0 means "not given" and
    /// is rejected).
    pub fn from_joint_limits<'a>(
        limits: impl IntoIterator<Item = &'a JointLimits>,
        default_acceleration: f64,
        scale: f64,
    ) -> Result<Self, PlanError> {
        if !(scale > 0.0 && scale <= 1.0) {
            return Err(PlanError::InvalidOption {
                name: "scale",
                value: scale,
                reason: "must lie in (0, 1]",
            });
        }
        let (v, a) = limits
            .into_iter()
            .map(|l| {
                (
                    l.velocity * scale,
                    l.acceleration.unwrap_or(default_acceleration) * scale,
                )
            })
            .unzip();
        Self::new(v, a)
    }

    /// Number of joints.
    pub fn dof(&self) -> usize {
        self.max_velocity.len()
    }

    /// Velocity limits.
    pub fn max_velocity(&self) -> &[f64] {
        &self.max_velocity
    }

    /// Acceleration limits.
    pub fn max_acceleration(&self) -> &[f64] {
        &self.max_acceleration
    }
}

/// The rest-to-rest profile of the path parameter `s in [0, 1]` on one
/// segment: accelerate at `accel` for `t_accel`, cruise at `peak`, brake.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Segment {
    /// Start time of the segment.
    t_start: f64,
    /// Duration.
    duration: f64,
    /// Length of the acceleration (and of the braking) phase.
    t_accel: f64,
    /// `d2s/dt2` while accelerating.
    accel: f64,
    /// Peak `ds/dt`.
    peak: f64,
}

impl Segment {
    /// `s` and `ds/dt` at time `t` since the segment's start.
    fn eval(&self, t: f64) -> (f64, f64) {
        let t = t.clamp(0.0, self.duration);
        if t < self.t_accel {
            (0.5 * self.accel * t * t, self.accel * t)
        } else if t <= self.duration - self.t_accel {
            (
                0.5 * self.accel * self.t_accel * self.t_accel + self.peak * (t - self.t_accel),
                self.peak,
            )
        } else {
            let r = self.duration - t;
            (
                (1.0 - 0.5 * self.accel * r * r).clamp(0.0, 1.0),
                self.accel * r,
            )
        }
    }
}

/// A piecewise-linear path with a time law: see
/// [`parameterize_trapezoidal`].
#[derive(Clone, Debug, PartialEq)]
pub struct TimedPath {
    pub(super) path: JointPath,
    pub(super) profile: Profile,
    pub(super) duration: f64,
    /// One time per waypoint.
    pub(super) waypoint_times: Vec<f64>,
}

/// How a [`TimedPath`] moves along its path.
#[derive(Clone, Debug, PartialEq)]
pub(super) enum Profile {
    /// Rest to rest on every segment.
    RestToRest(Vec<Segment>),
    /// Parabolic blends through the corners.
    Blended(super::parabolic_blend::Blended),
}

/// Times `path` within `limits`: a synchronised trapezoidal profile on each
/// segment, at rest at every waypoint (see the [module docs](super)). The
/// result never exceeds any joint's velocity or acceleration limit.
///
/// Errors: [`PlanError::EmptyPath`], [`PlanError::DimensionMismatch`] if the
/// limits have another dof than the path, [`PlanError::NonFinite`].
pub fn parameterize_trapezoidal(
    path: &JointPath,
    limits: &TimingLimits,
) -> Result<TimedPath, PlanError> {
    if path.is_empty() {
        return Err(PlanError::EmptyPath);
    }
    if limits.dof() != path.dof() {
        return Err(PlanError::DimensionMismatch {
            what: "the timing limits",
            expected: path.dof(),
            found: limits.dof(),
        });
    }
    check_finite(path.as_flat(), "the path")?;
    let mut segments = Vec::with_capacity(path.len().saturating_sub(1));
    let mut t = 0.0;
    for (a, b) in path.waypoints().zip(path.waypoints().skip(1)) {
        // Largest ds/dt and d2s/dt2 that keep every joint within its limits.
        let mut peak = f64::INFINITY;
        let mut accel = f64::INFINITY;
        for (((x, y), vmax), amax) in a
            .iter()
            .zip(b)
            .zip(&limits.max_velocity)
            .zip(&limits.max_acceleration)
        {
            let d = (y - x).abs();
            if d > 0.0 {
                peak = peak.min(vmax / d);
                accel = accel.min(amax / d);
            }
        }
        let segment = if !peak.is_finite() || !accel.is_finite() {
            // A zero-length segment: no time.
            Segment {
                t_start: t,
                duration: 0.0,
                t_accel: 0.0,
                accel: 0.0,
                peak: 0.0,
            }
        } else if peak * peak / accel >= 1.0 {
            // Triangle: the peak speed is never reached.
            let t_accel = (1.0 / accel).sqrt();
            Segment {
                t_start: t,
                duration: 2.0 * t_accel,
                t_accel,
                accel,
                peak: accel * t_accel,
            }
        } else {
            let t_accel = peak / accel;
            let t_cruise = (1.0 - peak * t_accel) / peak;
            Segment {
                t_start: t,
                duration: 2.0 * t_accel + t_cruise,
                t_accel,
                accel,
                peak,
            }
        };
        t += segment.duration;
        segments.push(segment);
    }
    let waypoint_times = std::iter::once(0.0)
        .chain(segments.iter().map(|s| s.t_start + s.duration))
        .collect();
    Ok(TimedPath {
        path: path.clone(),
        profile: Profile::RestToRest(segments),
        duration: t,
        waypoint_times,
    })
}

impl TimedPath {
    /// Total duration (s).
    pub fn duration(&self) -> f64 {
        self.duration
    }

    /// Number of joints.
    pub fn dof(&self) -> usize {
        self.path.dof()
    }

    /// The geometric path.
    pub fn path(&self) -> &JointPath {
        &self.path
    }

    /// Time at which each waypoint is reached (at rest), from 0 to
    /// [`duration`](Self::duration): exactly one per waypoint of
    /// [`path`](Self::path), in order (repeated waypoints get the same time).
    pub fn waypoint_times(&self) -> impl Iterator<Item = f64> + '_ {
        self.waypoint_times.iter().copied()
    }

    /// Writes position and velocity at time `t` (clamped to
    /// `[0, duration]`) into `position` and `velocity` (each of length
    /// [`dof`](Self::dof)). At `t <= 0` and `t >= duration` the position is the
    /// first and last waypoint exactly.
    ///
    /// Errors: [`PlanError::DimensionMismatch`] for buffers of another length,
    /// [`PlanError::NonFinite`] for a NaN time.
    pub fn sample(
        &self,
        t: f64,
        position: &mut [f64],
        velocity: &mut [f64],
    ) -> Result<(), PlanError> {
        let dof = self.dof();
        for (what, len) in [
            ("the position buffer", position.len()),
            ("the velocity buffer", velocity.len()),
        ] {
            if len != dof {
                return Err(PlanError::DimensionMismatch {
                    what,
                    expected: dof,
                    found: len,
                });
            }
        }
        if t.is_nan() {
            return Err(PlanError::NonFinite {
                what: "the sample time",
                joint: 0,
                value: t,
            });
        }
        self.sample_unchecked(t, position, velocity);
        Ok(())
    }

    fn sample_unchecked(&self, t: f64, position: &mut [f64], velocity: &mut [f64]) {
        if t >= self.duration {
            // Exactly the end, whatever rounding the profile's times carry.
            if let Some(q) = self.path.last() {
                position.copy_from_slice(q);
            }
            velocity.fill(0.0);
            return;
        }
        match &self.profile {
            Profile::RestToRest(segments) => {
                self.sample_rest_to_rest(segments, t, position, velocity);
            }
            Profile::Blended(blended) => blended.sample(&self.path, t, position, velocity),
        }
    }

    fn sample_rest_to_rest(
        &self,
        segments: &[Segment],
        t: f64,
        position: &mut [f64],
        velocity: &mut [f64],
    ) {
        velocity.fill(0.0);
        let last = self.path.len().saturating_sub(1);
        let at = |i: usize| self.path.waypoint(i).unwrap_or(&[]);
        if t <= 0.0 || segments.is_empty() {
            let q = if t <= 0.0 { at(0) } else { at(last) };
            position.copy_from_slice(q);
            return;
        }
        if t >= self.duration {
            position.copy_from_slice(at(last));
            return;
        }
        // The last segment starting at or before t.
        let k = segments
            .partition_point(|s| s.t_start <= t)
            .saturating_sub(1);
        let seg = segments[k];
        let (a, b) = (at(k), at(k + 1));
        let (s, sd) = seg.eval(t - seg.t_start);
        if s >= 1.0 {
            position.copy_from_slice(b);
            return;
        }
        for (((p, v), x), y) in position.iter_mut().zip(velocity.iter_mut()).zip(a).zip(b) {
            let d = y - x;
            *p = x + s * d;
            *v = sd * d;
        }
    }

    /// Samples the trajectory at `rate_hz`: times `0, 1/rate, 2/rate, ...`
    /// and a last sample at [`duration`](Self::duration) exactly (if the grid
    /// does not land on it), so the first and last positions are the path's
    /// end points exactly.
    ///
    /// Errors: [`PlanError::InvalidOption`] for a rate that is not positive
    /// and finite, or one that would give more than 1e8 samples.
    pub fn resample(&self, rate_hz: f64) -> Result<Trajectory, PlanError> {
        if !(rate_hz.is_finite() && rate_hz > 0.0) || self.duration * rate_hz > MAX_SAMPLES {
            return Err(PlanError::InvalidOption {
                name: "rate_hz",
                value: rate_hz,
                reason: "must be positive, finite and give at most 1e8 samples",
            });
        }
        let dof = self.dof();
        let dt = 1.0 / rate_hz;
        // Grid points strictly before the end (a point within 1e-9 s of the
        // end is replaced by the end).
        let grid = ((self.duration - 1e-9) * rate_hz).ceil().max(0.0) as usize;
        let n = grid + 1;
        let mut times = Vec::with_capacity(n);
        let mut positions = vec![0.0; n * dof];
        let mut velocities = vec![0.0; n * dof];
        for (k, (p, v)) in positions
            .chunks_exact_mut(dof)
            .zip(velocities.chunks_exact_mut(dof))
            .enumerate()
        {
            let t = if k == n - 1 {
                self.duration
            } else {
                k as f64 * dt
            };
            self.sample_unchecked(t, p, v);
            times.push(t);
        }
        Ok(Trajectory {
            dof,
            times,
            positions,
            velocities,
        })
    }
}

/// A trajectory sampled in time: timestamps (s, from 0) with positions and
/// velocities stored flat, one sample after another.
#[derive(Clone, Debug, PartialEq)]
pub struct Trajectory {
    dof: usize,
    times: Vec<f64>,
    positions: Vec<f64>,
    velocities: Vec<f64>,
}

impl Trajectory {
    /// Number of joints.
    pub fn dof(&self) -> usize {
        self.dof
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.times.len()
    }

    /// Whether there are no samples.
    pub fn is_empty(&self) -> bool {
        self.times.is_empty()
    }

    /// Timestamps (s).
    pub fn times(&self) -> &[f64] {
        &self.times
    }

    /// Position of sample `i`.
    pub fn position(&self, i: usize) -> Option<&[f64]> {
        self.positions.get(i * self.dof..(i + 1) * self.dof)
    }

    /// Velocity of sample `i`.
    pub fn velocity(&self, i: usize) -> Option<&[f64]> {
        self.velocities.get(i * self.dof..(i + 1) * self.dof)
    }

    /// Positions stored flat.
    pub fn positions(&self) -> &[f64] {
        &self.positions
    }

    /// Velocities stored flat.
    pub fn velocities(&self) -> &[f64] {
        &self.velocities
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn triangle_and_trapezoid_durations() {
        // 1 rad at vmax 1, amax 1: triangle needs vpeak = 1 exactly -> 2 s.
        let path = JointPath::from_flat(1, vec![0.0, 1.0]).unwrap();
        let limits = TimingLimits::uniform(1, 1.0, 1.0).unwrap();
        let timed = parameterize_trapezoidal(&path, &limits).unwrap();
        assert!((timed.duration() - 2.0).abs() < 1e-12);
        // 4 rad: accelerate 1 s, cruise 3 s, brake 1 s.
        let path = JointPath::from_flat(1, vec![0.0, 4.0]).unwrap();
        let timed = parameterize_trapezoidal(&path, &limits).unwrap();
        assert!((timed.duration() - 5.0).abs() < 1e-12);
        let (mut p, mut v) = ([0.0], [0.0]);
        timed.sample(2.5, &mut p, &mut v).unwrap();
        assert!((p[0] - 2.0).abs() < 1e-12 && (v[0] - 1.0).abs() < 1e-12);
    }

    #[test]
    fn bad_limits_are_errors() {
        assert!(matches!(
            TimingLimits::new(vec![1.0, 0.0], vec![1.0, 1.0]),
            Err(PlanError::InvalidLimit {
                joint: 1,
                what: "velocity",
                ..
            })
        ));
        assert!(TimingLimits::new(vec![1.0], vec![f64::NAN]).is_err());
        let path = JointPath::from_flat(1, vec![0.0, 1.0]).unwrap();
        let timed =
            parameterize_trapezoidal(&path, &TimingLimits::uniform(1, 1.0, 1.0).unwrap()).unwrap();
        assert!(timed.resample(0.0).is_err());
        assert!(timed.resample(f64::NAN).is_err());
    }
}
