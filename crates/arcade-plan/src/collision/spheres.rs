//! Sphere models of robot links: the geometry of the fast collision path.
//!
//! Each link's URDF collision shapes are covered by spheres so that **every
//! point of the geometry lies inside some sphere**: a sphere test that finds
//! no contact proves that the exact geometry is free too (the fast checker is
//! conservative). How much the spheres overshoot is chosen by
//! [`SphereOptions::max_overshoot_m`]: no point of the sphere union lies
//! farther than that from the shape it covers. Sphere counts per shape are the
//! smallest of the covers below that meet the bound.
//!
//! - **Box**: a grid of `nx x ny x nz` cells; each cell gets the sphere around
//!   its centre whose radius is half the cell diagonal (it contains the cell).
//!   Overshoot bound: a sphere of radius `rho` centred at `c`, where the box
//!   contains the ball of radius `r_in` around `c`, reaches at most
//!   `rho - r_in` outside the box. The worst cells are the corner cells,
//!   `r_in = min(h)`, so the bound is `|h| - min(h)` with `h` the cell's half
//!   sides. The grid minimising the count under the bound is found by search.
//! - **Cylinder**: a polar grid: `n_z` slices along the axis; each slice has a
//!   centre disk (one sphere on the axis) and `n_r - 1` rings cut into
//!   sectors; each cell's sphere passes through the cell's farthest corner.
//!   Same bound (`rho - r_in`, with `r_in` the ball around the centre inside
//!   the whole cylinder); the ring sector counts are the smallest that meet it.
//! - **Sphere**: itself (overshoot 0).
//! - **Capsule**: its cylinder as above plus the two end spheres.
//! - **Mesh**: the tight cover of `collision::inner_cover` (a greedy set cover
//!   of octree cells by spheres centred inside the shape, each reaching at
//!   most `max_overshoot_m` out of it; the bound is measured from the shape
//!   itself): of the convex hull of its vertices, or, for a closed mesh that
//!   fills less than 90 % of its hull (the exact checker tests such a mesh as
//!   its triangle surface, see [`cover_mesh_file`]), of the solid the mesh
//!   encloses, which contains that surface. A flat mesh (no hull volume) gets
//!   the box cover of its vertices. Mesh covers are cached per process.
//!   ARCADE's embedded Fetch has primitives only.
//!
//! [`SphereModel::coverage`] reports, per link, the geometry volume, the
//! sphere-union volume (Monte Carlo) and the overshoot bound.
//!
//! [`SphereModel::shrunk`] makes a cheaper model that is **not** a cover:
//! every sphere of a coarser cover shrunk about its centre, so that the
//! union lies within the cover and every point of the geometry within the
//! shrink of the union. The planner's lazy plans grow their trees with it
//! first (`World::approximate_spheres`) and check the path they find with
//! the covering model and the exact checker.
//!
//! Each link also gets a few **inscribed spheres** ([`LinkSpheres::inner`]):
//! spheres inside the solid the exact checker tests (a primitive, a mesh's
//! convex hull), at least [`INNER_MARGIN_M`] from its boundary, so that an
//! obstacle meeting one of them certainly meets the exact shape, and the
//! fast checker can report such a contact without asking the exact one
//! (most configurations a planner's trees reach into obstacles are deep in
//! contact). Shapes the exact checker tests as a triangle surface (closed
//! non-convex meshes), and meshes given by their vertices alone, get none.
//! They are picked greedily, largest first, from the centres of a grid over
//! the shape's box, with their depth from the exact signed distance (the face
//! planes of a hull).

use arcade_core::Robot;
use arcade_core::robot::Geometry;
use arcade_core::scene::TriangleMesh;
use arcade_core::transform::Transform;
use nalgebra::Vector3;
use parry3d_f64::math::{Pose, Vector};
use parry3d_f64::query::PointQuery;
use parry3d_f64::shape::{ConvexPolyhedron, Shape, TriMesh, TriMeshFlags};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use thiserror::Error;

/// Errors of sphere-model generation.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum SphereError {
    /// An option is out of range.
    #[error("invalid sphere option {name} = {value}: {reason}")]
    InvalidOption {
        /// Option name.
        name: &'static str,
        /// Its value.
        value: f64,
        /// What is wrong.
        reason: &'static str,
    },
    /// A shape has a non-finite or negative dimension.
    #[error("invalid collision geometry of link '{link}': {reason}")]
    InvalidGeometry {
        /// Link name.
        link: String,
        /// What is wrong.
        reason: String,
    },
    /// No cover within the sphere budget meets the overshoot bound.
    #[error(
        "cannot cover a shape of link '{link}' within {max_spheres} spheres at max overshoot {max_overshoot_m} m (raise max_overshoot_m or max_spheres_per_shape)"
    )]
    TooManySpheres {
        /// Link name.
        link: String,
        /// The overshoot bound asked for.
        max_overshoot_m: f64,
        /// The sphere budget per shape.
        max_spheres: usize,
    },
    /// A mesh's vertices could not be obtained.
    #[error("no vertices for mesh '{uri}' of link '{link}': {reason}")]
    MeshVertices {
        /// Link name.
        link: String,
        /// Mesh URI as written in the URDF.
        uri: String,
        /// Why.
        reason: String,
    },
}

/// A sphere (metres).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sphere {
    /// Centre.
    pub center: [f64; 3],
    /// Radius.
    pub radius: f64,
}

impl Sphere {
    /// Whether the point lies inside or on the sphere.
    pub fn contains(&self, p: [f64; 3]) -> bool {
        dist2(self.center, p) <= self.radius * self.radius
    }
}

/// The least radius a sphere of [`SphereModel::shrunk`] is shrunk to (m).
pub const MIN_SHRUNK_RADIUS_M: f64 = 1e-3;

/// A mesh loader: the vertices (m, before the URDF `scale`) of a mesh geometry.
pub type MeshLoader = dyn Fn(&Geometry) -> Result<Vec<[f64; 3]>, String>;

