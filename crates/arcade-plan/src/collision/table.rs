//! Clearance tables: where a moving link is clear of a rigid group's
//! distance field, precomputed over the few joints between them.
//!
//! # Why
//!
//! The fast checker tests each moving link against the distance fields of
//! the rigid groups before it (see [`super::sdf`]). Some links stay close to
//! such a group whatever the configuration: Fetch's `shoulder_lift_link`
//! sits a few centimetres from the torso, so the link's bound and every one
//! of its clusters reach the field's fine level in almost every batch
//! (temporary counters: all 16 clusters, 6-9 fine lookups and 12-25 sphere
//! lookups per batch of 16 configurations). Yet the link's pose relative to
//! the group depends on only the joints between them (two for that pair:
//! `shoulder_pan_joint` and `shoulder_lift_joint`), so where it is clear can
//! be tabulated once over those joints and looked up per configuration in a
//! few instructions. No crate offers such a table for parry shapes or our
//! fields, so it is our own.
//!
//! # The table
//!
//! The joints' ranges (their limits, within `[-pi, pi]` for angles; the
//! whole interval for continuous joints; prismatic joints need finite
//! limits) are cut into bins, a bit per bin. A bin's bit is set only when,
//! at its centre `c`, every sphere of the link's cover (the padded spheres
//! the checker tests) has a field bound that exceeds its radius by more
//! than `delta`, the most any point of the sphere can move between `c` and
//! any configuration of the bin:
//!
//! - change the joints one at a time, the last one first: when joint `j`
//!   turns by at most `h_j` (half the bin's width), the point moves by at
//!   most `h_j R_j`, with `R_j` its distance from the joint's axis; that
//!   distance is the one at `c` plus at most what the later joints moved it,
//!   so `R_j <= d_j(c) + sum_{i > j} delta_i` and `delta_j = h_j R_j`
//!   (`delta_j = h_j` for a prismatic joint along a unit axis);
//! - `delta = sum_j delta_j`; the distance to the group's geometry is
//!   1-Lipschitz and the field's bound never exceeds it, so the sphere stays
//!   clear of the geometry in the whole bin.
//!
//! The link's bound and its clusters are tried first, in the same way: a
//! clear bound (or cluster) clears every sphere inside it. Where the field
//! cannot clear a bin, parry's distance between the link's exact shapes and
//! the group's (the ones the exact checker tests) at `c` can: the bit is set
//! when it exceeds `delta` for the link's bound sphere (every point of the
//! geometry lies within it). On Fetch's official meshes this clears every
//! bin of `shoulder_lift_link` against the torso, where the field alone
//! cleared 96 %. A set bit thus means that the link's geometry is clear of
//! the group's exact geometry for every configuration of the bin, so
//! skipping the field there never misses a collision the exact checker
//! finds. Values outside the table's ranges (angles are not reduced by
//! turns), or NaN, are never clear: the field answers them.
//!
//! Bin widths are chosen so that every joint contributes the same share of
//! `delta` for the farthest point of the cover, with at most [`MAX_BINS`]
//! bins (32 KB) per table and a `delta` of at most [`MAX_DELTA_M`]. A pair
//! that needs more bins than that (Fetch's `upperarm_roll_link` against
//! the torso: three joints) is tried without its last joint when that one
//! is revolute: the cover swept by a full turn of it (each sphere about its
//! centre's foot on the axis, its radius grown by the centre's distance
//! from the axis) is tabulated over the joints before it, with the field
//! alone. Pairs with more than [`MAX_DIMS`] joints, or still too many bins,
//! get no table. Tables are built in parallel over bins (the bits do not
//! depend on the thread count) and cached per process by the field, the
//! link's geometry, its cover and the joints; with the official meshes the
//! tables of a checker take about 1-1.2 s to build, once (mostly parry's
//! distances for `shoulder_lift_link`).

use std::collections::HashMap;
use std::hash::{Hash, Hasher};
use std::sync::{Arc, Mutex, OnceLock};

