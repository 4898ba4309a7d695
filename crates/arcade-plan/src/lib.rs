//! ARCADE planning: collision checking of a robot against a scene and itself,
//! RRT-Connect in joint space, shortcutting and time parameterisation, and the
//! candidate generator that turns one demonstration into many.
//!
//! - [`validity`]: the [`validity::StateValidator`] trait the planner queries;
//!   the collision model implements it.
//! - [`collision`]: the exact checker (parry3d) and the fast sphere checker.
//! - [`planner`]: RRT-Connect, shortcutting, time parameterisation.

pub mod collision;
pub mod error;
pub mod planner;
pub mod validity;

pub use error::{Error, Result};
pub use validity::StateValidator;
