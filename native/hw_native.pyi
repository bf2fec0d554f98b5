"""Type stubs of the native module ``hw_native`` (native/, Rust + PyO3); maturin ships this file.

Each part of the crate keeps its own section below, between its BEGIN and END markers.
"""

import numpy as np
import numpy.typing as npt

_F64 = npt.NDArray[np.float64]

def version() -> str:
    """The crate's version (the Python side refuses a stale build)."""

# ==== BEGIN plant: actuators and joint/F/T sensors (native/src/actuator.rs, sensors.rs) ====
# The references (test oracles): plant.actuator_array.ActuatorArray,
# plant.coman_sensors.JointSensorArray, plant.coman_sensors.FtSensors; the Python wrappers:
# plant.native. All arrays float64, 1-d of length n (one per joint), C-contiguous.

class ActuatorArrayCore:
    """``ActuatorArray``'s hot path, bit-identical, on the reference's own state arrays
    (``theta`` rad, ``theta_dot`` rad/s, ``current`` A, ``voltage`` V, ``v_over_r`` A), which
    it updates in place."""

    def __init__(
        self,
        dt_s: float,
        coefficients: dict[str, _F64],
        theta: _F64,
        theta_dot: _F64,
        current: _F64,
        voltage: _F64,
        v_over_r: _F64,
    ) -> None: ...
    @property
    def n_joints(self) -> int: ...
    @property
    def has_stribeck(self) -> bool: ...
    @property
    def last_iterations(self) -> int:
        """Newton iterations of the last substep's friction solve."""
    def hold_voltages(self, voltages_v: _F64) -> None:
        """Saturate at ±supply into ``voltage`` (NaN already replaced), ``v/R`` for the tick."""
    def substep_held(self, spring_torque_nm: _F64) -> None:
        """One physics step of every joint under the held voltages."""
    def spring_torque(
        self, q_rad: _F64, q_dot_rad_s: _F64, out: _F64, copy_to: _F64 | None = None
    ) -> None:
        """``k_s (θ - q) + d_s (θ̇ - q̇)`` N·m into ``out`` (and ``copy_to``)."""
    def substep_spring(self, tau: _F64, q_rad: _F64, q_dot_rad_s: _F64, copy_to: _F64) -> None:
        """``substep_held(tau)``, then the new state's spring torque into ``tau`` and
        ``copy_to``."""

class JointSensorCore:
    """``JointSensorArray.read``'s quantisation: encoders (floor), torque and current (noise,
    then nearest step)."""

    def __init__(
        self,
        motor_step_rad: _F64,
        link_step_rad: _F64,
        torque_step_nm: _F64,
        current_step_a: _F64,
        torque_std_nm: _F64,
        current_std_a: _F64,
    ) -> None: ...
    @property
    def n_joints(self) -> int: ...
    def read(
        self,
        theta_rad: _F64,
        q_rad: _F64,
        spring_torque_nm: _F64,
        current_a: _F64,
        noise: _F64,
    ) -> tuple[_F64, _F64, _F64, _F64]:
        """(motor rad, link rad, torque N·m, current A); ``noise``: (2, n) standard normals."""

class FtSensorCore:
    """``FtSensors.read``'s gather-and-add: ``sensordata[idx] + std * noise``."""

    def __init__(self, indices: npt.NDArray[np.intp], std: _F64) -> None: ...
    @property
    def n_sensors(self) -> int: ...
    def read(self, sensordata: _F64, noise: _F64) -> list[list[float]]:
        """``[[fx, fy, fz, tx, ty, tz], ...]`` (N, N·m); ``noise``: (n_sensors, 6)."""

# ==== END plant ====
