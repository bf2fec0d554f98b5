"""Contacts disabled by cost, solver failures and bad shapes, missing and late IMU samples, the
optional QP shortcut against piqp, config errors, and the timing entry point."""

from __future__ import annotations

import msgspec
import numpy as np
import pytest
from test_estimation_truth import (
    robot,
    simulate,
    single_foot_roll_scenario,
    sway_scenario,
    tip_on_toes_scenario,
)

from bus.errors import ConfigError, HilError, SolverError
from pc_controller.estimation import (
    ContactConfig,
    EstimatorConfig,
    ImuSample,
    KinematicEstimator,
    SensorWrench,
    StagedEstimator,
    time_estimators,
)
from pc_controller.estimation.imu import ImuTracker
from pc_controller.estimation.rotations import quat_wxyz_to_matrix
from pc_controller.estimation.stage1 import VelocityQp
from pc_controller.robot import RobotModel


@pytest.fixture(scope="module")
def coman() -> RobotModel:
    return robot()


@pytest.fixture(scope="module")
def roll_ticks(coman: RobotModel):
    """Single-foot roll, right foot only: the left reads zero force (disabled by the ramp)."""
    q0, q_of_t, wrenches_of, _ = single_foot_roll_scenario(coman)
    return q0, list(simulate(coman, q_of_t, wrenches_of, 1.5, seed=11))


def _garbage_left(tick, rng, coman: RobotModel):
    """Left leg joints and rates replaced by garbage, a huge left wrench."""
    qj, dqj = tick.inputs.joint_positions_rad.copy(), tick.inputs.joint_velocities_rad_s.copy()
    for j in ("LHipSag", "LHipLat", "LHipYaw", "LKneeSag", "LAnkLat", "LAnkSag"):
        i = coman.joint_index(j)
        qj[i] += rng.normal(0, 0.3)
        dqj[i] = rng.normal(0, 5.0)
    wr = (SensorWrench(rng.normal(0, 300, 3), rng.normal(0, 20, 3)), tick.inputs.wrenches[1])
    return msgspec.structs.replace(
        tick.inputs, joint_positions_rad=qj, joint_velocities_rad_s=dqj, wrenches=wr
    )


@pytest.mark.parametrize("cls", [KinematicEstimator, StagedEstimator])
def test_disabled_contact_does_not_influence_the_estimate(coman, roll_ticks, cls) -> None:
    """Left foot disabled by the schedule: garbage on its kinematics and wrench changes
    nothing (bit for bit); enabled, the same garbage does change the estimate."""
    q0, ticks = roll_ticks
    cfg = EstimatorConfig()
    runs = {}
    for label, schedule, garbage in (
        ("clean", (0.0, 1.0), False),
        ("garbage_off", (0.0, 1.0), True),
        ("garbage_on", (1.0, 1.0), True),
    ):
        rng = np.random.default_rng(0)
        est = cls(coman)
        est.reset(cfg, q0)
        outs = []
        for tick in ticks:
            inp = _garbage_left(tick, rng, coman) if garbage else tick.inputs
            outs.append(est.step(msgspec.structs.replace(inp, contact_schedule=schedule)))
        runs[label] = np.array([np.concatenate((o.q[:7], o.v[:6])) for o in outs])
        assert est.counters.solver_failures == 0
    assert np.array_equal(runs["clean"], runs["garbage_off"])
    assert np.abs(runs["clean"] - runs["garbage_on"]).max() > 1e-2


def test_zero_normal_force_disables_without_a_schedule(coman, roll_ticks) -> None:
    """No schedule at all: the lifted foot's zero force alone gives it weight 0."""
    q0, ticks = roll_ticks
    a, b = StagedEstimator(coman), StagedEstimator(coman)
    a.reset(EstimatorConfig(), q0)
    b.reset(EstimatorConfig(), q0)
    rng = np.random.default_rng(1)
    for tick in ticks[:500]:
        inp = msgspec.structs.replace(tick.inputs, contact_schedule=None)
        bad = _garbage_left(tick, rng, coman)
        bad = msgspec.structs.replace(
            bad, wrenches=(SensorWrench(np.zeros(3), np.zeros(3)), bad.wrenches[1])
        )
        oa, ob = a.step(inp), b.step(msgspec.structs.replace(bad, contact_schedule=None))
        assert oa.contacts[0].weight == 0.0 and oa.contacts[1].weight == 1.0
        assert np.array_equal(oa.q[:7], ob.q[:7]) and np.array_equal(oa.v[:6], ob.v[:6])


