"""A standing COMAN for the estimators: the configuration, consistent sensor readings, and
:func:`time_estimators` (per-step timings the project's benchmark calls)."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from pc_controller.estimation.config import EstimatorConfig
from pc_controller.estimation.kinematic import KinematicEstimator
from pc_controller.estimation.staged import StagedEstimator
from pc_controller.estimation.types import EstimatorInputs, ImuSample, SensorWrench
from pc_controller.robot import RobotModel

#: The COMAN MJCF of this repository (read as a file; ``plant`` is never imported here).
DEFAULT_MJCF = Path(__file__).resolve().parents[2] / "plant" / "robots" / "coman" / "coman.xml"


def standing_configuration(
    robot: RobotModel, knee_rad: float = 0.5, yaw_rad: float = 0.0
) -> np.ndarray:
    """Pinocchio q of COMAN standing: knees bent by ``knee_rad``, hip and ankle pitch at
    −knee/2 each (soles flat), soles on z = 0, base yawed by ``yaw_rad`` about the origin."""
    qj = np.zeros(robot.n_joints)
    for side in "LR":
        qj[robot.joint_index(f"{side}HipSag")] = -0.5 * knee_rad
        qj[robot.joint_index(f"{side}KneeSag")] = knee_rad
        qj[robot.joint_index(f"{side}AnkSag")] = -0.5 * knee_rad
    q = robot.neutral(qj)
    q[3:7] = (0.0, 0.0, np.sin(0.5 * yaw_rad), np.cos(0.5 * yaw_rad))
    robot.update(q, np.zeros(robot.nv), dynamics=False)
    q[2] -= robot.position("l_sole")[2]
    return q


def standing_wrenches(
    robot: RobotModel, q: np.ndarray, config: EstimatorConfig, gravity_m_s2: float = 9.81
) -> tuple[SensorWrench, ...]:
    """Static ankle wrenches of a robot standing on all configured contacts at ``q``: the
    weight shared equally, each CoP at the foot's centre line (y = 0 of {c}) level with the
    CoM along the foot (x, clamped to the sole) — in balance when the CoM is midway between
    the feet, as in :func:`standing_configuration`."""
    robot.update(q, np.zeros(robot.nv), dynamics=False)
    k = len(config.contacts)
    g = np.array((0.0, 0.0, -gravity_m_s2))
    out = []
    for c in config.contacts:
        sole = robot.placement(c.sole_frame)
        centre = sole.act(np.asarray(c.centre_in_sole_m))
        local = sole.rotation.T @ (robot.com - centre)
        px = min(c.half_length_m, max(-c.half_length_m, local[0]))
        py = 0.0
        cop = centre + sole.rotation @ np.array((px, py, 0.0))
        sensor = robot.placement(c.sensor_frame)
        body = robot.model.frames[robot.frame_id(c.body_below_sensor)]
        inertia = robot.model.inertias[body.parentJoint]
        foot_com = robot.data.oMi[body.parentJoint].act(inertia.lever)
        f_ground = -g * (robot.total_mass_kg / k)
        f_weight = inertia.mass * g
        # the foot in equilibrium: leg-on-foot wrench = −(ground + weight), about the sensor
        f = -(f_ground + f_weight)
        m = -(
            np.cross(cop - sensor.translation, f_ground)
            + np.cross(foot_com - sensor.translation, f_weight)
        )
        R = sensor.rotation
        out.append(SensorWrench(R.T @ f, R.T @ m))
    return tuple(out)


def time_estimators(
    n: int = 2000, mjcf_path: str | Path | None = None, seed: int = 0, tick_hz: float = 1000.0
) -> dict[str, dict[str, float]]:
    """Median and p99 wall time (ms) of each estimator's ``step`` on a standing COMAN at
    ``tick_hz`` with an IMU at 200 Hz (new sample every 5th tick at 1 kHz) and sensor noise.

    Returns ``{"kinematic": {"median_ms", "p99_ms"}, "staged": {...},
    "staged_piqp_every_tick": {...}}``: ``staged`` with the default config
    (``stage1.skip_solver_when_inactive``: standing, the CoPs are inside the feet, so piqp is
    skipped on most ticks), ``staged_piqp_every_tick`` with piqp solving stage 1 every tick."""
    robot = RobotModel(mjcf_path or DEFAULT_MJCF)
    config = EstimatorConfig()
    q = standing_configuration(robot)
    wrenches = standing_wrenches(robot, q, config)
    rng = np.random.default_rng(seed)
    dt = 1.0 / tick_hz
    imu_every = max(1, round(tick_hz / 200.0))
    inputs = []
    for t in range(n):
        wr = tuple(
            SensorWrench(
                w.force_sensor_n + rng.normal(0, 0.5, 3),
                w.torque_sensor_nm + rng.normal(0, 0.02, 3),
            )
            for w in wrenches
        )
        imu = None
        if t % imu_every == 0:
            quat = np.array((q[6], q[3], q[4], q[5])) + rng.normal(0, 1e-3, 4) * (1, 1, 1, 0)
            gyro = rng.normal(0, 0.005, 3)
            accel = np.array((0.0, 0.0, 9.81)) + rng.normal(0, 0.05, 3)
            imu = ImuSample(quat / np.linalg.norm(quat), gyro, accel)
        inputs.append(
            EstimatorInputs(
                q[7:] + rng.normal(0, 1e-4, robot.n_joints),
                rng.normal(0, 0.01, robot.n_joints),
                wr,
                dt,
                imu,
            )
        )
    every_tick = config.model_copy(
        update={"stage1": config.stage1.model_copy(update={"skip_solver_when_inactive": False})}
    )
    result: dict[str, dict[str, float]] = {}
    runs: tuple[tuple[str, type[KinematicEstimator] | type[StagedEstimator], EstimatorConfig], ...]
    runs = (
        ("kinematic", KinematicEstimator, config),
        ("staged", StagedEstimator, config),
        ("staged_piqp_every_tick", StagedEstimator, every_tick),
    )
    for name, cls, cfg in runs:
        est = cls(robot)
        est.reset(cfg, q)
        for x in inputs[: min(50, n)]:
            est.step(x)  # warm up (first piqp setup, caches)
        est.reset(cfg, q)
        times = np.empty(n)
        for i, x in enumerate(inputs):
            t0 = time.perf_counter()
            est.step(x)
            times[i] = time.perf_counter() - t0
        result[name] = {
            "median_ms": float(np.median(times) * 1e3),
            "p99_ms": float(np.percentile(times, 99) * 1e3),
        }
    return result
