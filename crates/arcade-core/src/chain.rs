//! Kinematic chains of planning groups: forward kinematics, Jacobian, batch FK.
//!
//! A [`KinematicChain`] runs from a base link down to a tip link. Its
//! variables are the group's movable joints, in tree order; every other joint
//! on the path (fixed joints, and movable joints the group holds, such as
//! Fetch's torso in the `arm` group) is folded into constant transforms when
//! the chain is built. Forward kinematics then costs one constant transform
//! and one elementary motion per variable, and allocates nothing.

use std::collections::HashMap;

use nalgebra::Vector3;

use crate::error::{Error, Result, check_finite, check_len};
use crate::robot::{JointKind, JointLimits, Motion, Robot, list_names};
use crate::transform::Transform;

/// Which links a group spans and which of their joints it moves.
#[derive(Clone, Debug, PartialEq)]
pub struct GroupSpec {
    /// Group name (e.g. `arm`).
    pub name: String,
    /// Base link: poses are expressed in its frame.
    pub base_link: String,
    /// Tip link: the end effector.
    pub tip_link: String,
    /// The movable joints the group controls, in chain order; `None` means all
    /// movable joints on the path.
    pub joints: Option<Vec<String>>,
}

/// One variable of a chain.
#[derive(Clone, Debug)]
pub struct ChainJoint {
    /// Joint name.
    pub name: String,
    /// Joint type.
    pub kind: JointKind,
    /// Index in [`Robot::joints`].
    pub robot_joint: usize,
    /// Limits.
    pub limits: JointLimits,
    /// Unit axis in the joint frame.
    pub axis: Vector3<f64>,
    /// `previous_moving_frame_from_joint_frame`.
    pre: Transform,
    motion: Motion,
}

/// A serial chain from a base link to a tip link, with the group's joints as variables.
#[derive(Clone, Debug)]
pub struct KinematicChain {
    /// Group name.
    pub name: String,
    /// Robot name.
    pub robot_name: String,
    /// Base link name.
    pub base_link: String,
    /// Tip link name.
    pub tip_link: String,
    joints: Vec<ChainJoint>,
    /// `last_moving_frame_from_tip`.
    tip: Transform,
    /// Every robot joint's value with the group's variables at zero and held joints at their held value.
    template: Vec<f64>,
    base_link_index: usize,
}

impl KinematicChain {
    /// Builds the chain of `spec` on `robot`. Movable joints on the path that the
    /// group does not control are held at `held[name]` (0 when absent, clamped into limits).
    pub fn new(robot: &Robot, spec: &GroupSpec, held: &HashMap<String, f64>) -> Result<Self> {
        let base = robot.link_index(&spec.base_link)?;
        let tip = robot.link_index(&spec.tip_link)?;
        // Walk up from the tip to the base.
        let mut path = Vec::new();
        let mut link = tip;
        while link != base {
            let Some(ji) = robot.links[link].parent_joint else {
                return Err(Error::NoPath {
                    base: spec.base_link.clone(),
                    tip: spec.tip_link.clone(),
                    robot: robot.name.clone(),
                });
            };
            path.push(ji);
            link = robot.joints[ji].parent;
        }
        path.reverse();
        let movable: Vec<usize> = path
            .iter()
            .copied()
            .filter(|&j| robot.joints[j].kind.is_movable())
            .collect();
        let active: Vec<usize> = match &spec.joints {
            None => movable.clone(),
            Some(names) => {
                let mut v = Vec::with_capacity(names.len());
                for n in names {
                    let ji = robot.joint_index(n)?;
                    if !movable.contains(&ji) {
                        return Err(Error::JointNotOnChain {
                            joint: n.clone(),
                            base: spec.base_link.clone(),
                            tip: spec.tip_link.clone(),
                        });
                    }
                    v.push(ji);
                }
                // Keep tree order whatever order the names were given in.
                v.sort_by_key(|j| movable.iter().position(|m| m == j));
                v.dedup();
                v
            }
        };
        for name in held.keys() {
            robot.joint_index(name)?;
        }
        let mut template = vec![0.0; robot.joints.len()];
        for (ji, joint) in robot.joints.iter().enumerate() {
            let v = held.get(&joint.name).copied().unwrap_or(0.0);
            if !v.is_finite() {
                return Err(Error::NonFinite {
                    what: format!("held value of '{}'", joint.name),
                    index: 0,
                    value: v,
                });
            }
            if held.contains_key(&joint.name) && !joint.limits.contains(v) {
                return Err(Error::OutOfLimits {
                    joint: joint.name.clone(),
                    position: v,
                    lower: joint.limits.lower,
                    upper: joint.limits.upper,
                });
            }
            template[ji] = v.clamp(joint.limits.lower, joint.limits.upper);
        }
        let mut joints = Vec::with_capacity(active.len());
        let mut acc = Transform::IDENTITY;
        for &ji in &path {
            let joint = &robot.joints[ji];
            if active.contains(&ji) {
                joints.push(ChainJoint {
                    name: joint.name.clone(),
                    kind: joint.kind,
                    robot_joint: ji,
                    limits: joint.limits,
                    axis: joint.axis,
                    pre: acc.mul(&joint.origin),
                    motion: joint.motion,
                });
                acc = Transform::IDENTITY;
            } else {
                acc = acc.mul(&joint.origin);
                joint.motion.apply(&mut acc, template[ji]);
            }
        }
        Ok(Self {
            name: spec.name.clone(),
            robot_name: robot.name.clone(),
            base_link: spec.base_link.clone(),
            tip_link: spec.tip_link.clone(),
            joints,
            tip: acc,
            template,
            base_link_index: base,
        })
    }