use arcade_core::transform::Transform;
use nalgebra::{Matrix3, Rotation3, Unit, Vector3};
use parry3d_f64::math::Pose;
use parry3d_f64::query::{DefaultQueryDispatcher, QueryDispatcher};
use parry3d_f64::shape::SharedShape;
use rayon::prelude::*;

use super::sdf::Sdf;

/// Most joints a table spans.
pub(crate) const MAX_DIMS: usize = 3;
/// Most bins of one table.
pub(crate) const MAX_BINS: usize = 1 << 18;
/// Largest `delta` (m) a table may need for the cover's farthest point.
pub(crate) const MAX_DELTA_M: f64 = 0.02;
/// Smallest `delta` (m) the bins are cut for.
const MIN_DELTA_M: f64 = 5e-4;
/// Margin (m) for the `f32` field lookup and the cover's `f32` storage.
const EPS_M: f64 = 1e-4;

/// A joint between a group's frame and a moving link's frame.
#[derive(Clone, Copy, Debug)]
pub(crate) struct TableJoint {
    /// The checker's variable.
    pub var: usize,
    /// The joint frame (before its motion) in the previous joint's frame
    /// (after its motion); the first one's in the group's frame.
    pub pre: Transform,
    /// Unit axis in the joint frame.
    pub axis: Vector3<f64>,
    pub prismatic: bool,
    /// Limits.
    pub lower: f64,
    pub upper: f64,
}

impl TableJoint {
    /// The joint's range in the table, or `None` (a prismatic joint without
    /// finite limits).
    fn range(&self) -> Option<(f64, f64)> {
        use std::f64::consts::PI;
        let (lo, hi) = if self.prismatic {
            if !(self.lower.is_finite() && self.upper.is_finite()) {
                return None;
            }
            (self.lower, self.upper)
        } else if self.lower >= -PI && self.upper <= PI {
            (self.lower, self.upper)
        } else {
            (-PI, PI)
        };
        if !(hi >= lo) {
            return None;
        }
        // A range of (almost) one value still gets a bin of some width.
        Some(if hi - lo < 1e-9 {
            (lo - 1e-6, hi + 1e-6)
        } else {
            (lo, hi)
        })
    }

    /// The joint's motion at value `q`.
    fn motion(&self, q: f64) -> Transform {
        if self.prismatic {
            Transform {
                rot: Matrix3::identity(),
                trans: self.axis * q,
            }
        } else {
            Transform {
                rot: Rotation3::from_axis_angle(&Unit::new_normalize(self.axis), q).into_inner(),
                trans: Vector3::zeros(),
            }
        }
    }
}

/// A link's cover in its frame: the bound, and clusters (bound and padded
/// spheres), each `[x, y, z, r]`.
pub(crate) struct Cover {
    pub bound: [f32; 4],
    pub clusters: Vec<([f32; 4], Vec<[f32; 4]>)>,
}

impl Cover {
    /// The cover swept by a full turn of the last joint (revolute, unit
    /// `axis` through the origin of the cover's frame), in the frame before
    /// that joint (`pre`): each sphere `(c, r)` becomes the sphere about
    /// `c`'s foot on the axis with radius `r` plus `c`'s distance from it,
    /// which contains the sphere in every turn (the foot does not move).
    fn swept(&self, pre: &Transform, axis: &Vector3<f64>) -> Cover {
        let sweep = |s: &[f32; 4]| -> [f32; 4] {
            let c = Vector3::new(f64::from(s[0]), f64::from(s[1]), f64::from(s[2]));
            let foot = axis * c.dot(axis);
            let p = pre.transform_point(&foot);
            // Rounded up, and a little more for the f32 centre.
            let r = (f64::from(s[3]) + (c - foot).norm()) * (1.0 + 1e-6) + 1e-6;
            [p.x as f32, p.y as f32, p.z as f32, r as f32]
        };
        Cover {
            bound: sweep(&self.bound),
            clusters: self
                .clusters
                .iter()
                .map(|(b, s)| (sweep(b), s.iter().map(sweep).collect()))
                .collect(),
        }
    }
}

