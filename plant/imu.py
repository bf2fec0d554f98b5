"""The waist IMU: true motion in, the readings of a real (and imperfect) IMU out.

Roll and pitch are good (small noise); yaw drifts at a constant rate plus a random walk and
picks up scripted magnetic disturbances; the gyro has a random-walk bias and white noise; the
accelerometer white noise. Samples come at ``rate_hz`` (slower than the physics); latency is
the link's (ARCHITECTURE.md §3). Seeded per robot run.
"""

from __future__ import annotations

import math

import numpy as np

from bus.messages import ImuReading
from bus.seeds import rng_for
from plant.config import ImuParams, MagneticDisturbance


def _ramp(d: MagneticDisturbance, t_s: float) -> float:
    """0 → 1 → 0 envelope of one disturbance at ``t_s``."""
    if t_s <= d.start_s or t_s >= d.end_s:
        return 0.0
    if d.ramp_s <= 0:
        return 1.0
    return min(1.0, (t_s - d.start_s) / d.ramp_s, (d.end_s - t_s) / d.ramp_s)


def rpy_of(R: np.ndarray) -> tuple[float, float, float]:
    """Roll, pitch, yaw (ZYX) of a rotation matrix."""
    return (
        math.atan2(R[2, 1], R[2, 2]),
        -math.asin(max(-1.0, min(1.0, R[2, 0]))),
        math.atan2(R[1, 0], R[0, 0]),
    )


def quat_of_rpy(roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )


class ImuModel:
    """Call :meth:`sample` every physics tick; it returns a reading on the IMU's own ticks."""

    def __init__(self, params: ImuParams, seed: int, name: str = "imu") -> None:
        self.p = params
        self.period_ns = round(1e9 / params.rate_hz)
        self.rng = rng_for(seed, f"sensor/{name}")
        self.bias = np.zeros(3)
        self.yaw_walk = 0.0
        self.seq = 0
        self._last_ns: int | None = None

    def sample(
        self, t_ns: int, R_base_in_world: np.ndarray, omega_base: np.ndarray, accel_base: np.ndarray
    ) -> ImuReading | None:
        """True orientation (3×3), angular velocity and specific force in the base frame."""
        if t_ns % self.period_ns:
            return None
        p, rng = self.p, self.rng
        dt = 0.0 if self._last_ns is None else (t_ns - self._last_ns) * 1e-9
        self._last_ns = t_ns
        self.bias += rng.normal(0.0, p.gyro_bias_walk_rad_s_sqrt_s * math.sqrt(dt), 3)
        self.yaw_walk += rng.normal(0.0, p.yaw_noise_std_rad * math.sqrt(dt))
        t_s = t_ns * 1e-9
        roll, pitch, yaw = rpy_of(np.asarray(R_base_in_world))
        n = rng.normal(0.0, p.roll_pitch_noise_std_rad, 2)
        yaw_err = p.yaw_drift_rad_s * t_s + self.yaw_walk
        yaw_err += sum(d.yaw_offset_rad * _ramp(d, t_s) for d in p.magnetic)
        q = quat_of_rpy(roll + n[0], pitch + n[1], yaw + yaw_err)
        gyro = np.asarray(omega_base) + self.bias + rng.normal(0.0, p.gyro_noise_std_rad_s, 3)
        acc = np.asarray(accel_base) + rng.normal(0.0, p.accel_noise_std_m_s2, 3)
        reading = ImuReading(
            t_ns,
            self.seq,
            q,
            (float(gyro[0]), float(gyro[1]), float(gyro[2])),
            (float(acc[0]), float(acc[1]), float(acc[2])),
        )
        self.seq += 1
        return reading