    /// Number of variables.
    pub fn dof(&self) -> usize {
        self.joints.len()
    }

    /// The variables, in order.
    pub fn joints(&self) -> &[ChainJoint] {
        &self.joints
    }

    /// Variable names, in order.
    pub fn joint_names(&self) -> Vec<String> {
        self.joints.iter().map(|j| j.name.clone()).collect()
    }

    /// Index of a variable by joint name.
    pub fn variable_index(&self, name: &str) -> Result<usize> {
        self.joints
            .iter()
            .position(|j| j.name == name)
            .ok_or_else(|| Error::UnknownJoint {
                joint: name.to_owned(),
                available: list_names(self.joints.iter().map(|j| j.name.as_str())),
            })
    }

    /// Checks that `q` has one finite value per variable, within the position limits.
    pub fn check_configuration(&self, q: &[f64]) -> Result<()> {
        check_len(
            &format!("configuration of group '{}'", self.name),
            self.dof(),
            q.len(),
        )?;
        check_finite(&format!("configuration of group '{}'", self.name), q)?;
        for (j, &v) in self.joints.iter().zip(q) {
            if !j.limits.contains(v) {
                return Err(Error::OutOfLimits {
                    joint: j.name.clone(),
                    position: v,
                    lower: j.limits.lower,
                    upper: j.limits.upper,
                });
            }
        }
        Ok(())
    }

    /// Tip pose `base_from_tip` for configuration `q` (checked: length and finiteness).
    pub fn fk(&self, q: &[f64]) -> Result<Transform> {
        check_len(
            &format!("configuration of group '{}'", self.name),
            self.dof(),
            q.len(),
        )?;
        check_finite(&format!("configuration of group '{}'", self.name), q)?;
        Ok(self.fk_unchecked(q))
    }

    /// Tip pose without argument checks. `q` must have [`Self::dof`] entries
    /// (fewer are treated as missing trailing zeros in release builds).
    #[inline]
    pub fn fk_unchecked(&self, q: &[f64]) -> Transform {
        debug_assert_eq!(q.len(), self.dof());
        let mut t = Transform::IDENTITY;
        for (j, &v) in self.joints.iter().zip(q) {
            t = t.mul(&j.pre);
            j.motion.apply(&mut t, v);
        }
        t.mul(&self.tip)
    }

    /// Poses of each variable's joint frame (before its motion, so that the
    /// axis is fixed in it) and the tip pose, without checks.
    #[inline]
    fn frames(&self, q: &[f64], joint_frames: &mut [Transform]) -> Transform {
        let mut t = Transform::IDENTITY;
        for ((j, &v), out) in self.joints.iter().zip(q).zip(joint_frames.iter_mut()) {
            t = t.mul(&j.pre);
            *out = t;
            j.motion.apply(&mut t, v);
        }
        t.mul(&self.tip)
    }

