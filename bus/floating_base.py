"""The one place that converts floating-base configurations and velocities between MuJoCo and
Pinocchio (ARCHITECTURE.md §10).

* configuration: MuJoCo's free joint is ``(x, y, z, qw, qx, qy, qz)``, Pinocchio's free-flyer
  ``(x, y, z, qx, qy, qz, qw)``; joint coordinates follow in the same order in both (the same
  MJCF, depth-first);
* velocity: MuJoCo's free joint has the base's linear velocity in the **world** frame and its
  angular velocity in the **base** frame; Pinocchio's has both in the base frame. With R the
  base orientation, ``v_mujoco = T v_pinocchio``, ``T = diag(R, I₃, I)``, hence
  ``M_pinocchio = Tᵀ M_mujoco T`` for the mass matrices.

Pure numpy, so the plant, the telemetry and the PC side can all use it.
"""

from __future__ import annotations

import numpy as np


def quat_wxyz_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrix of a unit quaternion (w, x, y, z)."""
    w, x, y, z = (float(v) for v in q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def q_mujoco_to_pinocchio(q: np.ndarray) -> np.ndarray:
    out = np.array(q, dtype=float, copy=True)
    out[3:7] = [q[4], q[5], q[6], q[3]]
    return out


def q_pinocchio_to_mujoco(q: np.ndarray) -> np.ndarray:
    out = np.array(q, dtype=float, copy=True)
    out[3:7] = [q[6], q[3], q[4], q[5]]
    return out


def velocity_map(q_mujoco: np.ndarray, nv: int) -> np.ndarray:
    """``T`` with ``v_mujoco = T v_pinocchio`` at configuration ``q_mujoco``."""
    T = np.eye(nv)
    T[:3, :3] = quat_wxyz_to_matrix(np.asarray(q_mujoco)[3:7])
    return T


def v_mujoco_to_pinocchio(q_mujoco: np.ndarray, v: np.ndarray) -> np.ndarray:
    out = np.array(v, dtype=float, copy=True)
    out[:3] = quat_wxyz_to_matrix(np.asarray(q_mujoco)[3:7]).T @ out[:3]
    return out


def v_pinocchio_to_mujoco(q_mujoco: np.ndarray, v: np.ndarray) -> np.ndarray:
    out = np.array(v, dtype=float, copy=True)
    out[:3] = quat_wxyz_to_matrix(np.asarray(q_mujoco)[3:7]) @ out[:3]
    return out
