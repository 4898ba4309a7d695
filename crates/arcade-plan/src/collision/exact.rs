//! The exact collision checker: parry3d (f64) against the URDF collision
//! geometry, the scene's objects and the robot itself.
//!
//! - **Robot geometry**: each link's `<collision>` shapes (boxes, cylinders,
//!   capsules, spheres as they are; meshes as the convex hull of their STL
//!   file, scaled, as a [`ClimbingHull`]: parry's polyhedron with a
//!   hill-climbing support function, see [`super::hull`]). A closed mesh
//!   that fills less than 90 % of its hull (not
//!   convex, such as Fetch's official torso and base meshes) keeps its
//!   triangle surface instead, as MoveIt does, so that the hull does not
//!   cover its concave parts. A link whose mesh cannot be resolved or read is
//!   an error.
//! - **Scene**: boxes, cylinders and spheres as they are; meshes as triangle
//!   meshes (surfaces, as MoveIt/FCL treat them: a link entirely inside a
//!   closed mesh without touching its surface is not a contact).
//! - **Moving and fixed links**: a link moves with the group when one of the
//!   group's joints lies between it and the root (held joints, such as the
//!   torso in Fetch's `arm` group, do not count). Moving links are checked
//!   against the scene, against fixed links and against each other; fixed links
//!   never against each other. Pairs that never move relative to each other
//!   (fixed links against the scene; two links that the same group joint,
//!   and no other, carries) are checked once, when the checker is built:
//!   such a contact makes every configuration
//!   invalid (as in MoveIt) and is reported by [`ExactChecker::static_contact`].
//! - **Allowed pairs**: the [`AllowedCollisionMatrix`] (robot links, or a
//!   link and a scene object by name) plus the scene's `allowed_collisions`.
//! - A pair collides when parry's intersection test says the shapes
//!   intersect (touching counts). Before it, cheaper tests that can only
//!   prove "apart": one bounding sphere per link and per object (their
//!   centres placed once per configuration, not once per pair); per pair of
//!   shapes, their bounding spheres, each one's sphere against the other's
//!   box, and the two oriented boxes (each shape's bounds in its own frame;
//!   parry's separating-axis test for cuboids); then, for convex shapes (a
//!   triangle surface's convex hull standing in for it), the **remembered
//!   separating axis** of the pair, and only then GJK. Every cull has 1 um of
//!   slack, so round-off never skips a pair parry would find touching, as
//!   tests at bisected contacts check. The culls only skip parry's test
//!   where it would say "apart": answers are parry's.
//! - **Remembered axes** (our own, for speed): each thread keeps, per
//!   checker and shape pair, the direction along which GJK last found the
//!   two apart. Consecutive configurations of a motion (0.01 rad apart) are
//!   almost always apart along the same direction, which two support points
//!   prove, where GJK needs many (Fetch's official hulls have 230-2 100
//!   vertices). The axis is a hint, never an answer: it skips a pair only
//!   when it proves a gap at the configuration being checked, so answers do
//!   not depend on what the thread checked before (a test walks through
//!   contacts and compares with a checker that remembers nothing, and with
//!   another thread in reverse order). parry's intersection tests are
//!   stateless (GJK starts from the line between the shapes every time).
//!   Measured side by side on 45 official-mesh MotionBenchMaker problems
//!   (`mbm_bench --limit 15 --sets box_fetch,table_pick_fetch,table_under_pick_fetch`,
//!   two alternating runs each, the same 44 plans with the same iterations),
//!   the box culls, the placement once per configuration and the axes
//!   together made planning 2.0-2.3x and shortcutting 2.6x faster.
//!   A triangle surface's hull is a cull too: GJK's axis must show the gap
//!   (with the slack) to skip the triangles.
//! - Motions are checked at [`EdgePoints`], the same configurations in both
//!   directions of a segment (see [`super`], "Edge sampling").
//!
//! Kinematics stays in nalgebra f64 ([`arcade_core::Transform`]); poses are
//! converted to parry's glam types in one place ([`to_pose`]).

use std::cell::RefCell;

use arcade_core::robot::Geometry;
use arcade_core::scene::{Scene, SceneShape, TriangleMesh};
use arcade_core::{KinematicChain, Robot, Transform};
use parry3d_f64::bounding_volume::{BoundingSphere, BoundingVolume};
use parry3d_f64::math::{Mat3, Pose, Rotation, Vector};
use parry3d_f64::query::details::{
    intersection_test_cuboid_cuboid, intersection_test_support_map_support_map_with_params,
};
use parry3d_f64::query::gjk::VoronoiSimplex;
use parry3d_f64::query::{DefaultQueryDispatcher, QueryDispatcher, contact, intersection_test};
use parry3d_f64::shape::{Cuboid, Shape, SharedShape};

use super::acm::AllowedCollisionMatrix;
use super::fast::Other;
use super::hull::ClimbingHull;
use super::{CollisionError, EdgePoints, MAX_EDGE_STEPS};
use crate::validity::StateValidator;

/// Converts a transform of the kinematics (nalgebra) to a parry pose.
pub fn to_pose(t: &Transform) -> Pose {
    let m = Mat3::from_cols_array(&[
        t.rot[(0, 0)],
        t.rot[(1, 0)],
        t.rot[(2, 0)],
        t.rot[(0, 1)],
        t.rot[(1, 1)],
        t.rot[(2, 1)],
        t.rot[(0, 2)],
        t.rot[(1, 2)],
        t.rot[(2, 2)],
    ]);
    Pose::from_parts(
        Vector::new(t.trans.x, t.trans.y, t.trans.z),
        Rotation::from_mat3(&m).normalize(),
    )
}

/// A rigid set of shapes: one robot link or one scene object.
#[derive(Clone)]
pub(crate) struct Body {
    /// Link or object name.
    pub name: String,
    /// Robot link index (for robot bodies).
    pub link: usize,
    /// `body_from_shape` and the shape.
    parts: Vec<(Pose, SharedShape)>,
    /// Bounding sphere of each part, in the body frame.
    part_spheres: Vec<BoundingSphere>,
    /// The convex hull of a part that is a triangle surface (same frame):
    /// when it is apart from the other part, so are the triangles.
    part_hulls: Vec<Option<SharedShape>>,
    /// Each part's box (its shape's bounds in its own frame, grown by half
    /// the cull slack on every side): its pose in the body frame, and the
    /// box. An oriented box hugs a long link far closer than its bounding
    /// sphere does.
    part_boxes: Vec<(Pose, Cuboid)>,
    /// Bounding sphere in the body frame.
    sphere: BoundingSphere,
}

/// One shape of a body: its pose in the body frame, the shape, and its
/// convex hull when it is a triangle surface (see [`Body`]).
pub(crate) type Part = (Pose, SharedShape, Option<SharedShape>);

impl Body {
    fn new(name: String, link: usize, parts: Vec<Part>) -> Option<Self> {
        let (parts, part_hulls): (Vec<(Pose, SharedShape)>, Vec<Option<SharedShape>>) =
            parts.into_iter().map(|(p, s, h)| ((p, s), h)).unzip();
        let part_spheres: Vec<BoundingSphere> = parts
            .iter()
            .map(|(p, s)| s.compute_bounding_sphere(p))
            .collect();
        let part_boxes = parts
            .iter()
            .map(|(p, s)| {
                let b = s.compute_local_aabb();
                let half = b.half_extents() + Vector::splat(CULL_SLACK_M / 2.0);
                (*p * Pose::from_translation(b.center()), Cuboid::new(half))
            })
            .collect();
        let mut iter = part_spheres.iter();
        let mut sphere = *iter.next()?;
        for b in iter {
            sphere = sphere.merged(b);
        }
        Some(Self {
            name,
            link,
            parts,
            part_spheres,
            part_hulls,
            part_boxes,
            sphere,
        })
    }
}

/// Slack (m) of the bounding-volume tests that skip a part pair before
/// parry's test: a pair is skipped only when its bounds are at least this
/// far apart, so round-off never skips a pair parry finds touching.
const CULL_SLACK_M: f64 = 1e-6;

/// Whether the ball (`centre`, `radius`) reaches the cuboid of half sides
/// `half` at `pose` (closed-form; false only when they are apart).
fn ball_reaches_cuboid(centre: Vector, radius: f64, pose: &Pose, half: Vector) -> bool {
    let local = pose.inverse_transform_point(centre);
    let d = (local.abs() - half).max(Vector::ZERO);
    d.length_squared() <= radius * radius
}

fn positive(v: f64) -> bool {
    v.is_finite() && v > 0.0
}

