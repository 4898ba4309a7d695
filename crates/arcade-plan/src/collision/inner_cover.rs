//! Tight sphere covers of solids (convex hulls, closed meshes) with a true
//! overshoot bound: the cover of meshes in [`super::spheres`].
//!
//! # Why our own
//!
//! A grid of equal spheres (the cover of boxes and cylinders) reaches out
//! of a slanted or rounded shape by up to a sphere diameter; on Fetch's
//! official meshes that made the arm's spheres meet the torso's in 92 % of
//! the configurations the exact checker finds free
//! (`mbm_bench --conservatism`), and the fast checker useless there.
//! Sphere-tree builders of the graphics literature (octree, medial-axis or
//! Hubbard-style covers) do not bound how far the union leaves the shape; no
//! crate of the Rust ecosystem builds covers of either kind. This one is a
//! greedy set cover with a proven bound:
//!
//! 1. **Cells that must be covered**: an octree over the shape's box, split
//!    until a cell lies wholly inside the solid (then it may stay up to
//!    `4 h_min` in half side) or reaches half side
//!    `h_min = eps / (2 sqrt 3)`; a cell whose centre lies farther than its
//!    half diagonal from the solid misses it and is dropped. Every point of
//!    the solid lies in a kept cell.
//! 2. **Candidate spheres**: one per kept cell, centred at its centre `c`,
//!    radius `eps - s(c)` with `s` the signed distance to the solid's
//!    boundary (negative inside). A ball of radius `-s(c)` around an inside
//!    centre lies in the solid, so no point of the candidate is farther than
//!    `eps` from the solid; the same holds outside by the triangle
//!    inequality. With `h_min` as above each cell's own candidate contains
//!    it, so a cover always exists; deep candidates are large and contain
//!    many cells.
//! 3. **Greedy**: repeatedly take the candidate containing the most cells not
//!    yet contained (all eight corners inside; lazy evaluation, ties to the
//!    lower index, so the result is deterministic), shrunk to the farthest
//!    corner of the cells it newly contains.
//!
//! The cover contains every kept cell, so every point of the solid; its
//! overshoot bound is `max(r_i + s(c_i))` over the chosen spheres, at most
//! `eps`. Signed distances are parry3d's (hull: the face planes inside, parry's
//! projection outside; closed meshes: the projection on the triangles with
//! the inside told by pseudo-normals).
//!
//! Covers are cached per process (see [`cached`]): the planning world is
//! rebuilt for every scene, the robot's meshes are not.

use std::cmp::Reverse;
use std::collections::{BinaryHeap, HashMap};
use std::sync::{Mutex, OnceLock};

use super::spheres::{ShapeCover, Sphere};

const SQRT3: f64 = 1.732_050_807_568_877_2;
/// Most octree cells of one shape (memory bound; a finer request is an error).
const MAX_CELLS: usize = 4_000_000;
/// Interior cells may stay this many times `h_min` in half side.
const INTERIOR_SCALE: f64 = 4.0;

/// An octree cell that must be covered.
#[derive(Clone, Copy)]
struct Cell {
    c: [f64; 3],
    h: f64,
    /// Signed distance of the centre to the solid's boundary (negative inside).
    s: f64,
}

/// Why no cover was made.
#[derive(Debug)]
pub(crate) enum CoverFailure {
    /// More cells than [`MAX_CELLS`] or more spheres than the budget.
    TooMany,
}

