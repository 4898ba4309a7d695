//! Distance grids of rigid groups of robot links, for the fast checker.
//!
//! # Why our own
//!
//! Links that never move relative to each other (Fetch's base; its torso
//! with the head held) face the moving arm as one rigid body. Testing the
//! arm's spheres against *their* spheres puts the overshoot of both covers
//! between two surfaces that are often a centimetre apart (Fetch's
//! `shoulder_lift_link` and `torso_lift_link`), and costs sphere pairs by
//! the thousand on meshes. A grid of lower bounds on the distance to the
//! group's exact geometry (parry3d's shapes, as the exact checker tests
//! them) answers a sphere in one lookup with no overshoot on the group's
//! side. Rust's robotics crates offer no such field of parry shapes (parry
//! answers one point at a time, too slowly for the inner loop), so we build
//! it from parry's point queries.
//!
//! # The bound
//!
//! Grid point `v` stores `d(v)`, parry's distance from `v` to the group's
//! geometry (0 inside a convex shape; a non-convex mesh, which the exact
//! checker tests as its triangle surface, by the distance to its
//! triangles), rounded down. Distance is 1-Lipschitz, so for any point `p`
//! and any grid point `v`, `d(p) >= d(v) - |p - v|`; also `d(p)` is at
//! least the distance from `p` to the geometry's bounding box.
//! [`Sdf::lower_bound`] returns the larger of the two, with `v` the grid
//! point nearest `p` (clamped to the grid): never more than the true
//! distance, within about half a grid diagonal of it near the geometry. A
//! sphere of radius `r` at `p` is flagged when the bound is at most `r`, so
//! a sphere that touches the geometry is always flagged.
//!
//! Storage: each bound is kept as a whole number of 0.1 mm (u16, rounded
//! down, so still a lower bound; 6.5 m at most), in bricks of 4 x 4 x 4
//! points (128 bytes): the points one cluster of spheres looks up mostly
//! share a brick, where a row-major `f32` grid spread them over a cache line
//! each. A coarse level keeps every fourth point along each axis (one per
//! brick, 4 cm apart, 64 times smaller, so it stays in the cache), with the
//! same kind of bound (`d(v) - |p - v|` for the nearest coarse point):
//! weaker by up to about 3.5 cm, enough to dismiss the large spheres of a
//! link's bound and its clusters before the fine level is read
//! ([`Sdf::coarse_bounds`]). Lookups find the nearest point by truncation
//! of a clamped non-negative value (`floor` is a library call on the
//! baseline x86-64 target): 1.3-1.5x the fast checker's rate on Fetch's
//! official meshes. The clamp is a `max` and a `min` and the truncation an
//! unchecked conversion of a value known to be in range: with `f32::clamp`
//! and a saturating `as i32` the compiler did both lane by lane (a scalar
//! conversion and compares per lane), and a 16-lane fine lookup took 50 ns
//! under AVX-512 and 29 ns per 8 lanes under AVX2 against 13 and 12 ns now
//! (a throwaway micro-benchmark on a 591 KB field, alternating builds).
//! The stored bounds are then read lane by lane, except in the AVX2 and
//! AVX-512 kernels, which read them with one gather instruction (32-bit
//! words at 2-byte steps, the upper half masked off; each level ends with
//! a spare element so that the last word lies within it). Reading lane by
//! lane cost a scalar load, conversion and store per lane and a vector
//! reload: in a `perf` profile of the AVX-512 kernel over a table, the
//! fields' lookups took 69 % of its time, most of it there. With the
//! gathers the fast checker's rate over a table with the official meshes
//! went from 1.3 to 2.0 M configurations per second (mixed) and from 2.1
//! to 3.4 (free) under AVX-512, and 1.2x under AVX2 (`mbm_bench --rates`,
//! alternating builds); the values read are the same (tested).
//!
//! Building: grid points are filled in blocks of 4 x 4 x 4; parry is asked
//! at a block's centre `c`, and where that distance exceeds the block's
//! half diagonal by [`FAR_M`] the block's points get the bound
//! `d(c) - |v - c|` (still a lower bound, and far from anything a sphere
//! test needs precisely) instead of a query each. Blocks are computed in
//! parallel (rayon); the result does not depend on the thread count.
//!
//! Each link of a group gets its own field on one grid for the whole group;
//! the links a moving link must not touch (those the allowed-collision
//! matrix leaves) are their union: the point-wise minimum, still a lower
//! bound on the distance to the union of their geometry, with the box
//! around their boxes. Fields and unions are cached per process by
//! geometry; with the official Fetch description the mesh covers and fields
//! take about 11 s to build (2 threads), once.
//!
//! A grid spacing of 1 cm gives a bound within about 9 mm of the distance
//! near the geometry. On 20 MotionBenchMaker worlds with 2 cm mesh covers,
//! the fields took the share of exactly free configurations the spheres
//! flag from 29.5 % to 19.4 % and the fast checker from 0.16 to 0.41 M
//! configurations per second (`mbm_bench --conservatism`, `--rates`); with
//! the default 1 cm covers the spheres flag 11.2 %.

