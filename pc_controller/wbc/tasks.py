"""Cartesian control layer (paper §IV.B): desired task accelerations for eq. 13.

* Translational tasks (CoM, hands, feet), eq. 14::

      ẍ_e = ẍ_ref + K (x_ref − x_e) + D (ẋ_ref − ẋ_e)

* Orientation tasks (torso, hands), eq. 15–16. With R_e^ref = R_refᵀ R_e (the end-effector seen
  from the reference frame), θ_e^ref its rotation vector (log map), ω_e^ref =
  R_refᵀ(ω_e − ω_ref) the relative angular velocity in reference axes and ω^ref = R_refᵀ ω_ref
  the reference frame's own angular velocity in its axes::

      α_e^ref = −K θ_e^ref − D ω_e^ref                                   (15)
      α_e^i   = R_ref [S(ω^ref + 2 ω_e^ref) ω_e^ref + α_e^ref] + α_ref^i  (16)

  S(·) is the cross-product matrix. Implemented as the paper writes it. Note that
  S(2ω_e^ref) ω_e^ref = 2 ω_e^ref × ω_e^ref = 0, so (16) equals the exact kinematics
  α_e = α_ref + R_ref(ω^ref × ω_e^ref + α_e^ref) (differentiate ω_e = ω_ref + R_ref ω_e^ref);
  the Coriolis term that remains is ω^ref × ω_e^ref. ``tests/pc_controller/test_wbc_tasks.py``
  checks (16) against finite differences.

All vectors in world axes unless the name says otherwise; m, m/s, m/s², rad, rad/s, rad/s².
"""

from __future__ import annotations

from typing import Any, Final

import numpy as np
import pinocchio as pin

from pc_controller.estimation.vec import M3, V3, add, as_v3, cross, mm, mv, sub, transpose

_F64: Final = np.dtype(np.float64)
_ndarray: Final = np.ndarray
_log3: Final = pin.log3
_SHAPE3: Final = (3,)


def _f64(x: Any) -> np.ndarray:
    """``np.asarray(x, dtype=float)`` without its keyword parsing when x already is one."""
    if type(x) is _ndarray and x.dtype is _F64:
        return x  # type: ignore[no-any-return]
    return np.asarray(x, dtype=float)


def skew(w: np.ndarray) -> np.ndarray:
    """S(w): S(w) a = w × a."""
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def cartesian_pd(
    position_ref_m: np.ndarray,
    velocity_ref_m_s: np.ndarray,
    acceleration_ref_m_s2: np.ndarray,
    position_m: np.ndarray,
    velocity_m_s: np.ndarray,
    kp_per_s2: float,
    kd_per_s: float,
) -> np.ndarray:
    """Eq. 14: desired task acceleration ẍ_e in m/s² (any vector dimension). Float
    3-vectors (the usual case) are computed on Python floats, the same operations in the
    same order as numpy's (the same bits), at a fifth of the cost."""
    args = (acceleration_ref_m_s2, position_ref_m, position_m, velocity_ref_m_s, velocity_m_s)
    if all(type(x) is _ndarray and x.dtype is _F64 and x.shape == _SHAPE3 for x in args):
        a: list[float] = acceleration_ref_m_s2.tolist()
        r: list[float] = position_ref_m.tolist()
        p: list[float] = position_m.tolist()
        s: list[float] = velocity_ref_m_s.tolist()
        v: list[float] = velocity_m_s.tolist()
        kp: float = kp_per_s2
        kd: float = kd_per_s
        return np.array(
            (
                a[0] + kp * (r[0] - p[0]) + kd * (s[0] - v[0]),
                a[1] + kp * (r[1] - p[1]) + kd * (s[1] - v[1]),
                a[2] + kp * (r[2] - p[2]) + kd * (s[2] - v[2]),
            )
        )
    return (
        _f64(acceleration_ref_m_s2)
        + kp_per_s2 * (np.asarray(position_ref_m) - position_m)
        + kd_per_s * (np.asarray(velocity_ref_m_s) - velocity_m_s)
    )


