//! The robot model: links, joints and geometry read from a URDF with `urdf-rs`.
//!
//! The model keeps what kinematics, collision checking and simulation need:
//! the kinematic tree in topological order, joint types, axes, origins and
//! limits, and each link's collision, visual and inertial data. Joint
//! conventions:
//! - continuous joints are unbounded (URDF gives them no lower/upper; urdf-rs
//!   reads 0 and 0, which we ignore), `lower = -inf`, `upper = +inf`;
//! - floating, planar and spherical joints, and mimic joints, are rejected
//!   with an error naming the joint;
//! - acceleration limits come from the URDF 1.2 `acceleration` attribute when
//!   present, or from [`Robot::set_acceleration_limit`] (for example the values
//!   of a MoveIt `joint_limits.yaml`).

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use nalgebra::Vector3;

use crate::error::{Error, Result};
use crate::package::PackageResolver;
use crate::transform::Transform;

/// The kind of a joint.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointKind {
    /// Rotation about the axis, within limits.
    Revolute,
    /// Rotation about the axis, unbounded.
    Continuous,
    /// Translation along the axis, within limits.
    Prismatic,
    /// No motion.
    Fixed,
}

impl JointKind {
    /// Whether the joint has a degree of freedom.
    pub fn is_movable(self) -> bool {
        !matches!(self, JointKind::Fixed)
    }

    /// The URDF name of the type.
    pub fn as_str(self) -> &'static str {
        match self {
            JointKind::Revolute => "revolute",
            JointKind::Continuous => "continuous",
            JointKind::Prismatic => "prismatic",
            JointKind::Fixed => "fixed",
        }
    }
}

/// Joint limits, SI units (rad, m, rad/s, m/s, N m, N).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointLimits {
    /// Lower position limit (`-inf` for continuous joints).
    pub lower: f64,
    /// Upper position limit (`+inf` for continuous joints).
    pub upper: f64,
    /// Velocity limit.
    pub velocity: f64,
    /// Effort limit.
    pub effort: f64,
    /// Acceleration limit, where known.
    pub acceleration: Option<f64>,
}

impl JointLimits {
    /// Whether `q` lies within the position limits.
    pub fn contains(&self, q: f64) -> bool {
        q >= self.lower && q <= self.upper
    }

    /// Whether both position limits are finite.
    pub fn is_bounded(&self) -> bool {
        self.lower.is_finite() && self.upper.is_finite()
    }
}

/// One joint of the tree.
#[derive(Clone, Debug)]
pub struct Joint {
    /// Joint name.
    pub name: String,
    /// Joint type.
    pub kind: JointKind,
    /// Index of the parent link in [`Robot::links`].
    pub parent: usize,
    /// Index of the child link in [`Robot::links`].
    pub child: usize,
    /// `parent_from_joint` at zero joint value.
    pub origin: Transform,
    /// Unit axis in the joint frame.
    pub axis: Vector3<f64>,
    /// Limits.
    pub limits: JointLimits,
    /// Viscous damping, where the URDF gives it.
    pub damping: Option<f64>,
    /// The motion at a joint value (fast path for principal axes).
    pub(crate) motion: Motion,
}

/// A collision or visual shape.
#[derive(Clone, Debug, PartialEq)]
pub enum Geometry {
    /// A box with the given full side lengths (m).
    Box {
        /// Side lengths x, y, z.
        size: [f64; 3],
    },
    /// A cylinder along the local z axis.
    Cylinder {
        /// Radius (m).
        radius: f64,
        /// Length (m).
        length: f64,
    },
    /// A capsule along the local z axis.
    Capsule {
        /// Radius (m).
        radius: f64,
        /// Length of the cylindrical part (m).
        length: f64,
    },
    /// A sphere.
    Sphere {
        /// Radius (m).
        radius: f64,
    },
    /// A mesh file.
    Mesh {
        /// The URI as written in the URDF.
        uri: String,
        /// The file it resolves to, when it could be resolved.
        path: Option<PathBuf>,
        /// Scale factors.
        scale: [f64; 3],
    },
}

