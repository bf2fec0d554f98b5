"""The plant's joint and force sensors, vectorised over joints and F/T sites.

:class:`JointSensorArray` has exactly the semantics and seeding of
:class:`plant.sensors.JointSensors` (the same noise stream per ``(seed, joint)``), drawn in
blocks of ``_BLOCK`` ticks; :class:`FtSensors` reads the 6-axis F/T sites (ankles, wrists) in
their own frames.

Both are the reference implementation (the test oracle) of the native sensors the plant runs,
:class:`plant.native.NativeJointSensorArray` and :class:`plant.native.NativeFtSensors`, which
inherit the noise draws from here and must read bit-identically (``tests/plant/test_native.py``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import mujoco
import numpy as np
import numpy.typing as npt

from bus.errors import ConfigError
from bus.messages import (
    FtReading,
)
from bus.seeds import rng_for
from plant.config import FtParams, SensorParams

Array = npt.NDArray[np.float64]

_BLOCK = 1024  # ticks of sensor noise drawn at once


class JointSensorArray:
    """:class:`plant.sensors.JointSensors` of ``n`` joints at once, identical readings.

    Each joint's noise comes from its own ``rng_for(seed, f"sensor/{joint}")``, drawn in blocks
    of ``2 × 1024`` normals (torque, current, torque, current, ...) exactly like JointSensors.
    """

    def __init__(
        self,
        params: Sequence[SensorParams],
        gear_ratios: Sequence[float],
        seed: int,
        joints: Sequence[str],
    ) -> None:
        two_pi = 2.0 * math.pi
        self.motor_step_rad = np.array(
            [
                two_pi / (p.motor_encoder_counts_per_rev * g)
                for p, g in zip(params, gear_ratios, strict=True)
            ]
        )
        self.link_step_rad = np.array([two_pi / p.link_encoder_counts_per_rev for p in params])
        self.torque_step_nm = np.array([p.torque_resolution_nm for p in params])
        self.current_step_a = np.array([p.current_resolution_a for p in params])
        self.torque_std = np.array([p.torque_noise_std_nm for p in params])
        self.current_std = np.array([p.current_noise_std_a for p in params])
        self._rngs = [rng_for(seed, f"sensor/{j}") for j in joints]
        self._noise = np.empty((0, 2, len(joints)))
        self._k = 0

    def _refill(self) -> None:
        block = np.stack([r.standard_normal(2 * _BLOCK) for r in self._rngs])  # (n, 2·B)
        self._noise = np.ascontiguousarray(
            block.reshape(len(self._rngs), _BLOCK, 2).transpose(1, 2, 0)
        )
        self._k = 0

    def _next_noise(self) -> Array:
        """This tick's standard normal draws, ``(2, n)``: torque row, current row."""
        if self._k >= len(self._noise):
            self._refill()
        noise = self._noise[self._k]
        self._k += 1
        return noise

    def read(
        self, theta_rad: Array, q_rad: Array, spring_torque_nm: Array, current_a: Array
    ) -> tuple[Array, Array, Array, Array]:
        """One sample of every joint: (motor position rad, link position rad, torque N·m,
        current A), as new arrays."""
        noise = self._next_noise()
        torque = spring_torque_nm + self.torque_std * noise[0]
        current = current_a + self.current_std * noise[1]
        ms, ls, ts, cs = (
            self.motor_step_rad,
            self.link_step_rad,
            self.torque_step_nm,
            self.current_step_a,
        )
        return (
            np.floor(theta_rad / ms) * ms,
            np.floor(q_rad / ls) * ls,
            np.floor(torque / ts + 0.5) * ts,
            np.floor(current / cs + 0.5) * cs,
        )


class FtSensors:
    """The 6-axis F/T sensors of the MJCF (``<site>_force`` and ``<site>_torque``), noisy."""

    def __init__(self, model: mujoco.MjModel, params: FtParams, seed: int) -> None:
        self.names = tuple(params.sites)
        adr = []
        for s in self.names:
            ids = [
                mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, f"{s}_{k}")
                for k in ("force", "torque")
            ]
            if min(ids) < 0:
                raise ConfigError(
                    f"plant.ft.sites: the MJCF has no sensors '{s}_force' and '{s}_torque'"
                )
            adr.append((int(model.sensor_adr[ids[0]]), int(model.sensor_adr[ids[1]])))
        self._idx = np.array(
            [[f + i for i in range(3)] + [t + i for i in range(3)] for f, t in adr], dtype=np.intp
        )
        self._std = np.array([params.force_noise_std_n] * 3 + [params.torque_noise_std_nm] * 3)
        self._rngs = [rng_for(seed, f"sensor/ft/{s}") for s in self.names]
        self._noise = np.empty((0, len(self.names), 6))
        self._k = 0

    def _refill(self) -> None:
        block = np.stack([r.standard_normal((_BLOCK, 6)) for r in self._rngs])  # (n, B, 6)
        self._noise = np.ascontiguousarray(block.transpose(1, 0, 2))
        self._k = 0

    def true_wrenches(self, data: mujoco.MjData) -> Array:
        """(n_sensors, 6): force N, torque N·m in each site frame, noise-free."""
        return data.sensordata[self._idx]

    def read(self, t_ns: int, sensordata: Array) -> tuple[FtReading, ...]:
        """One noisy sample of every sensor (``sensordata``: the model's ``data.sensordata``)."""
        if self._k >= len(self._noise):
            self._refill()
        w = (sensordata[self._idx] + self._std * self._noise[self._k]).tolist()
        self._k += 1
        return tuple(
            FtReading(t_ns, name, (r[0], r[1], r[2]), (r[3], r[4], r[5]))
            for name, r in zip(self.names, w, strict=True)
        )
