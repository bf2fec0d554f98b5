"""Eq. 5: the CoP of a foot from its ankle F/T wrench, the foot's own weight included; and the
contact weight from the normal force.

Derivation (quasi-static foot, everything in the contact frame {c}, CoP p = (p_x, p_y, 0) on
the sole). On the part below the sensor act: the sensor wrench (f_s, m_s) — the leg's push
on the foot at x_s, :class:`~pc_controller.estimation.types.SensorWrench`'s convention —;
its weight f_sh = M_sh R_c^{iᵀ} g at its CoM x_sh; the ground's force at p with a free moment
along the normal only. Moments about p of everything but the ground:

    m_CoP(p) = (x_s − p) × f_s + m_s + (x_sh − p) × f_sh  =  F × p + B,
    F = f_s + f_sh,   B = x_s × f_s + m_s + x_sh × f_sh,

and the ground balances it, so the tangential components of m_CoP vanish:
p_x = −B_y / F_z, p_y = B_x / F_z. (The paper prints eq. 5 with S(·) signs that do not agree
with each other; this is the same balance written out.) The ground's normal force on the
sole is f_n = −F_z. The CoP from the wrench alone is not constrained; stage 1 keeps it in
the support polygon.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from pc_controller.estimation.chains import ContactGeometry
from pc_controller.estimation.config import ContactDetectionConfig
from pc_controller.estimation.vec import V3, Vec, add, as_v3, cross, mv, scale


def cop_moment_terms(
    geometry: ContactGeometry,
    force_sensor_n: Vec,
    torque_sensor_nm: Vec,
    gravity_in_contact_m_s2: Vec,
) -> tuple[V3, V3]:
    """F (N) and B (N·m) of m_CoP(p) = F × p + B (eq. 5), in {c}; float sequences in."""
    R = geometry.rotation_sensor_to_contact
    f = mv(R, force_sensor_n)
    m = mv(R, torque_sensor_nm)
    f_sh = scale(geometry.mass_below_sensor_kg, gravity_in_contact_m_s2)
    F = add(f, f_sh)
    B = add(
        add(cross(geometry.sensor_in_contact_m, f), m),
        cross(geometry.com_below_sensor_in_contact_m, f_sh),
    )
    return F, B


def cop_from_wrench(
    geometry: ContactGeometry,
    force_sensor_n: np.ndarray | Sequence[float],
    torque_sensor_nm: np.ndarray | Sequence[float],
    gravity_in_contact_m_s2: np.ndarray | Sequence[float],
    min_normal_force_n: float = 1e-3,
) -> tuple[np.ndarray, float]:
    """Unconstrained CoP (x, y) in {c} (m) and the ground's normal force on the sole (N) from
    one wrench (eq. 5). With a normal force below ``min_normal_force_n`` the CoP is undefined
    and the centre (0, 0) is returned."""
    F, B = cop_moment_terms(
        geometry,
        as_v3(force_sensor_n),
        as_v3(torque_sensor_nm),
        as_v3(gravity_in_contact_m_s2),
    )
    normal = -F[2]
    if normal < min_normal_force_n:
        return np.zeros(2), normal
    return np.array((B[1] / normal, -B[0] / normal)), normal


def contact_weight(
    normal_force_n: float, schedule: float, detection: ContactDetectionConfig
) -> float:
    """Weight in [0, 1] multiplying every cost of a contact: the caller's schedule times a ramp
    on the normal force (0 at or below ``force_off_n``, 1 at or above ``force_full_n``)."""
    ramp = (normal_force_n - detection.force_off_n) / (
        detection.force_full_n - detection.force_off_n
    )
    s = min(1.0, max(0.0, float(schedule)))
    return s * min(1.0, max(0.0, ramp))
