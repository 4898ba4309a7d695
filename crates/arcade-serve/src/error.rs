//! Errors of the servers.

use std::path::PathBuf;

/// An error of a server or of the data it serves.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A dataset, robot or scene error.
    #[error(transparent)]
    Core(#[from] arcade_core::Error),
    /// A planning-library error (loading a demo's context, the world, the reviewer).
    #[error(transparent)]
    Plan(#[from] arcade_plan::Error),
    /// An input that cannot be used.
    #[error("{what}: {reason}")]
    Invalid {
        /// What was wrong.
        what: String,
        /// Why.
        reason: String,
    },
    /// A file that could not be read or written.
    #[error("cannot {action} ({source}): {}", path.display())]
    Io {
        /// What was being done ("read", "write", ...).
        action: &'static str,
        /// The file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// The decisions file next to the output cannot be used.
    #[error("review decisions: {reason}, in {}", path.display())]
    Decisions {
        /// The decisions file.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// The server could not listen on an address.
    #[error("cannot listen on {addr}: {reason}")]
    Bind {
        /// The address asked for.
        addr: String,
        /// Why.
        reason: String,
    },
}

/// The result type of this crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;

pub(crate) fn invalid(what: impl Into<String>, reason: impl Into<String>) -> Error {
    Error::Invalid {
        what: what.into(),
        reason: reason.into(),
    }
}