def test_nan_wrench_falls_back_and_recovers(coman, roll_ticks) -> None:
    q0, ticks = roll_ticks
    est = StagedEstimator(coman)
    est.reset(EstimatorConfig(), q0)
    for k, tick in enumerate(ticks[:400]):
        inp = tick.inputs
        if 200 <= k < 210:
            nan = SensorWrench(np.full(3, np.nan), np.zeros(3))
            inp = msgspec.structs.replace(inp, wrenches=(inp.wrenches[0], nan))
        out = est.step(inp)
        assert np.isfinite(out.q).all() and np.isfinite(out.v).all()
        assert out.solver_ok == (not 200 <= k < 210)
        last = (out, tick)
    assert est.counters.solver_failures == 10
    out, tick = last
    assert np.linalg.norm(out.q[:3] - tick.q[:3]) < 5e-3


def test_piqp_failure_is_caught_and_counted(coman) -> None:
    """Tipped on the toes (active CoP bounds, piqp needed) with piqp allowed one iteration:
    every solve fails, step still returns, ẏ comes from eq. 7 and the CoPs from eq. 5."""
    q0, q_of_t, wrenches_of, _ = tip_on_toes_scenario(coman)
    est = StagedEstimator(coman)
    est.reset(EstimatorConfig(), q0)
    est.qp.solver.settings.max_iter = 1
    for tick in simulate(coman, q_of_t, wrenches_of, 1.5, seed=2):
        out = est.step(tick.inputs)
        assert np.isfinite(out.q).all()
    assert est.counters.solver_failures > 1000
    assert not out.solver_ok
    assert all(c.cop_in_contact_m[0] == pytest.approx(0.10, abs=5e-3) for c in out.contacts)


def test_qp_checks_shapes_before_calling_piqp() -> None:
    """piqp segfaults on wrong dimensions (ARCHITECTURE §10): a SolverError instead."""
    qp = VelocityQp(((0.1, 0.05), (0.1, 0.05)), EstimatorConfig().stage1, 20.0)
    with pytest.raises(SolverError, match="shapes"):
        qp.solve_dense(np.asfortranarray(np.eye(6)), np.zeros(7))
    with pytest.raises(SolverError, match="shapes"):
        qp.solve_dense(np.asfortranarray(np.eye(7)), np.zeros(6))
    with pytest.raises(SolverError, match="Fortran"):
        qp.solve_dense(np.ascontiguousarray(np.arange(49.0).reshape(7, 7)), np.zeros(7))
    with pytest.raises(SolverError, match="non-finite"):
        qp.solve_dense(np.asfortranarray(np.full((7, 7), np.nan)), np.zeros(7))
    z = qp.solve_dense(np.asfortranarray(np.eye(7)), -np.ones(7))  # then a sound call works
    assert z == pytest.approx([1.0, 1.0, 1.0, 0.1, 0.05, 0.1, 0.05], abs=1e-6)


def test_bad_input_shapes_raise_hil_error(coman) -> None:
    est = StagedEstimator(coman)
    q0, q_of_t, wrenches_of = sway_scenario(coman)
    est.reset(EstimatorConfig(), q0)
    tick = next(iter(simulate(coman, q_of_t, wrenches_of, 0.0)))
    with pytest.raises(HilError, match="joint_positions_rad"):
        est.step(msgspec.structs.replace(tick.inputs, joint_positions_rad=np.zeros(22)))
    with pytest.raises(HilError, match="wrenches"):
        est.step(msgspec.structs.replace(tick.inputs, wrenches=tick.inputs.wrenches[:1]))
    with pytest.raises(HilError, match="dt_s"):
        est.step(msgspec.structs.replace(tick.inputs, dt_s=0.0))
    with pytest.raises(ConfigError):
        est.reset(EstimatorConfig(), np.zeros(coman.nq))  # zero quaternion


def test_shortcut_equals_piqp(coman, roll_ticks) -> None:
    """The unconstrained shortcut (on by default) returns piqp's optimum whenever it is used: the
    whole run agrees with the piqp-every-tick run."""
    q0, ticks = roll_ticks
    fast = EstimatorConfig()
    assert fast.stage1.skip_solver_when_inactive  # the default
    base = fast.model_copy(
        update={"stage1": fast.stage1.model_copy(update={"skip_solver_when_inactive": False})}
    )
    a, b = StagedEstimator(coman), StagedEstimator(coman)
    a.reset(base, q0)
    b.reset(fast, q0)
    skipped = 0
    for tick in ticks:
        oa, ob = a.step(tick.inputs), b.step(tick.inputs)
        skipped += not b.qp.used_solver
        assert ob.q[:7] == pytest.approx(oa.q[:7], abs=1e-6)
        assert ob.v[:6] == pytest.approx(oa.v[:6], abs=1e-5)
    assert skipped > 100  # flat phase: CoP inside, piqp skipped
    assert skipped < len(ticks) - 100  # rolled phase: CoP on the edge, piqp used