/// The exact geometry of a link (in the last joint's frame) and of a group
/// (in its frame), as the exact checker tests them: a bin the field cannot
/// clear is cleared when parry's distance between them at the bin's centre
/// exceeds the most the link's geometry can move within the bin.
pub(crate) struct ExactPair {
    pub link: Vec<(Pose, SharedShape)>,
    pub group: Vec<(Pose, SharedShape)>,
}

/// Where one link is clear of one field (see the module docs).
pub(crate) struct ClearTable {
    n: usize,
    vars: [usize; MAX_DIMS],
    lo: [f64; MAX_DIMS],
    /// Bins per unit of the joint value.
    inv: [f64; MAX_DIMS],
    /// Bins along each joint.
    dims: [f64; MAX_DIMS],
    stride: [u32; MAX_DIMS],
    bits: Vec<u64>,
    /// The largest `delta` the bins were cut for (m).
    delta: f64,
    clear: usize,
    bins: usize,
}

impl std::fmt::Debug for ClearTable {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ClearTable")
            .field("vars", &&self.vars[..self.n])
            .field("bins", &self.bins)
            .field("clear", &self.clear)
            .field("delta", &self.delta)
            .finish()
    }
}

impl ClearTable {
    /// Bit mask of the lanes (`q[var][lane]`) whose configuration lies in a
    /// clear bin.
    ///
    /// Values are taken as given, not reduced by turns (the ranges lie
    /// within `[-pi, pi]`): an angle a turn away from its range is not
    /// clear, and the field answers it. The bins are found in one pass the
    /// compiler vectorises (scaling, a `max` and a `min` and an unchecked
    /// conversion of a value known to be in range, as in [`super::sdf`]);
    /// the bits are then read lane by lane, except in a table whose bins
    /// are all clear.
    #[inline(always)]
    pub(crate) fn clear_lanes<const L: usize>(&self, q: &[[f64; 16]]) -> u32 {
        let mut idx = [0u32; L];
        let mut inside = [1u64; L];
        for d in 0..self.n {
            let Some(col) = q.get(self.vars[d]) else {
                return 0;
            };
            let (lo, inv, dim, stride) = (self.lo[d], self.inv[d], self.dims[d], self.stride[d]);
            let top = dim - 1.0;
            for l in 0..L {
                let t = (col[l] - lo) * inv;
                inside[l] &= u64::from(t >= 0.0 && t < dim);
                // `max` first: NaN becomes 0 (and is not inside).
                let c = t.max(0.0).min(top);
                // SAFETY: `c` is finite and within [0, dim - 1], dim <= MAX_BINS.
                let i = unsafe { c.to_int_unchecked::<i32>() } as u32;
                idx[l] += i * stride;
            }
        }
        let mut m = 0u32;
        if self.clear == self.bins {
            for (l, &v) in inside.iter().enumerate() {
                m |= (v as u32) << l;
            }
            return m;
        }
        for l in 0..L {
            let i = idx[l] as usize;
            let w = self.bits.get(i >> 6).copied().unwrap_or(0);
            m |= (((w >> (i & 63)) & inside[l]) as u32) << l;
        }
        m
    }

    /// Share of the table's bins that are clear.
    pub(crate) fn clear_share(&self) -> f64 {
        self.clear as f64 / self.bins.max(1) as f64
    }

    /// The most any point of the cover can move within a bin, as the bins
    /// were cut (m).
    pub(crate) fn delta_m(&self) -> f64 {
        self.delta
    }