/// Parry's cylinders and capsules run along y; URDF's and MoveIt's along z.
fn z_up() -> Pose {
    Pose::from_rotation(Rotation::from_rotation_x(std::f64::consts::FRAC_PI_2))
}

pub(crate) fn link_shape(
    link: &str,
    origin: &Transform,
    geometry: &Geometry,
) -> Result<Part, CollisionError> {
    let bad = |reason: String| CollisionError::Geometry {
        name: link.to_owned(),
        reason,
    };
    let pose = to_pose(origin);
    let (pose, shape) = match geometry {
        Geometry::Box { size } => {
            if !size.iter().all(|&s| positive(s)) {
                return Err(bad(format!("box size {size:?} must be positive")));
            }
            (
                pose,
                SharedShape::cuboid(size[0] / 2.0, size[1] / 2.0, size[2] / 2.0),
            )
        }
        Geometry::Cylinder { radius, length } => {
            if !(positive(*radius) && positive(*length)) {
                return Err(bad(format!(
                    "cylinder radius {radius} and length {length} must be positive"
                )));
            }
            (pose * z_up(), SharedShape::cylinder(length / 2.0, *radius))
        }
        Geometry::Capsule { radius, length } => {
            if !(positive(*radius) && length.is_finite() && *length >= 0.0) {
                return Err(bad(format!(
                    "capsule radius {radius} and length {length} must be positive"
                )));
            }
            (pose, SharedShape::capsule_z(length / 2.0, *radius))
        }
        Geometry::Sphere { radius } => {
            if !positive(*radius) {
                return Err(bad(format!("sphere radius {radius} must be positive")));
            }
            (pose, SharedShape::ball(*radius))
        }
        Geometry::Mesh { uri, path, scale } => {
            let Some(path) = path else {
                return Err(bad(format!(
                    "mesh '{uri}' could not be resolved (give its package directory)"
                )));
            };
            let is_stl = path
                .extension()
                .is_some_and(|e| e.eq_ignore_ascii_case("stl"));
            if !is_stl {
                return Err(bad(format!(
                    "mesh '{}' is not an STL file (only STL meshes are read)",
                    path.display()
                )));
            }
            if !scale.iter().all(|&s| positive(s)) {
                return Err(bad(format!("mesh scale {scale:?} must be positive")));
            }
            let mesh = TriangleMesh::from_stl_file(path)?;
            let points: Vec<Vector> = mesh
                .vertices
                .iter()
                .map(|v| Vector::new(v[0] * scale[0], v[1] * scale[1], v[2] * scale[2]))
                .collect();
            let hull = ClimbingHull::from_points(&points).ok_or_else(|| {
                bad(format!(
                    "the convex hull of mesh '{}' is degenerate (flat or a point)",
                    path.display()
                ))
            })?;
            let hull_volume = parry3d_f64::shape::Shape::mass_properties(&hull, 1.0).mass();
            let hull = SharedShape(std::sync::Arc::new(hull));
            match closed_mesh_volume(&points, &mesh.triangles) {
                // A closed mesh that fills clearly less than its hull is
                // not convex: keep its surface (as MoveIt does) instead of
                // a hull that would cover its concave parts.
                Some(v) if v < NON_CONVEX_FILL * hull_volume => {
                    let (surface, hull) = surface_part(points, &mesh.triangles, Some(hull))
                        .map_err(|e| bad(format!("invalid mesh '{}': {e}", path.display())))?;
                    tracing::debug!(
                        link,
                        fill = v / hull_volume,
                        "non-convex collision mesh kept as a triangle surface"
                    );
                    return Ok((pose, surface, hull));
                }
                _ => (pose, hull),
            }
        }
    };
    Ok((pose, shape, None))
}

/// A triangle surface as a parry triangle mesh, with the convex hull of its
/// vertices (`None` when they are flat) as a cull: a shape apart from the
/// hull is apart from every triangle, and one GJK test on the hull (a
/// [`ClimbingHull`]) is cheaper than parry's traversal of the mesh, which
/// tests every triangle whose box meets the other shape's box (on Fetch's
/// torso, most of the arm's links are inside its bounding sphere but away
/// from its hull). `hull`: the hull when it is already built.
fn surface_part(
    points: Vec<Vector>,
    triangles: &[[u32; 3]],
    hull: Option<SharedShape>,
) -> Result<(SharedShape, Option<SharedShape>), String> {
    let hull = hull.or_else(|| {
        ClimbingHull::from_points(&points).map(|h| SharedShape(std::sync::Arc::new(h)))
    });
    let mesh = SharedShape::trimesh(points, triangles.to_vec()).map_err(|e| e.to_string())?;
    Ok((mesh, hull))
}

/// A closed mesh whose volume is below this fraction of its convex hull's
/// is treated as non-convex.
pub(crate) const NON_CONVEX_FILL: f64 = 0.9;

/// Volume enclosed by a closed triangle mesh, or `None` when it is not
/// (nearly) closed or has no volume. "Nearly": at most 2 % of the edges are
/// not shared by exactly two triangles (exported meshes often have a few
/// such seams; the volume is then still close).
pub(crate) fn closed_mesh_volume(points: &[Vector], triangles: &[[u32; 3]]) -> Option<f64> {
    let mut edges: std::collections::HashMap<(u32, u32), u32> = std::collections::HashMap::new();
    for t in triangles {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            *edges.entry((a.min(b), a.max(b))).or_insert(0) += 1;
        }
    }
    let open = edges.values().filter(|&&n| n != 2).count();
    if edges.is_empty() || open * 50 > edges.len() {
        return None;
    }
    let mut six_v = 0.0;
    for t in triangles {
        let [a, b, c] = t.map(|i| points.get(i as usize).copied());
        let (Some(a), Some(b), Some(c)) = (a, b, c) else {
            return None;
        };
        six_v += a.dot(b.cross(c));
    }
    let v = (six_v / 6.0).abs();
    (v > 0.0).then_some(v)
}

fn object_shape(obj: &arcade_core::scene::SceneObject) -> Result<Body, CollisionError> {
    let bad = |reason: String| CollisionError::Geometry {
        name: obj.name.clone(),
        reason,
    };
    let iso = obj.pose();
    let (t, q) = (iso.translation.vector, iso.rotation);
    if !(t.iter().all(|v| v.is_finite()) && [q.w, q.i, q.j, q.k].iter().all(|v| v.is_finite())) {
        return Err(bad("the pose is not finite".into()));
    }
    let pose = Pose::from_parts(
        Vector::new(t.x, t.y, t.z),
        Rotation::from_xyzw(q.i, q.j, q.k, q.w).normalize(),
    );
    let part = match &obj.shape {
        SceneShape::Box { size } => {
            if !size.iter().all(|&s| positive(s)) {
                return Err(bad(format!("box size {size:?} must be positive")));
            }
            (
                pose,
                SharedShape::cuboid(size[0] / 2.0, size[1] / 2.0, size[2] / 2.0),
            )
        }
        SceneShape::Cylinder { radius, length } => {
            if !(positive(*radius) && positive(*length)) {
                return Err(bad(format!(
                    "cylinder radius {radius} and length {length} must be positive"
                )));
            }
            (pose * z_up(), SharedShape::cylinder(length / 2.0, *radius))
        }
        SceneShape::Sphere { radius } => {
            if !positive(*radius) {
                return Err(bad(format!("sphere radius {radius} must be positive")));
            }
            (pose, SharedShape::ball(*radius))
        }
        SceneShape::Mesh {
            vertices,
            triangles,
            ..
        } => {
            let points: Vec<Vector> = vertices
                .iter()
                .map(|v| Vector::new(v[0], v[1], v[2]))
                .collect();
            let (mesh, hull) = surface_part(points, triangles, None)
                .map_err(|e| bad(format!("invalid triangle mesh: {e}")))?;
            return Body::new(obj.name.clone(), usize::MAX, vec![(pose, mesh, hull)])
                .ok_or_else(|| bad("the object has no shape".into()));
        }
    };
    Body::new(obj.name.clone(), usize::MAX, vec![(part.0, part.1, None)])
        .ok_or_else(|| bad("the object has no shape".into()))
}

/// Whether the bodies' bounding spheres, centred at `ca` and `cb` (world),
/// are apart by more than the cull slack.
fn spheres_apart(a: &Body, ca: Vector, b: &Body, cb: Vector) -> bool {
    let r = a.sphere.radius + b.sphere.radius + CULL_SLACK_M;
    ca.distance_squared(cb) > r * r
}

