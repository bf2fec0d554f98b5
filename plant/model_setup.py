"""The plant's MuJoCo model at reset: load it (the robot's MJCF or the rig's generated one),
find its actuated joints, its floating base, and the sites, sensors and geoms the config
names."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
import numpy.typing as npt

from bus.errors import ConfigError
from plant.config import PlantConfig
from plant.robots.rig import build_model


def support_geoms(model: mujoco.MjModel, floor: int) -> frozenset[int]:
    """Geoms fixed to the world (world body or static bodies) other than the floor."""
    return frozenset(
        g for g in range(model.ngeom) if model.body_weldid[model.geom_bodyid[g]] == 0 and g != floor
    )


def load_model(config: PlantConfig, dt_s: float) -> mujoco.MjModel:
    """The MuJoCo model of ``config`` with timestep ``dt_s``: the MJCF, or the rig's generated
    model, whose one hinge takes the name of the one joint of ``config.actuators``."""
    if config.rig is not None:
        joints = list(config.actuators.joints)
        if len(joints) != 1:
            raise ConfigError(
                f"plant.actuators.joints: the rig has exactly one joint, got {joints}"
            )
        model = build_model(config.rig, 1.0 / dt_s, joints[0])
    else:
        try:
            if config.mjcf_xml is not None:
                model = mujoco.MjModel.from_xml_string(config.mjcf_xml)
            else:
                assert config.mjcf_path is not None
                model = mujoco.MjModel.from_xml_path(config.mjcf_path)
        except ValueError as e:  # MuJoCo's parse/compile errors
            raise ConfigError(f"plant.mjcf: MuJoCo cannot load the model: {e}") from e
    model.opt.timestep = dt_s
    return model


@dataclass(frozen=True)
class Joints:
    """The model's actuated joints (its hinges, in model order) and its floating base."""

    names: tuple[str, ...]
    qadr: npt.NDArray[np.intp]
    dofadr: npt.NDArray[np.intp]
    base: int | None
    """The body of the free joint (the floating base), or None for a fixed base."""


def actuated_joints(model: mujoco.MjModel) -> Joints:
    """The hinges and the floating base; the model must be hinges only (a fixed base) or one
    free joint first and hinges (a floating base), so that both address lists are contiguous."""
    free = mujoco.mjtJoint.mjJNT_FREE
    hinge = mujoco.mjtJoint.mjJNT_HINGE
    types = model.jnt_type.tolist()
    floating = bool(types) and types[0] == free
    hinges = types[1:] if floating else types
    if not hinges or any(t != hinge for t in hinges):
        raise ConfigError(
            "plant.mjcf: the plant needs hinge joints, and at most one free joint (the "
            "floating base, first)"
        )
    idx = [i for i, t in enumerate(types) if t == hinge]
    names = tuple(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, i) or "" for i in idx)
    qadr = model.jnt_qposadr[idx].astype(np.intp)
    dofadr = model.jnt_dofadr[idx].astype(np.intp)
    base = int(model.jnt_bodyid[0]) if floating else None
    return Joints(names, qadr, dofadr, base)


@dataclass(frozen=True)
class PlantIds:
    """MuJoCo ids of the named parts the plant reads (None or empty: not configured)."""

    imu_site: int | None
    feet: tuple[int, ...]
    sole_sites: tuple[int, ...]
    floor: int | None


def find_ids(model: mujoco.MjModel, config: PlantConfig, floating: bool) -> PlantIds:
    def one(kind: mujoco.mjtObj, name: str, field: str) -> int:
        i = mujoco.mj_name2id(model, kind, name)
        if i < 0:
            raise ConfigError(f"plant.{field}: {name!r} is not in the MJCF")
        return int(i)

    B, S, G = mujoco.mjtObj.mjOBJ_BODY, mujoco.mjtObj.mjOBJ_SITE, mujoco.mjtObj.mjOBJ_GEOM
    imu_site = None
    if config.imu is not None:
        if not floating:
            raise ConfigError("plant.imu: the IMU sits on a floating base; the model has none")
        for s in ("imu_gyro", "imu_accel"):
            one(mujoco.mjtObj.mjOBJ_SENSOR, s, "imu.site (sensor)")
        imu_site = one(S, config.imu.site, "imu.site")
    c = config.contacts
    if c is None:
        return PlantIds(imu_site, (), (), None)
    return PlantIds(
        imu_site=imu_site,
        feet=tuple(one(B, f, "contacts.foot_bodies") for f in c.foot_bodies),
        sole_sites=tuple(one(S, s, "contacts.sole_sites") for s in c.sole_sites),
        floor=one(G, c.floor_geom, "contacts.floor_geom"),
    )


def sensor_adr(model: mujoco.MjModel, name: str) -> int:
    return int(model.sensor_adr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, name)])
