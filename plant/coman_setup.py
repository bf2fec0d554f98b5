"""Building and checking the whole-body plant at reset: load the MJCF, find the actuated
joints, sites and sensors, set the initial pose, settle the robot into the floor, and refuse
what would silently misbehave (a support touching the robot, a physics rate too slow for the
soles' friction time constant, an explicit spring coupling that would be unstable).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np
import numpy.typing as npt

from bus.errors import ConfigError
from plant.body_config import ComanPlantConfig
from plant.config import ActuatorParams

Array = npt.NDArray[np.float64]

STABILITY_LIMIT = 1.0
"""Largest ω·dt allowed for the explicit spring coupling (the symplectic step is unstable at
2; 1 keeps a margin, as in ``single_joint.py``)."""


def support_geoms(model: mujoco.MjModel, floor: int) -> frozenset[int]:
    """Geoms fixed to the world (world body or static bodies) other than the floor."""
    return frozenset(
        g for g in range(model.ngeom) if model.body_weldid[model.geom_bodyid[g]] == 0 and g != floor
    )


def check_supports_clear(model: mujoco.MjModel, data: mujoco.MjData, floor: int) -> None:
    """A support (a geom fixed to the world, not the floor) touching the robot in its initial
    pose would push on it from t = 0: refuse it, naming the support and the body."""
    mujoco.mj_forward(model, data)
    supports = support_geoms(model, floor)
    for c in data.contact[: data.ncon]:
        g1, g2 = int(c.geom[0]), int(c.geom[1])
        for g, other in ((g1, g2), (g2, g1)):
            if g in supports and other not in supports and other != floor:
                name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or f"geom {g}"
                body = mujoco.mj_id2name(
                    model, mujoco.mjtObj.mjOBJ_BODY, int(model.geom_bodyid[other])
                )
                raise ConfigError(
                    f"plant.supports: {name!r} touches the robot's {body} in the initial pose "
                    f"(penetration {max(0.0, -float(c.dist)) * 1e3:.1f} mm); move or shrink it"
                )


def check_friction_time_constants(model: mujoco.MjModel, dt_s: float) -> None:
    """MuJoCo silently raises a constraint time constant below 2 physics steps to 2 steps;
    the sole pairs' friction time constant is a modelling choice, so say it instead."""
    for k in range(model.npair):
        tc = float(model.pair_solreffriction[k][0])
        if 0.0 < tc < 2.0 * dt_s:
            name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_PAIR, k) or f"pair {k}"
            raise ConfigError(
                f"plant.physics_hz: contact pair {name!r} has a friction time constant of "
                f"{tc * 1e3:g} ms, under 2 physics steps ({2e3 * dt_s:g} ms): raise physics_hz "
                f"to at least {2.0 / tc:g} Hz"
            )


def load_model(config: ComanPlantConfig) -> mujoco.MjModel:
    try:
        if config.mjcf_xml is not None:
            return mujoco.MjModel.from_xml_string(config.mjcf_xml)
        assert config.mjcf_path is not None
        return mujoco.MjModel.from_xml_path(config.mjcf_path)
    except ValueError as e:  # MuJoCo's parse/compile errors
        raise ConfigError(f"plant.mjcf: MuJoCo cannot load the model: {e}") from e


def actuated_joints(
    model: mujoco.MjModel,
) -> tuple[tuple[str, ...], npt.NDArray[np.intp], npt.NDArray[np.intp]]:
    """Names, qpos and dof addresses of the hinge joints, in model order; the model must be
    one free joint (the base) and hinges, so that both address lists are contiguous."""
    free = mujoco.mjtJoint.mjJNT_FREE
    hinge = mujoco.mjtJoint.mjJNT_HINGE
    types = model.jnt_type.tolist()
    if types.count(free) != 1 or types[0] != free or any(t not in (free, hinge) for t in types):
        raise ConfigError(
            "plant.mjcf: the whole-body plant needs one free joint (the base, first) and "
            "hinge joints only"
        )
    idx = [i for i, t in enumerate(types) if t == hinge]
    names = tuple(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, i) or "" for i in idx)
    qadr = model.jnt_qposadr[idx].astype(np.intp)
    dofadr = model.jnt_dofadr[idx].astype(np.intp)
    return names, qadr, dofadr


@dataclass(frozen=True)
class PlantIds:
    """MuJoCo ids of the named parts the plant reads."""

    base: int
    imu_site: int
    feet: tuple[int, ...]
    sole_sites: tuple[int, ...]
    floor: int


def find_ids(model: mujoco.MjModel, config: ComanPlantConfig) -> PlantIds:
    def one(kind: mujoco.mjtObj, name: str, field: str) -> int:
        i = mujoco.mj_name2id(model, kind, name)
        if i < 0:
            raise ConfigError(f"plant.{field}: {name!r} is not in the MJCF")
        return int(i)

    B, S, G = mujoco.mjtObj.mjOBJ_BODY, mujoco.mjtObj.mjOBJ_SITE, mujoco.mjtObj.mjOBJ_GEOM
    for s in ("imu_gyro", "imu_accel"):
        one(mujoco.mjtObj.mjOBJ_SENSOR, s, "imu_site (sensor)")
    return PlantIds(
        base=one(B, config.base_body, "base_body"),
        imu_site=one(S, config.imu_site, "imu_site"),
        feet=tuple(one(B, f, "foot_bodies") for f in config.foot_bodies),
        sole_sites=tuple(one(S, s, "sole_sites") for s in config.sole_sites),
        floor=one(G, config.floor_geom, "floor_geom"),
    )


