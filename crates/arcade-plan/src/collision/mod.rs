//! The collision model of a robot in a scene.
//!
//! - [`exact`]: the exact checker ([`ExactChecker`], parry3d in f64) of a
//!   planning group against the scene and the robot itself; it validates
//!   final paths ([`ExactChecker::check_path`]) and implements
//!   [`StateValidator`](crate::validity::StateValidator).
//! - [`acm`]: the allowed-collision matrix ([`AllowedCollisionMatrix`]):
//!   adjacent links and pairs that are always or never in collision, computed
//!   by sampling as the MoveIt Setup Assistant does, or read from an SRDF.
//! - [`fast`]: the fast sphere checker of the planner's inner loop;
//!   [`spheres`]: the sphere model it uses.
//! - [`hull`]: convex hulls of meshes with a hill-climbing support function
//!   ([`hull::ClimbingHull`]), the exact checker's shape for convex meshes.
//! - `inner_cover` (internal): the tight sphere covers of meshes, every
//!   point of the union within a stated distance of the mesh.
//! - `sdf` (internal): grids of lower bounds on the distance to rigid groups
//!   of links with meshes (Fetch's base, its torso and head), which the fast
//!   checker tests later links against.
//! - `table` (internal): tables over the few joints between a moving link
//!   and such a group of where the link is clear of it.
//! - [`EdgePoints`]: the configurations every motion check tests on a
//!   segment, shared by both checkers.
//!
//! # Edge sampling
//!
//! Every motion check of this crate ([`ExactChecker::check_path`], the
//! [`StateValidator::is_motion_valid`](crate::StateValidator::is_motion_valid)
//! of both checkers and of [`crate::world::Confirmed`]) tests the points of
//! [`EdgePoints`]: the segment between `a` and `b` cut into
//! `n = ceil(max_k |b_k - a_k| / resolution)` equal steps, both ends
//! included. The points are computed from the segment's *canonical*
//! orientation (its lexicographically smaller end first), so `a -> b` and
//! `b -> a` test bit-for-bit the same configurations: at a grazing contact
//! `a + (b - a) t` and `b + (a - b) (1 - t)` differ by round-off, and one
//! direction could pass where the other fails. Each coordinate is clamped
//! to the interval between its two ends, so a point never leaves the joint
//! limits its ends satisfy.
pub mod acm;
pub mod exact;
pub mod fast;
pub mod hull;
mod inner_cover;
mod sdf;
pub mod spheres;
mod table;
use thiserror::Error;

pub use acm::{AcmOptions, AllowedCollisionMatrix, DisableReason};
pub use exact::{ExactChecker, PathCollision, PathFault};

/// Most steps a motion check cuts one segment into; longer (or non-finite)
/// segments are invalid.
pub const MAX_EDGE_STEPS: usize = 1_000_000_000;

/// The configurations a motion check tests on the straight joint-space
/// segment between two configurations, at a resolution (see the module docs,
/// "Edge sampling").
///
/// ```
/// use arcade_plan::collision::EdgePoints;
/// let (a, b) = ([0.0, 0.3], [0.1, -0.2]);
/// let ab = EdgePoints::new(&a, &b, 0.1).unwrap();
/// let ba = EdgePoints::new(&b, &a, 0.1).unwrap();
/// assert_eq!(ab.steps(), 5); // max |b - a| = 0.5
/// let (mut p, mut q) = ([0.0; 2], [0.0; 2]);
/// for i in 0..ab.len() {
///     ab.point(i, &mut p);
///     ba.point(ab.steps() - i, &mut q);
///     assert_eq!(p, q); // the same points, bit for bit
/// }
/// ab.point(0, &mut p);
/// assert_eq!(p, a);
/// ```
#[derive(Clone, Copy, Debug)]
pub struct EdgePoints<'a> {
    /// The canonical first end (the lexicographically smaller one).
    lo: &'a [f64],
    /// The canonical second end.
    hi: &'a [f64],
    steps: usize,
    /// Whether `a` is `hi` (point `i` counted from `a` is canonical `steps - i`).
    reversed: bool,
}

impl<'a> EdgePoints<'a> {
    /// The points of the segment `a -> b` at `resolution` (largest joint step
    /// between consecutive points; rad, or m for prismatic joints). `None`
    /// when the ends differ in length, a value or the resolution is not
    /// finite, the resolution is not positive, or the segment needs more than
    /// [`MAX_EDGE_STEPS`] steps.
    pub fn new(a: &'a [f64], b: &'a [f64], resolution: f64) -> Option<Self> {
        if a.len() != b.len() || !(resolution.is_finite() && resolution > 0.0) {
            return None;
        }
        let reversed = a
            .iter()
            .zip(b)
            .map(|(x, y)| x.total_cmp(y))
            .find(|o| o.is_ne())
            == Some(std::cmp::Ordering::Greater);
        let (lo, hi) = if reversed { (b, a) } else { (a, b) };
        let mut span = 0.0f64;
        for (x, y) in lo.iter().zip(hi) {
            let d = (y - x).abs();
            if !d.is_finite() {
                return None;
            }
            span = span.max(d);
        }
        let n = (span / resolution).ceil().max(1.0);
        if !(n <= MAX_EDGE_STEPS as f64) {
            return None;
        }
        Some(Self {
            lo,
            hi,
            steps: n as usize,
            reversed,
        })
    }

