"""Synthetic ground truth for the estimator tests (imported by the other test_estimation_*
files), and tests that the truth itself is what it claims to be.

Built with Pinocchio directly, independently of ``pc_controller.estimation``: q(t) from
smooth functions (inverse kinematics where the feet must stay put), v by central
differences, the IMU from ``plant.imu.ImuModel`` (drifting yaw, gyro bias, noise, its own
rate), the F/T wrenches from the statics of the foot in world coordinates.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
import pytest

from bus.floating_base import quat_wxyz_to_matrix
from pc_controller.estimation import (
    EstimatorConfig,
    EstimatorInputs,
    ImuSample,
    SensorWrench,
    standing_configuration,
)
from pc_controller.robot import RobotModel
from plant.config import ImuParams, MagneticDisturbance
from plant.imu import ImuModel
from plant.robots.coman import MJCF

G = 9.81
LEGS = {
    "l_sole": ("LHipSag", "LHipLat", "LHipYaw", "LKneeSag", "LAnkLat", "LAnkSag"),
    "r_sole": ("RHipSag", "RHipLat", "RHipYaw", "RKneeSag", "RAnkLat", "RAnkSag"),
}
FEET = {"l_sole": ("l_ankle", "LFoot"), "r_sole": ("r_ankle", "RFoot")}


@dataclass(frozen=True)
class Tick:
    t_s: float
    q: np.ndarray
    v: np.ndarray
    inputs: EstimatorInputs


def robot() -> RobotModel:
    return RobotModel(MJCF)


class Kin:
    """Pinocchio on its own data (independent of the estimator's private copy)."""

    def __init__(self, model: RobotModel) -> None:
        self.r = model
        self.m = model.model
        self.d = self.m.createData()

    def fk(self, q: np.ndarray) -> None:
        pin.forwardKinematics(self.m, self.d, q)
        pin.updateFramePlacements(self.m, self.d)

    def placement(self, name: str) -> pin.SE3:
        return self.d.oMf[self.r.frame_id(name)].copy()

    def solve_leg(self, q: np.ndarray, sole: str, target: pin.SE3) -> None:
        """Newton IK of one leg (6 joints) so ``sole`` reaches ``target``; q in place."""
        fid = self.r.frame_id(sole)
        idx = [self.r.joint_index(j) for j in LEGS[sole]]
        err = np.ones(6)
        for _ in range(30):
            pin.forwardKinematics(self.m, self.d, q)
            M = pin.updateFramePlacement(self.m, self.d, fid)
            err = pin.log6(M.actInv(target)).vector
            if np.linalg.norm(err) < 1e-13:
                return
            J = pin.computeFrameJacobian(self.m, self.d, q, fid, pin.ReferenceFrame.LOCAL)
            q[[7 + i for i in idx]] += np.linalg.solve(J[:, [6 + i for i in idx]], err)
        if np.linalg.norm(err) > 1e-11:
            raise AssertionError(f"IK of {sole} did not converge: |err| = {np.linalg.norm(err)}")


def pose_to_q(q: np.ndarray, x: np.ndarray, R: np.ndarray) -> None:
    q[:3] = x
    q[3:7] = pin.Quaternion(R).coeffs()


def rot(axis: np.ndarray, angle: float) -> np.ndarray:
    return pin.exp3(np.asarray(axis, dtype=float) * angle)


def ground_wrench(
    kin: Kin, sole: str, cop_world: np.ndarray, force_world: np.ndarray
) -> SensorWrench:
    """Sensor reading (leg on foot, about the sensor, sensor frame) of a foot in static
    balance under ``force_world`` of the ground at ``cop_world`` and its own weight."""
    sensor, body = FEET[sole]
    S = kin.placement(sensor)
    joint = kin.m.frames[kin.r.frame_id(body)].parentJoint
    inertia = kin.m.inertias[joint]
    com = kin.d.oMi[joint].act(inertia.lever)
    weight = np.array((0.0, 0.0, -G * inertia.mass))
    f = -(force_world + weight)
    m = -(np.cross(cop_world - S.translation, force_world) + np.cross(com - S.translation, weight))
    return SensorWrench(S.rotation.T @ f, S.rotation.T @ m)


def zero_wrench() -> SensorWrench:
    return SensorWrench(np.zeros(3), np.zeros(3))


def _imu_model(seed: int, yaw_drift: float, magnetic: bool, noise: bool) -> ImuModel:
    disturbances = (
        (MagneticDisturbance(start_s=0.5, end_s=1.5, yaw_offset_rad=0.3),) if magnetic else ()
    )
    params = ImuParams(
        rate_hz=200.0,
        yaw_drift_rad_s=yaw_drift,
        magnetic=disturbances,
        **(
            {}
            if noise
            else dict(
                gyro_noise_std_rad_s=0.0,
                gyro_bias_walk_rad_s_sqrt_s=0.0,
                accel_noise_std_m_s2=0.0,
                roll_pitch_noise_std_rad=0.0,
                yaw_noise_std_rad=0.0,
            )
        ),
    )
    return ImuModel(params, seed)


def simulate(
    model: RobotModel,
    q_of_t: Callable[[float], np.ndarray],
    wrenches_of: Callable[[Kin, float, np.ndarray], tuple[SensorWrench, ...]],
    duration_s: float,
    *,
    dt_s: float = 1e-3,
    seed: int = 0,
    noise: bool = True,
    yaw_drift_rad_s: float = 0.05,
    magnetic: bool = True,
    schedule_of: Callable[[float], tuple[float, ...] | None] = lambda t: None,
    ft_noise: tuple[float, float] = (1.0, 0.03),
    encoder_noise: tuple[float, float] = (2e-5, 5e-3),
) -> Iterator[Tick]:
    """Ticks of a motion q(t): truth (q, v) and the estimator inputs at each tick."""
    kin = Kin(model)
    imu = _imu_model(seed, yaw_drift_rad_s, magnetic, noise)
    rng = np.random.default_rng(seed + 1)
    h, ha = 1e-5, 1e-4
    imu_site = model.frame_id("imu")
    n = round(duration_s / dt_s)
    for k in range(n + 1):
        t = k * dt_s
        q = q_of_t(t)
        v = pin.difference(kin.m, q_of_t(t - h), q_of_t(t + h)) / (2 * h)
        # IMU: orientation, gyro and specific force at the IMU site (base frame = sensor frame)
        x_imu = []
        for tt in (t - ha, t, t + ha):
            kin.fk(q_of_t(tt))
            x_imu.append(kin.d.oMf[imu_site].translation.copy())
        acc_world = (x_imu[0] - 2 * x_imu[1] + x_imu[2]) / ha**2
        R = quat_wxyz_to_matrix(np.array((q[6], q[3], q[4], q[5])))
        specific = R.T @ (acc_world - np.array((0.0, 0.0, -G)))
        reading = imu.sample(round(t * 1e9), R, v[3:6], specific)
        sample = None
        if reading is not None:
            sample = ImuSample(
                np.array(reading.orientation_wxyz),
                np.array(reading.gyro_rad_s),
                np.array(reading.accel_m_s2),
            )
        kin.fk(q)
        wr = wrenches_of(kin, t, q)
        if noise:
            wr = tuple(
                SensorWrench(
                    w.force_sensor_n + rng.normal(0, ft_noise[0], 3),
                    w.torque_sensor_nm + rng.normal(0, ft_noise[1], 3),
                )
                for w in wr
            )
        qj, dqj = q[7:].copy(), v[6:].copy()
        if noise:
            qj += rng.normal(0, encoder_noise[0], qj.shape)
            dqj += rng.normal(0, encoder_noise[1], dqj.shape)
        yield Tick(t, q, v, EstimatorInputs(qj, dqj, wr, dt_s, sample, schedule_of(t)))


def smooth_step(t: float, t0: float, t1: float) -> float:
    """0 → 1 between t0 and t1, C² (quintic)."""
    s = min(1.0, max(0.0, (t - t0) / (t1 - t0)))
    return s * s * s * (10 - 15 * s + 6 * s * s)


# ----------------------------------------------------------------- scenarios


def sway_scenario(model: RobotModel, amplitude_m: float = 0.03, yaw_amp_rad: float = 0.25):
    """Both soles fixed flat; the base sways (x, y, z) and yaws (0.5–1 Hz), the torso yaws;
    the legs follow by IK. Returns (q0, q_of_t, wrenches_of)."""
    q0 = standing_configuration(model)
    kin = Kin(model)
    kin.fk(q0)
    soles = {s: kin.placement(s) for s in LEGS}
    x0 = q0[:3].copy()
    waist_yaw = model.joint_index("WaistYaw")
    cache: dict[float, np.ndarray] = {}

    def q_of_t(t: float) -> np.ndarray:
        if t in cache:
            return cache[t].copy()
        e = smooth_step(t, 0.0, 0.3)
        w = 2 * np.pi
        q = q0.copy()
        x = x0 + e * np.array(
            (
                amplitude_m * np.sin(w * 0.7 * t),
                amplitude_m * np.sin(w * 0.5 * t),
                0.5 * amplitude_m * (np.cos(w * 1.0 * t) - 1.0),
            )
        )
        R = rot((0, 0, 1), e * yaw_amp_rad * np.sin(w * 0.5 * t)) @ rot(
            (1, 0, 0), e * 0.03 * np.sin(w * 0.8 * t)
        )
        pose_to_q(q, x, R)
        q[7 + waist_yaw] = 0.3 * e * np.sin(w * 0.6 * t)
        for s, target in soles.items():
            kin.solve_leg(q, s, target)
        cache[t] = q
        return q.copy()

    def wrenches_of(k: Kin, t: float, q: np.ndarray) -> tuple[SensorWrench, ...]:
        return (
            _stance_wrench(k, model, "l_sole", 0.5),
            _stance_wrench(k, model, "r_sole", 0.5),
        )

    return q0, q_of_t, wrenches_of


def _stance_wrench(k: Kin, model: RobotModel, sole: str, share: float) -> SensorWrench:
    """A flat foot carrying ``share`` of the weight, CoP 2 cm ahead of its centre."""
    S = k.placement(sole)
    cop = S.act(np.array((0.05, 0.0, 0.0)))
    return ground_wrench(k, sole, cop, np.array((0.0, 0.0, share * G * model.total_mass_kg)))


def tip_on_toes_scenario(model: RobotModel, angle_rad: float = 0.12):
    """Both feet roll about their front sole edges (x = +0.13 of the sole frame, the toe
    line): the whole robot tips forward rigidly by up to ``angle_rad`` and back (joints fixed,
    slow so statics hold), the CoP on the toe edges. Returns (q0, q_of_t, wrenches_of)."""
    q0 = standing_configuration(model)
    kin = Kin(model)
    kin.fk(q0)
    toe_point = kin.placement("l_sole").act(np.array((0.13, 0.0, 0.0)))
    base0 = pin.SE3(pin.Quaternion(q0[3:7].reshape(4, 1)).toRotationMatrix(), q0[:3].copy())

    def tilt(t: float) -> float:
        return angle_rad * (smooth_step(t, 0.2, 1.2) - smooth_step(t, 2.0, 3.0))

    def q_of_t(t: float) -> np.ndarray:
        # rotation about the toe line (world y through toe_point) by +tilt (toes down = pitch +)
        Rt = rot((0, 1, 0), tilt(t))
        x = toe_point + Rt @ (base0.translation - toe_point)
        q = q0.copy()
        pose_to_q(q, x, Rt @ base0.rotation)
        return q

    def wrenches_of(k: Kin, t: float, q: np.ndarray) -> tuple[SensorWrench, ...]:
        out = []
        for sole in ("l_sole", "r_sole"):
            S = k.placement(sole)
            cop = S.act(np.array((0.13, 0.0, 0.0)))
            out.append(
                ground_wrench(k, sole, cop, np.array((0.0, 0.0, 0.5 * G * model.total_mass_kg)))
            )
        return tuple(out)

    return q0, q_of_t, wrenches_of, tilt


def single_foot_roll_scenario(model: RobotModel, angle_rad: float = 0.1):
    """Standing on the right foot only (left foot lifted, zero wrench, scheduled off): the
    right foot rolls about its outer edge (y = −0.05 of its sole frame) by up to
    ``angle_rad`` while the knee flexes; CoP on that edge. Returns (q0, q_of_t, wrenches_of)."""
    q0 = standing_configuration(model)
    lift = model.joint_index("LHipLat")
    kin = Kin(model)
    q_lift = q0.copy()
    q_lift[7 + lift] = 0.15
    kin.fk(q_lift)
    foot0 = kin.placement("r_sole")
    edge = foot0.act(np.array((0.03, -0.05, 0.0)))
    knee = model.joint_index("RKneeSag")
    hip = model.joint_index("RHipSag")
    ank = model.joint_index("RAnkSag")

    def roll(t: float) -> float:
        return -angle_rad * (smooth_step(t, 0.2, 1.2) - smooth_step(t, 2.0, 3.0))

    def q_of_t(t: float) -> np.ndarray:
        q = q_lift.copy()
        bend = 0.1 * smooth_step(t, 0.0, 0.5) * np.sin(2 * np.pi * 0.7 * t)
        q[7 + knee] += bend
        q[7 + hip] -= 0.5 * bend
        q[7 + ank] -= 0.5 * bend
        # the foot rotated about its outer edge line (world x through the edge point)
        Rr = rot((1, 0, 0), roll(t))
        foot = pin.SE3(Rr @ foot0.rotation, edge + Rr @ (foot0.translation - edge))
        kin.fk(q)  # base at q_lift's pose: sole placement relative to base
        base_in_sole = kin.placement("r_sole").actInv(
            pin.SE3(pin.Quaternion(q[3:7].reshape(4, 1)).toRotationMatrix(), q[:3].copy())
        )
        base = foot * base_in_sole
        pose_to_q(q, base.translation, base.rotation)
        return q

    def wrenches_of(k: Kin, t: float, q: np.ndarray) -> tuple[SensorWrench, ...]:
        S = k.placement("r_sole")
        cop = S.act(np.array((0.03, -0.05, 0.0)))
        right = ground_wrench(k, "r_sole", cop, np.array((0.0, 0.0, G * model.total_mass_kg)))
        return (zero_wrench(), right)

    return q0, q_of_t, wrenches_of, roll


def com_of(model: RobotModel, q: np.ndarray) -> np.ndarray:
    d = model.model.createData()
    return pin.centerOfMass(model.model, d, q).copy()


def default_config() -> EstimatorConfig:
    return EstimatorConfig()


# ----------------------------------------------------------------- tests of the truth


@pytest.fixture(scope="module")
def coman() -> RobotModel:
    return robot()


def test_sway_keeps_both_soles_fixed_and_v_matches_q(coman: RobotModel) -> None:
    q0, q_of_t, _ = sway_scenario(coman)
    kin = Kin(coman)
    kin.fk(q0)
    ref = {s: kin.placement(s) for s in LEGS}
    moved = 0.0
    for t in np.linspace(0.0, 2.0, 9):
        q = q_of_t(float(t))
        kin.fk(q)
        for s in LEGS:
            assert pin.log6(kin.placement(s).actInv(ref[s])).vector == pytest.approx(
                np.zeros(6), abs=1e-10
            )
        moved = max(moved, float(np.linalg.norm(q[:3] - q0[:3])))
        # v by central differences agrees with a forward Euler step of q
        v = pin.difference(coman.model, q_of_t(float(t) - 1e-5), q_of_t(float(t) + 1e-5)) / 2e-5
        q_next = pin.integrate(coman.model, q, v * 1e-4)
        assert pin.difference(coman.model, q_of_t(float(t) + 1e-4), q_next) == pytest.approx(
            np.zeros(coman.nv), abs=1e-7
        )
    assert moved > 0.02  # the base really moves


def test_tipping_keeps_the_toe_line_on_the_ground(coman: RobotModel) -> None:
    _, q_of_t, _, tilt = tip_on_toes_scenario(coman)
    kin = Kin(coman)
    kin.fk(q_of_t(0.0))
    toes0 = {s: kin.placement(s).act(np.array((0.13, y, 0.0))) for s in LEGS for y in (-0.05, 0.05)}
    kin.fk(q_of_t(1.5))
    assert tilt(1.5) == pytest.approx(0.12)
    for s in LEGS:
        heel = kin.placement(s).act(np.array((-0.07, 0.0, 0.0)))
        assert heel[2] > 0.02  # heel lifted
    toes1 = {s: kin.placement(s).act(np.array((0.13, y, 0.0))) for s in LEGS for y in (-0.05, 0.05)}
    for key in toes0:
        assert toes1[key] == pytest.approx(toes0[key], abs=1e-12)


def test_ground_wrench_balances_the_foot(coman: RobotModel) -> None:
    """The synthetic reading, moved back to world, plus the ground force and the weight
    leave no net force or moment on the foot."""
    kin = Kin(coman)
    q = standing_configuration(coman)
    kin.fk(q)
    cop = kin.placement("l_sole").act(np.array((0.1, 0.02, 0.0)))
    fg = np.array((3.0, -2.0, 120.0))
    w = ground_wrench(kin, "l_sole", cop, fg)
    S = kin.placement("l_ankle")
    f, m = S.rotation @ w.force_sensor_n, S.rotation @ w.torque_sensor_nm
    joint = coman.model.frames[coman.frame_id("LFoot")].parentJoint
    inertia = coman.model.inertias[joint]
    com = kin.d.oMi[joint].act(inertia.lever)
    weight = np.array((0.0, 0.0, -G * inertia.mass))
    assert f + fg + weight == pytest.approx(np.zeros(3), abs=1e-12)
    total_m = m + np.cross(cop - S.translation, fg) + np.cross(com - S.translation, weight)
    assert total_m == pytest.approx(np.zeros(3), abs=1e-12)