fn parts_touch(a: &Body, pose_a: &Pose, b: &Body, pose_b: &Pose) -> bool {
    let (ca, cb) = (
        pose_a.transform_point(a.sphere.center),
        pose_b.transform_point(b.sphere.center),
    );
    if spheres_apart(a, ca, b, cb) {
        return false;
    }
    let (mut placed_a, mut placed_b) = (Vec::new(), Vec::new());
    a.place(pose_a, &mut placed_a);
    b.place(pose_b, &mut placed_b);
    shapes_touch(a, &placed_a, b, &placed_b, None)
}

/// One part of a body, placed: its shape's pose, the centre of its bounding
/// sphere and its box's pose, in the world frame (computed once per
/// configuration and used for every pair the part is in).
#[derive(Clone, Copy)]
struct Placed {
    pose: Pose,
    centre: Vector,
    box_pose: Pose,
}

impl Body {
    /// Writes the placed parts of the body at `pose` to `out` (one per part).
    fn place_into(&self, pose: &Pose, out: &mut [Placed]) {
        for (o, ((p, _), (s, (b, _)))) in out.iter_mut().zip(
            self.parts
                .iter()
                .zip(self.part_spheres.iter().zip(&self.part_boxes)),
        ) {
            *o = Placed {
                pose: *pose * *p,
                centre: pose.transform_point(s.center),
                box_pose: *pose * *b,
            };
        }
    }

    /// Appends the placed parts of the body at `pose` to `out`.
    fn place(&self, pose: &Pose, out: &mut Vec<Placed>) {
        for ((p, _), (s, (b, _))) in self
            .parts
            .iter()
            .zip(self.part_spheres.iter().zip(&self.part_boxes))
        {
            out.push(Placed {
                pose: *pose * *p,
                centre: pose.transform_point(s.center),
                box_pose: *pose * *b,
            });
        }
    }
}

/// One configuration of a checker (see [`ExactChecker::with_placement`]):
/// the bodies' poses and bounding-sphere centres, and their parts, placed
/// on first use (a body whose pairs its bounding sphere settles is never
/// placed).
struct Placement<'a> {
    checker: &'a ExactChecker,
    poses: &'a [Pose],
    centres: &'a [Vector],
    /// Every body's parts, at `part_offsets`; valid where `done`.
    placed: &'a mut [Placed],
    done: &'a mut [bool],
    axes: &'a mut [Vector],
}

impl<'a> Placement<'a> {
    /// The configuration in `b` (placed by [`ExactChecker::place`]) of `checker`.
    fn of(checker: &'a ExactChecker, b: &'a mut Buffers, axes: &'a mut [Vector]) -> Self {
        Self {
            checker,
            poses: &b.poses,
            centres: &b.centres,
            placed: &mut b.placed,
            done: &mut b.done,
            axes,
        }
    }

    /// Places body `i`'s parts unless they are.
    fn ensure(&mut self, i: usize) {
        if !self.done[i] {
            self.done[i] = true;
            let o = &self.checker.part_offsets;
            self.checker.geometry.bodies()[i]
                .place_into(&self.poses[i], &mut self.placed[o[i]..o[i + 1]]);
        }
    }

    /// Whether world pair `p` (robot body, scene object) touches.
    fn world_pair(&mut self, p: usize) -> bool {
        let c = self.checker;
        let (i, k) = c.world_pairs[p];
        let (b, o) = (&c.geometry.bodies()[i], &c.objects[k]);
        if spheres_apart(b, self.centres[i], o, o.sphere.center) {
            return false;
        }
        self.ensure(i);
        let o_ = c.axis_offsets[p];
        let (parts, axes) = (&*self.placed, &mut *self.axes);
        let parts = &parts[c.part_offsets[i]..c.part_offsets[i + 1]];
        let slots = axes.get_mut(o_..).unwrap_or_default();
        shapes_touch(b, parts, o, &c.placed_objects[k], Some(slots))
    }

    /// Whether self pair `p` (two robot bodies) touches.
    fn self_pair(&mut self, p: usize) -> bool {
        let c = self.checker;
        let (i, j) = c.self_pairs[p];
        let bodies = c.geometry.bodies();
        if spheres_apart(&bodies[i], self.centres[i], &bodies[j], self.centres[j]) {
            return false;
        }
        self.ensure(i);
        self.ensure(j);
        let o_ = c.axis_offsets[c.world_pairs.len() + p];
        let (placed, axes) = (&*self.placed, &mut *self.axes);
        let off = &c.part_offsets;
        let (pi, pj) = (&placed[off[i]..off[i + 1]], &placed[off[j]..off[j + 1]]);
        let slots = axes.get_mut(o_..).unwrap_or_default();
        shapes_touch(&bodies[i], pi, &bodies[j], pj, Some(slots))
    }
}

/// [`parts_touch`] without the bodies' bounding spheres (tested already),
/// for the bodies' parts placed as `placed_a` and `placed_b`.
/// `axes`: one remembered separating direction per part pair (`k *
/// b.parts.len() + l`; zero: none), tried before GJK and updated by it
/// (see [`separated_along`]); `None` when the caller keeps none.
fn shapes_touch(
    a: &Body,
    placed_a: &[Placed],
    b: &Body,
    placed_b: &[Placed],
    mut axes: Option<&mut [Vector]>,
) -> bool {
    for (k, pa) in placed_a.iter().enumerate() {
        let (sa, ra, ha) = (&a.parts[k].1, a.part_spheres[k].radius, &a.part_hulls[k]);
        let box_a = &a.part_boxes[k].1;
        for (l, pb) in placed_b.iter().enumerate() {
            // Cheap conservative culls first: the parts' bounding spheres,
            // then each one's sphere against the other's box (closed form;
            // a table's bounding sphere is large, its box is not), then
            // the two boxes (parry's separating-axis test).
            let rb = b.part_spheres[l].radius;
            let r = ra + rb + CULL_SLACK_M;
            if pa.centre.distance_squared(pb.centre) > r * r {
                continue;
            }
            let box_b = &b.part_boxes[l].1;
            // (The boxes carry half the slack; the balls the other half.)
            let (ra_, rb_) = (ra + CULL_SLACK_M / 2.0, rb + CULL_SLACK_M / 2.0);
            if !ball_reaches_cuboid(pa.centre, ra_, &pb.box_pose, box_b.half_extents)
                || !ball_reaches_cuboid(pb.centre, rb_, &pa.box_pose, box_a.half_extents)
            {
                continue;
            }
            if !intersection_test_cuboid_cuboid(&pa.box_pose.inv_mul(&pb.box_pose), box_a, box_b) {
                continue;
            }
            let sb = &b.parts[l].1;
            let hb = &b.part_hulls[l];
            // The convex shapes (a triangle surface's hull stands in for
            // it): the remembered axis, then GJK.
            let pos12 = pa.pose.inv_mul(&pb.pose);
            let (ca_shape, cb_shape) = (ha.as_ref().unwrap_or(sa), hb.as_ref().unwrap_or(sb));
            let slot = axes
                .as_deref_mut()
                .and_then(|s| s.get_mut(k * b.parts.len() + l));
            if let Some(axis) = &slot
                && separated_along(&pos12, ca_shape.as_ref(), cb_shape.as_ref(), **axis)
            {
                continue;
            }
            let surface = ha.is_some() || hb.is_some();
            match convex_test(&pos12, ca_shape.as_ref(), cb_shape.as_ref()) {
                Some((false, axis)) => {
                    if let (Some(slot), Some(axis)) = (slot, axis) {
                        *slot = axis;
                    }
                    // Convex parts: parry's answer. A surface's hull: a
                    // cull, so only with the slack (GJK's axis must show
                    // the gap), else the triangles decide.
                    let proven = || {
                        axis.is_some_and(|v| {
                            separated_along(&pos12, ca_shape.as_ref(), cb_shape.as_ref(), v)
                        })
                    };
                    if !surface || proven() {
                        continue;
                    }
                }
                // Unsupported shape pairs count as contact (conservative);
                // the shapes built here are all supported.
                _ if !surface => return true,
                _ => {}
            }
            // A surface whose hull the other part meets: its triangles.
            match intersection_test(&pa.pose, sa.as_ref(), &pb.pose, sb.as_ref()) {
                Ok(hit) if !hit.intersecting => {}
                _ => return true,
            }
        }
    }
    false
}