/// The greedy cover of the solid whose signed distance is `sd` (negative
/// inside, exact) within the box `lo..hi`, every point of the union within
/// `eps` of the solid. `bound` is a cheaper function with `bound(p) <= sd(p)`
/// and `bound(p) = sd(p)` wherever it is not positive (a convex hull's face
/// planes); the octree splits on it and asks `sd` only at cells outside.
/// `volume` is the solid's volume (reported).
pub(crate) fn cover_solid(
    sd: &dyn Fn([f64; 3]) -> f64,
    bound: &dyn Fn([f64; 3]) -> f64,
    lo: [f64; 3],
    hi: [f64; 3],
    eps: f64,
    max_spheres: usize,
    volume: f64,
) -> Result<ShapeCover, CoverFailure> {
    let h_min = eps / (2.0 * SQRT3);
    let h_interior = INTERIOR_SCALE * h_min;
    let centre = [0, 1, 2].map(|k| 0.5 * (lo[k] + hi[k]));
    let half = (0..3).map(|k| 0.5 * (hi[k] - lo[k])).fold(0.0, f64::max) + 1e-9;
    // 1. The cells.
    let mut cells = Vec::new();
    let mut stack = vec![(centre, half)];
    while let Some((c, h)) = stack.pop() {
        let mut s = bound(c);
        let diag = SQRT3 * h;
        if s > diag + 1e-9 {
            continue;
        }
        if h <= h_min && s > 0.0 {
            s = sd(c);
            if s > diag + 1e-9 {
                continue;
            }
        }
        if h <= h_min || (s <= -diag && h <= h_interior) {
            cells.push(Cell { c, h, s });
            if cells.len() > MAX_CELLS {
                return Err(CoverFailure::TooMany);
            }
            continue;
        }
        let q = 0.5 * h;
        for corner in 0..8 {
            let d = [0, 1, 2].map(|k| if corner >> k & 1 == 1 { q } else { -q });
            stack.push(([c[0] + d[0], c[1] + d[1], c[2] + d[2]], q));
        }
    }
    if cells.is_empty() {
        return Ok(ShapeCover {
            spheres: Vec::new(),
            inner: Vec::new(),
            overshoot_bound_m: 0.0,
            volume_m3: volume,
        });
    }
    // Buckets of cell indices (by centre) for the range queries.
    let bucket = 2.0 * h_interior;
    let origin = [0, 1, 2].map(|k| centre[k] - half);
    let n = ((2.0 * half / bucket).ceil() as usize + 1).max(1);
    let key = |x: f64, k: usize| (((x - origin[k]) / bucket).floor().max(0.0) as usize).min(n - 1);
    let mut buckets: Vec<Vec<u32>> = vec![Vec::new(); n * n * n];
    for (i, cell) in cells.iter().enumerate() {
        let b = [0, 1, 2].map(|k| key(cell.c[k], k));
        buckets[(b[0] * n + b[1]) * n + b[2]].push(i as u32);
    }
    let radius = |i: usize| eps - cells[i].s;
    // Squared distance from `c` to the farthest corner of cell `j`.
    let far2 = |c: [f64; 3], j: &Cell| {
        (0..3)
            .map(|k| ((c[k] - j.c[k]).abs() + j.h).powi(2))
            .sum::<f64>()
    };
    // The uncovered cells candidate `i` contains (appended to `out`).
    let contained = |i: usize, covered: &[bool], out: &mut Vec<u32>| {
        let (c, r) = (cells[i].c, radius(i));
        let r2 = r * r;
        let lo = [0, 1, 2].map(|k| key(c[k] - r - h_interior, k));
        let hi = [0, 1, 2].map(|k| key(c[k] + r + h_interior, k));
        for bx in lo[0]..=hi[0] {
            for by in lo[1]..=hi[1] {
                for bz in lo[2]..=hi[2] {
                    for &j in &buckets[(bx * n + by) * n + bz] {
                        if !covered[j as usize] && far2(c, &cells[j as usize]) <= r2 {
                            out.push(j);
                        }
                    }
                }
            }
        }
    };
    // 2-3. Lazy greedy.
    let mut covered = vec![false; cells.len()];
    let mut scratch = Vec::new();
    let mut heap: BinaryHeap<(usize, Reverse<usize>)> = BinaryHeap::with_capacity(cells.len());
    for i in 0..cells.len() {
        scratch.clear();
        contained(i, &covered, &mut scratch);
        heap.push((scratch.len(), Reverse(i)));
    }
    let mut left = cells.len();
    let (mut spheres, mut bound) = (Vec::new(), 0.0f64);
    while left > 0 {
        let Some((_, Reverse(i))) = heap.pop() else {
            break;
        };
        scratch.clear();
        contained(i, &covered, &mut scratch);
        let gain = scratch.len();
        if gain == 0 {
            continue;
        }
        if heap
            .peek()
            .is_some_and(|&(g, Reverse(j))| (g, Reverse(j)) > (gain, Reverse(i)))
        {
            heap.push((gain, Reverse(i)));
            continue;
        }
        let c = cells[i].c;
        let mut r2 = 0.0f64;
        for &j in &scratch {
            covered[j as usize] = true;
            r2 = r2.max(far2(c, &cells[j as usize]));
        }
        left -= gain;
        let r = r2.sqrt() + 1e-9;
        bound = bound.max(r + cells[i].s);
        spheres.push(Sphere {
            center: c,
            radius: r,
        });
        if spheres.len() > max_spheres {
            return Err(CoverFailure::TooMany);
        }
    }
    // Each cell's own candidate contains it, so the greedy leaves none.
    debug_assert_eq!(left, 0);
    Ok(ShapeCover {
        spheres,
        inner: Vec::new(),
        overshoot_bound_m: bound.max(0.0),
        volume_m3: volume,
    })
}

