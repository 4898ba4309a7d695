//! `arcade._native`: the PyO3 extension module behind the `arcade` Python package.
//!
//! A thin layer: argument conversion (NumPy in and out, shapes checked before
//! the GIL is released), error mapping to the `arcade.ArcadeError` hierarchy,
//! and `py.detach` around anything that takes time. The logic lives in the
//! library crates.

mod collision;
mod dataset;
mod dtw;
mod errors;
mod parallel;
mod plan;
mod review;
mod robot;
mod task;

use pyo3::prelude::*;

/// The native module.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    errors::register(m)?;
    m.add_class::<robot::Robot>()?;
    m.add_class::<robot::Group>()?;
    dtw::register(m)?;
    collision::register(m)?;
    dataset::register(m)?;
    plan::register(m)?;
    review::register(m)?;
    task::register(m)?;
    Ok(())
}