use std::collections::HashMap;
use std::hash::{Hash, Hasher};
use std::sync::{Arc, Mutex, OnceLock};

use parry3d_f64::math::{Pose, Vector};
use parry3d_f64::shape::SharedShape;
use rayon::prelude::*;

/// Grid spacing (m).
pub(crate) const SPACING_M: f64 = 0.01;
/// Grid margin around the geometry's bounding box (m).
const MARGIN_M: f64 = 0.05;
/// Beyond this distance (m) plus a block's half diagonal, a block's points
/// get the bound from its centre.
const FAR_M: f64 = 0.08;
/// Most grid points of one field.
const MAX_POINTS: usize = 40_000_000;
/// Points per block side (blocks are also the storage bricks).
const BLOCK: usize = 4;
/// Points per brick.
const BRICK: usize = BLOCK * BLOCK * BLOCK;
/// The step of the stored bounds (m): each is a whole number of 0.1 mm.
const QUANTUM_M: f64 = 1e-4;

/// One shape of a group: its pose in the group's frame, the shape, and
/// whether it is a triangle surface (distance to its triangles) rather than a
/// solid.
pub(crate) struct GroupShape {
    pub pose: Pose,
    pub shape: SharedShape,
    pub surface: bool,
}

/// A grid of lower bounds on the distance to a group's geometry (see the
/// module docs), in the group's frame.
#[derive(Debug)]
pub(crate) struct Sdf {
    origin: [f32; 3],
    n: [usize; 3],
    /// Bricks per axis (`n` rounded up to whole bricks).
    bricks: [usize; 3],
    /// Per level (fine, coarse): the point spacing, its inverse, and the
    /// largest index per axis plus a half (where truncation stays in the grid).
    step: [f32; 2],
    inv: [f32; 2],
    top: [[f32; 3]; 2],
    /// The bounds in [`QUANTUM_M`] steps, rounded down, brick by brick
    /// (4 x 4 x 4 points, 128 bytes: the points a cluster of spheres
    /// looks up are mostly in one or two bricks, where a row-major grid of
    /// `f32` spread them over a cache line each).
    d: Vec<u16>,
    /// The coarse level: the bound at every brick's first point (every
    /// fourth grid point along each axis, 4 cm apart), row-major, one brick
    /// each: 64 times smaller than `d`, so it stays in the cache. Tests of
    /// large spheres (a link's bound, its clusters) look here first
    /// ([`Sdf::coarse_bounds`]).
    coarse: Vec<u16>,
    /// The geometry's bounding box.
    lo: [f32; 3],
    hi: [f32; 3],
}

/// A grid: origin, spacing and point counts (shared by the fields of one
/// group's links, so that a set of them combines point by point).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Grid {
    origin: [f64; 3],
    n: [usize; 3],
}

