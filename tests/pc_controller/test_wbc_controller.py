"""WholeBodyId on the real COMAN: static stance (q̈ ≈ 0, Σf = m g, gravity-compensating
torques), free fall without contacts, hard limits beating absurd soft tasks, stiff joints,
and failures that return the last safe torques instead of raising."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from pc_controller.robot import RobotModel
from pc_controller.wbc.bench import standing_configuration, standing_references, time_wbc
from pc_controller.wbc.config import QpSolverConfig, WbcConfig, WbcWeights
from pc_controller.wbc.controller import PositionReference, WholeBodyId
from plant.robots.coman import MJCF

G0 = 9.81
WAIST_AND_ARMS = ("WaistSag", "WaistLat", "WaistYaw", "RShSag", "RShLat", "RShYaw", "RElbj",
                  "LShSag", "LShLat", "LShYaw", "LElbj")  # fmt: skip


@pytest.fixture()
def robot() -> RobotModel:
    return RobotModel(MJCF)


def _world_force(robot: RobotModel, wbc: WholeBodyId, out) -> np.ndarray:
    total = np.zeros(3)
    for c in wbc.layout.contacts:
        total += robot.rotation(c.frame) @ out.contact_wrench[c.name][:3]
    return total


def test_static_stance_holds_with_gravity_compensation(robot: RobotModel) -> None:
    """Balancing with waist and arms in stiff position control (as the paper does for joints
    not in the motion): every task error is zero, so the robot must stay still."""
    wbc = WholeBodyId(robot, WbcConfig(stiff_joints=WAIST_AND_ARMS))
    q, v = standing_configuration(robot), np.zeros(robot.nv)
    robot.update(q, v)
    out = wbc.step(q, v, standing_references(robot, wbc.config))
    assert out.ok, out.status
    # ≈ 0: the paper's Q_τ = 10 and Q_λ = 1e-2 against Q_σ = 1e4 trade a little task accuracy
    # for smaller torques and forces (0.1 rad/s² here) ...
    assert np.abs(out.joint_acceleration).max() < 0.2  # rad/s², m/s²
    assert np.abs(out.task_slack["com"]).max() < 0.02
    assert np.abs(out.task_slack["torso"]).max() < 0.1
    # ... and that residual is only the weights' trade-off: with small Q_τ, Q_λ it vanishes
    light = WbcConfig(
        stiff_joints=WAIST_AND_ARMS, weights=WbcWeights(torque=1e-3, contact_force=1e-6)
    )
    still = WholeBodyId(robot, light).step(q, v, standing_references(robot, light))
    assert still.ok and np.abs(still.joint_acceleration).max() < 1e-4
    m = robot.total_mass_kg
    assert m == pytest.approx(28.88, abs=0.01)
    force = _world_force(robot, wbc, out)
    assert force[2] == pytest.approx(m * G0, rel=2e-3)
    assert np.abs(force[:2]).max() < 0.01 * m * G0
    # Newton exactly: Σf = m (c̈ + g), c̈ from the solution's q̈
    com_acc = robot.com_jacobian @ out.joint_acceleration + robot.com_jdot_v()
    assert force == pytest.approx(m * (com_acc + np.array([0.0, 0.0, G0])), abs=1e-6)
    # τ is the static torque: gravity (Pinocchio's own) minus what the contacts carry
    g = pin.computeGeneralizedGravity(robot.model, robot.data, q)
    Jc = np.vstack(
        [np.vstack([robot.rotation(c.frame).T @ robot.jacobian(c.frame)[:3],
                    robot.rotation(c.frame).T @ robot.jacobian(c.frame)[3:]])
         for c in wbc.layout.contacts]
    )  # fmt: skip
    lam = np.concatenate([out.contact_wrench[c.name] for c in wbc.layout.contacts])
    static = (g - Jc.T @ lam)[6:]
    assert np.abs(out.torque_solution_nm - static).max() < 0.05
    assert np.abs(static).max() > 1.0  # the comparison is not between two zero vectors
    # stiff joints: not commanded, held at q̈ = 0
    stiff = [robot.joint_index(n) for n in WAIST_AND_ARMS]
    assert not out.torque_commanded[stiff].any() and out.torque_commanded.sum() == 12
    assert np.all(out.torque_joint_nm[stiff] == 0.0)
    assert np.all(out.joint_acceleration[6 + np.array(stiff)] == 0.0)
    # the feet hold: their slacks are ~0 and the CoPs near the ankles' projections
    for name in ("l_foot", "r_foot"):
        assert np.abs(out.task_slack[name]).max() < 1e-3


def test_all_joints_free_still_balances(robot: RobotModel) -> None:
    wbc = WholeBodyId(robot)
    q, v = standing_configuration(robot), np.zeros(robot.nv)
    robot.update(q, v)
    out = wbc.step(q, v, standing_references(robot, wbc.config))
    assert out.ok and out.torque_commanded.all()
    force = _world_force(robot, wbc, out)
    com_acc = robot.com_jacobian @ out.joint_acceleration + robot.com_jdot_v()
    assert np.abs(com_acc).max() < 0.05
    assert force[2] == pytest.approx(robot.total_mass_kg * G0, rel=5e-3)
    for name in ("l_foot", "r_foot"):
        assert np.abs(out.task_slack[name]).max() < 1e-3  # the feet do not move


def test_no_contacts_means_free_fall(robot: RobotModel) -> None:
    wbc = WholeBodyId(robot)
    wbc.set_active_contacts(())
    rng = np.random.default_rng(2)
    q = standing_configuration(robot)
    v = rng.normal(0, 0.2, robot.nv)
    robot.update(q, v)
    refs = standing_references(robot, wbc.config)
    refs["com"] = PositionReference(robot.com + np.array([0.0, 0.0, 0.3]))  # up: impossible
    out = wbc.step(q, v, refs)
    assert out.ok, out.status
    com_acc = robot.com_jacobian @ out.joint_acceleration + robot.com_jdot_v()
    assert com_acc == pytest.approx([0.0, 0.0, -G0], abs=1e-6)
    assert out.contact_wrench == {}


def test_torque_limits_win_over_absurd_tasks(robot: RobotModel) -> None:
    cfg = WbcConfig(torque_limit_nm=0.5)
    wbc = WholeBodyId(robot, cfg)
    q, v = standing_configuration(robot), np.zeros(robot.nv)
    robot.update(q, v)
    refs = standing_references(robot, cfg)
    refs["com"] = PositionReference(robot.com, acceleration_m_s2=np.array([50.0, -30.0, 100.0]))
    out = wbc.step(q, v, refs)
    assert out.ok, out.status
    assert np.abs(out.torque_joint_nm).max() <= 0.5 + 1e-6
    assert np.abs(out.torque_joint_nm).max() > 0.49  # the limit is what stops it
    assert np.linalg.norm(out.task_slack["com"]) > 10.0  # the soft task gave way
    for c in wbc.layout.contacts:  # and the contacts stay physical
        lam = out.contact_wrench[c.name]
        assert lam[2] >= c.min_normal_force_n - 1e-6
        assert -lam[4] / lam[2] <= c.sole.x_max_m + 1e-7


def test_failures_hold_the_last_safe_torques_and_are_counted(robot: RobotModel) -> None:
    wbc = WholeBodyId(robot)
    q, v = standing_configuration(robot), np.zeros(robot.nv)
    robot.update(q, v)
    refs = standing_references(robot, wbc.config)
    good = wbc.step(q, v, refs)
    assert good.ok and good.qp_failures == 0 and not wbc.fault
    safe = good.torque_joint_nm.copy()
    assert np.abs(safe).max() > 0.1

    bad_v = v.copy()
    bad_v[8] = np.nan
    out = wbc.step(q, bad_v, refs)
    assert not out.ok and out.fault and wbc.fault and "not finite" in out.status
    assert np.array_equal(out.torque_joint_nm, safe)
    assert out.qp_failures == 1 == wbc.qp_failures

    nan_refs = dict(refs)
    nan_refs["com"] = PositionReference(np.array([np.nan, 0.0, 0.5]))
    out = wbc.step(q, v, nan_refs)  # NaN reaches the QP's c: SolverError inside, caught
    assert not out.ok and "SolverError" in out.status
    assert np.array_equal(out.torque_joint_nm, safe) and out.qp_failures == 2

    out = wbc.step(q[:-1], v, refs)
    assert not out.ok and "shape" in out.status and out.qp_failures == 3

    missing = {k: r for k, r in refs.items() if k != "torso"}
    out = wbc.step(q, v, missing)
    assert not out.ok and "torso" in out.status and out.qp_failures == 4

    recovered = wbc.step(q, v, refs)
    assert recovered.ok and not wbc.fault and recovered.qp_failures == 4


def test_solver_failure_before_any_success_sends_zero(robot: RobotModel) -> None:
    cfg = WbcConfig(solver=QpSolverConfig(max_iter=1, unconstrained_shortcut=False))
    wbc = WholeBodyId(robot, cfg)
    q, v = standing_configuration(robot), np.full(robot.nv, 0.05)
    robot.update(q, v)
    out = wbc.step(q, v, standing_references(robot, cfg))
    assert not out.ok and "MAX_ITER" in out.status
    assert np.array_equal(out.torque_joint_nm, np.zeros(robot.n_joints))
    assert wbc.qp_failures == 1


def test_stiff_set_can_change_at_run_time(robot: RobotModel) -> None:
    wbc = WholeBodyId(robot)
    q, v = standing_configuration(robot), np.zeros(robot.nv)
    robot.update(q, v)
    refs = standing_references(robot, wbc.config)
    wbc.set_stiff_joints(["RElbj", 22])
    out = wbc.step(q, v, refs)
    assert out.ok
    idx = [robot.joint_index("RElbj"), 22]
    assert not out.torque_commanded[idx].any() and out.torque_commanded.sum() == 21
    assert np.all(out.joint_acceleration[6 + np.array(idx)] == 0.0)


def test_bench_reports_times(robot: RobotModel) -> None:
    res = time_wbc(n=30)
    assert res["failures"] == 0
    for key in ("update", "build", "solve", "build_solve"):
        assert 0 < res[f"{key}_median_ms"] <= res[f"{key}_p99_ms"]