/// Parry's intersection test of two convex shapes at `pos12` (the second
/// in the first's frame), and, when they are apart and parry decides it by
/// GJK, the direction (first frame) along which GJK found them apart.
/// The answer is parry's `intersection_test`'s: the same dispatch order
/// (balls and box pairs in closed form, other support maps by GJK from the
/// same start). `None`: unsupported.
fn convex_test(pos12: &Pose, s1: &dyn Shape, s2: &dyn Shape) -> Option<(bool, Option<Vector>)> {
    let closed_form = s1.as_ball().is_some()
        || s2.as_ball().is_some()
        || (s1.as_cuboid().is_some() && s2.as_cuboid().is_some());
    if !closed_form && let (Some(m1), Some(m2)) = (s1.as_support_map(), s2.as_support_map()) {
        let (hit, dir) = intersection_test_support_map_support_map_with_params(
            pos12,
            m1,
            m2,
            &mut VoronoiSimplex::new(),
            None,
        );
        return Some((hit, (!hit).then(|| dir.try_normalize()).flatten()));
    }
    DefaultQueryDispatcher
        .intersection_test(pos12, s1, s2)
        .ok()
        .map(|h| (h.intersecting, None))
}

/// Whether convex `s1` and `s2` (the second at `pos12` in the first's frame)
/// are more than the cull slack apart along `axis` (first frame; zero: no
/// axis): the largest extent of `s1` along it and the smallest of `s2`,
/// each from the shape's support point, leave a gap. A proof of "apart",
/// as any separating axis is, so it skips only pairs parry finds apart; it
/// is cheap (two support points) where GJK needs many, and consecutive
/// configurations of a motion are usually separated along the axis GJK
/// found for the one before. The axes kept are hints, never answers.
fn separated_along(pos12: &Pose, s1: &dyn Shape, s2: &dyn Shape, axis: Vector) -> bool {
    if axis == Vector::ZERO {
        return false;
    }
    let (Some(m1), Some(m2)) = (s1.as_support_map(), s2.as_support_map()) else {
        return false;
    };
    let top1 = axis.dot(m1.local_support_point(axis));
    let bottom2 = axis.dot(m2.support_point(pos12, -axis));
    bottom2 - top1 > CULL_SLACK_M
}

/// Deepest penetration (m, >= 0) between two bodies in contact, or `None`
/// when they do not touch. Pairs parry cannot measure (triangle meshes
/// against some shapes) count as 0 m when they intersect.
fn penetration(a: &Body, pose_a: &Pose, b: &Body, pose_b: &Pose) -> Option<f64> {
    if !parts_touch(a, pose_a, b, pose_b) {
        return None;
    }
    let mut deepest: Option<f64> = None;
    for (pa, sa) in &a.parts {
        let wa = *pose_a * *pa;
        for (pb, sb) in &b.parts {
            let wb = *pose_b * *pb;
            let depth = match contact(&wa, sa.as_ref(), &wb, sb.as_ref(), 0.0) {
                Ok(Some(c)) => Some((-c.dist).max(0.0)),
                Ok(None) => None,
                Err(_) => intersection_test(&wa, sa.as_ref(), &wb, sb.as_ref())
                    .map_or(Some(0.0), |h| h.intersecting.then_some(0.0)),
            };
            if let Some(d) = depth {
                deepest = Some(deepest.map_or(d, |x| x.max(d)));
            }
        }
    }
    Some(deepest.unwrap_or(0.0))
}

/// The robot's collision geometry: one body per link that has collision shapes.
#[derive(Clone)]
pub(crate) struct RobotGeometry {
    bodies: Vec<Body>,
}

impl RobotGeometry {
    pub(crate) fn new(robot: &Robot) -> Result<Self, CollisionError> {
        let mut bodies = Vec::new();
        for (li, link) in robot.links.iter().enumerate() {
            let parts = link
                .collision
                .iter()
                .map(|s| link_shape(&link.name, &s.origin, &s.geometry))
                .collect::<Result<Vec<_>, _>>()?;
            if let Some(body) = Body::new(link.name.clone(), li, parts) {
                bodies.push(body);
            }
        }
        Ok(Self { bodies })
    }

    pub(crate) fn bodies(&self) -> &[Body] {
        &self.bodies
    }

    /// Body poses in the root frame for one value per robot joint.
    pub(crate) fn body_poses(&self, robot: &Robot, q_by_joint: &[f64]) -> crate::Result<Vec<Pose>> {
        let mut out = vec![Pose::IDENTITY; self.bodies.len()];
        self.body_poses_into(robot, q_by_joint, &mut out)?;
        Ok(out)
    }

    pub(crate) fn body_poses_into(
        &self,
        robot: &Robot,
        q_by_joint: &[f64],
        out: &mut [Pose],
    ) -> crate::Result<()> {
        let mut links = vec![Transform::IDENTITY; robot.links.len()];
        robot.link_poses(q_by_joint, &mut links)?;
        for (o, b) in out.iter_mut().zip(&self.bodies) {
            *o = to_pose(&links[b.link]);
        }
        Ok(())
    }

    pub(crate) fn bodies_touch(&self, i: usize, pose_i: &Pose, j: usize, pose_j: &Pose) -> bool {
        parts_touch(&self.bodies[i], pose_i, &self.bodies[j], pose_j)
    }
}

/// Where and why a path is invalid.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("path invalid on segment {segment} at t = {fraction:.3} (q = {configuration:?}): {fault}")]
pub struct PathCollision {
    /// Index of the segment (from waypoint `segment` to `segment + 1`; 0 for a one-point path).
    pub segment: usize,
    /// Position along the segment, 0 (its start) to 1 (its end).
    pub fraction: f64,
    /// The configuration that failed (empty when the path itself is malformed).
    pub configuration: Vec<f64>,
    /// What failed.
    pub fault: PathFault,
}

/// What made a path invalid.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum PathFault {
    /// Two bodies touch.
    #[error("'{first}' touches '{second}'")]
    Contact {
        /// A robot link.
        first: String,
        /// Another robot link or a scene object.
        second: String,
    },
    /// A joint value is outside its limits.
    #[error("joint '{joint}' at {value} is outside its limits [{lower}, {upper}]")]
    OutOfLimits {
        /// The joint.
        joint: String,
        /// Its value.
        value: f64,
        /// Lower limit.
        lower: f64,
        /// Upper limit.
        upper: f64,
    },
    /// The path or the resolution is malformed (empty, wrong lengths, NaN).
    #[error("{reason}")]
    Malformed {
        /// What is wrong.
        reason: String,
    },
}

/// One configuration's bodies (see [`Placement`]), per thread.
struct Buffers {
    poses: Vec<Pose>,
    centres: Vec<Vector>,
    placed: Vec<Placed>,
    done: Vec<bool>,
}

impl Buffers {
    const fn new() -> Self {
        Self {
            poses: Vec::new(),
            centres: Vec::new(),
            placed: Vec::new(),
            done: Vec::new(),
        }
    }
}

thread_local! {
    static SCRATCH: RefCell<(Vec<f64>, Vec<Transform>)> = const { RefCell::new((Vec::new(), Vec::new())) };
    /// [`ExactChecker::first_contact`]'s body poses and the world centres
    /// of the bodies' bounding spheres (each computed once per
    /// configuration, not once per pair).
    static BODY_POSES: RefCell<Buffers> = const { RefCell::new(Buffers::new()) };
    /// Separating axes that GJK found, per checker (by `axes_id`, the most
    /// recently used first, at most [`AXES_CHECKERS`]) and part pair: the
    /// next configuration of a motion is usually apart along the same axis,
    /// and testing one axis costs two support points (see
    /// [`separated_along`]). Hints only: an axis skips a pair only when it
    /// proves the shapes apart at the configuration being checked, so the
    /// answers never depend on what a thread checked before.
    static AXES: RefCell<Vec<(u64, Vec<Vector>)>> = const { RefCell::new(Vec::new()) };
}

/// How many checkers' axes one thread keeps.
const AXES_CHECKERS: usize = 4;

static NEXT_AXES_ID: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