/// What a cached cover is keyed by: a hash of the scaled vertices' bits (and
/// the triangle count), the vertex count, the kind of cover, the scale and
/// the options' bits.
pub(crate) type CoverKey = (String, u64, u128, [u64; 3], u64, usize);

/// The cover for `key`, made by `make` once per process.
pub(crate) fn cached<E>(
    key: CoverKey,
    make: impl FnOnce() -> Result<ShapeCover, E>,
) -> Result<ShapeCover, E> {
    static CACHE: OnceLock<Mutex<HashMap<CoverKey, ShapeCover>>> = OnceLock::new();
    let cache = CACHE.get_or_init(Default::default);
    if let Some(c) = cache.lock().ok().and_then(|m| m.get(&key).cloned()) {
        return Ok(c);
    }
    let cover = make()?;
    if let Ok(mut m) = cache.lock() {
        m.insert(key, cover.clone());
    }
    Ok(cover)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Signed distance to a ball of radius 0.1 at the origin united with a box
    /// 0.3 x 0.04 x 0.04 along x (the union is not convex; its signed distance
    /// is the minimum of the two, exact outside and a lower bound on the depth
    /// inside, which keeps the overshoot bound valid).
    fn sd(p: [f64; 3]) -> f64 {
        let ball = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt() - 0.1;
        let h = [0.15, 0.02, 0.02];
        let q = [0, 1, 2].map(|k| p[k].abs() - h[k]);
        let outside = q.iter().map(|v| v.max(0.0).powi(2)).sum::<f64>().sqrt();
        let inside = q.iter().copied().fold(f64::MIN, f64::max).min(0.0);
        ball.min(outside + inside)
    }

    #[test]
    fn the_cover_contains_the_solid_and_stays_within_eps_of_it() {
        let eps = 0.01;
        let cover = cover_solid(
            &sd,
            &sd,
            [-0.15, -0.1, -0.1],
            [0.15, 0.1, 0.1],
            eps,
            100_000,
            0.0,
        )
        .unwrap();
        assert!(
            cover.overshoot_bound_m <= eps + 1e-9,
            "{}",
            cover.overshoot_bound_m
        );
        // A grid of equal spheres with the same bound needs far more.
        assert!(cover.spheres.len() < 400, "{}", cover.spheres.len());
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let (mut inside, mut union) = (0, 0);
        for _ in 0..200_000 {
            let p = [
                rng.random_range(-0.2..0.2),
                rng.random_range(-0.15..0.15),
                rng.random_range(-0.15..0.15),
            ];
            let d = sd(p);
            let hit = cover.spheres.iter().any(|s| s.contains(p));
            if d <= 0.0 {
                inside += 1;
                assert!(hit, "{p:?} of the solid is not covered");
            }
            if hit {
                union += 1;
                assert!(d <= eps + 1e-9, "{p:?} is {d} m from the solid");
            }
        }
        assert!(inside > 1000 && union >= inside);
    }

    #[test]
    fn an_empty_solid_has_no_spheres_and_a_fine_request_is_refused() {
        let c = cover_solid(&|_| 1.0, &|_| 1.0, [0.0; 3], [0.1; 3], 0.01, 10, 0.0);
        assert!(c.unwrap().spheres.is_empty());
        let fine = cover_solid(
            &sd,
            &sd,
            [-0.15, -0.1, -0.1],
            [0.15, 0.1, 0.1],
            1e-5,
            100,
            0.0,
        );
        assert!(fine.is_err());
    }
}