    /// Number of steps `n` (at least 1).
    pub fn steps(&self) -> usize {
        self.steps
    }

    /// Number of points, `n + 1` (both ends included).
    #[allow(clippy::len_without_is_empty)]
    pub fn len(&self) -> usize {
        self.steps + 1
    }

    /// Joints per configuration.
    pub fn dof(&self) -> usize {
        self.lo.len()
    }

    /// Every point index once, in the "raked" order: `spread` points spread
    /// along the whole segment first (every `ceil(len / spread)`-th), then
    /// the ones next to them, and so on, so that a check that stops at the
    /// first collision meets a blocked stretch early wherever it lies.
    ///
    /// ```
    /// use arcade_plan::collision::EdgePoints;
    /// let e = EdgePoints::new(&[0.0], &[0.9], 0.1).unwrap(); // 10 points
    /// let order: Vec<usize> = e.raked(4).collect();
    /// assert_eq!(order, [0, 3, 6, 9, 1, 4, 7, 2, 5, 8]);
    /// ```
    pub fn raked(&self, spread: usize) -> impl Iterator<Item = usize> + use<> {
        let (points, spread) = (self.len(), spread.max(1));
        let rounds = points.div_ceil(spread);
        (0..rounds)
            .flat_map(move |round| (0..spread).map(move |v| v * rounds + round))
            .filter(move |&i| i < points)
    }

    /// Every point index once: `spread` points spread along the whole
    /// segment first (every `ceil(len / spread)`-th, as the first round of
    /// [`raked`](Self::raked)), then all the others in order from `a`. A
    /// check that stops at the first collision still meets a blocked stretch
    /// in the first round wherever it lies, and the points after it come in
    /// runs of neighbours, which a SIMD check of several points at once
    /// tests more cheaply than points spread apart (their hierarchies of
    /// bounds pass or fail alike).
    ///
    /// ```
    /// use arcade_plan::collision::EdgePoints;
    /// let e = EdgePoints::new(&[0.0], &[0.9], 0.1).unwrap(); // 10 points
    /// let order: Vec<usize> = e.spread_first(4).collect();
    /// assert_eq!(order, [0, 3, 6, 9, 1, 2, 4, 5, 7, 8]);
    /// ```
    pub fn spread_first(&self, spread: usize) -> impl Iterator<Item = usize> + use<> {
        let (points, spread) = (self.len(), spread.max(1));
        let every = points.div_ceil(spread);
        let first = (0..spread)
            .map(move |v| v * every)
            .filter(move |&i| i < points);
        first.chain((0..points).filter(move |&i| i % every != 0))
    }

    /// Position of point `i` (counted from `a`) along `a -> b`: `i / n`.
    pub fn fraction(&self, i: usize) -> f64 {
        i as f64 / self.steps as f64
    }

    /// Writes point `i` (counted from `a`: 0 is `a`, [`steps`](Self::steps)
    /// is `b`, exactly) into `out` (length [`dof`](Self::dof)). The value is
    /// the same whichever end the segment was given from.
    pub fn point(&self, i: usize, out: &mut [f64]) {
        let j = if self.reversed {
            self.steps.saturating_sub(i)
        } else {
            i
        };
        if j == 0 {
            out.copy_from_slice(self.lo);
        } else if j >= self.steps {
            out.copy_from_slice(self.hi);
        } else {
            let t = j as f64 / self.steps as f64;
            for ((o, &x), &y) in out.iter_mut().zip(self.lo).zip(self.hi) {
                *o = (x + (y - x) * t).clamp(x.min(y), x.max(y));
            }
        }
    }
}

/// Collision model errors.
#[derive(Debug, Error)]
pub enum CollisionError {
    /// Invalid input.
    #[error("{0}")]
    Invalid(String),
    /// A link's or scene object's geometry cannot be used.
    #[error("collision geometry of '{name}': {reason}")]
    Geometry {
        /// The link or object.
        name: String,
        /// What is wrong.
        reason: String,
    },
    /// An SRDF (allowed-collision matrix) is malformed.
    #[error("invalid SRDF: {reason}, in {origin}")]
    Srdf {
        /// What is wrong.
        reason: String,
        /// The file or description it came from.
        origin: String,
    },
    /// A mesh or scene file could not be read.
    #[error(transparent)]
    Core(#[from] arcade_core::Error),
}
