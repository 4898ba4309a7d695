//! Exact multivariate dynamic time warping.
//!
//! The distance is the one of dtaidistance's `dtw_ndim.distance` and tslearn's `dtw` with their
//! default arguments: local cost = squared Euclidean distance between the two D-dimensional
//! points, recurrence over the three neighbours (no window), result = square root of the
//! accumulated cost. See [`scalar`] for the exact floating-point definition and the optional band,
//! [`batch`] for the SIMD kernel that computes one query against many candidates at once with
//! bit-identical results.
//!
//! ```
//! use arcade_dtw::{Series, dtw};
//! let a = Series::new(&[0.0, 1.0, 2.0], 1)?;
//! let b = Series::new(&[0.0, 2.0], 1)?;
//! assert_eq!(dtw::distance(a, b)?, 1.0);
//! # Ok::<(), arcade_dtw::Error>(())
//! ```

pub mod batch;
pub mod scalar;

use crate::error::{Result, Which};
use crate::series::Series;

/// What an (optionally abandoning) kernel found for one pair.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Outcome {
    /// The exact squared cost.
    Finished(f64),
    /// Stopped: the minimum of a whole row, a lower bound of the squared cost, exceeded the
    /// budget.
    Abandoned {
        /// That row minimum.
        row_min: f64,
    },
}

/// The abandoning kernels test the row minimum only on every `ABANDON_EVERY`-th row (rows
/// `ABANDON_EVERY - 1, 2 * ABANDON_EVERY - 1, ...`, never the last one) and compute it only there.
///
/// Row minima never decrease down the matrix (see [`scalar`]), so testing fewer rows is still
/// exact: a candidate is abandoned at most `ABANDON_EVERY - 1` rows later than with a test on
/// every row, never wrongly. It takes the per-cell `min` of the row minimum and the per-lane
/// test out of 7 of every 8 rows; with a test on every row, abandoning ran slower than the full
/// computation on the BENCHMARKS.md workload at length 100 (8.7x against 10.2x dtaidistance's
/// rate, one thread), because most rejected candidates cross the threshold only in their last
/// accepted demonstration or two. Every kernel uses the same rows, so their lower bounds agree.
pub(crate) const ABANDON_EVERY: usize = 8;

/// Whether an abandoning kernel tests row `i` of `n` (see [`ABANDON_EVERY`]).
#[inline(always)]
pub(crate) fn tests_row(i: usize, n: usize) -> bool {
    (i + 1).is_multiple_of(ABANDON_EVERY) && i + 1 < n
}

/// `min` as one `minpd`-style compare-and-select. Exact for the values DTW produces (no NaN, no
/// `-0.0`), so every kernel agrees on it whatever the argument order.
#[inline(always)]
pub(crate) fn min2(a: f64, b: f64) -> f64 {
    if a < b { a } else { b }
}

fn check_pair(a: &Series<'_>, b: &Series<'_>) -> Result<()> {
    a.check(Which::A)?;
    b.check_dims(a.dims(), Which::B)
}

/// DTW distance between `a` and `b` (no band): the square root of [`squared_cost`].
///
/// Errors: the series differ in dimension, or one is empty or has a non-finite value.
pub fn distance(a: Series<'_>, b: Series<'_>) -> Result<f64> {
    squared_cost(a, b, None).map(f64::sqrt)
}

/// DTW distance with an optional Sakoe-Chiba band of half-width `band` (`None`: no band).
///
/// A band changes the definition (see [`scalar`] for how it treats series of different lengths);
/// `band = None` is the distance of Algorithm 2.
pub fn distance_with_band(a: Series<'_>, b: Series<'_>, band: Option<usize>) -> Result<f64> {
    squared_cost(a, b, band).map(f64::sqrt)
}

/// Accumulated squared cost `D(n-1, m-1)` (the DTW distance squared), optionally banded.
pub fn squared_cost(a: Series<'_>, b: Series<'_>, band: Option<usize>) -> Result<f64> {
    check_pair(&a, &b)?;
    let out = scalar::squared_cost::<false>(
        a.data(),
        b.data(),
        a.dims(),
        band,
        f64::INFINITY,
        &mut Vec::new(),
    );
    Ok(match out {
        Outcome::Finished(x) | Outcome::Abandoned { row_min: x } => x,
    })
}

/// Accumulated squared cost, or `None` once the minimum of a whole row of the cost matrix exceeds
/// `max_squared_cost` (which proves that the result would exceed it too).
///
/// `Some(x)` is always the exact squared cost, which may still exceed `max_squared_cost` (a final
/// row can hold a cell below the threshold and end above it). `None` therefore means exactly
/// "the squared cost is `> max_squared_cost`"; values equal to the threshold are never abandoned,
/// and a NaN threshold never abandons.
pub fn squared_cost_or_abandon(
    a: Series<'_>,
    b: Series<'_>,
    band: Option<usize>,
    max_squared_cost: f64,
) -> Result<Option<f64>> {
    check_pair(&a, &b)?;
    let out = scalar::squared_cost::<true>(
        a.data(),
        b.data(),
        a.dims(),
        band,
        max_squared_cost,
        &mut Vec::new(),
    );
    Ok(match out {
        Outcome::Finished(x) => Some(x),
        Outcome::Abandoned { .. } => None,
    })
}