    /// The table of `cover` (in the last joint's frame) against `sdf` (in
    /// the first joint's parent frame) over `joints` (in chain order), or
    /// `None` where the pair gets no table (see the module docs). `exact`
    /// gives the pair's exact geometry (called only when the table is
    /// built). Cached by `field_key` (the field's cache key), `link_key`
    /// (the link's geometry) and the inputs.
    pub(crate) fn cached(
        (field_key, link_key): (u64, u64),
        sdf: &Sdf,
        joints: &[TableJoint],
        cover: &Cover,
        exact: impl FnOnce() -> Option<ExactPair>,
    ) -> Option<Arc<ClearTable>> {
        let mut h = std::collections::hash_map::DefaultHasher::new();
        (
            field_key,
            link_key,
            MAX_BINS,
            MAX_DELTA_M.to_bits(),
            EPS_M.to_bits(),
        )
            .hash(&mut h);
        for j in joints {
            j.var.hash(&mut h);
            j.prismatic.hash(&mut h);
            let m = j
                .pre
                .rot
                .iter()
                .chain(j.pre.trans.iter())
                .chain(j.axis.iter());
            for v in m.chain([&j.lower, &j.upper]) {
                v.to_bits().hash(&mut h);
            }
        }
        cover.bound.map(f32::to_bits).hash(&mut h);
        for (b, s) in &cover.clusters {
            b.map(f32::to_bits).hash(&mut h);
            for x in s {
                x.map(f32::to_bits).hash(&mut h);
            }
        }
        let key = h.finish();
        static CACHE: OnceLock<Mutex<HashMap<u64, Option<Arc<ClearTable>>>>> = OnceLock::new();
        let cache = CACHE.get_or_init(Default::default);
        if let Some(t) = cache.lock().ok().and_then(|m| m.get(&key).cloned()) {
            return t;
        }
        // Too many bins: the last joint's turn swept into the cover instead.
        // (The swept cover has no exact check: the geometry turns.)
        let t = Self::build(sdf, joints, cover, exact)
            .or_else(|| {
                let (last, rest) = joints.split_last()?;
                if last.prismatic || rest.is_empty() {
                    return None;
                }
                Self::build(sdf, rest, &cover.swept(&last.pre, &last.axis), || None)
            })
            .map(Arc::new);
        if let Ok(mut m) = cache.lock() {
            m.insert(key, t.clone());
        }
        t
    }

    /// The table (see [`ClearTable::cached`]); `exact` is called once the
    /// bins are known to fit.
    fn build(
        sdf: &Sdf,
        joints: &[TableJoint],
        cover: &Cover,
        exact: impl FnOnce() -> Option<ExactPair>,
    ) -> Option<ClearTable> {
        let n = joints.len();
        if n == 0 || n > MAX_DIMS {
            return None;
        }
        let ranges: Vec<(f64, f64)> = joints
            .iter()
            .map(TableJoint::range)
            .collect::<Option<_>>()?;
        let centres = || {
            cover
                .clusters
                .iter()
                .flat_map(|(_, s)| s.iter())
                .map(|s| Vector3::new(f64::from(s[0]), f64::from(s[1]), f64::from(s[2])))
        };
        // Farthest reach from each joint's axis: the last joint's exact
        // radial distance, earlier ones by the triangle inequality along the chain.
        let last = &joints[n - 1];
        let far = centres().map(|c| c.norm()).fold(0.0f64, f64::max);
        let mut reach = vec![0.0f64; n];
        reach[n - 1] = if last.prismatic {
            1.0
        } else {
            centres()
                .map(|c| (c - last.axis * c.dot(&last.axis)).norm())
                .fold(0.0f64, f64::max)
        };
        let mut acc = far;
        for j in (0..n - 1).rev() {
            let next = &joints[j + 1];
            acc += next.pre.trans.norm();
            if next.prismatic {
                let (lo, hi) = ranges[j + 1];
                acc += lo.abs().max(hi.abs());
            }
            reach[j] = if joints[j].prismatic { 1.0 } else { acc };
        }
        // Equal shares of delta; the smallest delta within the bin budget.
        let bins_for = |delta: f64| -> Vec<usize> {
            (0..n)
                .map(|j| {
                    let h = delta / (n as f64 * reach[j].max(1e-6));
                    let (lo, hi) = ranges[j];
                    ((hi - lo) / (2.0 * h)).ceil().clamp(1.0, MAX_BINS as f64) as usize
                })
                .collect()
        };
        let mut delta = MIN_DELTA_M;
        let mut dims = bins_for(delta);
        while dims.iter().product::<usize>() > MAX_BINS {
            delta *= 1.05;
            if delta > MAX_DELTA_M {
                return None;
            }
            dims = bins_for(delta);
        }
        let bins: usize = dims.iter().product();
        let exact = exact();
        let exact = exact.as_ref();
        let width: Vec<f64> = (0..n)
            .map(|j| (ranges[j].1 - ranges[j].0) / dims[j] as f64)
            .collect();
        let mut stride = [0u32; MAX_DIMS];
        let mut s = 1usize;
        for j in (0..n).rev() {
            stride[j] = s as u32;
            s *= dims[j];
        }
        let clear: Vec<bool> = (0..bins)
            .into_par_iter()
            .map(|b| {
                let mut qc = [0.0f64; MAX_DIMS];
                let mut h = [0.0f64; MAX_DIMS];
                for j in 0..n {
                    let i = (b / stride[j] as usize) % dims[j];
                    qc[j] = ranges[j].0 + (i as f64 + 0.5) * width[j];
                    h[j] = 0.5 * width[j];
                }
                bin_is_clear(sdf, joints, cover, exact, &qc[..n], &h[..n])
            })
            .collect();
        let mut bits = vec![0u64; bins.div_ceil(64)];
        for (i, _) in clear.iter().enumerate().filter(|(_, c)| **c) {
            bits[i >> 6] |= 1 << (i & 63);
        }
        let mut t = ClearTable {
            n,
            vars: [0; MAX_DIMS],
            lo: [0.0; MAX_DIMS],
            inv: [0.0; MAX_DIMS],
            dims: [0.0; MAX_DIMS],
            stride,
            bits,
            delta,
            clear: clear.iter().filter(|c| **c).count(),
            bins,
        };
        for j in 0..n {
            t.vars[j] = joints[j].var;
            t.lo[j] = ranges[j].0;
            t.inv[j] = 1.0 / width[j];
            t.dims[j] = dims[j] as f64;
        }
        Some(t)
    }
}