impl Grid {
    /// The grid over the box of `shapes` with [`MARGIN_M`] around it, or
    /// `None` when there are no finite shapes or it would be too large.
    #[cfg(test)]
    pub(crate) fn around(shapes: &[GroupShape]) -> Option<Grid> {
        Self::around_refs(&shapes.iter().collect::<Vec<_>>())
    }

    /// [`Grid::around`] of borrowed shapes.
    pub(crate) fn around_refs(shapes: &[&GroupShape]) -> Option<Grid> {
        let (lo, hi) = bounds(shapes.iter().copied())?;
        let origin = [0, 1, 2].map(|k| lo[k] - MARGIN_M);
        let n = [0, 1, 2].map(|k| ((hi[k] + MARGIN_M - origin[k]) / SPACING_M).ceil() as usize + 1);
        (n.iter().product::<usize>() <= MAX_POINTS).then_some(Grid { origin, n })
    }

    /// The grid's bits, for cache keys.
    pub(crate) fn key(&self) -> [u64; 6] {
        [
            self.origin[0].to_bits(),
            self.origin[1].to_bits(),
            self.origin[2].to_bits(),
            self.n[0] as u64,
            self.n[1] as u64,
            self.n[2] as u64,
        ]
    }
}

/// The box of `shapes` (`None` when empty or not finite).
fn bounds<'a>(shapes: impl IntoIterator<Item = &'a GroupShape>) -> Option<([f64; 3], [f64; 3])> {
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for s in shapes {
        let aabb = s.shape.compute_aabb(&s.pose);
        for k in 0..3 {
            lo[k] = lo[k].min(aabb.mins[k]);
            hi[k] = hi[k].max(aabb.maxs[k]);
        }
    }
    lo.iter()
        .chain(&hi)
        .all(|v| v.is_finite())
        .then_some((lo, hi))
}

/// Fields cached per process by key.
fn cache() -> &'static Mutex<HashMap<u64, Arc<Sdf>>> {
    static CACHE: OnceLock<Mutex<HashMap<u64, Arc<Sdf>>>> = OnceLock::new();
    CACHE.get_or_init(Default::default)
}

fn cached_or(key: u64, make: impl FnOnce() -> Option<Sdf>) -> Option<Arc<Sdf>> {
    if let Some(s) = cache().lock().ok().and_then(|m| m.get(&key).cloned()) {
        return Some(s);
    }
    let sdf = Arc::new(make()?);
    if let Ok(mut m) = cache().lock() {
        m.insert(key, sdf.clone());
    }
    Some(sdf)
}

impl Sdf {
    /// The field of `shapes` on `grid` (cached by `key`, which must identify
    /// the geometry and the grid).
    pub(crate) fn cached(key: u64, shapes: &[GroupShape], grid: Grid) -> Option<Arc<Sdf>> {
        cached_or(key, || Self::build(shapes, grid))
    }

    /// The field of the union of `fields` (all on one grid): the smaller
    /// bound at each point, the box around all their boxes (cached by `key`).
    pub(crate) fn union(key: u64, fields: &[Arc<Sdf>]) -> Option<Arc<Sdf>> {
        let (first, rest) = fields.split_first()?;
        if rest.is_empty() {
            return Some(first.clone());
        }
        cached_or(key, || {
            let mut out = Sdf {
                d: first.d.clone(),
                coarse: first.coarse.clone(),
                ..**first
            };
            for f in rest {
                if f.n != out.n || f.origin != out.origin || f.d.len() != out.d.len() {
                    return None;
                }
                for (a, b) in out.d.iter_mut().zip(&f.d) {
                    *a = (*a).min(*b);
                }
                for (a, b) in out.coarse.iter_mut().zip(&f.coarse) {
                    *a = (*a).min(*b);
                }
                for k in 0..3 {
                    out.lo[k] = out.lo[k].min(f.lo[k]);
                    out.hi[k] = out.hi[k].max(f.hi[k]);
                }
            }
            Some(out)
        })
    }