/// The exact checker of one planning group of a robot in a scene.
///
/// ```
/// use std::collections::HashMap;
/// use arcade_plan::collision::{AllowedCollisionMatrix, ExactChecker};
/// let robot = arcade_core::fetch::fetch().unwrap();
/// let arm = arcade_core::group::load_group(&robot, "arm", None, &HashMap::new()).unwrap();
/// let scene = arcade_core::scene::Scene::embedded("push").unwrap();
/// let checker =
///     ExactChecker::new(&robot, &arm, &scene, AllowedCollisionMatrix::fetch().unwrap()).unwrap();
/// assert!(checker.is_valid(&[0.0; 7])); // the arm stretched out over the table
/// // The arm hanging down from the shoulder goes through the table's edge and the base.
/// let hanging = [0.0, 1.5, 0.0, 0.0, 0.0, 0.0, 0.0];
/// assert!(checker.first_contact(&hanging).is_some());
/// assert!(checker.contacts(&hanging).iter().any(|(a, _)| a == "base_link"));
/// ```
#[derive(Clone)]
pub struct ExactChecker {
    robot: Robot,
    chain: KinematicChain,
    geometry: RobotGeometry,
    objects: Vec<Body>,
    /// Body index pairs (robot, robot) to check.
    self_pairs: Vec<(usize, usize)>,
    /// Moving body pairs carried by the same group joint (checked once, at
    /// construction; kept for the diagnostics).
    rigid_pairs: Vec<(usize, usize)>,
    /// (robot body, object) pairs to check.
    world_pairs: Vec<(usize, usize)>,
    /// Whether each robot body moves with the group.
    moving: Vec<bool>,
    static_contact: Option<(String, String)>,
    acm: AllowedCollisionMatrix,
    motion_resolution_rad: f64,
    /// Identifies this checker's separating axes in the per-thread store
    /// (see [`AXES`]); clones share it, as they share the geometry.
    axes_id: u64,
    /// Where each pair's axes start in that store (world pairs, then self
    /// pairs), and how many there are (one per part pair).
    axis_offsets: Vec<usize>,
    axis_count: usize,
    /// Where each robot body's parts start among the placed parts (one
    /// more entry: their number).
    part_offsets: Vec<usize>,
    /// The scene objects' parts, placed (they do not move).
    placed_objects: Vec<Vec<Placed>>,
    /// Each robot link's body (`u32::MAX`: none).
    link_body: Vec<u32>,
    /// Index in `world_pairs` of each (body, object), `body * objects + object` (`u32::MAX`: not checked).
    world_pair_at: Vec<u32>,
    /// Index in `self_pairs` of each (body, body), both orders (`u32::MAX`: not checked).
    self_pair_at: Vec<u32>,
    /// See [`super::fast::pairs_key`].
    pairs_key: u64,
}

/// The default joint-space resolution of [`StateValidator::is_motion_valid`] (rad, or m for prismatic joints).
pub const DEFAULT_MOTION_RESOLUTION_RAD: f64 = 0.01;

impl ExactChecker {
    /// Builds the checker of `chain` (a group of `robot`, its held joints
    /// folded in) in `scene`, with the allowed pairs of `acm` plus the scene's
    /// `allowed_collisions`. The scene's frame must be the chain's base link
    /// (an empty frame is taken to be it).
    pub fn new(
        robot: &Robot,
        chain: &KinematicChain,
        scene: &Scene,
        acm: AllowedCollisionMatrix,
    ) -> crate::Result<Self> {
        if chain.robot_name != robot.name {
            return Err(CollisionError::Invalid(format!(
                "group '{}' belongs to robot '{}', not '{}'",
                chain.name, chain.robot_name, robot.name
            ))
            .into());
        }
        if !scene.frame.is_empty() && scene.frame != chain.base_link {
            return Err(CollisionError::Invalid(format!(
                "scene '{}' is in frame '{}', but group '{}' is based at '{}'",
                scene.name, scene.frame, chain.name, chain.base_link
            ))
            .into());
        }
        scene.validate(&format!("scene '{}'", scene.name))?;
        let mut acm = acm;
        acm.allow_pairs(&scene.allowed_collisions);
        let geometry = RobotGeometry::new(robot)?;
        // Links moved by the group's joints (links are in topological order).
        // The nearest group joint carrying each link, if any.
        let group_joints: Vec<usize> = chain.joints().iter().map(|j| j.robot_joint).collect();
        let mut link_var: Vec<Option<usize>> = vec![None; robot.links.len()];
        for (li, link) in robot.links.iter().enumerate() {
            if let Some(ji) = link.parent_joint {
                link_var[li] = if group_joints.contains(&ji) {
                    Some(ji)
                } else {
                    link_var[robot.joints[ji].parent]
                };
            }
        }
        let bodies = geometry.bodies();
        let moving: Vec<bool> = bodies.iter().map(|b| link_var[b.link].is_some()).collect();
        let (mut self_pairs, mut rigid_pairs) = (Vec::new(), Vec::new());
        for i in 0..bodies.len() {
            for j in i + 1..bodies.len() {
                if !(moving[i] || moving[j]) || acm.is_allowed(&bodies[i].name, &bodies[j].name) {
                    continue;
                }
                if link_var[bodies[i].link] == link_var[bodies[j].link] {
                    rigid_pairs.push((i, j));
                } else {
                    self_pairs.push((i, j));
                }
            }
        }
        let objects = scene
            .objects
            .iter()
            .map(object_shape)
            .collect::<Result<Vec<_>, _>>()?;
        let mut checker = Self {
            robot: robot.clone(),
            chain: chain.clone(),
            geometry,
            objects,
            self_pairs,
            rigid_pairs,
            world_pairs: Vec::new(),
            moving,
            static_contact: None,
            acm,
            motion_resolution_rad: DEFAULT_MOTION_RESOLUTION_RAD,
            axes_id: NEXT_AXES_ID.fetch_add(1, std::sync::atomic::Ordering::Relaxed),
            axis_offsets: Vec::new(),
            axis_count: 0,
            part_offsets: Vec::new(),
            placed_objects: Vec::new(),
            link_body: Vec::new(),
            world_pair_at: Vec::new(),
            self_pair_at: Vec::new(),
            pairs_key: super::fast::pairs_key(robot, chain, scene),
        };
        let mut static_pairs = Vec::new();
        for (i, b) in checker.geometry.bodies().iter().enumerate() {
            for (k, o) in checker.objects.iter().enumerate() {
                if checker.acm.is_allowed(&b.name, &o.name) {
                    continue;
                }
                if checker.moving[i] {
                    checker.world_pairs.push((i, k));
                } else {
                    static_pairs.push((i, k));
                }
            }
        }
        let bodies = checker.geometry.bodies();
        let part_pairs = checker
            .world_pairs
            .iter()
            .map(|&(i, k)| bodies[i].parts.len() * checker.objects[k].parts.len())
            .chain(
                checker
                    .self_pairs
                    .iter()
                    .map(|&(i, j)| bodies[i].parts.len() * bodies[j].parts.len()),
            );
        let mut offsets = Vec::with_capacity(checker.world_pairs.len() + checker.self_pairs.len());
        let mut count = 0;
        for n in part_pairs {
            offsets.push(count);
            count += n;
        }
        (checker.axis_offsets, checker.axis_count) = (offsets, count);
        let mut part_offsets = vec![0];
        for b in bodies {
            part_offsets.push(part_offsets[part_offsets.len() - 1] + b.parts.len());
        }
        checker.part_offsets = part_offsets;
        checker.placed_objects = checker
            .objects
            .iter()
            .map(|o| {
                let mut placed = Vec::new();
                o.place(&Pose::IDENTITY, &mut placed);
                placed
            })
            .collect();
        let (nb, no) = (bodies.len(), checker.objects.len());
        checker.link_body = vec![u32::MAX; robot.links.len()];
        for (i, b) in bodies.iter().enumerate() {
            checker.link_body[b.link] = i as u32;
        }
        checker.world_pair_at = vec![u32::MAX; nb * no];
        for (p, &(i, k)) in checker.world_pairs.iter().enumerate() {
            checker.world_pair_at[i * no + k] = p as u32;
        }
        checker.self_pair_at = vec![u32::MAX; nb * nb];
        for (p, &(i, j)) in checker.self_pairs.iter().enumerate() {
            checker.self_pair_at[i * nb + j] = p as u32;
            checker.self_pair_at[j * nb + i] = p as u32;
        }
        // Fixed links against the scene, and links carried by the same
        // joint: once, at any configuration.
        let q0 = chain.mid_configuration();
        let poses = checker.body_poses(&q0)?;
        for (i, k) in static_pairs {
            let (b, o) = (&checker.geometry.bodies()[i], &checker.objects[k]);
            if parts_touch(b, &poses[i], o, &Pose::IDENTITY) {
                tracing::warn!(
                    link = %b.name,
                    object = %o.name,
                    "a fixed robot link touches a scene object: every configuration is in collision"
                );
                checker.static_contact = Some((b.name.clone(), o.name.clone()));
                break;
            }
        }
        if checker.static_contact.is_none() {
            let bodies = checker.geometry.bodies();
            for &(i, j) in &checker.rigid_pairs {
                if parts_touch(&bodies[i], &poses[i], &bodies[j], &poses[j]) {
                    tracing::warn!(
                        first = %bodies[i].name,
                        second = %bodies[j].name,
                        "two robot links that move together touch: every configuration is in collision"
                    );
                    checker.static_contact = Some((bodies[i].name.clone(), bodies[j].name.clone()));
                    break;
                }
            }
        }
        Ok(checker)
    }

