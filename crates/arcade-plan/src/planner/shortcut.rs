//! Path shortcutting, redundant-vertex removal and corner-cutting smoothing.
//!
//! Every function here keeps the path's first and last waypoints exactly and
//! inserts an edge only after `validator.is_motion_valid` accepted it, so a
//! path whose edges were all valid stays so.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::{JointPath, PlanError, check_validator_dof, distance_squared, interpolate};
use crate::validity::StateValidator;

/// Waypoints closer than this (Euclidean, joint space) are merged.
const DUPLICATE_EPSILON: f64 = 1e-9;

/// Options of [`shortcut`].
#[derive(Clone, Debug, PartialEq)]
pub struct ShortcutOptions {
    /// Random shortcut attempts. Default 100.
    pub attempts: usize,
    /// Seed of the attempts. Default 0.
    pub seed: u64,
    /// Run [`remove_redundant_vertices`] afterwards. Default true.
    pub remove_redundant: bool,
}

impl Default for ShortcutOptions {
    fn default() -> Self {
        Self {
            attempts: 100,
            seed: 0,
            remove_redundant: true,
        }
    }
}

/// Options of [`smooth`].
#[derive(Clone, Debug, PartialEq)]
pub struct SmoothOptions {
    /// Rounds of corner cutting (each at most doubles the interior vertices).
    /// Default 2.
    pub iterations: usize,
    /// Where each corner is cut, as a fraction of the adjacent segments, in
    /// `(0, 0.5]`. Default 0.25 (Chaikin's scheme).
    pub fraction: f64,
}

impl Default for SmoothOptions {
    fn default() -> Self {
        Self {
            iterations: 2,
            fraction: 0.25,
        }
    }
}

/// Shortens `path` by random shortcuts: each attempt picks two points at
/// uniformly random arc lengths (on different segments), and replaces the
/// path between them by a straight edge if that is shorter and the validator
/// accepts the new edges. Seeded: the same path, validator and options give
/// the same result. Returns the number of shortcuts taken.
///
/// Errors: [`PlanError::DimensionMismatch`] if the validator's dof differs
/// from the path's.
pub fn shortcut<V: StateValidator + ?Sized>(
    path: &mut JointPath,
    validator: &V,
    options: &ShortcutOptions,
) -> Result<usize, PlanError> {
    let dof = path.dof();
    check_validator_dof(validator.dof(), dof)?;
    path.dedup(DUPLICATE_EPSILON);
    let mut rng = ChaCha8Rng::seed_from_u64(options.seed);
    let mut cumulative = Vec::with_capacity(path.len());
    let mut scratch = Vec::with_capacity(path.as_flat().len());
    let mut pa = vec![0.0; dof];
    let mut pb = vec![0.0; dof];
    let mut taken = 0;
    for _ in 0..options.attempts {
        if path.len() < 3 {
            break;
        }
        cumulative.clear();
        cumulative.push(0.0);
        let mut total = 0.0;
        for (a, b) in path.waypoints().zip(path.waypoints().skip(1)) {
            total += distance_squared(a, b).sqrt();
            cumulative.push(total);
        }
        let mut u = rng.random::<f64>() * total;
        let mut v = rng.random::<f64>() * total;
        if u > v {
            std::mem::swap(&mut u, &mut v);
        }
        let (i, ti) = locate(&cumulative, u);
        let (j, tj) = locate(&cumulative, v);
        if i >= j {
            continue; // the same segment is straight already
        }
        let flat = path.as_flat();
        let seg = |k: usize| {
            (
                &flat[k * dof..(k + 1) * dof],
                &flat[(k + 1) * dof..(k + 2) * dof],
            )
        };
        let (a0, a1) = seg(i);
        let (b0, b1) = seg(j);
        interpolate(a0, a1, ti, &mut pa);
        interpolate(b0, b1, tj, &mut pb);
        let old = v - u;
        let new = distance_squared(&pa, &pb).sqrt();
        if !(new < old - 1e-9) {
            continue;
        }
        let keep_a = distance_squared(a0, &pa) > DUPLICATE_EPSILON * DUPLICATE_EPSILON;
        let keep_b = distance_squared(&pb, b1) > DUPLICATE_EPSILON * DUPLICATE_EPSILON;
        let first: &[f64] = if keep_a { &pa } else { a0 };
        let second: &[f64] = if keep_b { &pb } else { b1 };
        let valid = (!keep_a || validator.is_motion_valid(a0, &pa))
            && validator.is_motion_valid(first, second)
            && (!keep_b || validator.is_motion_valid(&pb, b1));
        if !valid {
            continue;
        }
        // waypoints 0..=i, [pa], [pb], i+1.. from j+1
        scratch.clear();
        scratch.extend_from_slice(&flat[..(i + 1) * dof]);
        if keep_a {
            scratch.extend_from_slice(&pa);
        }
        if keep_b {
            scratch.extend_from_slice(&pb);
        }
        scratch.extend_from_slice(&flat[(j + 1) * dof..]);
        std::mem::swap(path.flat_mut(), &mut scratch);
        taken += 1;
    }
    path.dedup(DUPLICATE_EPSILON);
    if options.remove_redundant {
        remove_redundant_vertices(path, validator)?;
    }
    Ok(taken)
}