/// Options of sphere-model generation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SphereOptions {
    /// Largest distance (m) by which the sphere union of a primitive (box,
    /// cylinder, capsule) may reach outside it (an upper bound; see the
    /// module docs).
    pub max_overshoot_m: f64,
    /// The same bound for meshes, whose tight covers (`collision::inner_cover`)
    /// place large spheres deep inside and small ones only near the surface,
    /// so they reach a finer bound with fewer spheres than a grid (a grid at
    /// 1 cm exceeds the sphere budget on the embedded Fetch's base box).
    pub mesh_overshoot_m: f64,
    /// Upper bound on the spheres of one shape.
    pub max_spheres_per_shape: usize,
}

impl Default for SphereOptions {
    /// 2 cm overshoot for primitives, 1 cm for meshes, at most 4096 spheres
    /// per shape.
    fn default() -> Self {
        Self {
            max_overshoot_m: 0.02,
            mesh_overshoot_m: 0.01,
            max_spheres_per_shape: 4096,
        }
    }
}

/// Spheres covering one shape, in the shape's frame.
#[derive(Clone, Debug, PartialEq)]
pub struct ShapeCover {
    /// The spheres.
    pub spheres: Vec<Sphere>,
    /// Spheres inside the shape as the exact checker tests it, at least
    /// [`INNER_MARGIN_M`] from its boundary (see the module docs); empty
    /// where that is not known.
    pub inner: Vec<Sphere>,
    /// Upper bound (m) on how far the union reaches outside the shape.
    pub overshoot_bound_m: f64,
    /// Volume of the shape (m^3).
    pub volume_m3: f64,
}

/// The spheres of one link, in the link frame.
#[derive(Clone, Debug, PartialEq)]
pub struct LinkSpheres {
    /// Link name.
    pub link: String,
    /// Spheres covering all collision shapes of the link.
    pub spheres: Vec<Sphere>,
    /// Inscribed spheres of the link's shapes ([`ShapeCover::inner`]): an
    /// obstacle that meets one meets the link's exact geometry.
    pub inner: Vec<Sphere>,
    /// Bounding sphere of [`Self::spheres`] (`None` for a link without collision geometry).
    pub bound: Option<Sphere>,
    /// Largest overshoot bound of the link's shapes (m).
    pub overshoot_bound_m: f64,
    /// Sum of the volumes of the link's shapes (m^3; overlaps counted twice).
    pub geometry_volume_m3: f64,
}

/// How conservative a link's spheres are.
#[derive(Clone, Debug, PartialEq)]
pub struct LinkCoverage {
    /// Link name.
    pub link: String,
    /// Number of spheres.
    pub spheres: usize,
    /// Volume of the collision geometry (m^3), estimated by the same Monte Carlo samples.
    pub geometry_volume_m3: f64,
    /// Volume of the sphere union (m^3), Monte Carlo estimate.
    pub union_volume_m3: f64,
    /// Fraction of the samples inside the geometry that no sphere covers (0 for a correct cover).
    pub uncovered_fraction: f64,
    /// Upper bound on the overshoot (m).
    pub overshoot_bound_m: f64,
}

/// Sphere models of all links of a robot (indexed like [`Robot::links`]).
#[derive(Clone, Debug, PartialEq)]
pub struct SphereModel {
    /// One entry per robot link, in [`Robot::links`] order.
    pub links: Vec<LinkSpheres>,
    /// The options the model was made with.
    pub options: SphereOptions,
}

impl SphereModel {
    /// Covers every link's collision geometry. Meshes are read from their
    /// resolved files (binary or ASCII STL; an unresolved `package://` URI or
    /// another format is an error) and covered the way the exact checker
    /// treats them: a mesh that fills at least 90 % of its convex hull (or is
    /// not closed) by the spheres that meet its hull, a closed mesh that fills
    /// less (not convex, such as Fetch's official base and torso) by the
    /// spheres that meet its triangle surface, which is what the exact
    /// checker tests against such a mesh (see [`super::exact`]).
    pub fn from_robot(robot: &Robot, options: &SphereOptions) -> Result<Self, SphereError> {
        check_options(options)?;
        Self::build(robot, options, &mut |link, geometry| match geometry {
            Geometry::Mesh { uri, path, scale } => {
                let err = |reason: String| SphereError::MeshVertices {
                    link: link.to_owned(),
                    uri: uri.clone(),
                    reason,
                };
                let Some(path) = path else {
                    return Err(err(
                        "the mesh could not be resolved (give its package directory)".to_owned(),
                    ));
                };
                let mesh = TriangleMesh::from_stl_file(path).map_err(|e| err(e.to_string()))?;
                cover_mesh_file(link, &mesh, *scale, options)
            }
            g => cover_geometry(link, g, options),
        })
    }

    /// Covers every link's collision geometry; `mesh_vertices` returns the
    /// vertices (m, before the URDF `scale`) of a mesh geometry.
    pub fn from_robot_with_meshes(
        robot: &Robot,
        options: &SphereOptions,
        mesh_vertices: &MeshLoader,
    ) -> Result<Self, SphereError> {
        check_options(options)?;
        Self::build(robot, options, &mut |link, geometry| match geometry {
            Geometry::Mesh { uri, scale, .. } => {
                let verts =
                    mesh_vertices(geometry).map_err(|reason| SphereError::MeshVertices {
                        link: link.to_owned(),
                        uri: uri.clone(),
                        reason,
                    })?;
                cover_mesh(link, &verts, *scale, options)
            }
            g => cover_geometry(link, g, options),
        })
    }

    /// The model with `cover(link, geometry)` for each collision shape.
    fn build(
        robot: &Robot,
        options: &SphereOptions,
        cover: &mut dyn FnMut(&str, &Geometry) -> Result<ShapeCover, SphereError>,
    ) -> Result<Self, SphereError> {
        let mut links = Vec::with_capacity(robot.links.len());
        for link in &robot.links {
            let mut spheres = Vec::new();
            let mut inner = Vec::new();
            let mut overshoot = 0.0f64;
            let mut volume = 0.0;
            for shape in &link.collision {
                let cover = cover(&link.name, &shape.geometry)?;
                overshoot = overshoot.max(cover.overshoot_bound_m);
                volume += cover.volume_m3;
                spheres.extend(
                    cover
                        .spheres
                        .iter()
                        .map(|s| transform_sphere(&shape.origin, s)),
                );
                inner.extend(
                    cover
                        .inner
                        .iter()
                        .map(|s| transform_sphere(&shape.origin, s)),
                );
            }
            let bound = bounding_sphere(&spheres);
            links.push(LinkSpheres {
                link: link.name.clone(),
                spheres,
                inner,
                bound,
                overshoot_bound_m: overshoot,
                geometry_volume_m3: volume,
            });
        }
        Ok(Self {
            links,
            options: *options,
        })
    }