/// A shape placed in its link's frame.
#[derive(Clone, Debug)]
pub struct Shape {
    /// `link_from_shape`.
    pub origin: Transform,
    /// The geometry.
    pub geometry: Geometry,
    /// RGBA colour, for visuals that give one.
    pub rgba: Option<[f64; 4]>,
}

/// Mass properties of a link.
#[derive(Clone, Debug)]
pub struct Inertial {
    /// `link_from_com`.
    pub origin: Transform,
    /// Mass (kg).
    pub mass: f64,
    /// Inertia about the centre of mass, in the inertial frame: ixx, ixy, ixz, iyy, iyz, izz.
    pub inertia: [f64; 6],
}

/// One link of the tree.
#[derive(Clone, Debug)]
pub struct Link {
    /// Link name.
    pub name: String,
    /// Index of the joint whose child this link is (`None` for the root).
    pub parent_joint: Option<usize>,
    /// Collision shapes.
    pub collision: Vec<Shape>,
    /// Visual shapes.
    pub visual: Vec<Shape>,
    /// Mass properties (`None` when the URDF gives no mass).
    pub inertial: Option<Inertial>,
}

/// Options for loading a URDF.
#[derive(Clone, Debug, Default)]
pub struct LoadOptions {
    /// Where `package://` URIs are looked up (see [`PackageResolver`]).
    pub packages: PackageResolver,
}

impl LoadOptions {
    /// Options whose packages are the command-line style `entries`, each
    /// `NAME=DIR` or a directory to search ([`PackageResolver::with_entry`]),
    /// in order: `arcade-cli`'s `--package-dir` and the Python review's
    /// `package_dirs`.
    pub fn from_package_entries<S: AsRef<str>>(entries: impl IntoIterator<Item = S>) -> Self {
        let packages = entries
            .into_iter()
            .fold(PackageResolver::new(), |p, e| p.with_entry(e.as_ref()));
        Self { packages }
    }
}

/// A robot: its kinematic tree and geometry.
#[derive(Clone, Debug)]
pub struct Robot {
    /// Robot name from the URDF.
    pub name: String,
    /// Links in topological order: a link's parent link comes before it; `links[0]` is the root.
    pub links: Vec<Link>,
    /// Joints, in topological order of their child links.
    pub joints: Vec<Joint>,
    /// The URDF text the robot was read from.
    pub urdf: String,
    /// Where the robot came from (a path or "embedded Fetch").
    pub origin: String,
}

impl Robot {
    /// Reads a URDF file. Mesh URIs are resolved with `options.packages` and
    /// relative to the file's directory.
    pub fn from_urdf_file(path: impl AsRef<Path>, options: &LoadOptions) -> Result<Self> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| Error::Io {
            action: "read",
            path: path.to_owned(),
            source,
        })?;
        Self::from_urdf_str(&text, &path.display().to_string(), path.parent(), options)
    }

    /// Parses URDF text. `origin` names the source in error messages;
    /// `base_dir` is where relative mesh paths are resolved.
    pub fn from_urdf_str(
        text: &str,
        origin: &str,
        base_dir: Option<&Path>,
        options: &LoadOptions,
    ) -> Result<Self> {
        let parsed = urdf_rs::read_from_string(text).map_err(|e| Error::UrdfParse {
            message: one_line(&e.to_string()),
            origin: origin.to_owned(),
        })?;
        build(parsed, text, origin, base_dir, options)
    }

    /// Index of a link by name.
    pub fn link_index(&self, name: &str) -> Result<usize> {
        self.links
            .iter()
            .position(|l| l.name == name)
            .ok_or_else(|| Error::UnknownLink {
                link: name.to_owned(),
                robot: self.name.clone(),
                available: list_names(self.links.iter().map(|l| l.name.as_str())),
            })
    }

    /// Index of a joint by name.
    pub fn joint_index(&self, name: &str) -> Result<usize> {
        self.joints
            .iter()
            .position(|j| j.name == name)
            .ok_or_else(|| Error::UnknownJoint {
                joint: name.to_owned(),
                available: list_names(self.joints.iter().map(|j| j.name.as_str())),
            })
    }

    /// Sets (or overrides) a joint's acceleration limit.
    pub fn set_acceleration_limit(&mut self, joint: &str, acceleration: f64) -> Result<()> {
        if !(acceleration.is_finite() && acceleration > 0.0) {
            return Err(Error::InvalidArgument {
                what: format!("acceleration limit of '{joint}'"),
                reason: format!("{acceleration} is not a positive number"),
            });
        }
        let i = self.joint_index(joint)?;
        self.joints[i].limits.acceleration = Some(acceleration);
        Ok(())
    }

    /// Poses of all links in the root frame, for a value per joint (`q_by_joint[j]`
    /// is joint `j`'s position; entries of fixed joints are ignored). `out` must
    /// have one entry per link. Does not allocate.
    pub fn link_poses(&self, q_by_joint: &[f64], out: &mut [Transform]) -> Result<()> {
        crate::error::check_len("joint values", self.joints.len(), q_by_joint.len())?;
        crate::error::check_len("link pose buffer", self.links.len(), out.len())?;
        out[0] = Transform::IDENTITY;
        for (li, link) in self.links.iter().enumerate().skip(1) {
            if let Some(ji) = link.parent_joint {
                let joint = &self.joints[ji];
                let mut t = out[joint.parent].mul(&joint.origin);
                joint.motion.apply(&mut t, q_by_joint[ji]);
                out[li] = t;
            }
        }
        Ok(())
    }
}

