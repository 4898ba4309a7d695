//! Convex hulls with a hill-climbing support function, for the exact checker.
//!
//! parry3d's [`ConvexPolyhedron`] answers a support query (the hull's
//! farthest point in a direction, what GJK asks of each shape at every
//! iteration) by scanning every vertex. The hulls of real robot meshes are
//! large: the official Fetch collision meshes give hulls of 230 to 2100
//! vertices (260 to 660 on the arm), and on them the scan was about 60 % of
//! the samples of a MotionBenchMaker run (`perf record` of `mbm_bench` with
//! the official description).
//!
//! [`ClimbingHull`] keeps parry's polyhedron (for everything else parry does
//! with it: mass properties, contacts, ray casts) and answers support
//! queries by climbing the hull's edge graph: start from a precomputed
//! extreme vertex for the direction's rough heading (its cell of a 3 x 3 x 3
//! grid, no search), move to a neighbour while one is strictly farther in
//! the direction. A linear function on a convex polytope has no local
//! maximum on its vertex-edge graph other than the global one, so the climb
//! ends at a farthest vertex (or one as far, up to round-off). As a guard
//! against a degenerate triangulation, [`ClimbingHull::from_points`] compares
//! the climb with the full scan in 2 000 directions and keeps the scan when
//! they ever disagree by more than 1e-12 of the hull's size
//! ([`ClimbingHull::scans`]). Intersection answers are parry's GJK's, with
//! the same support points up to ties.
//!
//! The shape is a parry [`Shape`] (type `Custom`) that is a support map, so
//! parry's dispatcher runs GJK on it against primitives and other hulls, and
//! its composite-shape traversal against triangle meshes (the box it asks
//! for is computed with six support queries: the same box as parry's, without
//! the scan of every vertex). `cargo bench -p arcade-plan --bench hull`
//! compares it with parry's [`ConvexPolyhedron`] on the same queries and
//! intersection tests (8.7-8.8x per support query, 4.8-4.9x per intersection
//! test on 441-vertex hulls).

use parry3d_f64::bounding_volume::{Aabb, BoundingSphere};
use parry3d_f64::mass_properties::MassProperties;
use parry3d_f64::math::{Pose, Real, Vector};
use parry3d_f64::query::{PointProjection, PointQuery, Ray, RayCast, RayIntersection};
use parry3d_f64::shape::{
    ConvexPolyhedron, FeatureId, PolygonalFeature, PolygonalFeatureMap, Shape, ShapeType,
    SubShapeId, SupportMap, TypedShape,
};

/// Directions checked against the full scan when a hull is built.
const CHECK_DIRECTIONS: usize = 2000;

/// A convex hull whose support queries climb its edge graph (see the module docs).
#[derive(Clone, Debug)]
pub struct ClimbingHull {
    poly: ConvexPolyhedron,
    /// `neighbours[start[v]..start[v + 1]]`: the vertices sharing an edge with `v`.
    start: Vec<u32>,
    neighbours: Vec<u32>,
    /// Vertices the climbs start from: the one farthest in each of the 26
    /// directions of [`cube_directions`] (index `cube_cell`).
    seeds: [u32; 27],
    /// Whether the climb failed the check at construction (then every query scans).
    scan: bool,
}

impl ClimbingHull {
    /// The convex hull of `points`, or `None` when it is degenerate (flat, a
    /// segment or a point: no volume) or a point is not finite.
    pub fn from_points(points: &[Vector]) -> Option<Self> {
        if points.iter().any(|p| !p.is_finite()) {
            return None;
        }
        let (vertices, triangles) = parry3d_f64::transformation::try_convex_hull(points).ok()?;
        if triangles.len() < 4 {
            return None;
        }
        let poly = ConvexPolyhedron::from_convex_mesh(vertices, &triangles)?;
        let size = poly.local_aabb().extents().max_element();
        let volume = poly.mass_properties(1.0).mass();
        if !(volume > 1e-9 * size * size * size) {
            return None;
        }
        Some(Self::new(poly, &triangles))
    }