    /// This model with every sphere shrunk by `shrink_m` about its centre,
    /// to no less than [`MIN_SHRUNK_RADIUS_M`] (or the sphere's own radius
    /// where that is smaller): a cheaper model that is **not
    /// conservative**. Made from a coarser cover (e.g. 2 cm of overshoot
    /// where the planner's model has 1 cm) it has far fewer spheres, and
    /// its boundary lies near the geometry's on both sides:
    ///
    /// - every shrunk sphere lies inside the sphere it came from, so the
    ///   union lies inside this model's, and reaches at most this model's
    ///   overshoot bound out of the geometry (kept as
    ///   [`LinkSpheres::overshoot_bound_m`]; a sphere shrunk by the full
    ///   `shrink_m` reaches that much less);
    /// - every point of the geometry lies within `shrink_m` of the union (it
    ///   lies in some sphere of this model, whose shrunk sphere has the same
    ///   centre and a radius at most `shrink_m` smaller).
    ///
    /// A checker built from it may pass a configuration whose exact
    /// geometry touches something within `shrink_m`: it is meant for the
    /// first stage of lazy plans (`World::approximate_spheres`), whose path
    /// the conservative model and the exact checker then check. The
    /// inscribed spheres ([`LinkSpheres::inner`]) stay as they are.
    /// Errors: a negative or non-finite `shrink_m`.
    pub fn shrunk(&self, shrink_m: f64) -> Result<Self, SphereError> {
        if !(shrink_m >= 0.0 && shrink_m.is_finite()) {
            return Err(SphereError::InvalidOption {
                name: "shrink_m",
                value: shrink_m,
                reason: "must be non-negative and finite",
            });
        }
        let mut model = self.clone();
        for link in &mut model.links {
            for s in &mut link.spheres {
                s.radius = (s.radius - shrink_m).max(s.radius.min(MIN_SHRUNK_RADIUS_M));
            }
            link.bound = bounding_sphere(&link.spheres);
        }
        Ok(model)
    }

    /// Total number of spheres.
    pub fn sphere_count(&self) -> usize {
        self.links.iter().map(|l| l.spheres.len()).sum()
    }

    /// Per link with geometry: sphere count, geometry and sphere-union volumes
    /// (Monte Carlo, `samples` points per link in the box around the spheres,
    /// seeded), the fraction of geometry samples left uncovered (must be 0)
    /// and the overshoot bound. Mesh shapes count as their vertices' box.
    pub fn coverage(&self, robot: &Robot, samples: usize, seed: u64) -> Vec<LinkCoverage> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut out = Vec::new();
        for (li, ls) in self.links.iter().enumerate() {
            let (Some(link), false) = (robot.links.get(li), ls.spheres.is_empty()) else {
                continue;
            };
            let mut lo = [f64::INFINITY; 3];
            let mut hi = [f64::NEG_INFINITY; 3];
            for s in &ls.spheres {
                for k in 0..3 {
                    lo[k] = lo[k].min(s.center[k] - s.radius);
                    hi[k] = hi[k].max(s.center[k] + s.radius);
                }
            }
            let box_volume = (hi[0] - lo[0]) * (hi[1] - lo[1]) * (hi[2] - lo[2]);
            let (mut in_union, mut in_geom, mut uncovered) = (0usize, 0usize, 0usize);
            for _ in 0..samples {
                let p = [
                    rng.random_range(lo[0]..=hi[0]),
                    rng.random_range(lo[1]..=hi[1]),
                    rng.random_range(lo[2]..=hi[2]),
                ];
                let covered = ls.spheres.iter().any(|s| s.contains(p));
                let inside = link
                    .collision
                    .iter()
                    .any(|sh| point_in_geometry(&sh.origin, &sh.geometry, p));
                in_union += usize::from(covered);
                in_geom += usize::from(inside);
                uncovered += usize::from(inside && !covered);
            }
            let n = samples.max(1) as f64;
            out.push(LinkCoverage {
                link: ls.link.clone(),
                spheres: ls.spheres.len(),
                geometry_volume_m3: box_volume * in_geom as f64 / n,
                union_volume_m3: box_volume * in_union as f64 / n,
                uncovered_fraction: if in_geom == 0 {
                    0.0
                } else {
                    uncovered as f64 / in_geom as f64
                },
                overshoot_bound_m: ls.overshoot_bound_m,
            });
        }
        out
    }
}

fn check_options(o: &SphereOptions) -> Result<(), SphereError> {
    if !(o.max_overshoot_m > 0.0) || !o.max_overshoot_m.is_finite() {
        return Err(SphereError::InvalidOption {
            name: "max_overshoot_m",
            value: o.max_overshoot_m,
            reason: "must be positive and finite",
        });
    }
    if !(o.mesh_overshoot_m > 0.0) || !o.mesh_overshoot_m.is_finite() {
        return Err(SphereError::InvalidOption {
            name: "mesh_overshoot_m",
            value: o.mesh_overshoot_m,
            reason: "must be positive and finite",
        });
    }
    if o.max_spheres_per_shape == 0 {
        return Err(SphereError::InvalidOption {
            name: "max_spheres_per_shape",
            value: 0.0,
            reason: "must be at least 1",
        });
    }
    Ok(())
}

fn dist2(a: [f64; 3], b: [f64; 3]) -> f64 {
    (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)
}

fn transform_sphere(link_from_shape: &Transform, s: &Sphere) -> Sphere {
    let c = link_from_shape.transform_point(&Vector3::from(s.center));
    Sphere {
        center: [c.x, c.y, c.z],
        radius: s.radius,
    }
}