/// How a joint moves its child frame; principal axes get a fast path.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Motion {
    Fixed,
    RotX(f64),
    RotY(f64),
    RotZ(f64),
    Rot(Vector3<f64>),
    Slide(Vector3<f64>),
}

impl Motion {
    pub(crate) fn new(kind: JointKind, axis: Vector3<f64>) -> Self {
        let principal = |k: usize| {
            let mut e = [0.0; 3];
            e[k] = 1.0;
            let e = Vector3::from(e);
            if (axis - e).norm() < 1e-15 {
                Some(1.0)
            } else if (axis + e).norm() < 1e-15 {
                Some(-1.0)
            } else {
                None
            }
        };
        match kind {
            JointKind::Fixed => Motion::Fixed,
            JointKind::Prismatic => Motion::Slide(axis),
            _ => {
                if let Some(s) = principal(0) {
                    Motion::RotX(s)
                } else if let Some(s) = principal(1) {
                    Motion::RotY(s)
                } else if let Some(s) = principal(2) {
                    Motion::RotZ(s)
                } else {
                    Motion::Rot(axis)
                }
            }
        }
    }

    #[inline(always)]
    pub(crate) fn apply(&self, t: &mut Transform, q: f64) {
        match *self {
            Motion::Fixed => {}
            Motion::RotX(s) => {
                let (sn, c) = (s * q).sin_cos();
                t.rotate_local_x(sn, c);
            }
            Motion::RotY(s) => {
                let (sn, c) = (s * q).sin_cos();
                t.rotate_local_y(sn, c);
            }
            Motion::RotZ(s) => {
                let (sn, c) = (s * q).sin_cos();
                t.rotate_local_z(sn, c);
            }
            Motion::Rot(axis) => {
                let r =
                    nalgebra::Rotation3::from_axis_angle(&nalgebra::Unit::new_unchecked(axis), q);
                t.rot *= r.matrix();
            }
            Motion::Slide(axis) => {
                t.trans += t.rot * (axis * q);
            }
        }
    }
}

fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

pub(crate) fn list_names<'a>(names: impl Iterator<Item = &'a str>) -> String {
    let all: Vec<&str> = names.collect();
    if all.len() > 40 {
        format!("{}, ... ({} in all)", all[..40].join(", "), all.len())
    } else {
        all.join(", ")
    }
}

fn convert_geometry(
    g: &urdf_rs::Geometry,
    base_dir: Option<&Path>,
    options: &LoadOptions,
) -> Geometry {
    match g {
        urdf_rs::Geometry::Box { size } => Geometry::Box { size: size.0 },
        urdf_rs::Geometry::Cylinder { radius, length } => Geometry::Cylinder {
            radius: *radius,
            length: *length,
        },
        urdf_rs::Geometry::Capsule { radius, length } => Geometry::Capsule {
            radius: *radius,
            length: *length,
        },
        urdf_rs::Geometry::Sphere { radius } => Geometry::Sphere { radius: *radius },
        urdf_rs::Geometry::Mesh { filename, scale } => Geometry::Mesh {
            uri: filename.clone(),
            path: options.packages.resolve(filename, base_dir).ok(),
            scale: scale.as_ref().map_or([1.0; 3], |s| s.0),
        },
    }
}

