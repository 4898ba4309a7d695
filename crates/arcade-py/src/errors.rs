//! The Python exception hierarchy and the mapping from library errors.
//!
//! `arcade.ArcadeError` is the base; each library error kind maps to one
//! subclass, so users can catch what they mean (`except arcade.IkError`).

use pyo3::create_exception;
use pyo3::exceptions::PyException;
use pyo3::prelude::*;

create_exception!(
    arcade,
    ArcadeError,
    PyException,
    "Base class of all ARCADE errors."
);
create_exception!(
    arcade,
    UrdfError,
    ArcadeError,
    "A robot description that cannot be used: malformed URDF, unsupported joints, unknown links or groups."
);
create_exception!(
    arcade,
    InputError,
    ArcadeError,
    "An argument with the wrong shape, a non-finite value, a joint value outside its limits, an unknown joint."
);
create_exception!(
    arcade,
    FileError,
    ArcadeError,
    "A file that cannot be read or written."
);
create_exception!(
    arcade,
    IkError,
    ArcadeError,
    "Inverse kinematics found no configuration within tolerance."
);
create_exception!(
    arcade,
    ValidationError,
    ArcadeError,
    "DTW validation cannot run on the given data."
);
create_exception!(
    arcade,
    DatasetError,
    ArcadeError,
    "A dataset or recording that cannot be read or written."
);
create_exception!(
    arcade,
    PlanningError,
    ArcadeError,
    "Motion planning or candidate generation failed."
);

/// The message of an error and its sources, on one line.
pub fn chain_message(e: &dyn std::error::Error) -> String {
    let mut msg = e.to_string();
    let mut src = e.source();
    while let Some(s) = src {
        let s_msg = s.to_string();
        if !msg.contains(&s_msg) {
            msg.push_str(": ");
            msg.push_str(&s_msg);
        }
        src = s.source();
    }
    msg
}

/// Maps an `arcade-core` error to its Python exception.
pub fn core_error(e: arcade_core::Error) -> PyErr {
    use arcade_core::Error as E;
    let msg = chain_message(&e);
    match e {
        E::Io { .. } => FileError::new_err(msg),
        E::Dataset { .. } | E::Cdr { .. } => DatasetError::new_err(msg),
        E::IkFailed { .. } => IkError::new_err(msg),
        E::DimensionMismatch { .. }
        | E::NonFinite { .. }
        | E::OutOfLimits { .. }
        | E::UnknownJoint { .. }
        | E::InvalidArgument { .. } => InputError::new_err(msg),
        _ => UrdfError::new_err(msg),
    }
}

/// Maps an `arcade-dtw` error to its Python exception.
pub fn dtw_error(e: arcade_dtw::Error) -> PyErr {
    ValidationError::new_err(chain_message(&e))
}

/// Adds the exception classes to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("ArcadeError", py.get_type::<ArcadeError>())?;
    m.add("UrdfError", py.get_type::<UrdfError>())?;
    m.add("InputError", py.get_type::<InputError>())?;
    m.add("FileError", py.get_type::<FileError>())?;
    m.add("IkError", py.get_type::<IkError>())?;
    m.add("ValidationError", py.get_type::<ValidationError>())?;
    m.add("DatasetError", py.get_type::<DatasetError>())?;
    m.add("PlanningError", py.get_type::<PlanningError>())?;
    Ok(())
}