def sensor_adr(model: mujoco.MjModel, name: str) -> int:
    return int(model.sensor_adr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, name)])


def set_initial_pose(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    config: ComanPlantConfig,
    names: tuple[str, ...],
    qadr: npt.NDArray[np.intp],
) -> None:
    """Joint angles, base yaw and x-y, base height so that the robot's lowest colliding point
    is ``sole_height_m`` above the floor; at rest."""
    init = config.initial
    index = {n: int(a) for n, a in zip(names, qadr.tolist(), strict=True)}
    unknown = sorted(set(init.joint_positions_rad) - set(index))
    if unknown:
        raise ConfigError(f"plant.initial.joint_positions_rad: unknown joints {unknown}")
    mujoco.mj_resetData(model, data)
    for n, v in init.joint_positions_rad.items():
        data.qpos[index[n]] = v
    data.qpos[0:3] = (init.base_xy_m[0], init.base_xy_m[1], 0.0)
    data.qpos[3:7] = (math.cos(init.base_yaw_rad / 2), 0.0, 0.0, math.sin(init.base_yaw_rad / 2))
    data.qvel[:] = 0.0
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


def check_stability(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    names: tuple[str, ...],
    dofadr: npt.NDArray[np.intp],
    params: Sequence[ActuatorParams],
    dt: float,
) -> None:
    """Refuse springs too stiff (or spring damping too strong) for the physics rate.

    The spring couples the rotor (``J_m N²``) and the link explicitly; the link's inertia is
    the smallest one the joint can see, ``1/(M⁻¹)_jj`` at the initial pose (every other joint
    free). Per joint ``ω² = k_s (1/J_m N² + (M⁻¹)_jj)`` and ``d_s dt (1/J_m N² + (M⁻¹)_jj)``
    must stay within :data:`STABILITY_LIMIT`; then the coupled system (all springs, all
    rotors, the floating body) is checked by its highest mode, named after the joint whose
    spring carries most of that mode's energy.
    """
    nv = model.nv
    M = np.zeros((nv, nv))
    mujoco.mj_fullM(model, data, M)
    Minv = np.linalg.inv(M)
    for name, dof, p in zip(names, dofadr.tolist(), params, strict=True):
        j_rot = p.rotor_inertia_kg_m2 * p.gear_ratio**2
        mobility = 1.0 / j_rot + Minv[dof, dof]
        w = math.sqrt(p.spring_stiffness_nm_rad * mobility)
        damp = p.spring_damping_nm_s_rad * dt * mobility
        if w * dt > STABILITY_LIMIT or damp > STABILITY_LIMIT:
            raise ConfigError(
                f"plant.actuators: joint {name}: spring {p.spring_stiffness_nm_rad} N·m/rad, "
                f"damping {p.spring_damping_nm_s_rad} N·m·s/rad with rotor {j_rot:.4g} kg m² "
                f"and link {1.0 / Minv[dof, dof]:.4g} kg m² (effective, at the initial pose) "
                f"oscillate at {w:.0f} rad/s (ω·dt = {w * dt:.2f}, damping·dt/I = {damp:.2f}), "
                f"too fast for physics at {1.0 / dt:.0f} Hz (need <= {STABILITY_LIMIT}); "
                "soften that joint's spring (overrides) or raise physics_hz"
            )
    # coupled modes: coordinates (link dofs, rotor angles), K from the springs
    n = len(names)
    K = np.zeros((nv + n, nv + n))
    Mt = np.zeros((nv + n, nv + n))
    Mt[:nv, :nv] = M
    for j, (dof, p) in enumerate(zip(dofadr.tolist(), params, strict=True)):
        r = nv + j
        k = p.spring_stiffness_nm_rad
        K[dof, dof] += k
        K[r, r] += k
        K[dof, r] -= k
        K[r, dof] -= k
        Mt[r, r] = p.rotor_inertia_kg_m2 * p.gear_ratio**2
    L = np.linalg.cholesky(Mt)
    Linv = np.linalg.inv(L)
    lam, vec = np.linalg.eigh(Linv @ K @ Linv.T)
    w_max = math.sqrt(max(float(lam[-1]), 0.0))
    if w_max * dt > STABILITY_LIMIT:
        x = Linv.T @ vec[:, -1]  # the mode in (q, θ) coordinates
        energy = [
            p.spring_stiffness_nm_rad * (x[nv + j] - x[dof]) ** 2
            for j, (dof, p) in enumerate(zip(dofadr.tolist(), params, strict=True))
        ]
        worst = names[int(np.argmax(energy))]
        raise ConfigError(
            f"plant.actuators: joint {worst}: the springs' fastest coupled mode oscillates at "
            f"{w_max:.0f} rad/s (ω·dt = {w_max * dt:.2f} > {STABILITY_LIMIT}), mostly in the "
            f"spring of {worst}; soften it (overrides) or raise physics_hz"
        )