    fn build(shapes: &[GroupShape], grid: Grid) -> Option<Sdf> {
        let (lo, hi) = bounds(shapes)?;
        let g = SPACING_M;
        let (origin, n) = (grid.origin, grid.n);
        let dist = |p: [f64; 3]| {
            let x = Vector::new(p[0], p[1], p[2]);
            shapes
                .iter()
                .map(|s| s.shape.distance_to_point(&s.pose, x, !s.surface))
                .fold(f64::INFINITY, f64::min)
        };
        let point = |i: [usize; 3]| [0, 1, 2].map(|k| origin[k] + i[k] as f64 * g);
        let blocks = n.map(|m| m.div_ceil(BLOCK));
        let half_diag = 0.5 * (BLOCK as f64 - 1.0) * g * 3f64.sqrt();
        let values: Vec<Vec<u16>> = (0..blocks[0] * blocks[1] * blocks[2])
            .into_par_iter()
            .map(|b| {
                let bi = [
                    b / (blocks[1] * blocks[2]),
                    b / blocks[2] % blocks[1],
                    b % blocks[2],
                ];
                let first = bi.map(|x| x * BLOCK);
                let centre = [0, 1, 2].map(|k| origin[k] + (first[k] as f64 + 1.5) * g);
                let dc = dist(centre);
                let far = dc > half_diag + FAR_M;
                let mut out = Vec::with_capacity(BRICK);
                for i in 0..BLOCK {
                    for j in 0..BLOCK {
                        for l in 0..BLOCK {
                            let v = point([first[0] + i, first[1] + j, first[2] + l]);
                            let d = if far {
                                let e = (0..3).map(|k| (v[k] - centre[k]).powi(2)).sum::<f64>();
                                dc - e.sqrt()
                            } else {
                                dist(v)
                            };
                            out.push(quantize(d));
                        }
                    }
                }
                out
            })
            .collect();
        // Blocks are bricks: block `b` of the parallel fill is brick `b`.
        // Each level ends with a spare element (see `Sdf::gather`).
        let coarse = values.iter().map(|b| b[0]).chain([0]).collect();
        let d: Vec<u16> = values.into_iter().flatten().chain([0]).collect();
        let step = [g as f32, (g * BLOCK as f64) as f32];
        Some(Sdf {
            origin: origin.map(|v| v as f32),
            n,
            bricks: blocks,
            step,
            inv: step.map(|s| 1.0 / s),
            top: [n, blocks].map(|m| m.map(|m| (m.max(1) - 1) as f32 + 0.5)),
            d,
            coarse,
            lo: lo.map(|v| v as f32),
            hi: hi.map(|v| v as f32),
        })
    }

    /// A lower bound on the distance from `p` (group frame) to the geometry.
    pub(crate) fn lower_bound(&self, p: [f32; 3]) -> f32 {
        self.lower_bounds::<1, 0>(&[p[0]], &[p[1]], &[p[2]], f32::INFINITY)[0]
    }

    /// [`Sdf::lower_bound`] of `L` points (group frame) at once: the
    /// arithmetic of each lane is the same whatever `L` (in phases the
    /// compiler vectorises: nearest grid point and box bound; the gather;
    /// the bound). Where every lane's box bound exceeds `enough`, the box
    /// bounds are returned without reading the grid: a caller that only
    /// asks whether each bound exceeds `enough` gets the same answer.
    #[inline(always)]
    pub(crate) fn lower_bounds<const L: usize, const W: u8>(
        &self,
        x: &[f32; L],
        y: &[f32; L],
        z: &[f32; L],
        enough: f32,
    ) -> [f32; L] {
        self.bounds_at::<L, false, W>(x, y, z, enough)
    }