    /// Wraps `poly`, whose triangulated surface is `triangles` (indices into
    /// `poly.points()`; they give the edge graph).
    fn new(poly: ConvexPolyhedron, triangles: &[[u32; 3]]) -> Self {
        let n = poly.points().len();
        let mut edges: Vec<(u32, u32)> = Vec::with_capacity(triangles.len() * 6);
        for t in triangles {
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                if (a as usize) < n && (b as usize) < n && a != b {
                    edges.push((a, b));
                    edges.push((b, a));
                }
            }
        }
        edges.sort_unstable();
        edges.dedup();
        let mut start = vec![0u32; n + 1];
        for &(a, _) in &edges {
            start[a as usize + 1] += 1;
        }
        for v in 0..n {
            start[v + 1] += start[v];
        }
        let neighbours = edges.iter().map(|&(_, b)| b).collect();
        let mut hull = Self {
            poly,
            start,
            neighbours,
            seeds: [0; 27],
            scan: false,
        };
        for cell in 0..27 {
            if cell != 13 {
                hull.seeds[cell] = hull.scan_index(cube_direction(cell)) as u32;
            }
        }
        hull.scan = !hull.climb_matches_scan();
        if hull.scan {
            tracing::debug!(
                vertices = n,
                "hull support climb disagreed with the full scan; scanning instead"
            );
        }
        hull
    }

    /// The polyhedron parry would use.
    pub fn polyhedron(&self) -> &ConvexPolyhedron {
        &self.poly
    }

    /// Whether support queries scan every vertex (the climb failed the check at construction).
    pub fn scans(&self) -> bool {
        self.scan
    }

    fn scan_index(&self, dir: Vector) -> usize {
        let mut best = 0;
        let mut best_v = Real::NEG_INFINITY;
        for (i, p) in self.poly.points().iter().enumerate() {
            let v = p.dot(dir);
            if v > best_v {
                best = i;
                best_v = v;
            }
        }
        best
    }

    fn climb_index(&self, dir: Vector) -> usize {
        let points = self.poly.points();
        let mut cur = self.seeds[cube_cell(dir)] as usize;
        let mut cur_v = points[cur].dot(dir);
        // Each step strictly increases the value, so the climb ends.
        loop {
            let mut next = cur;
            for &nb in &self.neighbours[self.start[cur] as usize..self.start[cur + 1] as usize] {
                let v = points[nb as usize].dot(dir);
                if v > cur_v {
                    next = nb as usize;
                    cur_v = v;
                }
            }
            if next == cur {
                return cur;
            }
            cur = next;
        }
    }

    /// Whether the climb reaches the scan's maximum in every check direction.
    fn climb_matches_scan(&self) -> bool {
        let points = self.poly.points();
        let size = points.iter().map(|p| p.length()).fold(0.0, Real::max);
        let tolerance = 1e-12 * size.max(Real::MIN_POSITIVE);
        fibonacci_directions(CHECK_DIRECTIONS)
            .chain(cube_directions())
            .all(|d| {
                let best = points[self.scan_index(d)].dot(d);
                points[self.climb_index(d)].dot(d) >= best - tolerance
            })
    }

    fn support_index(&self, dir: Vector) -> usize {
        if self.scan || !dir.is_finite() || dir == Vector::ZERO {
            self.scan_index(dir)
        } else {
            self.climb_index(dir)
        }
    }
}

/// Direction of cell `i` of the 3 x 3 x 3 grid around the origin, where
/// `i = x + 3 y + 9 z` for `x, y, z` in 0..3 (the coordinates shifted by
/// one); cell 13 is the centre and has none (zero).
fn cube_direction(i: usize) -> Vector {
    Vector::new(
        (i % 3) as Real - 1.0,
        ((i / 3) % 3) as Real - 1.0,
        (i / 9) as Real - 1.0,
    )
    .normalize_or_zero()
}

/// The 26 directions from the centre of a cube to its corners, edges and faces.
fn cube_directions() -> impl Iterator<Item = Vector> {
    (0..27).filter(|&i| i != 13).map(cube_direction)
}

/// The cell of [`cube_direction`] nearest `dir` (finite, not zero): each
/// coordinate, divided by the largest magnitude, rounded to -1, 0 or 1.
#[inline]
fn cube_cell(dir: Vector) -> usize {
    let m = dir.abs().max_element();
    let t = 0.5 * m;
    let c = |v: Real| {
        if v > t {
            2
        } else if v < -t {
            0
        } else {
            1
        }
    };
    // The largest coordinate is never rounded to 0, so the cell is not the centre.
    c(dir.x) + 3 * c(dir.y) + 9 * c(dir.z)
}