/// Whether the cover is clear of the field in the whole bin with centre
/// `qc` and half widths `h` (see the module docs).
fn bin_is_clear(
    sdf: &Sdf,
    joints: &[TableJoint],
    cover: &Cover,
    exact: Option<&ExactPair>,
    qc: &[f64],
    h: &[f64],
) -> bool {
    let n = joints.len();
    let mut frames = [Transform::IDENTITY; MAX_DIMS];
    let mut f = Transform::IDENTITY;
    for (j, joint) in joints.iter().enumerate() {
        f = f.mul(&joint.pre).mul(&joint.motion(qc[j]));
        frames[j] = f;
    }
    let inverse: [Transform; MAX_DIMS] = frames.map(|t| t.inverse());
    // The most a point within `extra` of `s`'s centre moves in the bin.
    let moves = |s: &[f32; 4], extra: f64| -> (Vector3<f64>, f64) {
        let local = Vector3::new(f64::from(s[0]), f64::from(s[1]), f64::from(s[2]));
        let p = frames[n - 1].transform_point(&local);
        let mut delta = 0.0f64;
        for j in (0..n).rev() {
            let joint = &joints[j];
            delta += if joint.prismatic {
                h[j]
            } else {
                let pj = inverse[j].transform_point(&p);
                let radial = (pj - joint.axis * pj.dot(&joint.axis)).norm();
                h[j] * (radial + extra + delta)
            };
        }
        (p, delta)
    };
    let clear = |s: &[f32; 4]| -> bool {
        let (p, delta) = moves(s, 0.0);
        let bound = f64::from(sdf.lower_bound([p.x as f32, p.y as f32, p.z as f32]));
        bound - f64::from(s[3]) > delta + EPS_M
    };
    if clear(&cover.bound)
        || cover
            .clusters
            .iter()
            .all(|(b, spheres)| clear(b) || spheres.iter().all(&clear))
    {
        return true;
    }
    // The exact geometry lies within the cover's bound.
    let Some(exact) = exact else {
        return false;
    };
    let (_, delta) = moves(&cover.bound, f64::from(cover.bound[3]));
    let link_pose = super::exact::to_pose(&frames[n - 1]);
    exact.link.iter().all(|(pa, sa)| {
        let pa = link_pose * *pa;
        exact.group.iter().all(|(pb, sb)| {
            DefaultQueryDispatcher
                .distance(&pa.inv_mul(pb), sa.as_ref(), sb.as_ref())
                .is_ok_and(|d| d.distance > delta + EPS_M)
        })
    })
}