fn convert_shape(
    origin: &urdf_rs::Pose,
    geometry: &urdf_rs::Geometry,
    rgba: Option<[f64; 4]>,
    base_dir: Option<&Path>,
    options: &LoadOptions,
) -> Shape {
    Shape {
        origin: Transform::from_xyz_rpy(origin.xyz.0, origin.rpy.0),
        geometry: convert_geometry(geometry, base_dir, options),
        rgba,
    }
}

fn build(
    parsed: urdf_rs::Robot,
    text: &str,
    origin: &str,
    base_dir: Option<&Path>,
    options: &LoadOptions,
) -> Result<Robot> {
    let tree_err = |reason: String| Error::InvalidTree {
        reason,
        origin: origin.to_owned(),
    };
    if parsed.links.is_empty() {
        return Err(tree_err("the URDF has no links".into()));
    }
    let mut link_idx: HashMap<&str, usize> = HashMap::new();
    for (i, l) in parsed.links.iter().enumerate() {
        if link_idx.insert(l.name.as_str(), i).is_some() {
            return Err(tree_err(format!("link '{}' is defined twice", l.name)));
        }
    }
    // Parent joint of each link (by URDF index), and children lists.
    let mut parent_joint: Vec<Option<usize>> = vec![None; parsed.links.len()];
    let mut children: Vec<Vec<usize>> = vec![Vec::new(); parsed.links.len()];
    let mut joint_names = HashMap::new();
    for (ji, j) in parsed.joints.iter().enumerate() {
        if joint_names.insert(j.name.as_str(), ji).is_some() {
            return Err(tree_err(format!("joint '{}' is defined twice", j.name)));
        }
        if let Some(m) = &j.mimic {
            return Err(Error::MimicJoint {
                joint: j.name.clone(),
                mimicked: m.joint.clone(),
                origin: origin.to_owned(),
            });
        }
        let kind = match j.joint_type {
            urdf_rs::JointType::Revolute => "revolute",
            urdf_rs::JointType::Continuous => "continuous",
            urdf_rs::JointType::Prismatic => "prismatic",
            urdf_rs::JointType::Fixed => "fixed",
            urdf_rs::JointType::Floating => "floating",
            urdf_rs::JointType::Planar => "planar",
            urdf_rs::JointType::Spherical => "spherical",
        };
        if matches!(kind, "floating" | "planar" | "spherical") {
            return Err(Error::UnsupportedJointType {
                joint: j.name.clone(),
                kind: kind.to_owned(),
                origin: origin.to_owned(),
            });
        }
        let p = *link_idx.get(j.parent.link.as_str()).ok_or_else(|| {
            tree_err(format!(
                "joint '{}' names parent link '{}', which is not defined",
                j.name, j.parent.link
            ))
        })?;
        let c = *link_idx.get(j.child.link.as_str()).ok_or_else(|| {
            tree_err(format!(
                "joint '{}' names child link '{}', which is not defined",
                j.name, j.child.link
            ))
        })?;
        if parent_joint[c].is_some() {
            return Err(tree_err(format!(
                "link '{}' is the child of two joints",
                j.child.link
            )));
        }
        parent_joint[c] = Some(ji);
        children[p].push(c);
    }
    let roots: Vec<usize> = (0..parsed.links.len())
        .filter(|&i| parent_joint[i].is_none())
        .collect();
    if roots.len() != 1 {
        let names: Vec<&str> = roots
            .iter()
            .map(|&i| parsed.links[i].name.as_str())
            .collect();
        return Err(tree_err(format!(
            "expected one root link, found {} ({})",
            roots.len(),
            names.join(", ")
        )));
    }
    // Breadth-first order from the root.
    let mut order = vec![roots[0]];
    let mut k = 0;
    while k < order.len() {
        let l = order[k];
        order.extend(children[l].iter().copied());
        k += 1;
    }
    if order.len() != parsed.links.len() {
        return Err(tree_err("the joints form a cycle".into()));
    }
    let mut new_link_idx = vec![0usize; parsed.links.len()];
    for (new, &old) in order.iter().enumerate() {
        new_link_idx[old] = new;
    }
    // Joints ordered by their child link's position.
    let mut joints = Vec::with_capacity(parsed.joints.len());
    let mut new_joint_of_link = vec![None; parsed.links.len()];
    for &old_link in order.iter().skip(1) {
        let Some(ji) = parent_joint[old_link] else {
            continue;
        };
        let j = &parsed.joints[ji];
        let kind = match j.joint_type {
            urdf_rs::JointType::Revolute => JointKind::Revolute,
            urdf_rs::JointType::Continuous => JointKind::Continuous,
            urdf_rs::JointType::Prismatic => JointKind::Prismatic,
            _ => JointKind::Fixed,
        };
        let axis_raw = Vector3::from(j.axis.xyz.0);
        let norm = axis_raw.norm();
        let axis = if kind.is_movable() {
            if !(norm.is_finite() && norm > 1e-12) {
                return Err(tree_err(format!("joint '{}' has a zero axis", j.name)));
            }
            axis_raw / norm
        } else {
            Vector3::x()
        };
        let lim = &j.limit;
        let (lower, upper) = match kind {
            JointKind::Continuous | JointKind::Fixed => (f64::NEG_INFINITY, f64::INFINITY),
            _ => {
                if !(lim.lower.is_finite() && lim.upper.is_finite()) || lim.lower > lim.upper {
                    return Err(tree_err(format!(
                        "joint '{}' has invalid limits [{}, {}]",
                        j.name, lim.lower, lim.upper
                    )));
                }
                (lim.lower, lim.upper)
            }
        };
        let acceleration =
            (lim.acceleration.is_finite() && lim.acceleration > 0.0).then_some(lim.acceleration);
        let xyz = j.origin.xyz.0;
        let rpy = j.origin.rpy.0;
        if xyz.iter().chain(rpy.iter()).any(|v| !v.is_finite()) {
            return Err(tree_err(format!(
                "joint '{}' has a non-finite origin",
                j.name
            )));
        }
        new_joint_of_link[new_link_idx[old_link]] = Some(joints.len());
        let parent_old = link_idx[j.parent.link.as_str()];
        joints.push(Joint {
            name: j.name.clone(),
            kind,
            parent: new_link_idx[parent_old],
            child: new_link_idx[old_link],
            origin: Transform::from_xyz_rpy(xyz, rpy),
            axis,
            limits: JointLimits {
                lower,
                upper,
                velocity: lim.velocity,
                effort: lim.effort,
                acceleration,
            },
            damping: j.dynamics.as_ref().map(|d| d.damping),
            motion: Motion::new(kind, axis),
        });
    }
    let links = order
        .iter()
        .enumerate()
        .map(|(new, &old)| {
            let l = &parsed.links[old];
            let collision = l
                .collision
                .iter()
                .map(|c| convert_shape(&c.origin, &c.geometry, None, base_dir, options))
                .collect();
            let visual = l
                .visual
                .iter()
                .map(|v| {
                    let rgba = v
                        .material
                        .as_ref()
                        .and_then(|m| m.color.as_ref())
                        .map(|c| c.rgba.0);
                    convert_shape(&v.origin, &v.geometry, rgba, base_dir, options)
                })
                .collect();
            let i = &l.inertial;
            let inertial = (i.mass.value > 0.0).then(|| Inertial {
                origin: Transform::from_xyz_rpy(i.origin.xyz.0, i.origin.rpy.0),
                mass: i.mass.value,
                inertia: [
                    i.inertia.ixx,
                    i.inertia.ixy,
                    i.inertia.ixz,
                    i.inertia.iyy,
                    i.inertia.iyz,
                    i.inertia.izz,
                ],
            });
            Link {
                name: l.name.clone(),
                parent_joint: new_joint_of_link[new],
                collision,
                visual,
                inertial,
            }
        })
        .collect();
    Ok(Robot {
        name: parsed.name,
        links,
        joints,
        urdf: text.to_owned(),
        origin: origin.to_owned(),
    })
}
