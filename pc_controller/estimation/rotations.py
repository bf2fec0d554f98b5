"""Rotations for the estimators on plain floats (see :mod:`.vec`): ZYX Euler angles
(R = R_z(yaw) R_y(pitch) R_x(roll), world z up), quaternions, the exponential map."""

from __future__ import annotations

import math
from collections.abc import Sequence

from pc_controller.estimation.vec import M3, Mat, Vec


def quat_wxyz_to_matrix(q: Sequence[float]) -> M3:
    """Rotation matrix of a quaternion (w, x, y, z); normalised here."""
    w, x, y, z = float(q[0]), float(q[1]), float(q[2]), float(q[3])
    n = math.sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = w / n, x / n, y / n, z / n
    return (
        (1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)),
        (2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)),
        (2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)),
    )


def matrix_to_quat_xyzw(R: Mat) -> tuple[float, float, float, float]:
    """Unit quaternion (x, y, z, w), w ≥ 0, of a rotation matrix (Shepperd's method)."""
    m00, m01, m02 = R[0][0], R[0][1], R[0][2]
    m10, m11, m12 = R[1][0], R[1][1], R[1][2]
    m20, m21, m22 = R[2][0], R[2][1], R[2][2]
    tr = m00 + m11 + m22
    if tr > 0.0:
        s = 2.0 * math.sqrt(tr + 1.0)
        w, x, y, z = 0.25 * s, (m21 - m12) / s, (m02 - m20) / s, (m10 - m01) / s
    elif m00 > m11 and m00 > m22:
        s = 2.0 * math.sqrt(1.0 + m00 - m11 - m22)
        w, x, y, z = (m21 - m12) / s, 0.25 * s, (m01 + m10) / s, (m02 + m20) / s
    elif m11 > m22:
        s = 2.0 * math.sqrt(1.0 + m11 - m00 - m22)
        w, x, y, z = (m02 - m20) / s, (m01 + m10) / s, 0.25 * s, (m12 + m21) / s
    else:
        s = 2.0 * math.sqrt(1.0 + m22 - m00 - m11)
        w, x, y, z = (m10 - m01) / s, (m02 + m20) / s, (m12 + m21) / s, 0.25 * s
    if w < 0.0:
        w, x, y, z = -w, -x, -y, -z
    n = math.sqrt(w * w + x * x + y * y + z * z)
    return (x / n, y / n, z / n, w / n)


def quat_xyzw_to_matrix(q: Sequence[float]) -> M3:
    return quat_wxyz_to_matrix((q[3], q[0], q[1], q[2]))


def roll_pitch_yaw(R: Mat) -> tuple[float, float, float]:
    """ZYX angles (rad) of R = R_z(yaw) R_y(pitch) R_x(roll)."""
    return (
        math.atan2(R[2][1], R[2][2]),
        -math.asin(max(-1.0, min(1.0, R[2][0]))),
        math.atan2(R[1][0], R[0][0]),
    )


def rotation_roll_pitch(roll: float, pitch: float) -> M3:
    """R_{φx φy} of eq. 9: R_y(pitch) R_x(roll)."""
    cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
    return ((cp, sp * sr, sp * cr), (0.0, cr, -sr), (-sp, cp * sr, cp * cr))


def rotation_z(yaw: float) -> M3:
    c, s = math.cos(yaw), math.sin(yaw)
    return ((c, -s, 0.0), (s, c, 0.0), (0.0, 0.0, 1.0))


def yaw_rate_from_gyro(roll: float, pitch: float, omega_base: Vec) -> float:
    """ZYX yaw rate (rad/s) from the base-frame angular velocity: (sin φx ω_y + cos φx ω_z) /
    cos φy — the paper's Δφ_z,ref = ω_z Δt (eq. 12) without the small-tilt approximation."""
    return (math.sin(roll) * omega_base[1] + math.cos(roll) * omega_base[2]) / max(
        1e-6, math.cos(pitch)
    )


def exp_so3(w: Vec) -> M3:
    """Rotation matrix of the rotation vector ``w`` (rad), Rodrigues."""
    x, y, z = w[0], w[1], w[2]
    t2 = x * x + y * y + z * z
    if t2 < 1e-12:
        a, b = 1.0 - t2 / 6.0, 0.5 - t2 / 24.0
    else:
        t = math.sqrt(t2)
        a, b = math.sin(t) / t, (1.0 - math.cos(t)) / t2
    return (
        (1.0 - b * (y * y + z * z), -a * z + b * x * y, a * y + b * x * z),
        (a * z + b * x * y, 1.0 - b * (x * x + z * z), -a * x + b * y * z),
        (-a * y + b * x * z, a * x + b * y * z, 1.0 - b * (x * x + y * y)),
    )