#[cfg(test)]
#[allow(clippy::expect_used, clippy::unwrap_used)]
mod tests {
    use super::super::sdf::{Grid, GroupShape};
    use super::*;
    use parry3d_f64::math::Vector;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// A group of a box and a ball about the origin, and a two-joint arm
    /// beside it whose link is a capsule along the second joint's x axis.
    struct Toy {
        group: Vec<GroupShape>,
        sdf: Arc<Sdf>,
        joints: Vec<TableJoint>,
        cover: Cover,
        /// The capsule's ends and radius.
        capsule: (Vector3<f64>, Vector3<f64>, f64),
    }

    fn toy() -> Toy {
        let group = vec![
            GroupShape {
                pose: Pose::translation(0.0, 0.0, 0.0),
                shape: SharedShape::cuboid(0.1, 0.1, 0.3),
                surface: false,
            },
            GroupShape {
                pose: Pose::translation(0.0, 0.0, 0.4),
                shape: SharedShape::ball(0.08),
                surface: false,
            },
        ];
        let grid = Grid::around(&group).unwrap();
        let sdf = Sdf::cached(0x7ab1e, &group, grid).unwrap();
        let at = |x: f64, y: f64, z: f64| Transform {
            rot: Matrix3::identity(),
            trans: Vector3::new(x, y, z),
        };
        let joints = vec![
            TableJoint {
                var: 0,
                pre: at(0.25, 0.0, 0.0),
                axis: Vector3::z(),
                prismatic: false,
                lower: -2.5,
                upper: 2.5,
            },
            TableJoint {
                var: 1,
                pre: at(0.0, 0.0, 0.1),
                axis: Vector3::y(),
                prismatic: false,
                lower: -1.5,
                upper: 1.5,
            },
        ];
        // Spheres 2 cm apart along the capsule's axis, each covering its
        // stretch of the capsule; clusters of four.
        let (r, step) = (0.03f64, 0.02f64);
        let cover_r = ((r * r + 0.25 * step * step).sqrt() + 1e-4) as f32;
        let spheres: Vec<[f32; 4]> = (0..=15)
            .map(|i| [(i as f64 * step) as f32, 0.0, 0.0, cover_r])
            .collect();
        let bound_of = |s: &[[f32; 4]]| {
            let (a, b) = (s[0][0], s[s.len() - 1][0]);
            [0.5 * (a + b), 0.0, 0.0, 0.5 * (b - a) + cover_r + 1e-5]
        };
        let clusters = spheres
            .chunks(4)
            .map(|c| (bound_of(c), c.to_vec()))
            .collect();
        Toy {
            group,
            sdf,
            joints,
            cover: Cover {
                bound: bound_of(&spheres),
                clusters,
            },
            capsule: (Vector3::zeros(), Vector3::new(0.3, 0.0, 0.0), r),
        }
    }

    /// The link's frame in the group's for joint values `q` (written out
    /// here, independently of the table's own chain).
    fn link_frame(q: [f64; 2]) -> Transform {
        let r0 = Rotation3::from_axis_angle(&Vector3::z_axis(), q[0]).into_inner();
        let r1 = Rotation3::from_axis_angle(&Vector3::y_axis(), q[1]).into_inner();
        Transform {
            rot: r0 * r1,
            trans: Vector3::new(0.25, 0.0, 0.0) + r0 * Vector3::new(0.0, 0.0, 0.1),
        }
    }

