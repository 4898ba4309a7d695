//! Errors of the planning crate.

use thiserror::Error;

/// Result type of this crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Everything that can go wrong while checking, planning or generating.
#[derive(Debug, Error)]
pub enum Error {
    /// An error of the robot model, a demonstration or a file.
    #[error(transparent)]
    Core(#[from] arcade_core::Error),
    /// Building or querying the collision model failed.
    #[error(transparent)]
    Collision(#[from] crate::collision::CollisionError),
    /// The DTW validation refused its input.
    #[error(transparent)]
    Dtw(#[from] arcade_dtw::Error),
    /// The planner could not produce a path.
    #[error(transparent)]
    Plan(#[from] crate::planner::PlanError),
}
