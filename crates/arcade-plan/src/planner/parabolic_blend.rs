//! Linear segments with parabolic blends (LSPB) through the corners of a
//! piecewise-linear path, within joint velocity and acceleration limits.
//!
//! Each segment is crossed at a constant joint velocity `c_k` (the fastest
//! the velocity limits allow along it, lowered where blends would overlap);
//! at each interior waypoint the velocity changes linearly from `c_{k-1}` to
//! `c_k` over `tau_k = max_j |c_k,j - c_{k-1},j| / amax_j` (the shortest blend
//! the acceleration limits allow). During a blend every joint's velocity is a
//! convex combination of the two cruise velocities and its acceleration is
//! constant and at most its limit, so neither limit is ever exceeded. The path
//! starts and ends at rest (as do waypoints listed as stops, and the two ends
//! of a zero-length segment): those blends accelerate along the segment and
//! stay on it.
//!
//! A blend's curve is the quadratic Bezier with control point the waypoint,
//! from `V - c_{k-1} tau / 2` to `V + c_k tau / 2`: it cuts the corner and
//! leaves the checked path, so it is checked as a polyline of chords of at
//! most [`BlendOptions::max_chord`] with the validator; where a blend fails,
//! the trajectory stops at that waypoint instead (rest to rest there), which
//! stays on the checked path.

use super::time_parameterization::{Profile, TimedPath, TimingLimits};
use super::{JointPath, PlanError, check_finite, check_validator_dof, distance_squared};
use crate::validity::StateValidator;

/// Options of [`parameterize_blended`].
#[derive(Clone, Debug, PartialEq)]
pub struct BlendOptions {
    /// Longest chord (Euclidean, joint space) used to check a blend's curve
    /// with the validator. Default 0.02.
    pub max_chord: f64,
    /// Waypoints (indices into the path) where the trajectory must come to
    /// rest, e.g. where the gripper switches. The first and last always are.
    pub stops: Vec<usize>,
}

impl Default for BlendOptions {
    fn default() -> Self {
        Self {
            max_chord: 0.02,
            stops: Vec::new(),
        }
    }
}

/// Most chords per blend (a blend is shorter than its two half-segments).
const MAX_CHORDS: usize = 4096;

/// A run of waypoints between two rests, timed with blends.
#[derive(Clone, Debug, PartialEq)]
struct Piece {
    /// Index of the piece's first waypoint in the path.
    first: usize,
    /// Start time of the piece.
    t_start: f64,
    /// Duration of the piece.
    duration: f64,
    /// Per waypoint of the piece: the time (since the piece's start) at which
    /// the straight extensions of its segments pass it (the blend's middle).
    t_vertex: Vec<f64>,
    /// Per waypoint of the piece: blend duration.
    tau: Vec<f64>,
    /// Per segment of the piece: cruise velocity, flat.
    cruise: Vec<f64>,
}

/// The blended profile of a [`TimedPath`].
#[derive(Clone, Debug, PartialEq)]
pub(super) struct Blended {
    pieces: Vec<Piece>,
}