    fn lanes(q: &[[f64; 2]]) -> [[f64; 16]; 2] {
        let mut out = [[0.0; 16]; 2];
        for (l, v) in q.iter().enumerate() {
            out[0][l] = v[0];
            out[1][l] = v[1];
        }
        out
    }

    /// Parry's distance from the toy's capsule at `q` to its group.
    fn capsule_distance(toy: &Toy, q: [f64; 2]) -> f64 {
        let f = link_frame(q);
        let (a, b, r) = toy.capsule;
        let (a, b) = (f.transform_point(&a), f.transform_point(&b));
        let capsule =
            SharedShape::capsule(Vector::new(a.x, a.y, a.z), Vector::new(b.x, b.y, b.z), r);
        toy.group
            .iter()
            .map(|g| {
                parry3d_f64::query::distance(
                    &Pose::translation(0.0, 0.0, 0.0),
                    capsule.as_ref(),
                    &g.pose,
                    g.shape.as_ref(),
                )
                .unwrap()
                .distance
            })
            .fold(f64::INFINITY, f64::min)
    }

    /// Where a table says clear, the link is: with the field alone every
    /// sphere of the cover is clear of the group (parry's point distance),
    /// with the exact refinement the capsule itself is (parry's distance),
    /// on random configurations and on ones at bin edges. Both tables clear
    /// most configurations, some within a centimetre of the group, and
    /// never one where the link is in contact.
    #[test]
    fn a_clear_bin_is_clear_everywhere_in_it() {
        let toy = toy();
        let exact = ExactPair {
            link: vec![(
                Pose::translation(0.0, 0.0, 0.0),
                SharedShape::capsule(
                    Vector::new(0.0, 0.0, 0.0),
                    Vector::new(0.3, 0.0, 0.0),
                    toy.capsule.2,
                ),
            )],
            group: toy
                .group
                .iter()
                .map(|g| (g.pose, g.shape.clone()))
                .collect(),
        };
        let field_only = ClearTable::build(&toy.sdf, &toy.joints, &toy.cover, || None).unwrap();
        let refined = ClearTable::build(&toy.sdf, &toy.joints, &toy.cover, || Some(exact)).unwrap();
        assert!(field_only.delta_m() <= MAX_DELTA_M);
        assert!(refined.clear >= field_only.clear);
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let (mut cleared, mut near, mut contacts, mut refined_only) =
            ([0usize; 2], [0usize; 2], 0, 0);
        for i in 0..40_000 {
            let mut q = [rng.random_range(-2.5..2.5), rng.random_range(-1.5..1.5)];
            if i % 2 == 1 {
                // On a bin edge of the first joint (up to round-off either side).
                let w = 1.0 / field_only.inv[0];
                let k = ((q[0] - field_only.lo[0]) / w).round();
                q[0] = field_only.lo[0] + k * w + rng.random_range(-1e-12..1e-12);
            }
            let d = capsule_distance(&toy, q);
            contacts += usize::from(d <= 0.0);
            let f = link_frame(q);
            let spheres_clear = toy.cover.clusters.iter().flat_map(|(_, s)| s).all(|s| {
                let c = f.transform_point(&Vector3::new(
                    f64::from(s[0]),
                    f64::from(s[1]),
                    f64::from(s[2]),
                ));
                toy.group.iter().all(|g| {
                    g.shape
                        .distance_to_point(&g.pose, Vector::new(c.x, c.y, c.z), true)
                        > f64::from(s[3])
                })
            });
            let by_field = field_only.clear_lanes::<1>(&lanes(&[q])) & 1 == 1;
            let by_exact = refined.clear_lanes::<1>(&lanes(&[q])) & 1 == 1;
            if by_field {
                assert!(spheres_clear, "field table clears {q:?}, a sphere touches");
                cleared[0] += 1;
                near[0] += usize::from(d < 0.01);
            }
            if by_exact {
                assert!(d > 0.0, "refined table clears {q:?} at distance {d}");
                cleared[1] += 1;
                near[1] += usize::from(d < 0.01);
                refined_only += usize::from(!by_field);
            }
        }
        assert!(contacts > 1000, "the toy must reach the group: {contacts}");
        assert!(
            cleared[0] > 20_000 && cleared[1] > cleared[0],
            "{cleared:?}"
        );
        assert!(near[1] > 0 && refined_only > 0, "{near:?} {refined_only}");
    }