    /// Tip pose and geometric Jacobian in the base frame. `jac[k]` is column k:
    /// `[vx, vy, vz, wx, wy, wz]`, the tip's linear velocity (of the tip link
    /// origin) and angular velocity per unit velocity of variable k. `scratch`
    /// must have [`Self::dof`] entries; nothing is allocated.
    pub fn jacobian_into(
        &self,
        q: &[f64],
        scratch: &mut [Transform],
        jac: &mut [[f64; 6]],
    ) -> Transform {
        let tip = self.frames(q, scratch);
        for ((j, frame), col) in self.joints.iter().zip(scratch.iter()).zip(jac.iter_mut()) {
            let z: Vector3<f64> = frame.rot * j.axis;
            match j.kind {
                JointKind::Prismatic => *col = [z.x, z.y, z.z, 0.0, 0.0, 0.0],
                _ => {
                    let v = z.cross(&(tip.trans - frame.trans));
                    *col = [v.x, v.y, v.z, z.x, z.y, z.z];
                }
            }
        }
        tip
    }

    /// Geometric Jacobian (6 x dof, row-major rows: vx, vy, vz, wx, wy, wz).
    pub fn jacobian(&self, q: &[f64]) -> Result<Vec<[f64; 6]>> {
        check_len(
            &format!("configuration of group '{}'", self.name),
            self.dof(),
            q.len(),
        )?;
        check_finite(&format!("configuration of group '{}'", self.name), q)?;
        let mut scratch = vec![Transform::IDENTITY; self.dof()];
        let mut jac = vec![[0.0; 6]; self.dof()];
        self.jacobian_into(q, &mut scratch, &mut jac);
        Ok(jac)
    }

    /// FK of many configurations: `qs` holds `n * dof` values row by row; `out` gets `n` poses.
    pub fn fk_batch(&self, qs: &[f64], out: &mut [Transform]) -> Result<()> {
        let dof = self.dof().max(1);
        if self.dof() == 0 {
            out.fill(self.tip);
            return Ok(());
        }
        if !qs.len().is_multiple_of(dof) {
            return Err(Error::DimensionMismatch {
                what: format!(
                    "batch of configurations of group '{}' (a multiple of {dof})",
                    self.name
                ),
                expected: qs.len() / dof * dof,
                found: qs.len(),
            });
        }
        check_len("pose buffer", qs.len() / dof, out.len())?;
        check_finite("batch of configurations", qs)?;
        for (q, o) in qs.chunks_exact(dof).zip(out.iter_mut()) {
            *o = self.fk_unchecked(q);
        }
        Ok(())
    }

    /// The robot's full joint vector (one value per [`Robot::joints`]) for group configuration `q`.
    pub fn full_joint_values(&self, q: &[f64], out: &mut [f64]) -> Result<()> {
        check_len("full joint vector", self.template.len(), out.len())?;
        check_len(
            &format!("configuration of group '{}'", self.name),
            self.dof(),
            q.len(),
        )?;
        out.copy_from_slice(&self.template);
        for (j, &v) in self.joints.iter().zip(q) {
            out[j.robot_joint] = v;
        }
        Ok(())
    }

    /// Poses of all robot links in the chain's base frame for group configuration
    /// `q` (joints outside the group at their held values). `full` is scratch of
    /// one value per robot joint; `out` one pose per robot link.
    pub fn link_poses(
        &self,
        robot: &Robot,
        q: &[f64],
        full: &mut [f64],
        out: &mut [Transform],
    ) -> Result<()> {
        check_finite(&format!("configuration of group '{}'", self.name), q)?;
        self.full_joint_values(q, full)?;
        robot.link_poses(full, out)?;
        let base_inv = out[self.base_link_index].inverse();
        if self.base_link_index != 0 {
            for t in out.iter_mut() {
                *t = base_inv.mul(t);
            }
        }
        Ok(())
    }

    /// Mid-range configuration (0 for unbounded joints): a neutral seed.
    pub fn mid_configuration(&self) -> Vec<f64> {
        self.joints
            .iter()
            .map(|j| {
                if j.limits.is_bounded() {
                    0.5 * (j.limits.lower + j.limits.upper)
                } else {
                    0.0
                }
            })
            .collect()
    }
}
