//! The planning world: one robot group in one scene, with both collision
//! checkers built from the same description.
//!
//! Task objects (the ones the robot pushes, grasps, pours) are left out of
//! the planning scene: the robot is meant to touch and move them. Every other
//! object and the robot itself are obstacles. The allowed-collision matrix is
//! the embedded Fetch's for the embedded robot, otherwise computed by sampling
//! ([`AllowedCollisionMatrix::compute`]) unless one is given (an SRDF).

use arcade_core::scene::Scene;
use arcade_core::{KinematicChain, Robot};

use crate::collision::fast::{FastChecker, FastOptions};
use crate::collision::spheres::{SphereModel, SphereOptions};
use crate::collision::{AcmOptions, AllowedCollisionMatrix, CollisionError, ExactChecker};
use crate::error::Result;
use crate::validity::StateValidator;

/// Both checkers of a group in a scene.
pub struct World {
    /// The exact checker (parry3d): re-validates final paths.
    pub exact: ExactChecker,
    /// The fast sphere checker: the planner's inner loop.
    pub fast: FastChecker,
    /// The scene the checkers see (task objects removed).
    pub planning_scene: Scene,
}

impl World {
    /// Builds the world; `acm` overrides the default matrix.
    pub fn new(
        robot: &Robot,
        chain: &KinematicChain,
        scene: &Scene,
        acm: Option<AllowedCollisionMatrix>,
    ) -> Result<Self> {
        let mut planning_scene = scene.clone();
        planning_scene.objects.retain(|o| !o.task_object);
        let acm = match acm {
            Some(a) => a,
            None if arcade_core::fetch::is_fetch_like(robot) => AllowedCollisionMatrix::fetch()?,
            None => AllowedCollisionMatrix::compute(robot, &AcmOptions::default())?,
        };
        let exact = ExactChecker::new(robot, chain, &planning_scene, acm.clone())?;
        let model = SphereModel::from_robot(robot, &SphereOptions::default())
            .map_err(|e| CollisionError::Invalid(e.to_string()))?;
        let mut allowed: Vec<(String, String)> = acm
            .iter()
            .map(|(a, b, _)| (a.to_owned(), b.to_owned()))
            .collect();
        allowed.extend(
            planning_scene
                .allowed_collisions
                .iter()
                .map(|[a, b]| (a.clone(), b.clone())),
        );
        let fast = FastChecker::new(
            robot,
            chain,
            &model,
            &planning_scene,
            &allowed,
            &FastOptions::default(),
        )
        .map_err(|e| CollisionError::Invalid(e.to_string()))?;
        Ok(Self {
            exact,
            fast,
            planning_scene,
        })
    }

    /// The validator the generator plans with: the fast checker first; where
    /// it reports a collision, the exact checker decides (see [`Confirmed`]).
    pub fn planning_validator(&self) -> Confirmed<'_> {
        Confirmed {
            fast: &self.fast,
            exact: &self.exact,
        }
    }

    /// Why `q` is in collision, or `None` when both checkers find it free:
    /// the exact checker's first contact, else the fast checker's (which is
    /// conservative: it may report contact a few millimetres early).
    pub fn explain(&self, q: &[f64]) -> Option<String> {
        if let Some((a, b)) = self.exact.first_contact(q) {
            return Some(format!("'{a}' touches '{b}'"));
        }
        match self.fast.collisions(q) {
            Ok(c) if !c.is_empty() => Some(format!(
                "the sphere model of '{}' touches '{}' (within the fast checker's margin; the exact geometry is free)",
                c[0].link, c[0].other
            )),
            _ => None,
        }
    }
}

/// A fast conservative checker whose "collision" answers are confirmed by the
/// exact one.
///
/// The sphere model covers every link with some margin, so near a surface
/// (the gripper a few centimetres above the table, which is where table-top
/// tasks happen) it reports contacts the exact geometry does not have. A
/// configuration or motion is valid when the fast checker accepts it, or,
/// failing that, when the exact checker does. Answers are the exact
/// checker's wherever the fast one is unsure, and as fast as the fast one in
/// free space.
#[derive(Clone, Copy)]
pub struct Confirmed<'a> {
    /// The fast, conservative checker.
    pub fast: &'a dyn StateValidator,
    /// The exact checker.
    pub exact: &'a dyn StateValidator,
}

impl StateValidator for Confirmed<'_> {
    fn dof(&self) -> usize {
        self.fast.dof()
    }

    fn is_valid(&self, q: &[f64]) -> bool {
        self.fast.is_valid(q) || self.exact.is_valid(q)
    }

    fn is_motion_valid(&self, a: &[f64], b: &[f64]) -> bool {
        self.fast.is_motion_valid(a, b) || self.exact.is_motion_valid(a, b)
    }
}
