"""Both estimators on flat feet: exact when still; tracking a kinematically consistent sway
and yaw motion (legs by IK, both soles fixed), the staged yaw following the truth while the
IMU's own yaw drifts and is disturbed."""

from __future__ import annotations

import numpy as np
import pytest
from test_estimation_truth import (
    _stance_wrench,
    com_of,
    robot,
    simulate,
    sway_scenario,
    zero_wrench,
)

from bus.floating_base import quat_wxyz_to_matrix
from pc_controller.estimation import (
    EstimatorConfig,
    EstimatorInputs,
    ImuSample,
    KinematicEstimator,
    StagedEstimator,
    standing_configuration,
    standing_wrenches,
)
from pc_controller.robot import RobotModel
from plant.imu import rpy_of


@pytest.fixture(scope="module")
def coman() -> RobotModel:
    return robot()


def _yaw(q: np.ndarray) -> float:
    return rpy_of(quat_wxyz_to_matrix(np.array((q[6], q[3], q[4], q[5]))))[2]


@pytest.mark.parametrize("cls", [KinematicEstimator, StagedEstimator])
def test_still_robot_gives_true_pose_and_zero_velocity(coman: RobotModel, cls) -> None:
    cfg = EstimatorConfig()
    q = standing_configuration(coman, yaw_rad=0.4)
    q[:2] += (0.3, -0.2)
    wrenches = standing_wrenches(coman, q, cfg)
    imu = ImuSample(np.array((q[6], q[3], q[4], q[5])), np.zeros(3), np.array((0, 0, 9.81)))
    est = cls(coman)
    est.reset(cfg, q)
    for t in range(300):
        out = est.step(
            EstimatorInputs(q[7:].copy(), np.zeros(23), wrenches, 1e-3, imu if t % 5 == 0 else None)
        )
    assert out.q == pytest.approx(q, abs=1e-9)
    assert out.v == pytest.approx(np.zeros(coman.nv), abs=1e-9)
    assert out.yaw_rad == pytest.approx(0.4, abs=1e-9)
    assert [c.weight for c in out.contacts] == [1.0, 1.0]
    assert out.solver_ok
    assert est.counters.ticks == 300


@pytest.fixture(scope="module")
def sway_run(coman: RobotModel):
    """Both estimators over 3 s of sway/yaw with sensor noise (fixed seed); errors per tick."""
    q0, q_of_t, wrenches_of = sway_scenario(coman)
    cfg = EstimatorConfig()
    ests = {"kinematic": KinematicEstimator(coman), "staged": StagedEstimator(coman)}
    for e in ests.values():
        e.reset(cfg, q0)
    rows = []
    imu_yaw = None
    for tick in simulate(coman, q_of_t, wrenches_of, 3.0, seed=3):
        R = quat_wxyz_to_matrix(np.array((tick.q[6], *tick.q[3:6])))
        if tick.inputs.imu is not None:
            imu_yaw = rpy_of(quat_wxyz_to_matrix(tick.inputs.imu.orientation_wxyz))[2]
        row = {"t": tick.t_s, "yaw": _yaw(tick.q), "imu_yaw": imu_yaw, "com_z": None}
        for name, e in ests.items():
            out = e.step(tick.inputs)
            row[name] = (
                np.linalg.norm(out.position_base_in_world_m - tick.q[:3]),
                np.linalg.norm(out.linear_velocity_base_in_world_m_s - R @ tick.v[:3]),
                out.yaw_rad,
                np.linalg.norm(out.angular_velocity_base_in_world_rad_s - R @ tick.v[3:6]),
            )
        row["speed"] = np.linalg.norm(tick.v[:3])
        rows.append(row)
    return rows, ests


def test_sway_is_a_real_motion(sway_run) -> None:
    rows, _ = sway_run
    assert max(r["speed"] for r in rows) > 0.1  # m/s
    yaws = [r["yaw"] for r in rows]
    assert max(yaws) - min(yaws) > 0.4  # rad


