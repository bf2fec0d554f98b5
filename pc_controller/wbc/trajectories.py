"""Cartesian trajectory generation layer (paper §IV.C).

The paper uses "smooth exponential functions to generate 3-times differentiable trajectories"
and quaternion SLERP "derived once more to obtain the desired accelerations", and skips the
details. The exponential used here is the standard smooth transition built from
ψ(u) = exp(−1/u) (u > 0, else 0)::

    s(τ) = ψ(τ) / (ψ(τ) + ψ(1 − τ)),   τ = (t − t₀)/T ∈ [0, 1]

s goes from 0 to 1, is C^∞, and every derivative vanishes at τ = 0 and τ = 1, so position,
velocity, acceleration and jerk are continuous everywhere, including where the motion joins
the holds before and after it. Positions are ``x₀ + (x₁ − x₀) s``.

Orientation: SLERP ``q(t) = slerp(q₀, q₁, s(t))`` (shortest arc); with φ = log(R₀ᵀR₁) the same
rotation is R(t) = R₀ Exp(s φ), so the angular velocity is ``ω = R₀ φ ṡ`` and the angular
acceleration ``α = R₀ φ s̈`` (world axes; the axis R₀φ is fixed during the motion).

Quaternions are (x, y, z, w) like Pinocchio's configuration. Units: s, m, rad.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from bus.errors import ConfigError

_U_MIN = 1.0 / 600.0  # ψ(u) < 1e-260 below this: treated as 0 with all its derivatives


def _psi(u: float) -> tuple[float, float, float, float]:
    """ψ(u) = exp(−1/u) and its first three derivatives."""
    if u <= _U_MIN:
        return 0.0, 0.0, 0.0, 0.0
    p = math.exp(-1.0 / u)
    i = 1.0 / u
    i2 = i * i
    return (
        p,
        p * i2,
        p * (i2 * i2 - 2.0 * i2 * i),
        p * (i2 * i2 * i2 - 6.0 * i2 * i2 * i + 6.0 * i2 * i2),
    )


def smooth_step(tau: float) -> tuple[float, float, float, float]:
    """s(τ) and ds/dτ, d²s/dτ², d³s/dτ³ of the exponential transition (0 → 1 on [0, 1])."""
    if tau <= 0.0:
        return 0.0, 0.0, 0.0, 0.0
    if tau >= 1.0:
        return 1.0, 0.0, 0.0, 0.0
    a0, a1, a2, a3 = _psi(tau)
    b0, b1, b2, b3 = _psi(1.0 - tau)
    b1, b3 = -b1, -b3  # chain rule of u = 1 − τ
    g0, g1, g2, g3 = a0 + b0, a1 + b1, a2 + b2, a3 + b3
    s0 = a0 / g0
    s1 = (a1 - s0 * g1) / g0
    s2 = (a2 - 2.0 * s1 * g1 - s0 * g2) / g0
    s3 = (a3 - 3.0 * s2 * g1 - 3.0 * s1 * g2 - s0 * g3) / g0
    return s0, s1, s2, s3


def _timing(t: float, start_time_s: float, duration_s: float) -> tuple[float, float, float, float]:
    s0, s1, s2, s3 = smooth_step((t - start_time_s) / duration_s)
    k = 1.0 / duration_s
    return s0, s1 * k, s2 * k * k, s3 * k * k * k


@dataclass(frozen=True)
class TrajectorySample:
    """One sample: m, m/s, m/s², m/s³ (or rad... for joint-like use), world axes."""

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    jerk: np.ndarray


class SmoothTrajectory:
    """From ``start`` (held before ``start_time_s``) to ``goal`` (held after
    ``start_time_s + duration_s``) along the exponential transition; any vector size."""

    def __init__(
        self, start: np.ndarray, goal: np.ndarray, start_time_s: float, duration_s: float
    ) -> None:
        if not duration_s > 0:
            raise ConfigError(f"trajectory duration must be > 0 s, got {duration_s}")
        self.start = np.array(start, dtype=float)
        self.goal = np.array(goal, dtype=float)
        if self.start.shape != self.goal.shape:
            raise ConfigError(f"trajectory: start {self.start.shape} ≠ goal {self.goal.shape}")
        self.start_time_s, self.duration_s = float(start_time_s), float(duration_s)
        self._delta = self.goal - self.start

    def sample(self, t: float) -> TrajectorySample:
        s0, s1, s2, s3 = _timing(t, self.start_time_s, self.duration_s)
        d = self._delta
        return TrajectorySample(self.start + s0 * d, s1 * d, s2 * d, s3 * d)


@dataclass(frozen=True)
class OrientationSample:
    """Orientation reference: quaternion (x, y, z, w), rotation world ← frame, angular velocity
    (rad/s) and acceleration (rad/s²) in world axes."""

    quaternion_xyzw: np.ndarray
    rotation: np.ndarray
    angular_velocity_rad_s: np.ndarray
    angular_acceleration_rad_s2: np.ndarray


def _unit_quaternion(q_xyzw: np.ndarray) -> np.ndarray:
    q = np.array(q_xyzw, dtype=float)
    norm = float(np.linalg.norm(q))
    if q.shape != (4,) or not np.isfinite(norm) or norm < 1e-9:
        raise ConfigError(f"quaternion must be 4 finite numbers (x, y, z, w), got {q_xyzw}")
    return q / norm


def rotation_from_quaternion(q_xyzw: np.ndarray) -> np.ndarray:
    x, y, z, w = _unit_quaternion(q_xyzw)
    return np.asarray(pin.Quaternion(w, x, y, z).toRotationMatrix())


def quaternion_from_rotation(rotation: np.ndarray) -> np.ndarray:
    """(x, y, z, w) with w ≥ 0."""
    q = np.array(pin.Quaternion(np.asarray(rotation, dtype=float)).coeffs())
    return -q if q[3] < 0 else q


class QuaternionSlerp:
    """Orientation from ``start`` to ``goal`` (quaternions x, y, z, w) by SLERP on the
    exponential timing s(t); holds before and after like :class:`SmoothTrajectory`."""

    def __init__(
        self,
        start_xyzw: np.ndarray,
        goal_xyzw: np.ndarray,
        start_time_s: float,
        duration_s: float,
    ) -> None:
        if not duration_s > 0:
            raise ConfigError(f"SLERP duration must be > 0 s, got {duration_s}")
        q0, q1 = _unit_quaternion(start_xyzw), _unit_quaternion(goal_xyzw)
        if float(q0 @ q1) < 0.0:
            q1 = -q1  # shortest arc
        self.q0, self.q1 = q0, q1
        self.start_time_s, self.duration_s = float(start_time_s), float(duration_s)
        self.rotation_start = rotation_from_quaternion(q0)
        phi = np.asarray(pin.log3(self.rotation_start.T @ rotation_from_quaternion(q1)))
        self._axis_world = self.rotation_start @ phi  # R₀ φ, rad
        self._omega = math.acos(min(1.0, float(q0 @ q1)))  # half the rotation angle

    def _slerp(self, s: float) -> np.ndarray:
        w = self._omega
        if w < 1e-9:
            return self.q0.copy()
        sw = math.sin(w)
        q = (math.sin((1.0 - s) * w) * self.q0 + math.sin(s * w) * self.q1) / sw
        return q / np.linalg.norm(q)

    def sample(self, t: float) -> OrientationSample:
        s0, s1, s2, _ = _timing(t, self.start_time_s, self.duration_s)
        q = self._slerp(s0)
        return OrientationSample(
            q, rotation_from_quaternion(q), s1 * self._axis_world, s2 * self._axis_world
        )
