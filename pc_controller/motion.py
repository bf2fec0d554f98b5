"""Task references of the whole-body scenarios (paper §V.B), from the scenario's motion list.

A task's reference is its value at the start of the motion (the initial pose) plus the sum of
its trajectory components, each with three derivatives (position, velocity, acceleration,
jerk), so the Cartesian PD of eq. 14 gets ``x_ref, ẋ_ref, ẍ_ref``:

* ``move``: a smooth exponential transition of ``offset`` starting at ``start_s`` over
  ``duration_s`` (:func:`pc_controller.wbc.trajectories` — three times differentiable);
* ``sine``: ``amplitude · sin(2π f (t − start))`` along ``axis``, its amplitude faded in
  smoothly over ``fade_s`` (the fade is the same smooth transition, so the product stays C³);
* ``circle``: a circle of radius ``amplitude`` in the plane normal to ``axis``, starting at
  the current point (centre offset by one radius along the plane's first axis).

Position tasks (CoM, hands, feet) add the components as displacement vectors (m);
orientation tasks (torso, waist) compose them as rotations about fixed world axes
(``R_ref = R(Σ φ_i axis_i) R_0``, valid because every scenario rotates about one axis at a
time; angular velocity/acceleration are then the derivatives of the rotation vector).
"""

from __future__ import annotations

import math

import msgspec
import numpy as np

from pc_controller.body_config import TaskTrajectory
from pc_controller.wbc.trajectories import smooth_step

_EYE3 = np.eye(3)
_EYE3.flags.writeable = False


def _timed_step(t_s: float, duration_s: float) -> tuple[float, float, float, float]:
    """The smooth step over ``duration_s`` and its time derivatives (1/s, 1/s², 1/s³)."""
    s0, s1, s2, s3 = smooth_step(t_s / duration_s)
    k = 1.0 / duration_s
    return s0, s1 * k, s2 * k * k, s3 * k * k * k


class VectorRef(msgspec.Struct, frozen=True):
    """A 3-D reference and its derivatives (m or rad, per s, s², s³), world axes."""

    value: np.ndarray
    rate: np.ndarray
    accel: np.ndarray


def _component(tr: TaskTrajectory, t_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One trajectory component: displacement, velocity, acceleration (3-vectors)."""
    axis = np.asarray(tr.axis, dtype=float)
    zero = np.zeros(3)
    if t_s < tr.start_s:
        return zero, zero, zero
    tau = t_s - tr.start_s
    if tr.kind == "move":
        s, ds, dds, _ = _timed_step(tau, tr.duration_s)
        off = np.asarray(tr.offset, dtype=float)
        return off * s, off * ds, off * dds
    # sine / circle: faded in by the same smooth step
    f, df, ddf, _ = _timed_step(tau, tr.fade_s) if tr.fade_s > 0 else (1.0, 0.0, 0.0, 0.0)
    w = 2.0 * math.pi * tr.frequency_hz
    a = tr.amplitude
    if tr.kind == "sine":
        s, c = math.sin(w * tau), math.cos(w * tau)
        x, dx, ddx = a * s, a * w * c, -a * w * w * s
        val = f * x
        rate = df * x + f * dx
        acc = ddf * x + 2 * df * dx + f * ddx
        return axis * val, axis * rate, axis * acc
    # circle in the plane normal to axis, starting at the current point
    u, v = _plane_axes(axis)
    s, c = math.sin(w * tau), math.cos(w * tau)
    p = a * ((c - 1.0) * u + s * v)
    dp = a * w * (-s * u + c * v)
    ddp = -a * w * w * (c * u + s * v)
    return f * p, df * p + f * dp, ddf * p + 2 * df * dp + f * ddp


def _plane_axes(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    n = n / np.linalg.norm(n)
    ref = np.array([0.0, 0.0, 1.0]) if abs(n[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    u = np.cross(ref, n)
    u /= np.linalg.norm(u)
    return u, np.cross(n, u)


def vector_reference(trajectories: tuple[TaskTrajectory, ...], t_s: float) -> VectorRef:
    """The sum of the components at ``t_s`` (relative to the task's initial value)."""
    val, rate, acc = np.zeros(3), np.zeros(3), np.zeros(3)
    for tr in trajectories:
        p, dp, ddp = _component(tr, t_s)
        val += p
        rate += dp
        acc += ddp
    return VectorRef(val, rate, acc)


def rotation_from_vector(phi: np.ndarray) -> np.ndarray:
    """Rodrigues: the rotation matrix of rotation vector ``phi`` (rad)."""
    th = math.sqrt(float(phi.dot(phi)))  # np.linalg.norm's own sum, without its overhead
    if th < 1e-12:
        return _EYE3.copy()
    k = phi / th
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return _EYE3 + math.sin(th) * kx + (1 - math.cos(th)) * (kx @ kx)
