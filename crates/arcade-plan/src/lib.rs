//! ARCADE planning: collision checking of a robot against a scene and itself,
//! RRT-Connect in joint space, shortcutting and time parameterisation, and the
//! candidate generator that turns one demonstration into many.
//!
//! - [`validity`]: the [`validity::StateValidator`] trait the planner queries;
//!   the collision model implements it.
//! - [`collision`]: the exact checker (parry3d) and the fast sphere checker.
//! - [`planner`]: RRT-Connect, shortcutting, time parameterisation.
//! - [`generate`]: the candidate generator (waypoints, IK, planning, timing).
//! - [`scale`]: the scale loop (generate, validate with DTW, keep, stop),
//!   whole or as one shard of a run; [`merge`]: shards into one run's file.
//! - [`pipeline`]: whole jobs (load a demo, form the accepted set, generate or
//!   scale into a file) for the CLI, Python and shards.
//! - [`world`]: both collision checkers of a group in a scene; [`review`]: the
//!   rule-based reviewer.

pub mod collision;
pub mod error;
pub mod generate;
pub mod merge;
pub mod pipeline;
pub mod planner;
pub mod review;
pub mod scale;
pub mod validity;
pub mod world;

pub use error::{Error, Result};
pub use validity::StateValidator;
