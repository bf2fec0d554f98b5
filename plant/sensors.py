"""Raw joint sensors as the motor board sees them: encoders, torque sensor, current sense.

* Motor-side encoder: ``motor_encoder_counts_per_rev`` counts per MOTOR revolution, read as
  the output-side angle ``θ`` (rad), so its output-side step is ``2π / (cpr N)``.
* Link-side encoder: ``link_encoder_counts_per_rev`` counts per LINK revolution on ``q`` (rad):
  the paper's "too coarse to differentiate" post-spring encoder.
* Torque sensor on the spring torque ``τ_s`` (N·m): Gaussian noise, then quantised.
* Current sense on the armature current ``i`` (A): Gaussian noise, then quantised.

Encoders count like real ones: ``count = floor(angle / step)``, reading ``count · step``
(multi-turn, no noise; the reading is always at or below the true angle, by less than a step).
The torque and current channels are ADCs whose offset is calibrated out: they round to the
nearest step (mid-tread), so a zero torque reads zero on average rather than −½ step.

Noise is seeded per joint with ``bus.seeds.rng_for(seed, f"sensor/{joint}")`` and drawn in
blocks (deterministic: the same seed and joint give the same readings, in every process).

This scalar class is the test oracle of the semantics: the plant reads its joints with
:class:`plant.sensor_arrays.JointSensorArray` (run natively:
:class:`plant.native.NativeJointSensorArray`), which reads exactly what this class reads
(``tests/plant/test_plant_sensors.py``).
"""

from __future__ import annotations

import math

from bus.seeds import rng_for
from plant.config import SensorParams

TWO_PI = 2.0 * math.pi
_BLOCK = 1024  # ticks of noise drawn at once (2 normals per tick: torque, current)


def floor_quantise(value: float, step: float) -> float:
    """Encoder semantics: the largest whole number of ``step`` not above ``value``."""
    return math.floor(value / step) * step


def round_quantise(value: float, step: float) -> float:
    """Calibrated ADC semantics: the nearest whole number of ``step`` (halves round up)."""
    return math.floor(value / step + 0.5) * step


class JointSensors:
    """The four raw sensors of one joint, seeded by ``(seed, joint)``."""

    def __init__(self, params: SensorParams, gear_ratio: float, seed: int, joint: str) -> None:
        self.params = params
        self.joint = joint
        self.motor_step_rad = TWO_PI / (params.motor_encoder_counts_per_rev * gear_ratio)
        self.link_step_rad = TWO_PI / params.link_encoder_counts_per_rev
        self.torque_step_nm = params.torque_resolution_nm
        self.current_step_a = params.current_resolution_a
        self._torque_std = params.torque_noise_std_nm
        self._current_std = params.current_noise_std_a
        self._rng = rng_for(seed, f"sensor/{joint}")
        self._noise: list[float] = []
        self._k = 0

    def _refill(self) -> None:
        self._noise = self._rng.standard_normal(2 * _BLOCK).tolist()
        self._k = 0

    def read(
        self, theta_rad: float, q_rad: float, spring_torque_nm: float, current_a: float
    ) -> tuple[float, float, float, float]:
        """One sample: (motor position rad, link position rad, torque N·m, current A)."""
        k = self._k
        if k >= len(self._noise):
            self._refill()
            k = 0
        noise = self._noise
        self._k = k + 2
        torque = spring_torque_nm + self._torque_std * noise[k]
        current = current_a + self._current_std * noise[k + 1]
        return (
            math.floor(theta_rad / self.motor_step_rad) * self.motor_step_rad,
            math.floor(q_rad / self.link_step_rad) * self.link_step_rad,
            math.floor(torque / self.torque_step_nm + 0.5) * self.torque_step_nm,
            math.floor(current / self.current_step_a + 0.5) * self.current_step_a,
        )