/// A sphere containing all `spheres` (centre: middle of their bounding box).
pub fn bounding_sphere(spheres: &[Sphere]) -> Option<Sphere> {
    if spheres.is_empty() {
        return None;
    }
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for s in spheres {
        for k in 0..3 {
            lo[k] = lo[k].min(s.center[k] - s.radius);
            hi[k] = hi[k].max(s.center[k] + s.radius);
        }
    }
    let c = [
        0.5 * (lo[0] + hi[0]),
        0.5 * (lo[1] + hi[1]),
        0.5 * (lo[2] + hi[2]),
    ];
    let r = spheres
        .iter()
        .map(|s| dist2(c, s.center).sqrt() + s.radius)
        .fold(0.0f64, f64::max);
    Some(Sphere {
        center: c,
        radius: r,
    })
}

/// Whether point `p` (link frame) lies inside `geometry` placed at `link_from_shape`
/// (meshes: never; their cover is checked against their vertices' box by the tests).
pub fn point_in_geometry(link_from_shape: &Transform, geometry: &Geometry, p: [f64; 3]) -> bool {
    let local = link_from_shape.inverse().transform_point(&Vector3::from(p));
    match *geometry {
        Geometry::Box { size } => {
            local.x.abs() <= 0.5 * size[0]
                && local.y.abs() <= 0.5 * size[1]
                && local.z.abs() <= 0.5 * size[2]
        }
        Geometry::Cylinder { radius, length } => {
            local.z.abs() <= 0.5 * length && local.x.hypot(local.y) <= radius
        }
        Geometry::Sphere { radius } => local.norm() <= radius,
        Geometry::Capsule { radius, length } => {
            let z = local.z.clamp(-0.5 * length, 0.5 * length);
            (local - Vector3::new(0.0, 0.0, z)).norm() <= radius
        }
        Geometry::Mesh { .. } => false,
    }
}

fn positive(link: &str, what: &str, v: f64) -> Result<f64, SphereError> {
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(SphereError::InvalidGeometry {
            link: link.to_owned(),
            reason: format!("{what} = {v}"),
        })
    }
}

/// Covers one primitive geometry (in its own frame). `link` names it in errors.
/// Meshes are an error here (see [`SphereModel::from_robot`], which reads them).
pub fn cover_geometry(
    link: &str,
    geometry: &Geometry,
    options: &SphereOptions,
) -> Result<ShapeCover, SphereError> {
    check_options(options)?;
    match *geometry {
        Geometry::Box { size } => {
            let h = [
                0.5 * positive(link, "box size x", size[0])?,
                0.5 * positive(link, "box size y", size[1])?,
                0.5 * positive(link, "box size z", size[2])?,
            ];
            let mut cover = cover_box(link, [0.0; 3], h, options)?;
            cover.inner = inscribed_spheres(
                &|p| (0..3).map(|k| p[k].abs() - h[k]).fold(f64::MIN, f64::max),
                [-h[0], -h[1], -h[2]],
                h,
            );
            Ok(cover)
        }
        Geometry::Cylinder { radius, length } => {
            let r = positive(link, "cylinder radius", radius)?;
            let l = positive(link, "cylinder length", length)?;
            let mut cover = cover_cylinder(link, r, 0.5 * l, options)?;
            cover.inner = inscribed_spheres(
                &|p| (p[0].hypot(p[1]) - r).max(p[2].abs() - 0.5 * l),
                [-r, -r, -0.5 * l],
                [r, r, 0.5 * l],
            );
            Ok(cover)
        }
        Geometry::Sphere { radius } => {
            let r = positive(link, "sphere radius", radius)?;
            let sphere = Sphere {
                center: [0.0; 3],
                radius: r,
            };
            Ok(ShapeCover {
                spheres: vec![sphere],
                inner: inscribed_spheres(
                    &|p| (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt() - r,
                    [-r; 3],
                    [r; 3],
                ),
                overshoot_bound_m: 0.0,
                volume_m3: 4.0 / 3.0 * std::f64::consts::PI * r.powi(3),
            })
        }
        Geometry::Capsule { radius, length } => {
            let r = positive(link, "capsule radius", radius)?;
            let l = positive(link, "capsule length", length)?;
            let mut cover = cover_cylinder(link, r, 0.5 * l, options)?;
            let hl = 0.5 * l;
            cover.inner = inscribed_spheres(
                &|p| {
                    let z = p[2].clamp(-hl, hl);
                    (p[0] * p[0] + p[1] * p[1] + (p[2] - z) * (p[2] - z)).sqrt() - r
                },
                [-r, -r, -hl - r],
                [r, r, hl + r],
            );
            for z in [-0.5 * l, 0.5 * l] {
                cover.spheres.push(Sphere {
                    center: [0.0, 0.0, z],
                    radius: r,
                });
            }
            cover.volume_m3 += 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
            Ok(cover)
        }
        Geometry::Mesh { ref uri, .. } => Err(SphereError::MeshVertices {
            link: link.to_owned(),
            uri: uri.clone(),
            reason: "cover_geometry takes primitives; meshes need their vertices".to_owned(),
        }),
    }
}

/// Covers a mesh by its vertices: the tight cover of their convex hull
/// (see `collision::inner_cover`: every point of the hull covered, no point of
/// the union farther than [`SphereOptions::max_overshoot_m`] from it). A
/// degenerate hull (a flat mesh) gets the grid cover of the box its vertices
/// span.
pub fn cover_mesh(
    link: &str,
    vertices: &[[f64; 3]],
    scale: [f64; 3],
    options: &SphereOptions,
) -> Result<ShapeCover, SphereError> {
    check_options(options)?;
    let (lo, hi) = mesh_box(link, vertices, scale)?;
    let points = scaled_points(vertices, scale);
    let key = (
        format!("vertices:{:x}", vertices_hash(&points)),
        vertices.len() as u64,
        0,
        scale.map(f64::to_bits),
        options.mesh_overshoot_m.to_bits(),
        options.max_spheres_per_shape,
    );
    // Without the triangles it is not known whether the exact checker tests
    // the hull or the surface: no inscribed spheres.
    super::inner_cover::cached(key, || match ConvexPolyhedron::from_convex_hull(&points) {
        Some(hull) => cover_hull(link, &hull, lo, hi, options).map(|c| ShapeCover {
            inner: Vec::new(),
            ..c
        }),
        None => box_cover(link, lo, hi, options),
    })
}

/// Covers a mesh read from its file the way the exact checker sees it: a
/// closed mesh that fills less than 90 % of its hull (tested by the exact
/// checker as its triangle surface) by the tight cover of the solid it
/// encloses (which contains the surface), any other by that of its hull
/// ([`cover_mesh`]). Covers are cached per process by content (the scaled
/// vertices' bits and the triangle count), scale and options.
pub fn cover_mesh_file(
    link: &str,
    mesh: &TriangleMesh,
    scale: [f64; 3],
    options: &SphereOptions,
) -> Result<ShapeCover, SphereError> {
    check_options(options)?;
    let (lo, hi) = mesh_box(link, &mesh.vertices, scale)?;
    let points = scaled_points(&mesh.vertices, scale);
    let key = (
        format!("mesh:{:x}:{}", vertices_hash(&points), mesh.triangles.len()),
        mesh.vertices.len() as u64,
        1,
        scale.map(f64::to_bits),
        options.mesh_overshoot_m.to_bits(),
        options.max_spheres_per_shape,
    );
    super::inner_cover::cached(key, || {
        let Some(hull) = ConvexPolyhedron::from_convex_hull(&points) else {
            return box_cover(link, lo, hi, options);
        };
        let hull_volume = hull.mass_properties(1.0).mass();
        let closed = super::exact::closed_mesh_volume(&points, &mesh.triangles)
            .filter(|&v| v < super::exact::NON_CONVEX_FILL * hull_volume);
        let Some(volume) = closed else {
            return cover_hull(link, &hull, lo, hi, options);
        };
        // Outward triangles (positive signed volume) for the inside test.
        let six_v: f64 = mesh
            .triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| points[i as usize]);
                a.dot(b.cross(c))
            })
            .sum();
        let triangles: Vec<[u32; 3]> = if six_v < 0.0 {
            mesh.triangles.iter().map(|t| [t[0], t[2], t[1]]).collect()
        } else {
            mesh.triangles.clone()
        };
        match TriMesh::with_flags(points.clone(), triangles, TriMeshFlags::ORIENTED) {
            Ok(surface) => {
                let at = Pose::identity();
                let sd = |p: [f64; 3]| {
                    let x = Vector::new(p[0], p[1], p[2]);
                    let proj = surface.project_point(&at, x, false);
                    let d = (proj.point - x).length();
                    if proj.is_inside { -d } else { d }
                };
                solid_cover(link, &sd, &sd, lo, hi, volume, options)
            }
            Err(_) => cover_hull(link, &hull, lo, hi, options),
        }
    })
}