    /// Sets the joint-space resolution (largest joint step between checked
    /// configurations; rad, or m for prismatic joints) of
    /// [`StateValidator::is_motion_valid`].
    pub fn with_motion_resolution(mut self, resolution_rad: f64) -> crate::Result<Self> {
        if !positive(resolution_rad) {
            return Err(CollisionError::Invalid(format!(
                "motion resolution {resolution_rad} must be positive"
            ))
            .into());
        }
        self.motion_resolution_rad = resolution_rad;
        Ok(self)
    }

    /// The resolution of [`StateValidator::is_motion_valid`].
    pub fn motion_resolution_rad(&self) -> f64 {
        self.motion_resolution_rad
    }

    /// The group.
    pub fn chain(&self) -> &KinematicChain {
        &self.chain
    }

    /// The allowed pairs in use (the matrix given plus the scene's).
    pub fn acm(&self) -> &AllowedCollisionMatrix {
        &self.acm
    }

    /// A contact of a fixed robot link with the scene, found when the
    /// checker was built: then every configuration is invalid.
    pub fn static_contact(&self) -> Option<&(String, String)> {
        self.static_contact.as_ref()
    }

    /// Names of the robot links that have collision geometry, and whether each moves with the group.
    pub fn links(&self) -> Vec<(String, bool)> {
        self.geometry
            .bodies()
            .iter()
            .zip(&self.moving)
            .map(|(b, m)| (b.name.clone(), *m))
            .collect()
    }

    /// Number of (link, link) and (link, object) pairs checked per configuration.
    pub fn checked_pairs(&self) -> (usize, usize) {
        (self.self_pairs.len(), self.world_pairs.len())
    }

    /// Body poses (base frame) for group configuration `q`.
    fn body_poses(&self, q: &[f64]) -> crate::Result<Vec<Pose>> {
        let mut out = vec![Pose::IDENTITY; self.geometry.bodies().len()];
        self.body_poses_into(q, &mut out)?;
        Ok(out)
    }

    fn body_poses_into(&self, q: &[f64], out: &mut [Pose]) -> crate::Result<()> {
        SCRATCH.with(|s| -> crate::Result<()> {
            let mut s = s.borrow_mut();
            let (full, links) = &mut *s;
            full.resize(self.robot.joints.len(), 0.0);
            links.resize(self.robot.links.len(), Transform::IDENTITY);
            self.chain.link_poses(&self.robot, q, full, links)?;
            for (o, b) in out.iter_mut().zip(self.geometry.bodies()) {
                *o = to_pose(&links[b.link]);
            }
            Ok(())
        })
    }

    /// The first pair in contact at configuration `q` (link, link) or (link,
    /// object), or `None` when `q` is collision-free. Joint limits are not
    /// checked here (see [`is_valid`](Self::is_valid)); a malformed `q`
    /// (wrong length, NaN) gives `Some((group name, reason))`.
    pub fn first_contact(&self, q: &[f64]) -> Option<(String, String)> {
        if let Some(c) = &self.static_contact {
            return Some(c.clone());
        }
        let bodies = self.geometry.bodies();
        let found = self.with_placement(q, |pl| {
            for p in 0..self.world_pairs.len() {
                if pl.world_pair(p) {
                    let (i, k) = self.world_pairs[p];
                    return Some((bodies[i].name.clone(), self.objects[k].name.clone()));
                }
            }
            for p in 0..self.self_pairs.len() {
                if pl.self_pair(p) {
                    let (i, j) = self.self_pairs[p];
                    return Some((bodies[i].name.clone(), bodies[j].name.clone()));
                }
            }
            None
        });
        found.unwrap_or_else(|e| Some((self.chain.name.clone(), e)))
    }

    /// Whether configuration `q` (joint limits not checked) is in contact,
    /// testing only the pairs that `pairs` hands to its tester: `pairs`
    /// gets a function that says whether a robot link (its index in the
    /// robot) touches the other side of a pair (a scene object by its index
    /// in the scene, or another robot link), and returns its answer.
    /// Pairs this checker does not test (allowed ones, two fixed links) are
    /// apart. `None` when `q` is malformed or a pair touches at every
    /// configuration ([`ExactChecker::static_contact`]).
    ///
    /// [`crate::world::Confirmed`] hands it the pairs the sphere model
    /// flags: those it does not flag are apart (the model is conservative
    /// pair by pair), so the answer is that of [`first_contact`](Self::first_contact).
    pub(crate) fn contact_among<R>(
        &self,
        q: &[f64],
        pairs: impl FnOnce(&mut dyn FnMut(usize, Other) -> bool) -> R,
    ) -> Option<R> {
        if self.static_contact.is_some() {
            return None;
        }
        let (nb, no) = (self.geometry.bodies().len(), self.objects.len());
        BODY_POSES.with(|buffers| {
            let mut buffers = buffers.borrow_mut();
            let b = &mut *buffers;
            self.with_axes(|axes| {
                // The poses on the first pair (none: nothing to compute).
                let mut placed_ok: Option<bool> = None;
                let answer = pairs(&mut |link, other| {
                    let ok = *placed_ok.get_or_insert_with(|| self.place(q, b).is_ok());
                    if !ok {
                        return true;
                    }
                    let mut pl = Placement::of(self, b, axes);
                    let Some(&i) = self.link_body.get(link).filter(|&&i| i != u32::MAX) else {
                        return false;
                    };
                    let i = i as usize;
                    match other {
                        Other::Object(k) if k < no => {
                            let p = self.world_pair_at[i * no + k];
                            p != u32::MAX && pl.world_pair(p as usize)
                        }
                        Other::Link(l) => {
                            let Some(&j) = self.link_body.get(l).filter(|&&j| j != u32::MAX) else {
                                return false;
                            };
                            let p = self.self_pair_at[i * nb + j as usize];
                            p != u32::MAX && pl.self_pair(p as usize)
                        }
                        Other::Object(_) => false,
                    }
                });
                (placed_ok != Some(false)).then_some(answer)
            })
        })
    }

    /// Identifies this checker (and its clones, which give the same
    /// answers): distinct for every checker built in the process.
    pub(crate) fn id(&self) -> u64 {
        self.axes_id
    }

    /// The fingerprint of the robot, group and scene (see [`super::fast::pairs_key`]).
    pub(crate) fn pairs_key(&self) -> u64 {
        self.pairs_key
    }

    /// Places configuration `q`: every body's pose and the centre of its
    /// bounding sphere (once per configuration, not once per pair); no part
    /// placed yet. Err: `q` is malformed (the reason).
    fn place(&self, q: &[f64], b: &mut Buffers) -> Result<(), String> {
        let bodies = self.geometry.bodies();
        b.poses.resize(bodies.len(), Pose::IDENTITY);
        self.body_poses_into(q, &mut b.poses)
            .map_err(|e| e.to_string())?;
        b.centres.clear();
        b.centres.extend(
            bodies
                .iter()
                .zip(b.poses.iter())
                .map(|(body, p)| p.transform_point(body.sphere.center)),
        );
        let parts = self.part_offsets.last().copied().unwrap_or(0);
        let blank = Placed {
            pose: Pose::IDENTITY,
            centre: Vector::ZERO,
            box_pose: Pose::IDENTITY,
        };
        b.placed.resize(parts, blank);
        b.done.clear();
        b.done.resize(bodies.len(), false);
        Ok(())
    }

    /// Runs `f` with this checker's remembered separating axes (this
    /// thread's; see [`AXES`]).
    fn with_axes<R>(&self, f: impl FnOnce(&mut [Vector]) -> R) -> R {
        AXES.with(|store| {
            let mut store = store.borrow_mut();
            let at = match store.iter().position(|(id, _)| *id == self.axes_id) {
                Some(at) => at,
                None => {
                    if store.len() == AXES_CHECKERS {
                        store.pop();
                    }
                    store.push((self.axes_id, vec![Vector::ZERO; self.axis_count]));
                    store.len() - 1
                }
            };
            store[..=at].rotate_right(1);
            let axes = &mut store[0].1;
            axes.resize(self.axis_count, Vector::ZERO);
            f(axes)
        })
    }

