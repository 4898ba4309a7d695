//! Planner (in progress).
use thiserror::Error;
/// Planning errors.
#[derive(Debug, Error)]
pub enum PlanError {
    /// Invalid input.
    #[error("{0}")]
    Invalid(String),
}