/// The tight cover of a convex hull: depth from the face planes inside,
/// parry's distance outside.
fn cover_hull(
    link: &str,
    hull: &ConvexPolyhedron,
    lo: [f64; 3],
    hi: [f64; 3],
    options: &SphereOptions,
) -> Result<ShapeCover, SphereError> {
    let points = hull.points();
    let adjacent = hull.vertices_adj_to_face();
    let planes: Vec<(Vector, f64)> = hull
        .faces()
        .iter()
        .filter_map(|f| {
            let v = points.get(*adjacent.get(f.first_vertex_or_edge as usize)? as usize)?;
            Some((f.normal, f.normal.dot(*v)))
        })
        .collect();
    let at = Pose::identity();
    // The largest face-plane distance: the depth inside, a lower bound outside.
    let planar = |p: [f64; 3]| {
        let x = Vector::new(p[0], p[1], p[2]);
        planes
            .iter()
            .map(|(n, d)| n.dot(x) - d)
            .fold(f64::NEG_INFINITY, f64::max)
    };
    let sd = |p: [f64; 3]| {
        let phi = planar(p);
        if phi <= 0.0 {
            phi
        } else {
            hull.distance_to_point(&at, Vector::new(p[0], p[1], p[2]), true)
        }
    };
    let volume = hull.mass_properties(1.0).mass();
    let cover = solid_cover(link, &sd, &planar, lo, hi, volume, options)?;
    Ok(ShapeCover {
        inner: inscribed_spheres(&planar, lo, hi),
        ..cover
    })
}

/// How far inside its shape an inscribed sphere stays (m): the slack for the
/// fast checker's single-precision placement.
pub const INNER_MARGIN_M: f64 = 1e-3;
/// Inscribed spheres per shape, at most.
const INNER_PER_SHAPE: usize = 8;
/// Grid points per axis of the candidate centres.
const INNER_GRID: usize = 8;
/// Smallest inscribed radius kept (m, after the margin).
const INNER_MIN_RADIUS_M: f64 = 2e-3;

/// Up to [`INNER_PER_SHAPE`] spheres inside the convex solid with signed
/// distance `sd` (negative inside, exact there) in the box `lo..hi`, each
/// [`INNER_MARGIN_M`] short of the boundary: grid cell centres, largest
/// first (ties to the lower index), each new one at least three quarters of
/// the larger radius from those taken.
fn inscribed_spheres(sd: &dyn Fn([f64; 3]) -> f64, lo: [f64; 3], hi: [f64; 3]) -> Vec<Sphere> {
    let n = INNER_GRID;
    let at = |i: usize, k: usize| lo[k] + (hi[k] - lo[k]) * (i as f64 + 0.5) / n as f64;
    let mut candidates: Vec<Sphere> = Vec::with_capacity(n * n * n + 1);
    let centre = [0, 1, 2].map(|k| 0.5 * (lo[k] + hi[k]));
    for c in std::iter::once(centre)
        .chain((0..n * n * n).map(|i| [at(i / (n * n), 0), at(i / n % n, 1), at(i % n, 2)]))
    {
        let radius = -sd(c) - INNER_MARGIN_M;
        if radius.is_finite() && radius >= INNER_MIN_RADIUS_M {
            candidates.push(Sphere { center: c, radius });
        }
    }
    // Stable: equal radii keep the grid order.
    candidates.sort_by(|a, b| b.radius.total_cmp(&a.radius));
    let mut taken: Vec<Sphere> = Vec::with_capacity(INNER_PER_SHAPE);
    for c in candidates {
        if taken.len() == INNER_PER_SHAPE {
            break;
        }
        let apart = taken.iter().all(|t| {
            let d = 0.75 * t.radius.max(c.radius);
            dist2(t.center, c.center) >= d * d
        });
        if apart {
            taken.push(c);
        }
    }
    taken
}

