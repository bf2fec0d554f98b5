//! humanoid-hil's emulated hardware side at native speed.
//!
//! One Python module, `hw_native`, with one submodule-free flat API; each concept lives in
//! its own Rust file and registers its classes and functions here.
use pyo3::prelude::*;

// ---- board firmware and codecs
mod board_host;
mod codec;
mod firmware;
mod joint_filter;
mod torque_laws;
// ---- CAN wire model and endpoint core
mod can_timing;
mod endpoint;
mod errors;
mod link;
mod wire;
// ---- actuators and joint/F/T sensors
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
    // ---- board firmware and codecs
    m.add_function(wrap_pyfunction!(codec::codec_messages, m)?)?;
    m.add_function(wrap_pyfunction!(codec::pack_values, m)?)?;
    m.add_function(wrap_pyfunction!(codec::unpack_values, m)?)?;
    m.add_function(wrap_pyfunction!(codec::pack_batch, m)?)?;
    m.add_function(wrap_pyfunction!(codec::unpack_batch, m)?)?;
    m.add_class::<board_host::PyBoardParams>()?;
    m.add_class::<board_host::BoardHostCore>()?;
    // ---- CAN wire model and endpoint core
    m.add_function(wrap_pyfunction!(can_timing::py_frame_time_ns, m)?)?;
    m.add_class::<wire::WireModel>()?;
    m.add_class::<link::LinkDraws>()?;
    m.add_class::<endpoint::EndpointCore>()?;
    // ---- actuators and joint/F/T sensors
    m.add_class::<actuator::ActuatorArrayCore>()?;
    m.add_class::<sensors::JointSensorCore>()?;
    m.add_class::<sensors::FtSensorCore>()?;
    Ok(())
}
