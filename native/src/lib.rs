//! humanoid-hil's emulated hardware side at native speed.
//!
//! One Python module, `hw_native`, with one submodule-free flat API; each concept lives in
//! its own Rust file and registers its classes and functions here.
use pyo3::prelude::*;

// ---- CAN wire model and endpoint core (branch wire)
mod can_timing;
mod endpoint;
mod errors;
mod link;
mod wire;

/// The version of the native module (the Python side refuses a stale build).
#[pyfunction]
fn version() -> &'static str {
    env!("CARGO_PKG_VERSION")
}

#[pymodule]
fn hw_native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(version, m)?)?;
    // ---- CAN wire model and endpoint core
    m.add_function(wrap_pyfunction!(can_timing::py_frame_time_ns, m)?)?;
    m.add_class::<wire::WireModel>()?;
    m.add_class::<link::LinkDraws>()?;
    m.add_class::<endpoint::EndpointCore>()?;
    Ok(())
}