/// `n` directions spread evenly over the sphere (a Fibonacci lattice).
fn fibonacci_directions(n: usize) -> impl Iterator<Item = Vector> {
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    (0..n).map(move |i| {
        let z = 1.0 - 2.0 * (i as Real + 0.5) / n as Real;
        let r = (1.0 - z * z).max(0.0).sqrt();
        let a = golden * i as Real;
        Vector::new(r * a.cos(), r * a.sin(), z)
    })
}

impl SupportMap for ClimbingHull {
    #[inline]
    fn local_support_point(&self, dir: Vector) -> Vector {
        self.poly.points()[self.support_index(dir)]
    }
}

impl PolygonalFeatureMap for ClimbingHull {
    fn local_support_feature(&self, dir: Vector, out_feature: &mut PolygonalFeature) {
        self.poly.local_support_feature(dir, out_feature)
    }
}

impl PointQuery for ClimbingHull {
    fn project_local_point(&self, pt: Vector, solid: bool) -> PointProjection {
        self.poly.project_local_point(pt, solid)
    }

    fn project_local_point_and_get_feature(&self, pt: Vector) -> (PointProjection, FeatureId) {
        self.poly.project_local_point_and_get_feature(pt)
    }
}

impl RayCast for ClimbingHull {
    fn cast_local_ray_and_get_normal(
        &self,
        ray: &Ray,
        max_time_of_impact: Real,
        solid: bool,
    ) -> Option<RayIntersection> {
        self.poly
            .cast_local_ray_and_get_normal(ray, max_time_of_impact, solid)
    }
}

impl Shape for ClimbingHull {
    fn compute_local_aabb(&self) -> Aabb {
        self.poly.local_aabb()
    }

    fn compute_local_bounding_sphere(&self) -> BoundingSphere {
        self.poly.local_bounding_sphere()
    }

    /// The tight box at `position`: six support queries.
    fn compute_aabb(&self, position: &Pose) -> Aabb {
        let points = self.poly.points();
        let mut mins = Vector::ZERO;
        let mut maxs = Vector::ZERO;
        for axis in 0..3 {
            let mut e = Vector::ZERO;
            e[axis] = 1.0;
            let local = position.rotation.inverse() * e;
            let hi = position.transform_point(points[self.support_index(local)]);
            let lo = position.transform_point(points[self.support_index(-local)]);
            maxs[axis] = hi[axis];
            mins[axis] = lo[axis];
        }
        Aabb::new(mins, maxs)
    }

    fn clone_dyn(&self) -> Box<dyn Shape> {
        Box::new(self.clone())
    }

    fn scale_dyn(&self, scale: Vector, _num_subdivisions: u32) -> Option<Box<dyn Shape>> {
        let points: Vec<Vector> = self.poly.points().iter().map(|p| *p * scale).collect();
        Self::from_points(&points).map(|h| Box::new(h) as Box<dyn Shape>)
    }

    fn mass_properties(&self, density: Real) -> MassProperties {
        self.poly.mass_properties(density)
    }

    fn shape_type(&self) -> ShapeType {
        ShapeType::Custom
    }

    fn as_typed_shape(&self) -> TypedShape<'_> {
        TypedShape::Custom(self)
    }

    fn ccd_thickness(&self) -> Real {
        self.poly.ccd_thickness()
    }

    fn ccd_angular_thickness(&self) -> Real {
        self.poly.ccd_angular_thickness()
    }

    fn is_convex(&self) -> bool {
        true
    }

    fn as_support_map(&self) -> Option<&dyn SupportMap> {
        Some(self as &dyn SupportMap)
    }

    fn as_polygonal_feature_map(&self) -> Option<(&dyn PolygonalFeatureMap, Real)> {
        Some((self as &dyn PolygonalFeatureMap, 0.0))
    }

    fn feature_normal_at_point(
        &self,
        _subshape: SubShapeId,
        feature: FeatureId,
        _point: Vector,
    ) -> Option<Vector> {
        self.poly.feature_normal(feature)
    }
}