    /// Weaker lower bounds than [`Sdf::lower_bounds`] from the coarse level
    /// (the nearest of the points 4 cm apart): about 3.5 cm weaker at worst,
    /// and their points stay in the cache.
    #[inline(always)]
    pub(crate) fn coarse_bounds<const L: usize, const W: u8>(
        &self,
        x: &[f32; L],
        y: &[f32; L],
        z: &[f32; L],
        enough: f32,
    ) -> [f32; L] {
        self.bounds_at::<L, true, W>(x, y, z, enough)
    }

    /// `W` names the instruction set the caller is compiled for (as the
    /// fast checker's `pack`): 1 AVX2 (`L = 8`) and 2 AVX-512F (`L = 16`)
    /// read the stored bounds with one gather instruction, the others lane
    /// by lane; the values are the same.
    #[inline(always)]
    fn bounds_at<const L: usize, const COARSE: bool, const W: u8>(
        &self,
        x: &[f32; L],
        y: &[f32; L],
        z: &[f32; L],
        enough: f32,
    ) -> [f32; L] {
        // The box bound in f32: shrink by a relative ulp-scale slack.
        let mut boxed = [0.0f32; L];
        for (k, p) in [x, y, z].into_iter().enumerate() {
            let (lo, hi) = (self.lo[k], self.hi[k]);
            for l in 0..L {
                let out = (lo - p[l]).max(p[l] - hi).max(0.0);
                boxed[l] += out * out;
            }
        }
        let mut far = true;
        for b in &mut boxed {
            *b = b.sqrt() * (1.0 - 1e-6) - 1e-6;
            far &= *b > enough;
        }
        if far {
            return boxed;
        }
        let level = usize::from(COARSE);
        let (step, inv, top) = (self.step[level], self.inv[level], self.top[level]);
        let (b1, b2) = (self.bricks[1] as i32, self.bricks[2] as i32);
        // Brick index, then the point within the brick (coarse: the brick's first).
        let (mut brick, mut within) = ([0i32; L], [0i32; L]);
        let mut e2 = [0.0f32; L];
        for (k, p) in [x, y, z].into_iter().enumerate() {
            let o = self.origin[k];
            for l in 0..L {
                let v = p[l];
                // The nearest grid point (any grid point gives a lower bound),
                // within the grid: truncating a non-negative value floors it.
                // `max` then `min` (not `clamp`, and no saturating cast) so
                // that the lanes stay in vector registers: `f32::max` returns
                // 0 for NaN, so the value is in `[0, top]`.
                let t = ((v - o) * inv + 0.5).max(0.0).min(top[k]);
                // SAFETY: `t` is finite and in `[0, top]`, `top` at most the
                // grid's point count per axis (below 40 million) plus a half:
                // it fits an `i32`.
                let i = unsafe { t.to_int_unchecked::<i32>() };
                let g = o + i as f32 * step;
                e2[l] += (v - g) * (v - g);
                let (bi, wi) = if COARSE { (i, 0) } else { (i >> 2, i & 3) };
                (brick[l], within[l]) = match k {
                    0 => (bi, wi),
                    1 => (brick[l] * b1 + bi, within[l] * 4 + wi),
                    _ => (brick[l] * b2 + bi, within[l] * 4 + wi),
                };
            }
        }
        let q = QUANTUM_M as f32;
        let mut index = [0i32; L];
        for l in 0..L {
            index[l] = if COARSE {
                brick[l]
            } else {
                brick[l] * BRICK as i32 + within[l]
            };
        }
        let d = self.gather::<L, COARSE, W>(&index).map(|v| v * q);
        let mut out = [0.0f32; L];
        for l in 0..L {
            let grid = d[l] - e2[l].sqrt();
            out[l] = grid.max(boxed[l]);
        }
        out
    }