    /// Lanes answer as one configuration at a time does; NaN, values
    /// outside the limits (an angle a turn away too) and a missing variable
    /// are never clear.
    #[test]
    fn lanes_agree_and_odd_values_are_not_clear() {
        let toy = toy();
        let t = ClearTable::build(&toy.sdf, &toy.joints, &toy.cover, || None).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(12);
        for _ in 0..500 {
            let qs: Vec<[f64; 2]> = (0..16)
                .map(|_| [rng.random_range(-2.5..2.5), rng.random_range(-1.5..1.5)])
                .collect();
            let all = t.clear_lanes::<16>(&lanes(&qs));
            for (l, q) in qs.iter().enumerate() {
                let one = t.clear_lanes::<1>(&lanes(&[*q])) & 1;
                assert_eq!((all >> l) & 1, one);
                // An angle a turn away is not reduced: never clear.
                let turned = [q[0] + std::f64::consts::TAU, q[1]];
                assert_eq!(t.clear_lanes::<1>(&lanes(&[turned])), 0);
            }
        }
        // A configuration far from the group is clear; odd values next to it are not.
        let far = [0.0, 0.0];
        assert!(capsule_distance(&toy, far) > 0.05);
        assert_eq!(t.clear_lanes::<1>(&lanes(&[far])), 1);
        for odd in [
            [f64::NAN, 0.0],
            [0.0, f64::NAN],
            [0.0, 1.6],
            [0.0, -1.6],
            [2.6, 0.0],
        ] {
            assert_eq!(t.clear_lanes::<1>(&lanes(&[odd])), 0, "{odd:?}");
        }
        assert_eq!(
            t.clear_lanes::<1>(&lanes(&[far])[..1]),
            0,
            "a missing variable"
        );
        // A link that never comes near: every bin clear, and still only
        // values within the ranges are.
        let mut away = toy;
        away.joints[0].pre.trans.x = 2.0;
        let t = ClearTable::build(&away.sdf, &away.joints, &away.cover, || None).unwrap();
        assert_eq!(t.clear, t.bins);
        assert_eq!(t.clear_lanes::<2>(&lanes(&[far, [-2.5, 1.499]])), 0b11);
        for odd in [
            [f64::NAN, 0.0],
            [0.0, 1.6],
            [2.6, 0.0],
            [f64::INFINITY, 0.0],
        ] {
            assert_eq!(t.clear_lanes::<1>(&lanes(&[odd])), 0, "{odd:?}");
        }
    }

    /// The swept cover holds every sphere of the cover in every turn of the
    /// last joint, in the frame before that joint.
    #[test]
    fn the_swept_cover_holds_every_turn() {
        let toy = toy();
        let last = &toy.joints[1];
        let swept = toy.cover.swept(&last.pre, &last.axis);
        let mut rng = ChaCha8Rng::seed_from_u64(13);
        for _ in 0..2000 {
            let f = last.pre.mul(&last.motion(rng.random_range(-4.0..4.0)));
            let pairs = std::iter::once((&toy.cover.bound, &swept.bound)).chain(
                toy.cover
                    .clusters
                    .iter()
                    .zip(&swept.clusters)
                    .flat_map(|((_, s), (_, w))| s.iter().zip(w)),
            );
            for (s, w) in pairs {
                let c = f.transform_point(&Vector3::new(
                    f64::from(s[0]),
                    f64::from(s[1]),
                    f64::from(s[2]),
                ));
                let wc = Vector3::new(f64::from(w[0]), f64::from(w[1]), f64::from(w[2]));
                assert!((c - wc).norm() + f64::from(s[3]) <= f64::from(w[3]));
            }
        }
    }
}