    /// Runs `f` on configuration `q` placed ([`ExactChecker::place`]), with
    /// this checker's remembered separating axes. Err: `q` is malformed
    /// (the reason).
    fn with_placement<R>(
        &self,
        q: &[f64],
        f: impl FnOnce(&mut Placement<'_>) -> R,
    ) -> Result<R, String> {
        BODY_POSES.with(|buffers| {
            let mut buffers = buffers.borrow_mut();
            let b = &mut *buffers;
            self.place(q, b)?;
            Ok(self.with_axes(|axes| f(&mut Placement::of(self, b, axes))))
        })
    }

    /// All pairs in contact at `q` (for diagnostics; empty when `q` is malformed).
    pub fn contacts(&self, q: &[f64]) -> Vec<(String, String)> {
        let mut out: Vec<(String, String)> = self.static_contact.iter().cloned().collect();
        let Ok(poses) = self.body_poses(q) else {
            return out;
        };
        let bodies = self.geometry.bodies();
        for &(i, k) in &self.world_pairs {
            if parts_touch(&bodies[i], &poses[i], &self.objects[k], &Pose::IDENTITY) {
                out.push((bodies[i].name.clone(), self.objects[k].name.clone()));
            }
        }
        for &(i, j) in self.self_pairs.iter().chain(&self.rigid_pairs) {
            let pair = (bodies[i].name.clone(), bodies[j].name.clone());
            // (A rigid pair in contact is the static contact already listed.)
            if !out.contains(&pair) && parts_touch(&bodies[i], &poses[i], &bodies[j], &poses[j]) {
                out.push(pair);
            }
        }
        out
    }

    /// Every pair in contact at `q` with its penetration depth (m): how far
    /// the two would have to move apart. For diagnostics (slower than
    /// [`first_contact`](Self::first_contact)); empty when `q` is malformed.
    pub fn penetrations(&self, q: &[f64]) -> Vec<(String, String, f64)> {
        let Ok(poses) = self.body_poses(q) else {
            return Vec::new();
        };
        let bodies = self.geometry.bodies();
        let mut out = Vec::new();
        let fixed = self.static_contact.is_some();
        for (i, b) in bodies.iter().enumerate() {
            for (k, o) in self.objects.iter().enumerate() {
                let checked = self.world_pairs.contains(&(i, k))
                    || (fixed && !self.moving[i] && !self.acm.is_allowed(&b.name, &o.name));
                if checked && let Some(d) = penetration(b, &poses[i], o, &Pose::IDENTITY) {
                    out.push((b.name.clone(), o.name.clone(), d));
                }
            }
        }
        for &(i, j) in self.self_pairs.iter().chain(&self.rigid_pairs) {
            if let Some(d) = penetration(&bodies[i], &poses[i], &bodies[j], &poses[j]) {
                out.push((bodies[i].name.clone(), bodies[j].name.clone(), d));
            }
        }
        out
    }

    /// Why `q` is invalid (length, NaN, limits, contact), or `None` when it is valid.
    pub fn fault(&self, q: &[f64]) -> Option<PathFault> {
        if let Err(e) = arcade_core::error::check_len("configuration", self.chain.dof(), q.len())
            .and_then(|()| arcade_core::error::check_finite("configuration", q))
        {
            return Some(PathFault::Malformed {
                reason: e.to_string(),
            });
        }
        for (j, &v) in self.chain.joints().iter().zip(q) {
            if !j.limits.contains(v) {
                return Some(PathFault::OutOfLimits {
                    joint: j.name.clone(),
                    value: v,
                    lower: j.limits.lower,
                    upper: j.limits.upper,
                });
            }
        }
        self.first_contact(q)
            .map(|(first, second)| PathFault::Contact { first, second })
    }

    /// Whether `q` has one finite value per joint, within the limits, and is collision-free.
    pub fn is_valid(&self, q: &[f64]) -> bool {
        self.fault(q).is_none()
    }

    /// Checks every segment of `path` at joint-space resolution
    /// `resolution_rad`: each segment from `a` to `b` is cut into
    /// `n = ceil(max_k |b_k - a_k| / resolution_rad)` equal steps (so no joint
    /// moves more than the resolution between two checked configurations; the
    /// same number is metres for prismatic joints), and every one of its
    /// [`EdgePoints`] is checked, both ends included: the same configurations
    /// whichever way the segment is run (see [`super`], "Edge sampling").
    /// Joints are interpolated linearly (continuous joints are not wrapped).
    pub fn check_path(&self, path: &[Vec<f64>], resolution_rad: f64) -> Result<(), PathCollision> {
        let malformed = |segment: usize, reason: String| PathCollision {
            segment,
            fraction: 0.0,
            configuration: Vec::new(),
            fault: PathFault::Malformed { reason },
        };
        if !positive(resolution_rad) {
            return Err(malformed(
                0,
                format!("resolution {resolution_rad} must be positive"),
            ));
        }
        let Some(first) = path.first() else {
            return Err(malformed(0, "the path is empty".into()));
        };
        if let Some(fault) = self.fault(first) {
            return Err(PathCollision {
                segment: 0,
                fraction: 0.0,
                configuration: first.clone(),
                fault,
            });
        }
        for (s, w) in path.windows(2).enumerate() {
            self.check_segment(&w[0], &w[1], resolution_rad, false)
                .map_err(|(fraction, configuration, fault)| PathCollision {
                    segment: s,
                    fraction,
                    configuration,
                    fault,
                })?;
        }
        Ok(())
    }

    /// Checks the [`EdgePoints`] of the segment `a -> b`; `a` itself only
    /// when `include_start`. The end `b` first, then the interior from `a`
    /// on (the first fault found is the one nearest `a`).
    fn check_segment(
        &self,
        a: &[f64],
        b: &[f64],
        resolution: f64,
        include_start: bool,
    ) -> Result<(), (f64, Vec<f64>, PathFault)> {
        if let Some(fault) = self.fault(b) {
            return Err((1.0, b.to_vec(), fault));
        }
        if include_start && let Some(fault) = self.fault(a) {
            return Err((0.0, a.to_vec(), fault));
        }
        let Some(edge) = EdgePoints::new(a, b, resolution) else {
            return Err((
                0.0,
                a.to_vec(),
                PathFault::Malformed {
                    reason: format!(
                        "the segment needs more than {MAX_EDGE_STEPS} steps of {resolution} \
                         (or its ends differ in length)"
                    ),
                },
            ));
        };
        let mut q = vec![0.0; a.len()];
        for i in 1..edge.steps() {
            edge.point(i, &mut q);
            if let Some(fault) = self.fault(&q) {
                return Err((edge.fraction(i), q, fault));
            }
        }
        Ok(())
    }

    /// Whether `q` has one finite value per joint of the group, each within
    /// its joint's limits (collisions are not checked).
    pub fn within_limits(&self, q: &[f64]) -> bool {
        q.len() == self.chain.dof()
            && self
                .chain
                .joints()
                .iter()
                .zip(q)
                .all(|(j, &v)| v.is_finite() && j.limits.contains(v))
    }
}

impl StateValidator for ExactChecker {
    fn dof(&self) -> usize {
        self.chain.dof()
    }

    fn is_valid(&self, q: &[f64]) -> bool {
        ExactChecker::is_valid(self, q)
    }

    fn is_motion_valid(&self, a: &[f64], b: &[f64]) -> bool {
        a.len() == b.len()
            && self
                .check_segment(a, b, self.motion_resolution_rad, true)
                .is_ok()
    }

