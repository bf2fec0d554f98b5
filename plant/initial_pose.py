"""The initial state at reset: the joint angles, a floating base placed on (or above) the
floor, the static joint torques that hold a standing pose, and the settling of its soles into
the soft floor."""

from __future__ import annotations

import math
from collections.abc import Sequence

import mujoco
import numpy as np
import numpy.typing as npt

from bus.errors import ConfigError
from plant.config import PlantConfig
from plant.model_setup import Joints

Array = npt.NDArray[np.float64]


def set_initial_pose(
    model: mujoco.MjModel, data: mujoco.MjData, config: PlantConfig, joints: Joints
) -> None:
    """Joint angles, at rest; a floating base at its yaw and x-y, its height such that the
    robot's lowest colliding point is ``sole_height_m`` above the floor."""
    init = config.initial
    index = {n: int(a) for n, a in zip(joints.names, joints.qadr.tolist(), strict=True)}
    unknown = sorted(set(init.joint_positions_rad) - set(index))
    if unknown:
        raise ConfigError(f"plant.initial.joint_positions_rad: unknown joints {unknown}")
    mujoco.mj_resetData(model, data)
    for n, v in init.joint_positions_rad.items():
        data.qpos[index[n]] = v
    if joints.base is not None:
        data.qpos[0:3] = (init.base_xy_m[0], init.base_xy_m[1], 0.0)
        data.qpos[3:7] = (
            math.cos(init.base_yaw_rad / 2),
            0.0,
            0.0,
            math.sin(init.base_yaw_rad / 2),
        )
    data.qvel[:] = 0.0
    if joints.base is not None:
        mujoco.mj_kinematics(model, data)
        data.qpos[2] = init.sole_height_m - _lowest_point_z(model, data)
    mujoco.mj_forward(model, data)


def _lowest_point_z(model: mujoco.MjModel, data: mujoco.MjData) -> float:
    """Lowest world z of the robot's colliding geoms (boxes, capsules, spheres)."""
    lowest = math.inf
    for g in range(model.ngeom):
        if model.geom_bodyid[g] == 0 or (model.geom_contype[g] | model.geom_conaffinity[g]) == 0:
            continue
        size = model.geom_size[g]
        R = data.geom_xmat[g].reshape(3, 3)
        c = data.geom_xpos[g]
        t = model.geom_type[g]
        if t == mujoco.mjtGeom.mjGEOM_BOX:
            z = c[2] - float(np.abs(R[2]) @ size)
        elif t == mujoco.mjtGeom.mjGEOM_CAPSULE:
            z = c[2] - abs(R[2, 2]) * size[1] - size[0]
        elif t == mujoco.mjtGeom.mjGEOM_SPHERE:
            z = c[2] - size[0]
        else:
            z = c[2] - float(model.geom_rbound[g])
        lowest = min(lowest, float(z))
    if not math.isfinite(lowest):
        raise ConfigError("plant.mjcf: the robot has no colliding geom to stand on")
    return lowest


def static_torques(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    feet: Sequence[int],
    soles: Sequence[int],
    dofadr: npt.NDArray[np.intp],
) -> Array:
    """Joint torques holding the pose at rest with both feet carrying the robot (N·m).

    Static equilibrium ``g(q) = S^T τ + J_c^T w`` with ``w`` the feet's wrenches at the sole
    sites: the base rows ``g_b = J_cb^T w`` fix ``w`` up to the internal forces between the
    feet; the minimum-norm ``w`` is taken (symmetric for a symmetric pose), then
    ``τ = g_j - J_cj^T w``.
    """
    data.qvel[:] = 0.0
    mujoco.mj_forward(model, data)
    g = data.qfrc_bias.copy()  # gravity only, at rest
    rows = []
    jacp = np.zeros((3, model.nv))
    jacr = np.zeros((3, model.nv))
    for body, site in zip(feet, soles, strict=True):
        mujoco.mj_jac(model, data, jacp, jacr, data.site_xpos[site], body)
        rows += [jacp.copy(), jacr.copy()]
    Jc = np.vstack(rows)  # (6 · feet, nv)
    w = np.linalg.pinv(Jc[:, :6].T) @ g[:6]
    return np.asarray(g[dofadr] - Jc[:, dofadr].T @ w, dtype=np.float64)


def settle_into_floor(
    model: mujoco.MjModel, data: mujoco.MjData, dofadr: npt.NDArray[np.intp], tau_nm: Array
) -> None:
    """Lower the base into the soft floor until, with the joint torques ``tau_nm`` applied and
    everything at rest, the base's vertical acceleration vanishes (the contacts' static
    deflection, a few mm with the soft soles): the robot then does not drop at t = 0.
    Bisection over 0 .. 2 cm of sinking."""
    z_touch = float(data.qpos[2])
    data.qfrc_applied[:] = 0.0
    data.qfrc_applied[dofadr] = tau_nm

    def base_accel_z(sink: float) -> float:
        data.qpos[2] = z_touch - sink
        mujoco.mj_forward(model, data)
        return float(data.qacc[2])

    lo, hi = 0.0, 0.02
    if base_accel_z(hi) < 0.0:  # even 2 cm deep the floor does not carry it: leave it touching
        base_accel_z(0.0)
        data.qfrc_applied[:] = 0.0
        return
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        if base_accel_z(mid) < 0.0:
            lo = mid
        else:
            hi = mid
    base_accel_z(0.5 * (lo + hi))
    data.qfrc_applied[:] = 0.0