    /// The stored bounds (in [`QUANTUM_M`] steps) at `index` of the fine
    /// level (`COARSE` false) or the coarse one. An index beyond the level
    /// reads 0 (the grid's clamping keeps every index within it). `W` as in
    /// [`Sdf::bounds_at`]: a gather of 32-bit words at 2-byte steps, the
    /// upper half masked off (each level holds a spare element at its end, so
    /// that the last one's word lies within it), and every index clamped
    /// to the level (where the lane-by-lane way reads 0: never, as above).
    #[inline(always)]
    fn gather<const L: usize, const COARSE: bool, const W: u8>(
        &self,
        index: &[i32; L],
    ) -> [f32; L] {
        let level = if COARSE { &self.coarse } else { &self.d };
        // The stored values, without the spare element.
        let len = level.len().saturating_sub(1);
        #[cfg(target_arch = "x86_64")]
        if len > 0 && len <= i32::MAX as usize {
            use std::arch::x86_64::*;
            let last = (len - 1) as i32;
            if W == 1 && L == 8 {
                let mut out = [0.0f32; L];
                // SAFETY: W = 1 is only instantiated inside the fast
                // checker's AVX2 kernel, run only where AVX2 was detected;
                // `index` and `out` hold 8 lanes. Each index is clamped to
                // `[0, len - 1]`, and a word at `2 * i` bytes ends at most at
                // `2 * len + 2` bytes, within the level's `len + 1` u16s.
                unsafe {
                    let i = _mm256_loadu_si256(index.as_ptr().cast());
                    let i = _mm256_min_epi32(
                        _mm256_max_epi32(i, _mm256_setzero_si256()),
                        _mm256_set1_epi32(last),
                    );
                    let w = _mm256_i32gather_epi32::<2>(level.as_ptr().cast(), i);
                    let v = _mm256_and_si256(w, _mm256_set1_epi32(0xffff));
                    _mm256_storeu_ps(out.as_mut_ptr(), _mm256_cvtepi32_ps(v));
                }
                return out;
            }
            if W == 2 && L == 16 {
                let mut out = [0.0f32; L];
                // SAFETY: as above, inside the AVX-512F kernel; 16 lanes.
                unsafe {
                    let i = _mm512_loadu_si512(index.as_ptr().cast());
                    let i = _mm512_min_epi32(
                        _mm512_max_epi32(i, _mm512_setzero_si512()),
                        _mm512_set1_epi32(last),
                    );
                    let w = _mm512_i32gather_epi32::<2>(i, level.as_ptr().cast());
                    let v = _mm512_and_si512(w, _mm512_set1_epi32(0xffff));
                    _mm512_storeu_ps(out.as_mut_ptr(), _mm512_cvtepi32_ps(v));
                }
                return out;
            }
        }
        let mut out = [0.0f32; L];
        for l in 0..L {
            out[l] = usize::try_from(index[l])
                .ok()
                .filter(|&i| i < len)
                .map_or(0.0, |i| f32::from(level[i]));
        }
        out
    }
}

/// `d` (m) as a whole number of [`QUANTUM_M`] steps no more than `d`, less
/// 1 um for the lookup's `f32` arithmetic (at most 6.5 m; 0 below 0).
fn quantize(d: f64) -> u16 {
    ((d - 1e-6) / QUANTUM_M)
        .floor()
        .clamp(0.0, f64::from(u16::MAX)) as u16
}