def test_without_imu_the_staged_estimator_degrades_gracefully(coman) -> None:
    """IMU samples stop after 0.5 s: after the timeout ω and roll/pitch come from the feet;
    on flat feet the estimate stays within millimetres."""
    q0, q_of_t, wrenches_of = sway_scenario(coman)
    est = StagedEstimator(coman)
    est.reset(EstimatorConfig(), q0)
    worst = 0.0
    for tick in simulate(coman, q_of_t, wrenches_of, 1.5, seed=4):
        inp = tick.inputs if tick.t_s < 0.5 else msgspec.structs.replace(tick.inputs, imu=None)
        out = est.step(inp)
        worst = max(worst, float(np.linalg.norm(out.q[:3] - tick.q[:3])))
    c = est.counters
    assert c.imu_samples == 100 and c.imu_timeouts > 900
    assert worst < 5e-3


def test_late_imu_sample_is_propagated_by_its_age() -> None:
    """A sample ``age_s`` old is rotated forward by its own gyro; no sample: held and
    propagated each tick, then invalid after the timeout."""
    w = np.array((0.0, 0.5, 0.0))  # pitching at 0.5 rad/s
    trk = ImuTracker(9.81, (0.0, 0.0, 0.0), lever_arm=False, timeout_s=0.02)
    trk.tick(ImuSample(np.array((1.0, 0, 0, 0)), w, np.array((0, 0, 9.81)), age_s=0.01), 1e-3)
    assert trk.valid and trk.pitch_rad == pytest.approx(0.005, abs=1e-9)
    for _ in range(5):
        trk.tick(None, 1e-3)
    assert trk.pitch_rad == pytest.approx(0.0075, abs=1e-9)  # + 5 ms × 0.5 rad/s
    assert trk.valid
    for _ in range(10):
        trk.tick(None, 1e-3)
    assert not trk.valid


def test_gyro_rate_is_extrapolated_from_the_sample_time_to_now() -> None:
    """A yaw rate ramping at 2 rad/s² sampled every 5 ms: between samples the held rate lags
    by the sample's age; the first-order hold (rate + ω̇ · age) is exact on a ramp."""
    trk = ImuTracker(9.81, (0.0, 0.0, 0.0), lever_arm=False, timeout_s=0.02)
    up = np.array((1.0, 0.0, 0.0, 0.0))
    g = np.array((0.0, 0.0, 9.81))
    alpha, dt = 2.0, 1e-3
    for k in range(40):
        t = k * dt
        sample = ImuSample(up, np.array((0.0, 0.0, alpha * t)), g) if k % 5 == 0 else None
        trk.tick(sample, dt)
        if k >= 5:  # one sample spacing in: ω̇ known
            assert trk.gyro_now_base_rad_s[2] == pytest.approx(alpha * t, abs=1e-9)
            held_lag = alpha * t - trk.gyro_base_rad_s[2]
            assert held_lag == pytest.approx(alpha * (k % 5) * dt, abs=1e-9)


def test_accelerometer_convention_at_rest_is_zero_base_acceleration() -> None:
    """Specific force (0, 0, +g) upright at rest → a_b = 0; tilted by pitch θ the
    accelerometer reads g (−sin θ... ) in the base frame and a_b is still 0."""
    th = 0.2
    q = np.array((np.cos(th / 2), 0.0, np.sin(th / 2), 0.0))  # pitch about y
    R = np.array(quat_wxyz_to_matrix(q))
    trk = ImuTracker(9.81, (0.0, 0.0, 0.0), lever_arm=True, timeout_s=0.1)
    trk.tick(ImuSample(q, np.zeros(3), R.T @ np.array((0, 0, 9.81))), 1e-3)
    assert trk.accel_base_m_s2 == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)
    assert trk.pitch_rad == pytest.approx(th)


def test_config_errors() -> None:
    with pytest.raises(ValueError, match="unique"):
        EstimatorConfig(contacts=(EstimatorConfig().contacts[0],) * 2)
    bad = ContactConfig(
        name="hand", sole_frame="l_wrist", sensor_frame="l_ankle", body_below_sensor="LFoot"
    )
    with pytest.raises(ConfigError, match="one rigid body"):
        StagedEstimator(robot()).reset(EstimatorConfig(contacts=(bad,)), robot().neutral())
    missing = ContactConfig(
        name="x", sole_frame="nope", sensor_frame="l_ankle", body_below_sensor="LFoot"
    )
    with pytest.raises(ConfigError, match="nope"):
        KinematicEstimator(robot()).reset(EstimatorConfig(contacts=(missing,)), robot().neutral())


def test_time_estimators_reports_each_estimator() -> None:
    out = time_estimators(n=200)
    assert set(out) == {"kinematic", "staged", "staged_piqp_every_tick"}
    for v in out.values():
        # the target (0.1 ms) is machine-dependent and not asserted; a gross regression is
        assert 0.0 < v["median_ms"] <= v["p99_ms"]
        assert v["median_ms"] < 5.0
