//! ARCADE core: the robot model and its kinematics.
//!
//! - [`robot`]: load any URDF (revolute, continuous, prismatic, fixed joints)
//!   with `urdf-rs`, resolve `package://` meshes ([`package`]);
//! - [`chain`]: kinematic chains of planning groups, forward kinematics without
//!   allocation, geometric Jacobian, batch FK; [`group`]: named groups;
//! - [`ik`]: inverse kinematics (full pose or position only) with limits, a
//!   seed and seeded restarts;
//! - [`fetch`]: the embedded Fetch description and its groups.
//!
//! ```
//! use std::collections::HashMap;
//! let robot = arcade_core::fetch::fetch().unwrap();
//! let arm = arcade_core::group::load_group(&robot, "arm", None, &HashMap::new()).unwrap();
//! let tip = arm.fk(&[0.0; 7]).unwrap();
//! assert!((tip.trans.x - 1.12810).abs() < 1e-4);
//! ```

pub mod builtin;
pub mod chain;
pub mod demo;
pub mod error;
pub mod fetch;
pub mod group;
pub mod ik;
pub mod key_poses;
pub mod kinesthetic;
pub mod learning;
pub mod mcap_io;
pub mod package;
pub mod retarget;
pub mod robot;
pub mod scene;
pub mod task;
pub mod transform;
pub mod waypoints;

pub use chain::{GroupSpec, KinematicChain};
pub use error::{Error, Result};
pub use ik::{IkOptions, IkSolution, IkSolver, IkTarget};
pub use robot::{JointKind, LoadOptions, Robot};
pub use transform::Transform;
