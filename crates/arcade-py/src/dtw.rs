//! Bindings of `arcade-dtw`: `dtw_distance` and `dtw_validate` (Algorithm 2).
//!
//! Conversion only: arrays are checked to be 2-D `(n, D)` float64 and copied into row-major
//! buffers while the GIL is held (contiguous ones in parallel) (so that Python code running while it is released cannot change
//! them under us; the copy is O(n D), the work O(n m D) per pair), then the library call runs in
//! `py.detach`. Every other check (matching dimensions, empty series, NaN, beta, at least two
//! accepted demonstrations) is the library's, mapped by `crate::errors::dtw_error`.

use arcade_dtw::{Series, Validator, ValidatorOptions};
use numpy::{IntoPyArray, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyModule};
use rayon::prelude::*;

use crate::errors::dtw_error;

/// An `(n, D)` series copied out of a NumPy array, row-major.
struct OwnedSeries {
    data: Vec<f64>,
    dims: usize,
}

impl OwnedSeries {
    fn from_array(array: &PyReadonlyArray2<'_, f64>) -> Self {
        let dims = array.shape()[1];
        // `as_slice` also accepts Fortran order (column-major memory), so test for C order.
        let data = match array.as_slice() {
            Ok(slice) if array.is_c_contiguous() => slice.to_vec(),
            // Otherwise iterate in logical (row-major) order.
            _ => array.as_array().iter().copied().collect(),
        };
        Self { data, dims }
    }

    /// Copies every array; C-contiguous ones (the usual case) in parallel on the module's
    /// pool. The copies are plain memory copies that touch no Python object, so they may run
    /// on other threads while this one holds the GIL; Python code cannot run meanwhile.
    fn from_arrays(arrays: &[PyReadonlyArray2<'_, f64>]) -> Vec<Self> {
        let views: Vec<Result<(&[f64], usize), Self>> = arrays
            .iter()
            .map(|a| match a.as_slice() {
                Ok(slice) if a.is_c_contiguous() => Ok((slice, a.shape()[1])),
                _ => Err(Self::from_array(a)),
            })
            .collect();
        crate::parallel::install(|| {
            views
                .into_par_iter()
                .map(|v| match v {
                    Ok((slice, dims)) => Self {
                        data: slice.to_vec(),
                        dims,
                    },
                    Err(owned) => owned,
                })
                .collect()
        })
    }

    fn series(&self) -> arcade_dtw::Result<Series<'_>> {
        Series::new(&self.data, self.dims)
    }
}

/// DTW distance between two series.
///
/// `a` has shape `(n, D)`, `b` shape `(m, D)` (float64). The distance is dtaidistance's
/// `dtw_ndim.distance` with default arguments: squared Euclidean local cost, no window, square
/// root of the total. `band` (optional) restricts the warping to `|i - j| <= max(band, |n - m|)`,
/// which changes the definition.
///
/// Raises `arcade.ArcadeError` (a subclass) on mismatched dimensions, empty series or
/// non-finite values.
#[pyfunction]
#[pyo3(signature = (a, b, band = None))]
fn dtw_distance(
    py: Python<'_>,
    a: PyReadonlyArray2<'_, f64>,
    b: PyReadonlyArray2<'_, f64>,
    band: Option<usize>,
) -> PyResult<f64> {
    let a = OwnedSeries::from_array(&a);
    let b = OwnedSeries::from_array(&b);
    py.detach(|| arcade_dtw::dtw::distance_with_band(a.series()?, b.series()?, band))
        .map_err(dtw_error)
}

/// What `dtw_validate` hands back from the computation, before conversion to Python.
struct ValidateOutput {
    decisions: Vec<arcade_dtw::Decision>,
    min_s: f64,
    threshold: f64,
    s_values: Vec<f64>,
}

/// Algorithm 2: validates `candidates` against the `accepted` demonstrations.
///
/// `accepted` and `candidates` are lists of `(n_i, D)` float64 arrays (lengths may differ). The
/// threshold is `beta * min(S)` with `S_i = sum_{j != i} DTW(A_i, A_j)`. Candidate `j` has global
/// index `first_index + j`; its left-out index `l` depends on `(seed, first_index + j)` only.
/// With `early_abandon`, a candidate whose sum is proven to exceed the threshold is stopped early
/// (same decisions; `delta` is then a lower bound and `abandoned` is set).
///
/// Returns a dict: `accepted` (bool), `l` (int64), `delta` (float64), `abandoned` (bool),
/// `index` (uint64) arrays with one entry per candidate, and `min_s` (float), `threshold`
/// (float), `s_values` (float64 array, one per accepted demonstration).
///
/// Runs on the module's rayon thread pool (size from `RAYON_NUM_THREADS`, default: all cores;
/// safe in forked children, see `crate::parallel`) with the GIL released.
#[pyfunction]
#[pyo3(signature = (accepted, candidates, beta, seed, first_index = 0, early_abandon = true))]
fn dtw_validate<'py>(
    py: Python<'py>,
    accepted: Vec<PyReadonlyArray2<'py, f64>>,
    candidates: Vec<PyReadonlyArray2<'py, f64>>,
    beta: f64,
    seed: u64,
    first_index: u64,
    early_abandon: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let accepted = OwnedSeries::from_arrays(&accepted);
    let candidates = OwnedSeries::from_arrays(&candidates);
    let out = py
        .detach(|| {
            crate::parallel::install(|| -> arcade_dtw::Result<ValidateOutput> {
                let accepted = accepted
                    .iter()
                    .map(OwnedSeries::series)
                    .collect::<arcade_dtw::Result<Vec<_>>>()?;
                let candidates = candidates
                    .iter()
                    .map(OwnedSeries::series)
                    .collect::<arcade_dtw::Result<Vec<_>>>()?;
                let validator =
                    Validator::new(&accepted, beta)?.with_options(ValidatorOptions {
                        early_abandon,
                        ..ValidatorOptions::default()
                    })?;
                let decisions = validator.validate(&candidates, seed, first_index)?;
                Ok(ValidateOutput {
                    decisions,
                    min_s: validator.min_s(),
                    threshold: validator.threshold(),
                    s_values: validator.s_values().to_vec(),
                })
            })
        })
        .map_err(dtw_error)?;

    let d = &out.decisions;
    let dict = PyDict::new(py);
    let accepted_flags: Vec<bool> = d.iter().map(|x| x.accepted).collect();
    // l < H, which is a list length: it fits in i64.
    let left_out: Vec<i64> = d
        .iter()
        .map(|x| i64::try_from(x.left_out).unwrap_or(i64::MAX))
        .collect();
    let delta: Vec<f64> = d.iter().map(|x| x.delta).collect();
    let abandoned: Vec<bool> = d.iter().map(|x| x.abandoned).collect();
    let index: Vec<u64> = d.iter().map(|x| x.index).collect();
    dict.set_item("accepted", accepted_flags.into_pyarray(py))?;
    dict.set_item("l", left_out.into_pyarray(py))?;
    dict.set_item("delta", delta.into_pyarray(py))?;
    dict.set_item("abandoned", abandoned.into_pyarray(py))?;
    dict.set_item("index", index.into_pyarray(py))?;
    dict.set_item("min_s", out.min_s)?;
    dict.set_item("threshold", out.threshold)?;
    dict.set_item("s_values", out.s_values.into_pyarray(py))?;
    Ok(dict)
}

/// Adds `dtw_distance` and `dtw_validate` to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(dtw_distance, m)?)?;
    m.add_function(wrap_pyfunction!(dtw_validate, m)?)?;
    Ok(())
}