fn solid_cover(
    link: &str,
    sd: &dyn Fn([f64; 3]) -> f64,
    bound: &dyn Fn([f64; 3]) -> f64,
    lo: [f64; 3],
    hi: [f64; 3],
    volume: f64,
    options: &SphereOptions,
) -> Result<ShapeCover, SphereError> {
    super::inner_cover::cover_solid(
        sd,
        bound,
        lo,
        hi,
        options.mesh_overshoot_m,
        options.max_spheres_per_shape,
        volume,
    )
    .map_err(|_| SphereError::TooManySpheres {
        link: link.to_owned(),
        max_overshoot_m: options.mesh_overshoot_m,
        max_spheres: options.max_spheres_per_shape,
    })
}

/// The grid cover of the box `lo..hi`.
fn box_cover(
    link: &str,
    lo: [f64; 3],
    hi: [f64; 3],
    options: &SphereOptions,
) -> Result<ShapeCover, SphereError> {
    let c = [0, 1, 2].map(|k| 0.5 * (lo[k] + hi[k]));
    let h = [0, 1, 2].map(|k| 0.5 * (hi[k] - lo[k]));
    cover_box(link, c, h, options)
}

/// A hash of the points' bits (the cache key of a vertex cloud).
fn vertices_hash(points: &[Vector]) -> u64 {
    use std::hash::{Hash, Hasher};
    let mut h = std::collections::hash_map::DefaultHasher::new();
    for p in points {
        [p.x, p.y, p.z].map(f64::to_bits).hash(&mut h);
    }
    h.finish()
}

/// The box spanned by the scaled `vertices`.
fn mesh_box(
    link: &str,
    vertices: &[[f64; 3]],
    scale: [f64; 3],
) -> Result<([f64; 3], [f64; 3]), SphereError> {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for v in vertices {
        for k in 0..3 {
            let x = v[k] * scale[k];
            if !x.is_finite() {
                return Err(SphereError::InvalidGeometry {
                    link: link.to_owned(),
                    reason: format!("non-finite mesh vertex {v:?}"),
                });
            }
            lo[k] = lo[k].min(x);
            hi[k] = hi[k].max(x);
        }
    }
    if vertices.is_empty() {
        return Err(SphereError::InvalidGeometry {
            link: link.to_owned(),
            reason: "mesh without vertices".to_owned(),
        });
    }
    Ok((lo, hi))
}

fn scaled_points(vertices: &[[f64; 3]], scale: [f64; 3]) -> Vec<Vector> {
    vertices
        .iter()
        .map(|v| Vector::new(v[0] * scale[0], v[1] * scale[1], v[2] * scale[2]))
        .collect()
}

/// Grid cover of the box with half sides `h` centred at `c`.
fn cover_box(
    link: &str,
    c: [f64; 3],
    h: [f64; 3],
    options: &SphereOptions,
) -> Result<ShapeCover, SphereError> {
    let delta = options.max_overshoot_m;
    let budget = options.max_spheres_per_shape;
    // Bound for grid n: |h/n| - min(h/n).
    let bound = |n: [usize; 3]| {
        let cell = [h[0] / n[0] as f64, h[1] / n[1] as f64, h[2] / n[2] as f64];
        let rho = (cell[0] * cell[0] + cell[1] * cell[1] + cell[2] * cell[2]).sqrt();
        rho - cell[0].min(cell[1]).min(cell[2])
    };
    let mut best: Option<([usize; 3], f64)> = None;
    let cap = budget.min(4096);
    for nx in 1..=cap {
        if nx > budget {
            break;
        }
        for ny in 1..=cap / nx {
            for nz in 1..=cap / (nx * ny) {
                let count = nx * ny * nz;
                if best.is_some_and(|(b, _)| b[0] * b[1] * b[2] <= count) {
                    break;
                }
                let b = bound([nx, ny, nz]);
                if b <= delta {
                    best = Some(([nx, ny, nz], b));
                    break;
                }
            }
        }
    }
    let Some((n, b)) = best else {
        return Err(SphereError::TooManySpheres {
            link: link.to_owned(),
            max_overshoot_m: delta,
            max_spheres: budget,
        });
    };
    let cell = [h[0] / n[0] as f64, h[1] / n[1] as f64, h[2] / n[2] as f64];
    let rho = (cell[0] * cell[0] + cell[1] * cell[1] + cell[2] * cell[2]).sqrt();
    let mut spheres = Vec::with_capacity(n[0] * n[1] * n[2]);
    for i in 0..n[0] {
        for j in 0..n[1] {
            for k in 0..n[2] {
                spheres.push(Sphere {
                    center: [
                        c[0] - h[0] + (2 * i + 1) as f64 * cell[0],
                        c[1] - h[1] + (2 * j + 1) as f64 * cell[1],
                        c[2] - h[2] + (2 * k + 1) as f64 * cell[2],
                    ],
                    radius: rho,
                });
            }
        }
    }
    Ok(ShapeCover {
        spheres,
        inner: Vec::new(),
        overshoot_bound_m: b.max(0.0),
        volume_m3: 8.0 * h[0] * h[1] * h[2],
    })
}

/// One ring of a cylinder slice: radial range and sector count (0: the centre disk).
#[derive(Clone, Copy)]
struct Ring {
    r0: f64,
    r1: f64,
    sectors: usize,
}

/// Radius and centre radius of the sphere of a ring cell (slice half height `hz`).
fn ring_sphere(ring: Ring, hz: f64) -> (f64, f64) {
    if ring.sectors == 0 {
        return ((ring.r1 * ring.r1 + hz * hz).sqrt(), 0.0);
    }
    let rc = 0.5 * (ring.r0 + ring.r1);
    let half = std::f64::consts::PI / ring.sectors as f64;
    let d2 = |r: f64| rc * rc + r * r - 2.0 * rc * r * half.cos() + hz * hz;
    (d2(ring.r0).max(d2(ring.r1)).max(0.0).sqrt(), rc)
}

/// Overshoot bound of a ring cell sphere in an end slice of a cylinder of radius `r`.
fn ring_bound(ring: Ring, hz: f64, r: f64) -> f64 {
    let (rho, rc) = ring_sphere(ring, hz);
    rho - (r - rc).min(hz)
}

