"""The plant's hot loops at native speed: actuators and sensors in ``hw_native``.

ARCHITECTURE.md §10: the emulated hardware side's per-tick work is one native extension
(``native/``, Rust + PyO3, built by ``make setup``). This module is its plant half:

* :class:`NativeActuatorArray` is :class:`plant.actuator_array.ActuatorArray` with
  ``hold_voltages``, ``substep_held``, ``spring_torque`` and ``friction_torque`` run by
  ``hw_native.ActuatorArrayCore`` on the same state arrays;
* :class:`NativeJointSensorArray` and :class:`NativeFtSensors` are
  :class:`plant.sensor_arrays.JointSensorArray` and :class:`plant.sensor_arrays.FtSensors`
  with their per-tick ``read`` in ``hw_native.JointSensorCore`` / ``FtSensorCore``.

The numpy classes are the reference implementation (the test oracle); these are what
:class:`plant.plant.Plant` runs (every robot). They are bit-identical to the references, not
merely close: the native code performs the same IEEE-754 operations in the same order, calls
numpy's own float64 ``tanh``/``arctanh``/``exp`` kernels (numpy's ``tanh`` is not glibc's),
and receives its noise from the very numpy ``Generator`` draws of the references (this module
draws the noise blocks exactly as they do and hands one tick's row to native code). Everything
computed once at construction (coefficients, steps, indices) is computed by the references'
own ``__init__``. ``tests/plant/test_native.py`` drives both side by side (hypothesis) and
compares states bit for bit; the whole-run ``trace_sha256`` is unchanged.

``hw_native`` missing or stale (built from another branch): importing this module raises
:class:`bus.errors.NativeModuleError`, which says to run ``make setup`` (:mod:`bus.native`).
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np
import numpy.typing as npt

from bus.messages import FtReading
from bus.native import hw_native
from plant.actuator_array import ActuatorArray
from plant.config import ActuatorParams, FtParams, SensorParams
from plant.sensor_arrays import FtSensors, JointSensorArray

Array = npt.NDArray[np.float64]


class NativeActuatorArray(ActuatorArray):
    """:class:`ActuatorArray` (same state, same results, bit for bit) with its per-substep
    work in ``hw_native.ActuatorArrayCore``.

    The state arrays ``theta``, ``theta_dot``, ``current``, ``voltage`` are the reference's,
    shared with the core, which updates them in place: read them, and change them only through
    :meth:`set_state`. Inputs are float64 numpy arrays of length ``n`` (contiguous).
    """

    def __init__(self, params: Sequence[ActuatorParams], dt_s: float) -> None:
        super().__init__(params, dt_s)
        self.core: hw_native.ActuatorArrayCore = hw_native.ActuatorArrayCore(
            self.dt_s,
            self.coefficients(),
            self.theta,
            self.theta_dot,
            self.current,
            self.voltage,
            self._v_over_r,
        )

    def coefficients(self) -> dict[str, Array]:
        """The reference's per-joint constants the hot path reads, by the core's names."""
        return {
            "v_supply": self.v_supply,
            "neg_v_supply": self.neg_v_supply,
            "inv_r": self.inv_r,
            "ke_n_over_r": self._ke_n_over_r,
            "decay": self.decay,
            "mean": self.mean,
            "i_limit": self.i_limit,
            "neg_i_limit": self.neg_i_limit,
            "kt_n": self.kt_n,
            "j_out": self.j_out,
            "a_lin": self.a_lin,
            "k_s": self.k_s,
            "d_s": self.d_s,
            "t_co": self.t_co,
            "t_st": self.t_st,
            "inv_vs": self.inv_vs,
            "inv_eps": self.inv_eps,
            "eps": self._eps,
            "tol_abs": self._tol_abs,
            "dt_t_max": self._dt_t_max,
            "c": self._c,
            "inv_a": self._inv_a,
            "inv_c": self._inv_c,
            "thr": self._thr,
            "c_inv_eps": self._c_inv_eps,
            "a_plus_c_inv_eps": self._a_plus_c_inv_eps,
            "t_v": self.t_v,
        }

    def spring_torque(self, q_rad: Array, q_dot_rad_s: Array, out: Array | None = None) -> Array:
        """``τ_s = k_s (θ - q) + d_s (θ̇ - q̇)`` per joint, N·m (into ``out`` if given)."""
        if out is None:
            out = np.empty(self.n_joints)
        self.core.spring_torque(q_rad, q_dot_rad_s, out)
        return out

    def friction_torque(self, velocity_rad_s: Array, out: Array | None = None) -> Array:
        """``τ_fric(θ̇)`` per joint, N·m (output side); into ``out`` (not ``velocity_rad_s``)
        if given."""
        if out is None:
            out = np.empty(self.n_joints)
        self.core.friction_torque(velocity_rad_s, out)
        return out

    def hold_voltages(self, voltages_v: Array) -> None:
        """PWM voltages (finite or ±inf, V; NaN already replaced by the caller) saturated at
        ±supply, held by the following :meth:`substep_held` calls."""
        self.core.hold_voltages(np.asarray(voltages_v, dtype=np.float64))

    def substep_held(self, spring_torque_nm: Array) -> None:
        """One physics step of every joint under the held voltages (see the reference)."""
        self.core.substep_held(spring_torque_nm)

    def substep_spring(self, tau: Array, q_rad: Array, q_dot_rad_s: Array, qfrc: Array) -> None:
        """:meth:`substep_held` under ``tau`` (N·m), then the spring torque of the new state
        against the link's ``q``, ``q̇`` into ``tau`` and ``qfrc`` (MuJoCo's applied forces of
        the joints): one native call per physics substep."""
        self.core.substep_spring(tau, q_rad, q_dot_rad_s, qfrc)


class NativeJointSensorArray(JointSensorArray):
    """:class:`JointSensorArray` (same noise stream, same readings, bit for bit) whose
    quantisation runs in ``hw_native.JointSensorCore``; the noise is still drawn here."""

    def __init__(
        self,
        params: Sequence[SensorParams],
        gear_ratios: Sequence[float],
        seed: int,
        joints: Sequence[str],
    ) -> None:
        super().__init__(params, gear_ratios, seed, joints)
        self.core: hw_native.JointSensorCore = hw_native.JointSensorCore(
            self.motor_step_rad,
            self.link_step_rad,
            self.torque_step_nm,
            self.current_step_a,
            self.torque_std,
            self.current_std,
        )

    def read(
        self, theta_rad: Array, q_rad: Array, spring_torque_nm: Array, current_a: Array
    ) -> tuple[Array, Array, Array, Array]:
        """One sample of every joint: (motor position rad, link position rad, torque N·m,
        current A), as new arrays."""
        return self.core.read(theta_rad, q_rad, spring_torque_nm, current_a, self._next_noise())


class NativeFtSensors(FtSensors):
    """:class:`FtSensors` (same noise stream, same readings) whose gather-and-add runs in
    ``hw_native.FtSensorCore``."""

    def __init__(self, model: mujoco.MjModel, params: FtParams, seed: int) -> None:
        super().__init__(model, params, seed)
        self.core: hw_native.FtSensorCore = hw_native.FtSensorCore(self._idx, self._std)

    def read(self, t_ns: int, sensordata: Array) -> tuple[FtReading, ...]:
        """One noisy sample of every sensor (``sensordata``: the model's ``data.sensordata``)."""
        if self._k >= len(self._noise):
            self._refill()
        w = self.core.read(sensordata, self._noise[self._k])
        self._k += 1
        return tuple(
            FtReading(t_ns, name, (r[0], r[1], r[2]), (r[3], r[4], r[5]))
            for name, r in zip(self.names, w, strict=True)
        )
