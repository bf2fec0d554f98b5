//! The project's Python exceptions (`bus.errors`, root `HilError`), raised from Rust.
//!
//! The classes are looked up in `bus.errors` when an error is raised (never on the hot
//! path), so a native error is the same class as the Python implementation's.
use pyo3::prelude::*;

fn project_error(py: Python<'_>, class: &str, msg: &str) -> PyErr {
    match py.import("bus.errors").and_then(|m| m.getattr(class)) {
        Ok(cls) => PyErr::from_type(
            cls.cast_into().expect("bus.errors holds classes"),
            msg.to_owned(),
        ),
        // outside the project (hw_native used on its own): the nearest built-in error
        Err(_) => pyo3::exceptions::PyValueError::new_err(msg.to_owned()),
    }
}

/// `bus.errors.FrameLengthError(msg)`: a payload too long for its frame kind.
pub fn frame_length_error(py: Python<'_>, msg: &str) -> PyErr {
    project_error(py, "FrameLengthError", msg)
}

/// `bus.errors.ConfigError(msg)`: an invalid construction argument.
pub fn config_error(py: Python<'_>, msg: &str) -> PyErr {
    project_error(py, "ConfigError", msg)
}