@pytest.mark.parametrize("name", ["kinematic", "staged"])
def test_both_track_position_and_velocity_on_flat_feet(sway_run, name: str) -> None:
    rows, est = sway_run
    pos = np.array([r[name][0] for r in rows])
    vel = np.array([r[name][1] for r in rows])
    # flat fixed feet is the kinematic estimator's own assumption: only encoder noise (20 µrad,
    # 5 mrad/s) remains; the staged one also filters F/T and IMU noise through its QP
    assert pos.max() < (1e-3 if name == "kinematic" else 4e-3)
    assert np.sqrt(np.mean(vel**2)) < 0.01
    assert est[name].counters.solver_failures == 0


def test_staged_yaw_follows_truth_while_the_imu_yaw_drifts(sway_run) -> None:
    rows, _ = sway_run
    imu_err = [abs(r["imu_yaw"] - r["yaw"]) for r in rows if r["imu_yaw"] is not None]
    staged_err = [abs(r["staged"][2] - r["yaw"]) for r in rows]
    # the IMU fusion drifts 0.05 rad/s and picks up a 0.3 rad magnetic offset
    assert max(imu_err) > 0.25
    assert imu_err[-1] > 0.1
    # the estimate uses the gyro rate and the two CoP chains, never the IMU's yaw
    assert max(staged_err) < 0.05
    assert staged_err[-1] < 0.03
    # and the yaw rate is the gyro's: angular velocity error at the gyro noise level
    w_err = np.array([r["staged"][3] for r in rows])
    assert np.sqrt(np.mean(w_err**2)) < 0.02


def test_staged_yaw_without_drift_matches_noise_free_truth(coman: RobotModel) -> None:
    """Noise-free sensors: the staged estimate is close to exact (what remains is the IMU's
    200 Hz hold and the gyro-differenced α of the accelerometer's lever arm α × r)."""
    q0, q_of_t, wrenches_of = sway_scenario(coman)
    est = StagedEstimator(coman)
    est.reset(EstimatorConfig(), q0)
    worst_pos = worst_yaw = worst_com = 0.0
    for tick in simulate(coman, q_of_t, wrenches_of, 1.5, noise=False):
        out = est.step(tick.inputs)
        worst_pos = max(worst_pos, float(np.linalg.norm(out.q[:3] - tick.q[:3])))
        worst_yaw = max(worst_yaw, abs(out.yaw_rad - _yaw(tick.q)))
        worst_com = max(worst_com, abs(com_of(coman, out.q)[2] - com_of(coman, tick.q)[2]))
    assert worst_pos < 5e-4
    assert worst_yaw < 2e-3
    assert worst_com < 1e-4


def test_staged_yaw_on_one_foot_does_not_drift_while_the_base_yaws(coman: RobotModel) -> None:
    """One foot (yaw from the gyro and a single CoP chain), the base yawing ±0.3 rad at
    0.5 Hz, real IMU model with noise (fixed seed). The accelerometer sits ~7 cm from the base
    origin: without its tangential lever-arm term α × r the IMU-integrated velocity (eq. 7)
    carries ~0.2 m/s² of yaw acceleration that is not the base's, and stage 2, with one
    contact, turned that into a yaw drift (−0.06 rad within 3 s; gyro alone: < 0.01)."""
    q0, q_of_t, _ = sway_scenario(coman, yaw_amp_rad=0.3)

    def one_foot(k, t: float, q: np.ndarray):
        return (_stance_wrench(k, coman, "l_sole", 1.0), zero_wrench())

    est = StagedEstimator(coman)
    est.reset(EstimatorConfig(), q0)
    err, late = [], []
    for tick in simulate(
        coman, q_of_t, one_foot, 4.0, seed=3, yaw_drift_rad_s=0.01, magnetic=False,
        schedule_of=lambda t: (1.0, 0.0),
    ):  # fmt: skip
        out = est.step(tick.inputs)
        err.append(abs(out.yaw_rad - _yaw(tick.q)))
        if tick.t_s >= 2.5:
            late.append(err[-1])
    assert [c.weight for c in out.contacts] == [1.0, 0.0]
    # the drift (was ~0.05 rad mean over the last 1.5 s); single-tick F/T-noise spikes aside
    assert np.mean(late) < 0.02
    assert max(err) < 0.06
