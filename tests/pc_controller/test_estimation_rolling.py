"""The paper's Fig. 3/5 claim: when feet roll about an edge of the sole (CoP on that edge),
the fixed-foot kinematic estimator is wrong by the lever arm times the roll angle, the
staged one (CoP chains + IMU roll/pitch) is not."""

from __future__ import annotations

import numpy as np
import pytest
from test_estimation_truth import (
    com_of,
    robot,
    simulate,
    single_foot_roll_scenario,
    tip_on_toes_scenario,
)

from pc_controller.estimation import EstimatorConfig, KinematicEstimator, StagedEstimator
from pc_controller.robot import RobotModel


@pytest.fixture(scope="module")
def coman() -> RobotModel:
    return robot()


def _run(coman: RobotModel, scenario, duration_s: float, **kw):
    q0, q_of_t, wrenches_of, angle = scenario
    cfg = EstimatorConfig()
    ests = {"kinematic": KinematicEstimator(coman), "staged": StagedEstimator(coman)}
    for e in ests.values():
        e.reset(cfg, q0)
    err = {n: {"pos": [], "com_z": [], "vel": []} for n in ests}
    cops = []
    max_angle = 0.0
    for tick in simulate(coman, q_of_t, wrenches_of, duration_s, seed=5, **kw):
        max_angle = max(max_angle, abs(angle(tick.t_s)))
        com_true = com_of(coman, tick.q)[2]
        for n, e in ests.items():
            out = e.step(tick.inputs)
            err[n]["pos"].append(float(np.linalg.norm(out.q[:3] - tick.q[:3])))
            err[n]["com_z"].append(abs(float(com_of(coman, out.q)[2] - com_true)))
            err[n]["vel"].append(float(np.linalg.norm(out.v[:3] - tick.v[:3])))
            if n == "staged":
                cops.append([c.cop_in_contact_m.copy() for c in out.contacts])
    return (
        {n: {k: np.array(v) for k, v in d.items()} for n, d in err.items()},
        ests,
        cops,
        max_angle,
    )


@pytest.fixture(scope="module")
def tip_run(coman: RobotModel):
    return _run(coman, tip_on_toes_scenario(coman, angle_rad=0.12), 3.2)


@pytest.fixture(scope="module")
def roll_run(coman: RobotModel):
    return _run(
        coman,
        single_foot_roll_scenario(coman, angle_rad=0.1),
        3.2,
        schedule_of=lambda t: (0.0, 1.0),
    )


@pytest.mark.parametrize("run", ["tip_run", "roll_run"])
def test_kinematic_estimator_is_wrong_by_the_roll(run: str, request) -> None:
    """Fixed flat feet assumed: the error is about (base height above the edge) × angle."""
    err, _, _, angle = request.getfixturevalue(run)
    assert angle > 0.09
    assert err["kinematic"]["pos"].max() > 0.3 * angle  # > 3 cm for 0.1 rad at ~0.5 m
    assert err["kinematic"]["com_z"].max() > 5e-3


@pytest.mark.parametrize("run", ["tip_run", "roll_run"])
def test_staged_position_and_com_height_clearly_better(run: str, request) -> None:
    err, ests, _, _ = request.getfixturevalue(run)
    k, s = err["kinematic"], err["staged"]
    assert s["pos"].max() < 4e-3  # m, with IMU, F/T and encoder noise
    assert s["com_z"].max() < 1.5e-3
    assert s["pos"].max() < 0.15 * k["pos"].max()
    assert s["com_z"].max() < 0.15 * k["com_z"].max()
    assert np.sqrt(np.mean(s["vel"] ** 2)) < 0.25 * np.sqrt(np.mean(k["vel"] ** 2))
    assert ests["staged"].counters.solver_failures == 0


def test_staged_cop_sits_on_the_rolling_edge(tip_run, roll_run) -> None:
    """While rolled, stage 1 puts the CoP on the edge (the box constraint is active)."""
    _, _, cops, _ = tip_run
    mid = cops[1600]  # t = 1.6 s, fully tipped
    for c in mid:
        assert c[0] == pytest.approx(0.10, abs=2e-3)  # toe edge: +0.13 of sole = +0.10 of {c}
    _, _, cops, _ = roll_run
    right = cops[1600][1]
    assert right[1] == pytest.approx(-0.05, abs=2e-3)  # outer edge of the right foot


def test_staged_back_to_flat_returns_to_truth(tip_run) -> None:
    err, _, _, _ = tip_run
    assert err["staged"]["pos"][-1] < 3e-3
    assert err["kinematic"]["pos"][-1] < 3e-3  # flat again: the baseline is right again
