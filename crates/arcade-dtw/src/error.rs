//! Errors of `arcade-dtw`.

use std::fmt;

/// Which input series an error is about.
///
/// Candidates are named by their *global* index (`first_index + position` in
/// [`Validator::validate`](crate::Validator::validate)), so that a message from a batch in the
/// middle of a scale run points at the candidate the user knows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Which {
    /// The first argument of a two-series function.
    A,
    /// The second argument of a two-series function.
    B,
    /// The query of a batched computation.
    Query,
    /// Accepted demonstration number `i` (0-based).
    Accepted(usize),
    /// Candidate with global index `k`.
    Candidate(u64),
}

impl fmt::Display for Which {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Which::A => write!(f, "series a"),
            Which::B => write!(f, "series b"),
            Which::Query => write!(f, "the query"),
            Which::Accepted(i) => write!(f, "accepted demonstration {i}"),
            Which::Candidate(k) => write!(f, "candidate {k}"),
        }
    }
}

/// Everything that can go wrong in `arcade-dtw`.
///
/// Every variant is about the input: the kernels themselves cannot fail once it is checked.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A series was declared with zero dimensions per point.
    #[error("a series needs at least one dimension per point, got dims = {dims}")]
    InvalidDims {
        /// The number of dimensions given.
        dims: usize,
    },
    /// The flat data of a series is not a whole number of points.
    #[error("series data of length {len} is not a multiple of dims = {dims}")]
    RaggedLength {
        /// Length of the flat data slice.
        len: usize,
        /// Declared dimensions per point.
        dims: usize,
    },
    /// Two series that must have the same point dimension do not.
    #[error("{which} has {found} dimensions per point, expected {expected}")]
    DimensionMismatch {
        /// Dimension required (of the first series, or of the accepted set).
        expected: usize,
        /// Dimension found.
        found: usize,
        /// The offending series.
        which: Which,
    },
    /// A series has no points (DTW is undefined).
    #[error("{which} is empty")]
    EmptySeries {
        /// The offending series.
        which: Which,
    },
    /// A series contains NaN or an infinity.
    #[error("{which} has a non-finite value at time step {index}, dimension {dim}")]
    NonFinite {
        /// The offending series.
        which: Which,
        /// Time step (point index) of the first non-finite value.
        index: usize,
        /// Dimension of that value within the point.
        dim: usize,
    },
    /// Algorithm 2 needs at least two accepted demonstrations (it sums over pairs).
    #[error("validation needs at least 2 accepted demonstrations, got {count}")]
    TooFewAccepted {
        /// The number given.
        count: usize,
    },
    /// The acceptance factor beta must be finite and positive.
    #[error("beta must be finite and > 0, got {beta}")]
    InvalidBeta {
        /// The value given.
        beta: f64,
    },
    /// A per-candidate list (such as abandoning budgets) does not have one entry per candidate.
    #[error("got {budgets} budgets for {candidates} candidates")]
    BudgetCount {
        /// Number of candidates.
        candidates: usize,
        /// Number of budgets.
        budgets: usize,
    },
    /// A list of candidate indices does not have one entry per candidate.
    #[error("got {indices} candidate indices for {candidates} candidates")]
    IndexCount {
        /// Number of candidates.
        candidates: usize,
        /// Number of indices.
        indices: usize,
    },
    /// A SIMD kernel was requested explicitly on a CPU that does not support it.
    #[error("the {level} DTW kernel is not supported by this CPU")]
    UnsupportedSimd {
        /// The level requested.
        level: crate::SimdLevel,
    },
}

/// `Result` with this crate's [`Error`] as the default error type.
pub type Result<T, E = Error> = std::result::Result<T, E>;
