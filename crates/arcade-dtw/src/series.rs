//! A borrowed, row-major multivariate time series.

use crate::error::{Error, Result, Which};

/// A borrowed multivariate time series: `len()` points of `dims()` values each, stored row-major
/// (point after point) in one flat slice.
///
/// [`Series::new`] checks the shape (at least one dimension, whole points). Emptiness and
/// finiteness are checked by the functions that consume a series, so that the error can say which
/// series is wrong ([`Which`]).
///
/// ```
/// use arcade_dtw::Series;
/// // Three 2-D points: (0, 0), (1, 0), (1, 1).
/// let data = [0.0, 0.0, 1.0, 0.0, 1.0, 1.0];
/// let s = Series::new(&data, 2)?;
/// assert_eq!(s.len(), 3);
/// assert_eq!(s.point(1), Some(&[1.0, 0.0][..]));
/// # Ok::<(), arcade_dtw::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Series<'a> {
    data: &'a [f64],
    dims: usize,
}

impl<'a> Series<'a> {
    /// Wraps `data` (row-major, `dims` values per point).
    ///
    /// Errors: [`Error::InvalidDims`] if `dims == 0`, [`Error::RaggedLength`] if `data.len()` is
    /// not a multiple of `dims`.
    pub fn new(data: &'a [f64], dims: usize) -> Result<Self> {
        if dims == 0 {
            return Err(Error::InvalidDims { dims });
        }
        if !data.len().is_multiple_of(dims) {
            return Err(Error::RaggedLength {
                len: data.len(),
                dims,
            });
        }
        Ok(Self { data, dims })
    }

    /// The flat row-major data.
    pub fn data(&self) -> &'a [f64] {
        self.data
    }

    /// Values per point.
    pub fn dims(&self) -> usize {
        self.dims
    }

    /// Number of points (time steps).
    pub fn len(&self) -> usize {
        self.data.len() / self.dims
    }

    /// Whether the series has no points.
    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }

    /// Point `i`, or `None` past the end.
    pub fn point(&self, i: usize) -> Option<&'a [f64]> {
        let start = i.checked_mul(self.dims)?;
        self.data.get(start..start.checked_add(self.dims)?)
    }

    /// Checks that the series is non-empty and finite, naming it `which` in the error.
    pub(crate) fn check(&self, which: Which) -> Result<()> {
        if self.data.is_empty() {
            return Err(Error::EmptySeries { which });
        }
        if let Some(pos) = self.data.iter().position(|x| !x.is_finite()) {
            return Err(Error::NonFinite {
                which,
                index: pos / self.dims,
                dim: pos % self.dims,
            });
        }
        Ok(())
    }

    /// [`Series::check`] plus a dimension check against `expected`.
    pub(crate) fn check_dims(&self, expected: usize, which: Which) -> Result<()> {
        if self.dims != expected {
            return Err(Error::DimensionMismatch {
                expected,
                found: self.dims,
                which,
            });
        }
        self.check(which)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn shape_errors() {
        assert!(matches!(
            Series::new(&[1.0], 0),
            Err(Error::InvalidDims { dims: 0 })
        ));
        assert!(matches!(
            Series::new(&[1.0, 2.0, 3.0], 2),
            Err(Error::RaggedLength { len: 3, dims: 2 })
        ));
        let empty = Series::new(&[], 3).unwrap();
        assert!(empty.is_empty());
        assert!(matches!(
            empty.check(Which::A),
            Err(Error::EmptySeries { which: Which::A })
        ));
    }

    #[test]
    fn non_finite_is_located() {
        let data = [0.0, 1.0, 2.0, f64::NAN];
        let s = Series::new(&data, 2).unwrap();
        match s.check(Which::Candidate(7)) {
            Err(Error::NonFinite { which, index, dim }) => {
                assert_eq!((which, index, dim), (Which::Candidate(7), 1, 1));
            }
            other => panic!("unexpected {other:?}"),
        }
        let msg = s.check(Which::Candidate(7)).unwrap_err().to_string();
        assert_eq!(
            msg,
            "candidate 7 has a non-finite value at time step 1, dimension 1"
        );
    }

    #[test]
    fn points() {
        let data = [1.0, 2.0, 3.0, 4.0];
        let s = Series::new(&data, 2).unwrap();
        assert_eq!(s.len(), 2);
        assert_eq!(s.point(0), Some(&[1.0, 2.0][..]));
        assert_eq!(s.point(2), None);
        assert_eq!(s.point(usize::MAX), None);
    }
}