/// Times `path` within `limits` with parabolic blends through its corners,
/// at rest only at the ends, at `options.stops`, around zero-length segments
/// and where a blend's curve fails the validator (see the
/// [module docs](super)). Never exceeds a velocity or acceleration limit; the
/// positions leave the path only inside blends, whose curves were checked.
/// [`TimedPath::waypoint_times`] gives, for an interior waypoint passed in a
/// blend, the middle of that blend (the trajectory passes near it, not
/// through it); rests are exact.
///
/// Errors: as [`parameterize_trapezoidal`](super::parameterize_trapezoidal),
/// plus [`PlanError::DimensionMismatch`] for a validator of another dof and
/// [`PlanError::InvalidOption`] for a chord that is not positive and finite
/// or a stop past the end.
pub fn parameterize_blended<V: StateValidator + ?Sized>(
    path: &JointPath,
    limits: &TimingLimits,
    validator: &V,
    options: &BlendOptions,
) -> Result<TimedPath, PlanError> {
    let dof = path.dof();
    if path.is_empty() {
        return Err(PlanError::EmptyPath);
    }
    if limits.dof() != dof {
        return Err(PlanError::DimensionMismatch {
            what: "the timing limits",
            expected: dof,
            found: limits.dof(),
        });
    }
    check_validator_dof(validator.dof(), dof)?;
    check_finite(path.as_flat(), "the path")?;
    if !(options.max_chord.is_finite() && options.max_chord > 0.0) {
        return Err(PlanError::InvalidOption {
            name: "max_chord",
            value: options.max_chord,
            reason: "must be positive and finite",
        });
    }
    let n = path.len();
    let mut rest = vec![false; n];
    rest[0] = true;
    rest[n - 1] = true;
    for &k in &options.stops {
        match rest.get_mut(k) {
            Some(r) => *r = true,
            None => {
                return Err(PlanError::InvalidOption {
                    name: "stops",
                    value: k as f64,
                    reason: "must be waypoint indices of the path",
                });
            }
        }
    }
    let wp = |i: usize| &path.as_flat()[i * dof..(i + 1) * dof];
    for k in 0..n - 1 {
        if distance_squared(wp(k), wp(k + 1)) == 0.0 {
            rest[k] = true;
            rest[k + 1] = true;
        }
    }

    // Time the pieces; where a blend fails the validator, rest there and
    // redo (each round adds a rest, so at most n rounds).
    let pieces = loop {
        let mut pieces = Vec::new();
        let mut failed = false;
        let mut first = 0;
        while first < n - 1 {
            let mut last = first + 1;
            while !rest[last] {
                last += 1;
            }
            let piece = time_piece(path, first, last, limits);
            for k in 1..last - first {
                if !blend_valid(path, &piece, k, validator, options.max_chord) {
                    rest[first + k] = true;
                    failed = true;
                }
            }
            pieces.push(piece);
            first = last;
        }
        if !failed {
            break pieces;
        }
    };

    // Place the pieces in time.
    let mut t = 0.0;
    let mut pieces = pieces;
    let mut waypoint_times = Vec::with_capacity(n);
    waypoint_times.push(0.0);
    for piece in &mut pieces {
        piece.t_start = t;
        let m = piece.tau.len();
        for k in 1..m - 1 {
            waypoint_times.push(t + piece.t_vertex[k]);
        }
        t += piece.duration;
        waypoint_times.push(t);
    }
    Ok(TimedPath {
        path: path.clone(),
        profile: Profile::Blended(Blended { pieces }),
        duration: t,
        waypoint_times,
    })
}

/// Times waypoints `first..=last` (no zero-length segments unless it is the
/// single one) from rest to rest.
fn time_piece(path: &JointPath, first: usize, last: usize, limits: &TimingLimits) -> Piece {
    let dof = path.dof();
    let flat = path.as_flat();
    let segments = last - first;
    let wp = |i: usize| &flat[(first + i) * dof..(first + i + 1) * dof];
    // Fastest cruise along each segment, in segment fractions per second.
    let mut sigma: Vec<f64> = (0..segments)
        .map(|k| {
            let (a, b) = (wp(k), wp(k + 1));
            a.iter()
                .zip(b)
                .zip(limits.max_velocity())
                .map(|((x, y), v)| {
                    let d = (y - x).abs();
                    if d > 0.0 { v / d } else { f64::INFINITY }
                })
                .fold(f64::INFINITY, f64::min)
        })
        .collect();
    if sigma.iter().any(|s| !s.is_finite()) {
        // A zero-length segment: no time.
        return Piece {
            first,
            t_start: 0.0,
            duration: 0.0,
            t_vertex: vec![0.0; segments + 1],
            tau: vec![0.0; segments + 1],
            cruise: vec![0.0; segments * dof],
        };
    }
    let mut cruise = vec![0.0; segments * dof];
    let mut tau = vec![0.0; segments + 1];
    let fill = |sigma: &[f64], cruise: &mut [f64], tau: &mut [f64]| {
        for k in 0..segments {
            let (a, b) = (wp(k), wp(k + 1));
            for j in 0..dof {
                cruise[k * dof + j] = (b[j] - a[j]) * sigma[k];
            }
        }
        for (k, t) in tau.iter_mut().enumerate() {
            let mut longest: f64 = 0.0;
            for (j, amax) in limits.max_acceleration().iter().enumerate() {
                let c_in = if k > 0 {
                    cruise[(k - 1) * dof + j]
                } else {
                    0.0
                };
                let c_out = if k < segments {
                    cruise[k * dof + j]
                } else {
                    0.0
                };
                longest = longest.max((c_out - c_in).abs() / amax);
            }
            *t = longest;
        }
    };
    // Blends of one segment's two ends must fit in it: (tau_k + tau_k+1) / 2
    // <= 1 / sigma_k. Slow the offending segments down locally, then, if
    // needed, everything by one factor (which always works: tau scales with
    // the speed and the segment time with its inverse).
    fill(&sigma, &mut cruise, &mut tau);
    for _ in 0..20 {
        let mut ok = true;
        for k in 0..segments {
            let need = 0.5 * (tau[k] + tau[k + 1]) * sigma[k];
            if need > 1.0 + 1e-12 {
                sigma[k] /= need.sqrt();
                ok = false;
            }
        }
        fill(&sigma, &mut cruise, &mut tau);
        if ok {
            break;
        }
    }
    let worst = (0..segments)
        .map(|k| 0.5 * (tau[k] + tau[k + 1]) * sigma[k])
        .fold(0.0, f64::max);
    if worst > 1.0 + 1e-12 {
        let lambda = (1.0 / worst).sqrt() * (1.0 - 1e-9);
        for s in &mut sigma {
            *s *= lambda;
        }
        fill(&sigma, &mut cruise, &mut tau);
    }
    // Blend middles: the first blend starts at rest at time 0.
    let mut t_vertex = vec![0.0; segments + 1];
    t_vertex[0] = 0.5 * tau[0];
    for k in 0..segments {
        t_vertex[k + 1] = t_vertex[k] + 1.0 / sigma[k];
    }
    let duration = t_vertex[segments] + 0.5 * tau[segments];
    Piece {
        first,
        t_start: 0.0,
        duration,
        t_vertex,
        tau,
        cruise,
    }
}