/// Polar-grid cover of the cylinder of radius `r`, half length `hl`, along z.
fn cover_cylinder(
    link: &str,
    r: f64,
    hl: f64,
    options: &SphereOptions,
) -> Result<ShapeCover, SphereError> {
    let delta = options.max_overshoot_m;
    let budget = options.max_spheres_per_shape;
    let mut best: Option<(usize, usize, Vec<Ring>, f64)> = None;
    for nz in 1..=budget.min(512) {
        let hz = hl / nz as f64;
        for nr in 1..=32usize {
            let mut rings = Vec::with_capacity(nr);
            let mut worst = 0.0f64;
            let mut per_slice = 0usize;
            let mut ok = true;
            for k in 0..nr {
                let r0 = r * k as f64 / nr as f64;
                let r1 = r * (k + 1) as f64 / nr as f64;
                let ring = if k == 0 {
                    Ring { r0, r1, sectors: 0 }
                } else {
                    let mut found = None;
                    for sectors in 3..=1024usize {
                        let ring = Ring { r0, r1, sectors };
                        if ring_bound(ring, hz, r) <= delta {
                            found = Some(ring);
                            break;
                        }
                    }
                    match found {
                        Some(ring) => ring,
                        None => {
                            ok = false;
                            break;
                        }
                    }
                };
                let b = ring_bound(ring, hz, r);
                if b > delta {
                    ok = false;
                    break;
                }
                worst = worst.max(b);
                per_slice += ring.sectors.max(1);
                rings.push(ring);
            }
            if !ok {
                continue;
            }
            let total = per_slice * nz;
            if total <= budget && best.as_ref().is_none_or(|(t, _, _, _)| total < *t) {
                best = Some((total, nz, rings, worst));
            }
        }
        if best.as_ref().is_some_and(|(t, _, _, _)| *t <= nz) {
            break;
        }
    }
    let Some((total, nz, rings, worst)) = best else {
        return Err(SphereError::TooManySpheres {
            link: link.to_owned(),
            max_overshoot_m: delta,
            max_spheres: budget,
        });
    };
    let hz = hl / nz as f64;
    let mut spheres = Vec::with_capacity(total);
    for iz in 0..nz {
        let z = -hl + (2 * iz + 1) as f64 * hz;
        for &ring in &rings {
            let (rho, rc) = ring_sphere(ring, hz);
            if ring.sectors == 0 {
                spheres.push(Sphere {
                    center: [0.0, 0.0, z],
                    radius: rho,
                });
                continue;
            }
            for s in 0..ring.sectors {
                let th = (2 * s + 1) as f64 * std::f64::consts::PI / ring.sectors as f64;
                spheres.push(Sphere {
                    center: [rc * th.cos(), rc * th.sin(), z],
                    radius: rho,
                });
            }
        }
    }
    Ok(ShapeCover {
        spheres,
        inner: Vec::new(),
        overshoot_bound_m: worst.max(0.0),
        volume_m3: std::f64::consts::PI * r * r * 2.0 * hl,
    })
}

#[cfg(test)]
#[allow(clippy::expect_used, clippy::unwrap_used)]
mod tests {
    use super::*;

    fn covered(cover: &ShapeCover, g: &Geometry, n: usize) -> bool {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let ext = match *g {
            Geometry::Box { size } => [size[0] / 2.0, size[1] / 2.0, size[2] / 2.0],
            Geometry::Cylinder { radius, length } => [radius, radius, length / 2.0],
            _ => [1.0; 3],
        };
        (0..n).all(|_| {
            let p = [
                rng.random_range(-ext[0]..=ext[0]),
                rng.random_range(-ext[1]..=ext[1]),
                rng.random_range(-ext[2]..=ext[2]),
            ];
            !point_in_geometry(&Transform::IDENTITY, g, p)
                || cover.spheres.iter().any(|s| s.contains(p))
        })
    }

