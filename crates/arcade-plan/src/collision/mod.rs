//! The collision model of a robot in a scene.
//!
//! - [`exact`]: the exact checker ([`ExactChecker`], parry3d in f64) of a
//!   planning group against the scene and the robot itself; it validates
//!   final paths ([`ExactChecker::check_path`]) and implements
//!   [`StateValidator`](crate::validity::StateValidator).
//! - [`acm`]: the allowed-collision matrix ([`AllowedCollisionMatrix`]):
//!   adjacent links and pairs that are always or never in collision, computed
//!   by sampling as the MoveIt Setup Assistant does, or read from an SRDF.
pub mod acm;
pub mod exact;
pub mod fast;
pub mod spheres;
use thiserror::Error;

pub use acm::{AcmOptions, AllowedCollisionMatrix, DisableReason};
pub use exact::{ExactChecker, PathCollision, PathFault};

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