/// Writes the blend of `piece`'s waypoint `k` at fraction `s in [0, 1]`.
fn blend_point(path: &JointPath, piece: &Piece, k: usize, s: f64, out: &mut [f64]) {
    let dof = path.dof();
    let v = &path.as_flat()[(piece.first + k) * dof..(piece.first + k + 1) * dof];
    let tau = piece.tau[k];
    let segments = piece.tau.len() - 1;
    for (j, o) in out.iter_mut().enumerate() {
        let c_in = if k > 0 {
            piece.cruise[(k - 1) * dof + j]
        } else {
            0.0
        };
        let c_out = if k < segments {
            piece.cruise[k * dof + j]
        } else {
            0.0
        };
        let u = s * tau;
        *o = v[j] - 0.5 * c_in * tau + c_in * u + 0.5 * (c_out - c_in) * s * u;
    }
}

/// Whether the curve of interior blend `k` passes the validator as chords of
/// at most `max_chord`.
fn blend_valid<V: StateValidator + ?Sized>(
    path: &JointPath,
    piece: &Piece,
    k: usize,
    validator: &V,
    max_chord: f64,
) -> bool {
    let dof = path.dof();
    let mut a = vec![0.0; dof];
    let mut b = vec![0.0; dof];
    blend_point(path, piece, k, 0.0, &mut a);
    blend_point(path, piece, k, 1.0, &mut b);
    let v = &path.as_flat()[(piece.first + k) * dof..(piece.first + k + 1) * dof];
    let bound = distance_squared(&a, v).sqrt() + distance_squared(v, &b).sqrt();
    let chords = ((bound / max_chord).ceil() as usize).clamp(2, MAX_CHORDS);
    for i in 1..=chords {
        blend_point(path, piece, k, i as f64 / chords as f64, &mut b);
        if !validator.is_motion_valid(&a, &b) {
            return false;
        }
        std::mem::swap(&mut a, &mut b);
    }
    true
}

impl Blended {
    /// Position and velocity at time `t`.
    pub(super) fn sample(
        &self,
        path: &JointPath,
        t: f64,
        position: &mut [f64],
        velocity: &mut [f64],
    ) {
        let dof = path.dof();
        velocity.fill(0.0);
        let at = |i: usize| path.waypoint(i).unwrap_or(&[]);
        if t <= 0.0 || self.pieces.is_empty() {
            position.copy_from_slice(at(0));
            return;
        }
        let i = self
            .pieces
            .partition_point(|p| p.t_start <= t)
            .saturating_sub(1);
        let piece = &self.pieces[i];
        let segments = piece.tau.len() - 1;
        let local = t - piece.t_start;
        if local >= piece.duration {
            position.copy_from_slice(at(piece.first + segments));
            return;
        }
        // The last blend starting at or before `local`.
        let k = piece
            .t_vertex
            .iter()
            .zip(&piece.tau)
            .take_while(|(tv, tau)| *tv - 0.5 * *tau <= local)
            .count()
            .saturating_sub(1);
        let tau = piece.tau[k];
        let blend_start = piece.t_vertex[k] - 0.5 * tau;
        let v = at(piece.first + k);
        if local <= blend_start + tau && tau > 0.0 {
            let u = local - blend_start;
            for j in 0..dof {
                let c_in = if k > 0 {
                    piece.cruise[(k - 1) * dof + j]
                } else {
                    0.0
                };
                let c_out = if k < segments {
                    piece.cruise[k * dof + j]
                } else {
                    0.0
                };
                let acc = (c_out - c_in) / tau;
                position[j] = v[j] - 0.5 * c_in * tau + c_in * u + 0.5 * acc * u * u;
                velocity[j] = c_in + acc * u;
            }
        } else {
            // Cruising on segment k.
            let dt = local - piece.t_vertex[k];
            for j in 0..dof {
                let c = piece.cruise.get(k * dof + j).copied().unwrap_or(0.0);
                position[j] = v[j] + c * dt;
                velocity[j] = c;
            }
        }
    }
}