    #[test]
    fn mesh_cover_covers_the_hull_within_the_overshoot_bound() {
        // A slanted slab: a 30 x 4 x 4 cm bar turned by 0.6 rad in the xy plane, as the
        // vertices of its 8 corners (a mesh's vertex cloud), scaled by 1.5 in x.
        let (c, sn) = (0.6f64.cos(), 0.6f64.sin());
        let (u, v, w) = ([c, sn, 0.0], [-sn, c, 0.0], [0.0, 0.0, 1.0]);
        let mut corners = Vec::new();
        for a in [-0.15, 0.15] {
            for b in [-0.02, 0.02] {
                for c in [-0.02, 0.02] {
                    corners.push([0, 1, 2].map(|k| a * u[k] + b * v[k] + c * w[k]));
                }
            }
        }
        let scale = [1.5, 1.0, 1.0];
        let o = SphereOptions {
            max_overshoot_m: 0.005,
            mesh_overshoot_m: 0.005,
            ..SphereOptions::default()
        };
        let cover = cover_mesh("bar", &corners, scale, &o).unwrap();
        // The box cover of the same vertex box, for comparison.
        let scaled: Vec<[f64; 3]> = corners
            .iter()
            .map(|p| [p[0] * scale[0], p[1], p[2]])
            .collect();
        let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
        for p in &scaled {
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        let c = [0, 1, 2].map(|k| 0.5 * (lo[k] + hi[k]));
        let h = [0, 1, 2].map(|k| 0.5 * (hi[k] - lo[k]));
        let full = cover_box("bar", c, h, &o).unwrap();
        assert!(
            cover.spheres.len() * 5 <= full.spheres.len() * 3,
            "{} of {}",
            cover.spheres.len(),
            full.spheres.len()
        );
        // Every point of the (scaled) bar, sampled as convex combinations of its corners,
        // lies in a kept sphere.
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for _ in 0..20_000 {
            let (a, b, cc) = (
                rng.random_range(-0.15..=0.15),
                rng.random_range(-0.02..=0.02),
                rng.random_range(-0.02..=0.02),
            );
            let p = [0, 1, 2].map(|k| (a * u[k] + b * v[k] + cc * w[k]) * scale[k]);
            assert!(cover.spheres.iter().any(|s| s.contains(p)), "{p:?}");
        }
        // No point of the union is farther than the bound from the (scaled) bar: its hull,
        // measured by parry.
        assert!(cover.overshoot_bound_m <= o.mesh_overshoot_m + 1e-9);
        let points: Vec<Vector> = scaled
            .iter()
            .map(|p| Vector::new(p[0], p[1], p[2]))
            .collect();
        let hull = ConvexPolyhedron::from_convex_hull(&points).unwrap();
        for s in &cover.spheres {
            for _ in 0..50 {
                let d = [0; 3].map(|_| rng.random_range(-1.0..=1.0f64));
                let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt().max(1e-9);
                let p = Vector::new(
                    s.center[0] + s.radius * d[0] / n,
                    s.center[1] + s.radius * d[1] / n,
                    s.center[2] + s.radius * d[2] / n,
                );
                let gap = hull.distance_to_point(&Pose::identity(), p, true);
                assert!(gap <= o.mesh_overshoot_m + 1e-6, "{gap} m out at {p:?}");
            }
        }
    }

    /// Points on a sphere `margin` beyond `s` (random directions).
    fn around(s: &Sphere, margin: f64, rng: &mut ChaCha8Rng) -> [f64; 3] {
        let d = [0; 3].map(|_| rng.random_range(-1.0..=1.0f64));
        let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt().max(1e-9);
        [0, 1, 2].map(|k| s.center[k] + (s.radius + margin) * d[k] / n)
    }

    #[test]
    fn inscribed_spheres_lie_inside_their_shapes_by_the_margin() {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let o = SphereOptions::default();
        let margin = 0.999 * INNER_MARGIN_M;
        for g in [
            Geometry::Box {
                size: [0.3, 0.1, 0.05],
            },
            Geometry::Cylinder {
                radius: 0.05,
                length: 0.4,
            },
            Geometry::Sphere { radius: 0.07 },
            Geometry::Capsule {
                radius: 0.04,
                length: 0.2,
            },
        ] {
            let cover = cover_geometry("shape", &g, &o).unwrap();
            assert!(
                (2..=INNER_PER_SHAPE).contains(&cover.inner.len())
                    || matches!(g, Geometry::Sphere { .. }),
                "{g:?}: {} inscribed spheres",
                cover.inner.len()
            );
            assert!(!cover.inner.is_empty(), "{g:?}");
            for s in &cover.inner {
                assert!(s.radius >= INNER_MIN_RADIUS_M, "{g:?}: {s:?}");
                for _ in 0..500 {
                    let p = around(s, margin, &mut rng);
                    assert!(
                        point_in_geometry(&Transform::IDENTITY, &g, p),
                        "{g:?}: {s:?}, {p:?}"
                    );
                }
            }
        }
        // A convex hull (a random point cloud): inside every face plane by the margin.
        let points: Vec<Vector> = (0..60)
            .map(|_| {
                Vector::new(
                    rng.random_range(-0.1..=0.1),
                    rng.random_range(-0.04..=0.04),
                    rng.random_range(-0.03..=0.03),
                )
            })
            .collect();
        let hull = ConvexPolyhedron::from_convex_hull(&points).unwrap();
        let (lo, hi) = ([-0.1, -0.04, -0.03], [0.1, 0.04, 0.03]);
        let cover = cover_hull("cloud", &hull, lo, hi, &o).unwrap();
        assert!(cover.inner.len() >= 2, "{}", cover.inner.len());
        for s in &cover.inner {
            for _ in 0..500 {
                let p = around(s, margin, &mut rng);
                let p = Vector::new(p[0], p[1], p[2]);
                assert!(hull.contains_local_point(p), "{s:?}: {p:?}");
            }
        }
        // Vertices alone: whether the exact checker tests the hull is not known.
        let verts: Vec<[f64; 3]> = points.iter().map(|p| [p.x, p.y, p.z]).collect();
        assert!(
            cover_mesh("cloud", &verts, [1.0; 3], &o)
                .unwrap()
                .inner
                .is_empty()
        );
    }

    #[test]
    fn box_and_cylinder_covers_contain_the_shape() {
        let o = SphereOptions::default();
        for g in [
            Geometry::Box {
                size: [0.25, 0.11, 0.12],
            },
            Geometry::Box {
                size: [0.6, 0.02, 0.3],
            },
            Geometry::Cylinder {
                radius: 0.061,
                length: 0.2374,
            },
            Geometry::Cylinder {
                radius: 0.2882,
                length: 0.361,
            },
        ] {
            let c = cover_geometry("l", &g, &o).expect("cover");
            assert!(c.overshoot_bound_m <= o.max_overshoot_m + 1e-12);
            assert!(covered(&c, &g, 20_000), "{g:?}");
            // Corners of a box are covered too.
            if let Geometry::Box { size } = g {
                for sx in [-1.0, 1.0] {
                    for sy in [-1.0, 1.0] {
                        for sz in [-1.0, 1.0] {
                            let p = [sx * size[0] / 2.0, sy * size[1] / 2.0, sz * size[2] / 2.0];
                            assert!(
                                c.spheres
                                    .iter()
                                    .any(|s| dist2(s.center, p).sqrt() <= s.radius + 1e-12)
                            );
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn bad_options_and_geometry_are_errors() {
        let g = Geometry::Box { size: [0.1; 3] };
        let bad = SphereOptions {
            max_overshoot_m: f64::NAN,
            ..SphereOptions::default()
        };
        assert!(cover_geometry("l", &g, &bad).is_err());
        let neg = Geometry::Sphere { radius: -1.0 };
        assert!(cover_geometry("l", &neg, &SphereOptions::default()).is_err());
        let tiny = SphereOptions {
            max_overshoot_m: 1e-6,
            max_spheres_per_shape: 10,
            ..SphereOptions::default()
        };
        let bad_mesh = SphereOptions {
            mesh_overshoot_m: 0.0,
            ..SphereOptions::default()
        };
        assert!(cover_geometry("l", &g, &bad_mesh).is_err());
        let corners = [
            [0.0, 0.0, 0.0],
            [0.1, 0.0, 0.0],
            [0.0, 0.1, 0.0],
            [0.0, 0.0, 0.1],
        ];
        let nan_mesh = SphereOptions {
            mesh_overshoot_m: f64::NAN,
            ..SphereOptions::default()
        };
        assert!(cover_mesh("l", &corners, [1.0; 3], &nan_mesh).is_err());
        assert!(matches!(
            cover_geometry("l", &g, &tiny),
            Err(SphereError::TooManySpheres { .. })
        ));
    }
}
