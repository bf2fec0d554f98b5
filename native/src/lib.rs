//! humanoid-hil's emulated hardware side at native speed.
//!
//! One Python module, `hw_native`, with one submodule-free flat API; each concept lives in
//! its own Rust file and registers its classes and functions here.
use pyo3::prelude::*;

mod actuator;
mod sensors;

/// The version of the native module (the Python side refuses a stale build).
#[pyfunction]
fn version() -> &'static str {
    env!("CARGO_PKG_VERSION")
}

#[pymodule]
fn hw_native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(version, m)?)?;
    m.add_class::<actuator::ActuatorArrayCore>()?;
    m.add_class::<sensors::JointSensorCore>()?;
    m.add_class::<sensors::FtSensorCore>()?;
    Ok(())
}