/// A cache key of a group's geometry: the shapes' poses (bits) and
/// descriptions.
pub(crate) fn geometry_key(items: &[(String, [f64; 16])], grid: &Grid) -> u64 {
    let mut h = std::collections::hash_map::DefaultHasher::new();
    SPACING_M.to_bits().hash(&mut h);
    grid.key().hash(&mut h);
    for (desc, m) in items {
        desc.hash(&mut h);
        m.map(f64::to_bits).hash(&mut h);
    }
    h.finish()
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn the_bound_never_exceeds_parrys_distance_and_is_close_near_the_geometry() {
        let shapes = vec![
            GroupShape {
                pose: Pose::translation(0.1, 0.0, 0.0),
                shape: SharedShape::cuboid(0.1, 0.05, 0.2),
                surface: false,
            },
            GroupShape {
                pose: Pose::translation(-0.2, 0.1, 0.1),
                shape: SharedShape::ball(0.07),
                surface: false,
            },
        ];
        let sdf = Sdf::build(&shapes, Grid::around(&shapes).unwrap()).unwrap();
        // The union of the two shapes' fields on the same grid is the field of both.
        let grid = Grid::around(&shapes).unwrap();
        let parts: Vec<Arc<Sdf>> = shapes
            .chunks(1)
            .map(|one| Arc::new(Sdf::build(one, grid).unwrap()))
            .collect();
        let union = Sdf::union(0x5eed, &parts).unwrap();
        assert_eq!((union.lo, union.hi), (sdf.lo, sdf.hi));
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let (mut worst, mut worst_coarse) = (0.0f64, 0.0f64);
        for _ in 0..50_000 {
            let p = [0; 3].map(|_| rng.random_range(-0.6..0.6));
            let x = Vector::new(p[0], p[1], p[2]);
            let d = shapes
                .iter()
                .map(|s| s.shape.distance_to_point(&s.pose, x, true))
                .fold(f64::INFINITY, f64::min);
            for field in [&sdf, &*union] {
                let b = f64::from(field.lower_bound(p.map(|v| v as f32)));
                assert!(b <= d + 1e-6, "bound {b} above the distance {d} at {p:?}");
                let [x, y, z] = p.map(|v| [v as f32]);
                let c = f64::from(field.coarse_bounds::<1, 0>(&x, &y, &z, f32::INFINITY)[0]);
                assert!(
                    c <= d + 1e-6,
                    "coarse bound {c} above the distance {d} at {p:?}"
                );
                if d < 0.05 {
                    worst_coarse = worst_coarse.max(d - c);
                }
                if d < 0.05 {
                    worst = worst.max(d - b);
                }
            }
        }
        // Near the geometry the bound is within a grid diagonal of the distance.
        assert!(worst <= 3f64.sqrt() * SPACING_M + 1e-4, "{worst}");
        assert!(
            worst_coarse > worst && worst_coarse <= 4.0 * 3f64.sqrt() * SPACING_M + 1e-4,
            "{worst_coarse}"
        );
    }

    /// Where every lane's box bound exceeds `enough` the grid is not read,
    /// and each lane's answer to "is the bound above `enough`?" is the one
    /// of the full lookup, on both levels; both ways are taken.
    #[test]
    fn lookups_far_from_the_box_answer_as_full_ones() {
        let shapes = vec![GroupShape {
            // A ball: off its box's faces the grid's bound is the larger one.
            pose: Pose::translation(0.05, 0.0, -0.1),
            shape: SharedShape::ball(0.2),
            surface: false,
        }];
        let sdf = Sdf::build(&shapes, Grid::around(&shapes).unwrap()).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let (mut skipped, mut read) = (0, 0);
        for _ in 0..4000 {
            let c = [0; 3].map(|_| rng.random_range(-0.8f32..0.8));
            let [x, y, z] = [0, 1, 2].map(|k| {
                std::array::from_fn::<f32, 16, _>(|_| c[k] + rng.random_range(-0.05..0.05))
            });
            let r = rng.random_range(0.0f32..0.4);
            for coarse in [false, true] {
                let (part, full) = if coarse {
                    (
                        sdf.coarse_bounds::<16, 0>(&x, &y, &z, r),
                        sdf.coarse_bounds::<16, 0>(&x, &y, &z, f32::INFINITY),
                    )
                } else {
                    (
                        sdf.lower_bounds::<16, 0>(&x, &y, &z, r),
                        sdf.lower_bounds::<16, 0>(&x, &y, &z, f32::INFINITY),
                    )
                };
                for l in 0..16 {
                    assert_eq!(part[l] > r, full[l] > r, "lane {l} at {c:?}, r {r}");
                }
                // Whether the grid was skipped: every point beyond `r` of the box.
                let far = (0..16).all(|l| {
                    let out = [x[l], y[l], z[l]]
                        .iter()
                        .enumerate()
                        .map(|(k, &v)| (sdf.lo[k] - v).max(v - sdf.hi[k]).max(0.0).powi(2))
                        .sum::<f32>();
                    out.sqrt() > r * 1.001 + 1e-5
                });
                if far {
                    skipped += 1;
                } else {
                    read += 1;
                }
            }
        }
        assert!(skipped > 100 && read > 100, "{skipped} {read}");
    }

    /// Both levels' bounds at `p`, `L` points at a time, read the way `W` reads them.
    #[cfg(target_arch = "x86_64")]
    fn lanes_of<const L: usize, const W: u8>(sdf: &Sdf, p: &[[f32; 3]]) -> Vec<[f32; 2]> {
        p.chunks_exact(L)
            .flat_map(|c| {
                let [x, y, z] = [0, 1, 2].map(|k| std::array::from_fn::<f32, L, _>(|l| c[l][k]));
                let fine = sdf.lower_bounds::<L, W>(&x, &y, &z, f32::INFINITY);
                let coarse = sdf.coarse_bounds::<L, W>(&x, &y, &z, f32::INFINITY);
                (0..L).map(move |l| [fine[l], coarse[l]])
            })
            .collect()
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn avx2_lanes(sdf: &Sdf, p: &[[f32; 3]]) -> Vec<[f32; 2]> {
        lanes_of::<8, 1>(sdf, p)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    fn avx512_lanes(sdf: &Sdf, p: &[[f32; 3]]) -> Vec<[f32; 2]> {
        lanes_of::<16, 2>(sdf, p)
    }

    /// The AVX2 and AVX-512 gathers read the same bounds as the lane-by-lane
    /// way, bit for bit, at points in the grid, at its edges, far outside it
    /// (clamped to its faces) and at NaN.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn the_gathers_read_what_the_lanes_read() {
        // Two shapes, so that between them the grid's bound exceeds the box's.
        let shapes = vec![
            GroupShape {
                pose: Pose::translation(0.15, -0.02, 0.1),
                shape: SharedShape::cuboid(0.05, 0.04, 0.09),
                surface: false,
            },
            GroupShape {
                pose: Pose::translation(-0.15, 0.05, -0.05),
                shape: SharedShape::ball(0.06),
                surface: false,
            },
        ];
        let sdf = Sdf::build(&shapes, Grid::around(&shapes).unwrap()).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let mut p: Vec<[f32; 3]> = (0..4096)
            .map(|_| [0; 3].map(|_| rng.random_range(-0.3f32..0.3)))
            .collect();
        p.extend([
            [1e4, -1e4, 0.0],
            [f32::NAN, 0.0, 0.0],
            [0.0, f32::INFINITY, 0.0],
        ]);
        p.extend(std::iter::repeat_n([-50.0, 50.0, -50.0], 13));
        assert_eq!(p.len() % 16, 0);
        let bits = |v: Vec<[f32; 2]>| v.iter().map(|b| b.map(f32::to_bits)).collect::<Vec<_>>();
        let lanes = bits(lanes_of::<1, 0>(&sdf, &p));
        // Many points lie where the grid's bound exceeds the box's.
        let box_bound = |q: &[f32; 3]| {
            let out2: f32 = (0..3)
                .map(|k| (sdf.lo[k] - q[k]).max(q[k] - sdf.hi[k]).max(0.0).powi(2))
                .sum();
            out2.sqrt()
        };
        let from_grid = p
            .iter()
            .zip(&lanes)
            .filter(|(q, b)| f32::from_bits(b[0]) > box_bound(q) + 1e-3)
            .count();
        assert!(from_grid > 1000, "{from_grid}");
        assert_eq!(bits(lanes_of::<8, 0>(&sdf, &p)), lanes);
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: AVX2 and FMA were detected.
            assert_eq!(bits(unsafe { avx2_lanes(&sdf, &p) }), lanes);
        }
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: AVX-512F was detected.
            assert_eq!(bits(unsafe { avx512_lanes(&sdf, &p) }), lanes);
        }
    }
}
