"""Everything :meth:`plant.plant.Plant.reset` builds and checks before it changes any state:
the model, its joints and parts, the initial pose, the static torques of a standing robot."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
import numpy.typing as npt

from bus.clock import TickClock, substeps
from bus.errors import ConfigError
from plant.as_built import AsBuilt, build
from plant.config import ActuatorParams, PlantConfig
from plant.initial_pose import set_initial_pose, settle_into_floor, static_torques
from plant.model_setup import Joints, PlantIds, actuated_joints, find_ids, load_model
from plant.stability import check_friction_time_constants, check_stability, check_supports_clear

Array = npt.NDArray[np.float64]


@dataclass(frozen=True)
class Assembly:
    """A checked plant set-up: model and data at the initial state, ready to adopt."""

    model: mujoco.MjModel
    data: mujoco.MjData
    joints: Joints
    ids: PlantIds
    params: tuple[ActuatorParams, ...]
    n_sub: int
    tick_period_ns: int
    dt_ns: int
    dt_s: float
    imu_period_ns: int
    hand_index: int | None
    """Index (in joint order) of the joint the hand holds, None without a hand."""
    locked: bool
    """The clamped rig: MuJoCo does not step, the links stay at rest."""
    q0: Array
    """Initial joint angles, rad."""
    tau_g: Array
    """Static joint torques the springs are preloaded with (zeros unless standing), N·m."""
    as_built: AsBuilt
    """The robot run: ``params`` and the model's bodies are its (the nominal ones when off)."""


def assemble(config: PlantConfig) -> Assembly:
    """Load, check and set up the model of ``config`` (ConfigError naming the field)."""
    tick = TickClock(config.tick_hz)
    physics = TickClock(config.physics_hz)
    n_sub = substeps(tick, physics)
    dt = physics.period_s
    model = load_model(config, dt)
    check_friction_time_constants(model, dt)
    joints = actuated_joints(model)
    names = joints.names
    acts = config.actuators
    missing = [j for j in names if j not in acts.joints]
    extra = sorted(set(acts.joints) - set(names))
    if missing or extra:
        raise ConfigError(
            f"plant.actuators.joints must map every actuated joint of the model to a group: "
            f"missing {missing}, not in the model {extra}"
        )
    as_built = build(model, names, tuple(acts.actuator(j) for j in names), config.as_built)
    params = as_built.actuators
    hand_index, hand = None, None
    if config.hand is not None:
        if config.hand.joint not in names:
            raise ConfigError(
                f"plant.hand.joint: {config.hand.joint!r} is not a joint of the model {list(names)}"
            )
        hand_index = names.index(config.hand.joint)
        if config.hand.phases:
            hand = (hand_index, max(p.stiffness_nm_rad for p in config.hand.phases))
    floating = joints.base is not None
    ids = find_ids(model, config, floating)
    imu_period_ns = 0
    if config.imu is not None:
        imu_period_ns = round(1e9 / config.imu.rate_hz)
        if imu_period_ns % tick.period_ns:
            raise ConfigError(
                f"plant.imu.rate_hz={config.imu.rate_hz}: the IMU period must be a whole "
                f"number of plant ticks ({config.tick_hz} Hz)"
            )
    locked = config.rig is not None and config.rig.clamped
    data = mujoco.MjData(model)
    set_initial_pose(model, data, config, joints)
    q0 = data.qpos[joints.qadr].copy()
    check_stability(model, data, joints, params, dt, locked=locked, hand=hand)
    init = config.initial
    standing = floating and bool(ids.feet) and init.sole_height_m <= 0.0
    tau_g = (
        static_torques(model, data, ids.feet, ids.sole_sites, joints.dofadr)
        if standing and init.relax_springs
        else np.zeros(len(names))
    )
    if standing:
        settle_into_floor(model, data, joints.dofadr, tau_g)
    if ids.floor is not None:
        check_supports_clear(model, data, ids.floor)
    return Assembly(
        model=model,
        data=data,
        joints=joints,
        ids=ids,
        params=params,
        n_sub=n_sub,
        tick_period_ns=tick.period_ns,
        dt_ns=physics.period_ns,
        dt_s=dt,
        imu_period_ns=imu_period_ns,
        hand_index=hand_index,
        locked=locked,
        q0=q0,
        tau_g=tau_g,
        as_built=as_built,
    )
