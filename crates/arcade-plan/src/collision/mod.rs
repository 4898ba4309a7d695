//! Collision model (in progress).
use thiserror::Error;
/// Collision model errors.
#[derive(Debug, Error)]
pub enum CollisionError {
    /// Invalid input.
    #[error("{0}")]
    Invalid(String),
}