/// The segment holding arc length `s` and the fraction along it.
fn locate(cumulative: &[f64], s: f64) -> (usize, f64) {
    let segments = cumulative.len().saturating_sub(1);
    let k = cumulative
        .partition_point(|&c| c <= s)
        .saturating_sub(1)
        .min(segments.saturating_sub(1));
    let (c0, c1) = (cumulative[k], cumulative[k + 1]);
    let t = if c1 > c0 {
        ((s - c0) / (c1 - c0)).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (k, t)
}

/// Removes interior waypoints that the path can skip: walking from the start,
/// a waypoint is dropped when the edge from the last kept waypoint to the one
/// after it is valid. Returns the number removed.
///
/// Errors: [`PlanError::DimensionMismatch`] if the validator's dof differs
/// from the path's.
pub fn remove_redundant_vertices<V: StateValidator + ?Sized>(
    path: &mut JointPath,
    validator: &V,
) -> Result<usize, PlanError> {
    let dof = path.dof();
    check_validator_dof(validator.dof(), dof)?;
    let n = path.len();
    if n < 3 {
        return Ok(0);
    }
    let flat = path.flat_mut();
    // `kept` waypoints are compacted at the front; the anchor is the last one.
    let mut kept = 1;
    for k in 1..n - 1 {
        let anchor = (kept - 1) * dof;
        let next = (k + 1) * dof;
        if validator.is_motion_valid(&flat[anchor..anchor + dof], &flat[next..next + dof]) {
            continue;
        }
        flat.copy_within(k * dof..(k + 1) * dof, kept * dof);
        kept += 1;
    }
    flat.copy_within((n - 1) * dof..n * dof, kept * dof);
    kept += 1;
    flat.truncate(kept * dof);
    Ok(n - kept)
}

/// Cuts corners (Chaikin's scheme): each interior waypoint `v` between `p`
/// and `n` becomes the two points `v + f (p - v)` and `v + f (n - v)` when
/// the three new edges are valid; where they are not, the corner stays. The
/// geometry gets rounder at the price of more (shallower) corners.
///
/// Errors: [`PlanError::DimensionMismatch`] for a validator of another dof,
/// [`PlanError::InvalidOption`] for a fraction outside `(0, 0.5]`.
pub fn smooth<V: StateValidator + ?Sized>(
    path: &mut JointPath,
    validator: &V,
    options: &SmoothOptions,
) -> Result<(), PlanError> {
    let dof = path.dof();
    check_validator_dof(validator.dof(), dof)?;
    let f = options.fraction;
    if !(f > 0.0 && f <= 0.5) {
        return Err(PlanError::InvalidOption {
            name: "fraction",
            value: f,
            reason: "must lie in (0, 0.5]",
        });
    }
    let mut out: Vec<f64> = Vec::with_capacity(path.as_flat().len() * 2);
    let mut q1 = vec![0.0; dof];
    let mut q2 = vec![0.0; dof];
    for _ in 0..options.iterations {
        let n = path.len();
        if n < 3 {
            return Ok(());
        }
        let flat = path.as_flat();
        out.clear();
        out.extend_from_slice(&flat[..dof]);
        for k in 1..n - 1 {
            let p = &flat[(k - 1) * dof..k * dof];
            let v = &flat[k * dof..(k + 1) * dof];
            let nx = &flat[(k + 1) * dof..(k + 2) * dof];
            interpolate(v, p, f, &mut q1);
            interpolate(v, nx, f, &mut q2);
            // The last point written is where the path now arrives from:
            // `p`, or the previous cut's second point, whose edge to `v` that
            // cut checked. Either way the edge to `v` is valid if kept.
            let prev = &out[out.len() - dof..];
            let cut = validator.is_motion_valid(prev, &q1)
                && validator.is_motion_valid(&q1, &q2)
                && validator.is_motion_valid(&q2, nx);
            if cut {
                out.extend_from_slice(&q1);
                out.extend_from_slice(&q2);
            } else {
                out.extend_from_slice(v);
            }
        }
        out.extend_from_slice(&flat[(n - 1) * dof..]);
        std::mem::swap(path.flat_mut(), &mut out);
        path.dedup(DUPLICATE_EPSILON);
    }
    Ok(())
}