    fn motion_resolution(&self) -> Option<f64> {
        Some(self.motion_resolution_rad)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    use super::*;

    /// Parry's test on every pair of parts, without the culls.
    fn touch_uncull(a: &Body, pose_a: &Pose, b: &Body, pose_b: &Pose) -> bool {
        a.parts.iter().any(|(pa, sa)| {
            b.parts.iter().any(|(pb, sb)| {
                intersection_test(&(*pose_a * *pa), sa.as_ref(), &(*pose_b * *pb), sb.as_ref())
                    .map_or(true, |h| h.intersecting)
            })
        })
    }

    fn random_pose(rng: &mut ChaCha8Rng, spread: f64) -> Pose {
        let mut v = || rng.random_range(-spread..spread);
        let t = Vector::new(v(), v(), v());
        let r = Vector::new(v(), v(), v()) * (3.0 / spread.max(1e-9));
        Pose::from_parts(t, Rotation::from_scaled_axis(r))
    }

    fn random_body(rng: &mut ChaCha8Rng) -> Body {
        let parts = (0..rng.random_range(1..4))
            .map(|_| {
                let kind = rng.random_range(0..4);
                let mut s = || rng.random_range(0.01..0.3);
                let shape = match kind {
                    0 => SharedShape::cuboid(s(), s(), s()),
                    1 => SharedShape::cylinder(s(), s()),
                    2 => SharedShape::ball(s()),
                    _ => {
                        let half = Vector::new(s(), s(), s());
                        let blob: Vec<Vector> = (0..60)
                            .map(|_| {
                                let mut u = || rng.random_range(-1.0..1.0);
                                Vector::new(u(), u(), u()) * half
                            })
                            .collect();
                        SharedShape(std::sync::Arc::new(
                            ClimbingHull::from_points(&blob).unwrap(),
                        ))
                    }
                };
                (random_pose(rng, 0.2), shape, None)
            })
            .collect();
        Body::new("b".into(), 0, parts).unwrap()
    }

    /// A bumpy sheet folded over a box (a non-convex surface of 1 800 triangles).
    fn bumpy_surface() -> (Vec<Vector>, Vec<[u32; 3]>) {
        let n = 31u32;
        let mut points = Vec::new();
        let mut triangles = Vec::new();
        for i in 0..n {
            for j in 0..n {
                let (u, v) = (
                    i as f64 / (n - 1) as f64 - 0.5,
                    j as f64 / (n - 1) as f64 - 0.5,
                );
                let z = 0.04 * (9.0 * u).sin() * (7.0 * v).cos() - 0.3 * u * u;
                points.push(Vector::new(0.6 * u, 0.6 * v, z));
                if i + 1 < n && j + 1 < n {
                    let k = i * n + j;
                    triangles.push([k, k + n, k + 1]);
                    triangles.push([k + 1, k + n, k + n + 1]);
                }
            }
        }
        (points, triangles)
    }

    #[test]
    fn surface_hull_culls_never_change_an_answer() {
        let (points, triangles) = bumpy_surface();
        let (mesh, hull) = surface_part(points.clone(), &triangles, None).unwrap();
        assert!(hull.is_some());
        let surface = Body::new("surface".into(), 0, vec![(Pose::IDENTITY, mesh, hull)]).unwrap();
        let whole = SharedShape::trimesh(points, triangles).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let (mut hits, mut misses) = (0, 0);
        for k in 0..3000 {
            let other = if k % 2 == 0 {
                random_body(&mut rng)
            } else {
                let blob: Vec<Vector> = (0..200)
                    .map(|_| {
                        Vector::new(
                            rng.random_range(-0.08..0.08),
                            rng.random_range(-0.05..0.05),
                            rng.random_range(-0.12..0.12),
                        )
                    })
                    .collect();
                let hull = SharedShape(std::sync::Arc::new(
                    ClimbingHull::from_points(&blob).unwrap(),
                ));
                Body::new("blob".into(), 1, vec![(Pose::IDENTITY, hull, None)]).unwrap()
            };
            let pose = random_pose(&mut rng, 0.35);
            let ours = parts_touch(&surface, &Pose::IDENTITY, &other, &pose);
            let theirs = other.parts.iter().any(|(p, sh)| {
                intersection_test(&Pose::IDENTITY, whole.as_ref(), &(pose * *p), sh.as_ref())
                    .map_or(true, |h| h.intersecting)
            });
            assert_eq!(ours, theirs, "pose {k}");
            if ours { hits += 1 } else { misses += 1 }
        }
        assert!(hits > 300 && misses > 300, "{hits} hits, {misses} misses");
    }

    /// The separating axes remembered from one configuration never change
    /// the answer at the next: bodies of boxes, cylinders, balls and hulls
    /// (and a non-convex surface) walk in small steps through contact, and
    /// each is checked on both sides of bisected contact boundaries right
    /// after the other side primed the axes.
    #[test]
    fn remembered_axes_never_change_an_answer() {
        let (points, triangles) = bumpy_surface();
        let (mesh, hull) = surface_part(points, &triangles, None).unwrap();
        let surface = Body::new("surface".into(), 0, vec![(Pose::IDENTITY, mesh, hull)]).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let (mut touching, mut apart, mut boundary, mut skipped) = (0, 0, 0, 0usize);
        for walk in 0..400 {
            let a = if walk % 4 == 0 {
                surface.clone()
            } else {
                random_body(&mut rng)
            };
            let b = random_body(&mut rng);
            let mut axes = vec![Vector::ZERO; a.parts.len() * b.parts.len()];
            let check = |axes: &mut [Vector], pose_b: &Pose| {
                let (mut placed_a, mut placed_b) = (Vec::new(), Vec::new());
                a.place(&Pose::IDENTITY, &mut placed_a);
                b.place(pose_b, &mut placed_b);
                let ours = shapes_touch(&a, &placed_a, &b, &placed_b, Some(axes));
                assert_eq!(ours, touch_uncull(&a, &Pose::IDENTITY, &b, pose_b));
                ours
            };
            // A straight walk through the middle of `a`, turning as it goes.
            let dir = random_pose(&mut rng, 1.0).translation.normalize_or_zero();
            let spin = random_pose(&mut rng, 1.0).translation.normalize_or_zero() * 0.02;
            let at =
                |s: f64| Pose::from_parts(dir * s, Rotation::from_scaled_axis(spin * (s * 100.0)));
            let mut last = None;
            for step in 0..=240 {
                let s = -0.6 + 0.005 * f64::from(step);
                // How often a remembered axis alone proves a part pair apart.
                let pose_b = at(s);
                for (k, (pa, sa)) in a.parts.iter().enumerate() {
                    for (l, (pb, sb)) in b.parts.iter().enumerate() {
                        let (ca, cb) = (
                            a.part_hulls[k].as_ref().unwrap_or(sa),
                            b.part_hulls[l].as_ref().unwrap_or(sb),
                        );
                        let pos12 = pa.inv_mul(&(pose_b * *pb));
                        let axis = axes[k * b.parts.len() + l];
                        if separated_along(&pos12, ca.as_ref(), cb.as_ref(), axis) {
                            skipped += 1;
                        }
                    }
                }
                let hit = check(&mut axes, &pose_b);
                if hit {
                    touching += 1
                } else {
                    apart += 1
                }
                // A change of answer: bisect it, then check each side just
                // after the other.
                if let Some((s0, h0)) = last
                    && h0 != hit
                {
                    let (mut lo, mut hi) = (s0, s);
                    for _ in 0..60 {
                        let mid = 0.5 * (lo + hi);
                        if touch_uncull(&a, &Pose::IDENTITY, &b, &at(mid)) == h0 {
                            lo = mid;
                        } else {
                            hi = mid;
                        }
                    }
                    for s in [lo, hi, lo, hi, lo] {
                        check(&mut axes, &at(s));
                    }
                    boundary += 1;
                }
                last = Some((s, hit));
            }
        }
        assert!(
            touching > 2000 && apart > 2000 && boundary > 300 && skipped > 1000,
            "{touching} touching, {apart} apart, {boundary} boundaries, {skipped} skipped"
        );
    }

    /// The bounding-volume culls of `parts_touch` only ever skip pairs parry
    /// finds apart: random bodies of boxes, cylinders and balls, at random
    /// poses and at poses bisected to parry's contact boundary.
    #[test]
    fn culls_never_change_an_answer() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let (mut touching, mut apart, mut boundary) = (0, 0, 0);
        for _ in 0..20_000 {
            let (a, b) = (random_body(&mut rng), random_body(&mut rng));
            let pose_a = random_pose(&mut rng, 0.5);
            let pose_b = random_pose(&mut rng, 0.5);
            let hit = touch_uncull(&a, &pose_a, &b, &pose_b);
            assert_eq!(parts_touch(&a, &pose_a, &b, &pose_b), hit);
            if hit {
                touching += 1;
            } else {
                apart += 1;
            }
            // Slide b away along a random direction until it is apart, then
            // bisect to the boundary and compare on both sides of it.
            let d = random_pose(&mut rng, 1.0).translation.normalize_or_zero();
            let at = |s: f64| Pose::from_parts(pose_b.translation + d * s, pose_b.rotation);
            if !hit || touch_uncull(&a, &pose_a, &b, &at(3.0)) {
                continue;
            }
            let (mut lo, mut hi) = (0.0f64, 3.0f64);
            for _ in 0..80 {
                let mid = 0.5 * (lo + hi);
                if touch_uncull(&a, &pose_a, &b, &at(mid)) {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            for s in [lo, hi] {
                assert_eq!(
                    parts_touch(&a, &pose_a, &b, &at(s)),
                    touch_uncull(&a, &pose_a, &b, &at(s)),
                    "at the boundary, offset {s}"
                );
            }
            boundary += 1;
        }
        assert!(
            touching > 200 && apart > 200 && boundary > 200,
            "{touching} {apart} {boundary}"
        );
    }
}
