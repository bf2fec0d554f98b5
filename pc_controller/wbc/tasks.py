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

_F64: Final = np.dtype(np.float64)
_ndarray: Final = np.ndarray
_log3: Final = pin.log3


def _f64(x: Any) -> np.ndarray:
    """``np.asarray(x, dtype=float)`` without its keyword parsing when x already is one."""
    if type(x) is _ndarray and x.dtype is _F64:
        return x  # type: ignore[no-any-return]
    return np.asarray(x, dtype=float)


def skew(w: np.ndarray) -> np.ndarray:
    """S(w): S(w) a = w × a."""
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a × b for 3-vectors (np.cross is ~10× slower at this size)."""
    a0, a1, a2 = a.tolist()
    b0, b1, b2 = b.tolist()
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def cartesian_pd(
    position_ref_m: np.ndarray,
    velocity_ref_m_s: np.ndarray,
    acceleration_ref_m_s2: np.ndarray,
    position_m: np.ndarray,
    velocity_m_s: np.ndarray,
    kp_per_s2: float,
    kd_per_s: float,
) -> np.ndarray:
    """Eq. 14: desired task acceleration ẍ_e in m/s² (any vector dimension)."""
    return (
        _f64(acceleration_ref_m_s2)
        + kp_per_s2 * (np.asarray(position_ref_m) - position_m)
        + kd_per_s * (np.asarray(velocity_ref_m_s) - velocity_m_s)
    )


def orientation_error_in_ref_rad(rotation_ref: np.ndarray, rotation_e: np.ndarray) -> np.ndarray:
    """θ_e^ref: rotation vector of R_e^ref = R_refᵀ R_e (rad, reference axes)."""
    return np.asarray(pin.log3(rotation_ref.T @ rotation_e))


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
    acceleration are in world axes."""
    R_ref = _f64(rotation_ref)
    R_ref_t = R_ref.T
    theta = np.asarray(_log3(R_ref_t @ rotation_e))  # θ_e^ref
    omega_rel_in_ref = R_ref_t @ (angular_velocity_e_rad_s - angular_velocity_ref_rad_s)
    alpha_rel_in_ref = -kp_per_s2 * theta - kd_per_s * omega_rel_in_ref  # (15)
    return relative_angular_acceleration_to_world(  # (16)
        R_ref,
        angular_velocity_ref_rad_s,
        angular_acceleration_ref_rad_s2,
        omega_rel_in_ref,
        alpha_rel_in_ref,
    )


def relative_angular_acceleration_to_world(
    rotation_ref: np.ndarray,
    angular_velocity_ref_rad_s: np.ndarray,
    angular_acceleration_ref_rad_s2: np.ndarray,
    angular_velocity_rel_in_ref_rad_s: np.ndarray,
    angular_acceleration_rel_in_ref_rad_s2: np.ndarray,
) -> np.ndarray:
    """Eq. 16 alone: α_e^i from a relative motion (ω_e^ref, α_e^ref) seen from the reference
    frame, rad/s², world axes."""
    R_ref = _f64(rotation_ref)
    w_ref = R_ref.T @ angular_velocity_ref_rad_s
    w_rel = _f64(angular_velocity_rel_in_ref_rad_s)
    inner = _cross(w_ref + 2.0 * w_rel, w_rel)  # S(ω^ref + 2ω_e^ref) ω_e^ref
    inner += angular_acceleration_rel_in_ref_rad_s2
    return R_ref @ inner + angular_acceleration_ref_rad_s2