def orientation_error_in_ref_rad(rotation_ref: np.ndarray, rotation_e: np.ndarray) -> np.ndarray:
    """θ_e^ref: rotation vector of R_e^ref = R_refᵀ R_e (rad, reference axes)."""
    return np.asarray(pin.log3(rotation_ref.T @ rotation_e))


def _rows(R: Any) -> M3:
    """A 3×3 rotation (array or nested sequence) as float row tuples (:mod:`~pc_controller.
    estimation.vec`)."""
    rows: list[list[float]] = _f64(R).tolist()
    r0, r1, r2 = rows[0], rows[1], rows[2]
    return ((r0[0], r0[1], r0[2]), (r1[0], r1[1], r1[2]), (r2[0], r2[1], r2[2]))


def orientation_pd(
    rotation_ref: np.ndarray,
    angular_velocity_ref_rad_s: np.ndarray,
    angular_acceleration_ref_rad_s2: np.ndarray,
    rotation_e: np.ndarray,
    angular_velocity_e_rad_s: np.ndarray,
    kp_per_s2: float,
    kd_per_s: float,
) -> np.ndarray:
    """Eq. 15–16: desired angular acceleration α_e^i of the end-effector, world axes, rad/s².

    ``rotation_*`` are world ← frame rotation matrices; angular velocities and the reference
    acceleration are in world axes. Computed on float tuples (numpy on 3-vectors costs ~1 µs
    a call); only the log map goes through Pinocchio."""
    R_ref = _rows(rotation_ref)
    R_ref_t = transpose(R_ref)
    theta: list[float] = _log3(np.array(mm(R_ref_t, _rows(rotation_e)))).tolist()  # θ_e^ref
    t0, t1, t2 = theta[0], theta[1], theta[2]
    w_ref = as_v3(angular_velocity_ref_rad_s)
    w_rel = mv(R_ref_t, sub(as_v3(angular_velocity_e_rad_s), w_ref))  # ω_e^ref
    alpha_rel = (  # (15)
        -kp_per_s2 * t0 - kd_per_s * w_rel[0],
        -kp_per_s2 * t1 - kd_per_s * w_rel[1],
        -kp_per_s2 * t2 - kd_per_s * w_rel[2],
    )
    return np.array(  # (16)
        _eq16(R_ref, R_ref_t, w_ref, as_v3(angular_acceleration_ref_rad_s2), w_rel, alpha_rel)
    )


def _eq16(R_ref: M3, R_ref_t: M3, w_ref: V3, a_ref: V3, w_rel: V3, alpha_rel: V3) -> V3:
    """α_e^i = R_ref [S(ω^ref + 2 ω_e^ref) ω_e^ref + α_e^ref] + α_ref^i, ω^ref = R_refᵀ ω_ref."""
    w_ref_in_ref = mv(R_ref_t, w_ref)
    wr, wx = w_ref_in_ref, w_rel
    inner = cross((wr[0] + 2.0 * wx[0], wr[1] + 2.0 * wx[1], wr[2] + 2.0 * wx[2]), w_rel)
    return add(mv(R_ref, add(inner, alpha_rel)), a_ref)


def relative_angular_acceleration_to_world(
    rotation_ref: np.ndarray,
    angular_velocity_ref_rad_s: np.ndarray,
    angular_acceleration_ref_rad_s2: np.ndarray,
    angular_velocity_rel_in_ref_rad_s: np.ndarray,
    angular_acceleration_rel_in_ref_rad_s2: np.ndarray,
) -> np.ndarray:
    """Eq. 16 alone: α_e^i from a relative motion (ω_e^ref, α_e^ref) seen from the reference
    frame, rad/s², world axes."""
    R_ref = _rows(rotation_ref)
    return np.array(
        _eq16(
            R_ref,
            transpose(R_ref),
            as_v3(angular_velocity_ref_rad_s),
            as_v3(angular_acceleration_ref_rad_s2),
            as_v3(angular_velocity_rel_in_ref_rad_s),
            as_v3(angular_acceleration_rel_in_ref_rad_s2),
        )
    )
