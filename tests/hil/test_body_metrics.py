"""Whole-body metrics: a synthetic trace whose answers are known, and a real short stance run.

The synthetic trace holds the robot's standing pose and moves the true base by known amounts
(so the soles, by forward kinematics, slip by known amounts), offsets the references and the
estimates by known errors, and in a second variant falls at a known tick."""

from __future__ import annotations

import json
import math

import numpy as np
import pinocchio as pin
import pytest

from hil.body_metrics import body_metrics, foot_slip, rms, wrap_angle
from hil.config import CONFIG_DIR, Scenario, load_scenario
from hil.runtime.inprocess import run_inprocess
from hil.runtime.result import RunResult
from hil.trace import TraceRecorder
from pc_controller.robot import RobotModel

STANCE = CONFIG_DIR / "scenarios" / "stance.yaml"
N = 1000  # ticks of 1 ms
TORSO_ANGLE = 0.03  # rad, reference rotated from the truth about x
COM_OFFSET = np.array([0.003, 0.004, 0.0])  # |.| = 5 mm
DZ = np.array([0.0, 0.0, 0.002])  # staged base position error
DVX = np.array([0.01, 0.0, 0.0])  # staged base velocity error


@pytest.fixture(scope="module")
def scenario() -> Scenario:
    return load_scenario(STANCE)


def _base_xy(t: float) -> tuple[float, float]:
    """x ramps 0 → 20 mm over [0.3, 0.5) s, y 0 → 5 mm over [0.7, 0.8) s."""
    x = 0.02 * min(1.0, max(0.0, (t - 0.3) / 0.2))
    y = 0.005 * min(1.0, max(0.0, (t - 0.7) / 0.1))
    return x, y


def synthetic(scenario: Scenario, fall_at_s: float | None = None) -> RunResult:
    robot = RobotModel(scenario.files.mjcf)
    qj = np.array(scenario.initial_joint_positions())
    q = robot.neutral(qj)
    q[2] = 0.5
    robot.update(q, np.zeros(robot.nv), dynamics=False)
    R_torso = robot.rotation("torso")
    com0 = robot.com - q[:3]
    # true CoPs: LFoot's 80 % of the way to its toe border, RFoot's on its outer (y) border
    cop0 = {
        f: robot.position(s) - q[:3] + robot.rotation(s) @ np.array(local)
        for f, s, local in (
            ("LFoot", "l_sole", (0.11, 0.0, 0.0)),
            ("RFoot", "r_sole", (0.03, -0.05, 0.0)),
        )
    }
    ref = pin.Quaternion(R_torso @ pin.exp3(np.array([TORSO_ANGLE, 0.0, 0.0])))
    ref_wxyz = (ref.w, ref.x, ref.y, ref.z)
    joints = [f"plant/{j}/link_position_rad" for j in robot.joint_names]
    plant_names = (
        *joints,
        *(f"plant/base/position_{a}_m" for a in "xyz"),
        *(f"plant/base/orientation_{a}" for a in "wxyz"),
        *(f"plant/com/position_{a}_m" for a in "xyz"),
        "plant/contact/LFoot",
        "plant/contact/RFoot",
        "plant/contact/other_bodies_count",
        *(f"plant/contact/{f}/cop_{a}_m" for f in ("LFoot", "RFoot") for a in "xyz"),
    )
    est = ("base_x_m", "base_y_m", "base_z_m", "base_vx_m_s", "base_vy_m_s", "base_vz_m_s",
           "yaw_rad", "com_z_m")  # fmt: skip
    pc_names = (
        *(f"pc/ref/com/{a}_m" for a in "xyz"),
        *(f"pc/ref/torso/q{a}" for a in "wxyz"),
        *(f"pc/est/{e}/{k}" for e in ("staged", "kinematic") for k in est),
        "pc/wbc/qp_failures",
    )
    tr = TraceRecorder(["plant", "pc"], 1_000_000)
    t = np.arange(N) * 1e-3
    pos = np.array([(*_base_xy(ti), 0.5) for ti in t])
    vel = np.gradient(pos, 1e-3, axis=0)
    for k, ti in enumerate(t):
        p = pos[k].copy()
        other = 0.0
        if fall_at_s is not None and ti >= fall_at_s - 1e-9:
            p[2], other = 0.3, 1.0
        com = p + com0
        r_foot = 0.0 if 0.25 <= ti < 0.55 else 1.0  # lifted while the base moves in x
        cop_r = p + cop0["RFoot"] if r_foot else (math.nan,) * 3
        plant = (
            *qj,
            *p,
            1.0,
            0.0,
            0.0,
            0.0,
            *com,
            1.0,
            r_foot,
            other,
            *(p + cop0["LFoot"]),
            *cop_r,
        )
        torso = ref_wxyz if not 0.9 <= ti < 0.95 else (math.nan,) * 4  # task off: skipped
        staged = (*(p + DZ), *(vel[k] + DVX), 2 * math.pi - 0.01, com[2] + 0.001)
        kinematic = (*p, *vel[k], 0.02, com[2])
        pc = (*(com + COM_OFFSET), *torso, *staged, *kinematic, 3.0)
        tr.add_tick(k, {"plant": (plant_names, plant), "pc": (pc_names, pc)})
    timings = {"wbc_ms": list(np.linspace(0.1, 1.0, N)), "estimators_ms": [0.05] * N}
    return RunResult("inprocess", 1, tr, N * 1e-3, 1.0, {"pc_timings_ms": timings})


def test_helpers() -> None:
    assert rms(np.array([3.0, -3.0, math.nan])) == pytest.approx(3.0)
    assert rms(np.array([[3.0, 4.0], [math.nan, 0.0]])) == pytest.approx(5.0)
    assert rms(np.array([math.nan])) is None
    assert wrap_angle(np.array([2 * math.pi - 0.01]))[0] == pytest.approx(-0.01)
    xy = np.array([[0.0, 0], [0.01, 0], [0.02, 0], [0.5, 0], [0.5, 0.003]])
    assert foot_slip(xy, np.array([1, 1, 1, 0, 1])) == pytest.approx(0.02)
    assert foot_slip(xy, np.array([0, 0, 0, 1, 1])) == pytest.approx(0.003)
    assert foot_slip(xy, np.zeros(5)) == 0.0


def test_synthetic_trace_gives_the_known_figures(scenario: Scenario) -> None:
    m = body_metrics(synthetic(scenario), scenario)
    assert m["fell"] is False and m["fell_at_s"] is None
    assert m["rms_window_s"] == pytest.approx([0.1, 0.999])
    assert m["com_rms_error_m"] == pytest.approx(0.005, rel=1e-6)
    assert m["torso_rms_error_rad"] == pytest.approx(TORSO_ANGLE, rel=1e-6)
    # LFoot in contact throughout: 20 mm in x then 5 mm in y from its place at 0.1 s;
    # RFoot lifted during the x ramp: only the 5 mm in y from its new place
    assert m["foot_slip_m"]["LFoot"] == pytest.approx(math.hypot(0.02, 0.005), rel=1e-6)
    assert m["foot_slip_m"]["RFoot"] == pytest.approx(0.005, rel=1e-6)
    assert m["max_foot_slip_m"] == m["foot_slip_m"]["LFoot"]
    feet = m["feet"]  # soles flat in the initial pose; the CoPs where synthetic() put them
    assert feet["LFoot"]["cop_reach_max"] == pytest.approx(0.8, rel=1e-6)
    assert feet["LFoot"]["cop_at_border_fraction"] == 0.0
    assert feet["RFoot"]["cop_reach_max"] == pytest.approx(1.0, rel=1e-6)
    assert feet["RFoot"]["cop_at_border_fraction"] == 1.0
    assert feet["LFoot"]["contact_ticks"] == 900 and feet["RFoot"]["contact_ticks"] == 600
    assert max(f["max_tilt_rad"] for f in feet.values()) < 1e-6
    e = m["estimators"]
    assert e["in_loop"] == "staged"
    assert e["staged"]["base_position_rms_m"] == pytest.approx(0.002, rel=1e-6)
    assert e["staged"]["base_velocity_rms_m_s"] == pytest.approx(0.01, rel=1e-6)
    assert e["staged"]["yaw_rms_rad"] == pytest.approx(0.01, rel=1e-6)  # wrapped
    assert e["staged"]["com_height_rms_m"] == pytest.approx(0.001, rel=1e-6)
    assert e["kinematic"]["base_position_rms_m"] == pytest.approx(0.0, abs=1e-12)
    assert e["kinematic"]["yaw_rms_rad"] == pytest.approx(0.02, rel=1e-6)
    assert m["wbc_solve_ms"]["median"] == pytest.approx(0.55)
    assert 0.98 < m["wbc_solve_ms"]["p99"] <= 1.0
    assert m["estimator_ms"]["median"] == pytest.approx(0.05)
    assert m["qp_failures"] == 3
    wb = m["within_bounds"]  # stance: 10 mm CoM, 0.05 rad torso, 10 mm slip
    assert wb["com_rms_error_m"]["ok"] and wb["torso_rms_error_rad"]["ok"]
    assert not wb["max_foot_slip_m"]["ok"] and wb["max_foot_slip_m"]["bound"] == 0.01
    assert m["passed"] is False


def test_synthetic_fall_is_found_and_output_is_nan_free(scenario: Scenario) -> None:
    loose = scenario.model_copy(
        update={
            "bounds": scenario.bounds.model_copy(update={"max_foot_slip_m": 0.1}),
        }
    )
    assert body_metrics(synthetic(loose), loose)["passed"] is True
    m = body_metrics(synthetic(loose, fall_at_s=0.6), loose)
    assert m["fell"] is True and m["fell_at_s"] == pytest.approx(0.6)
    assert m["passed"] is False
    assert m["rms_window_s"] == pytest.approx([0.1, 0.599])  # stops at the fall
    # before the fall only the x ramp has happened
    assert m["foot_slip_m"]["LFoot"] == pytest.approx(0.02, rel=1e-6)
    json.dumps(m, allow_nan=False)
    # a fall within the start-up: still figures (the ticks before it), no NaN
    m = body_metrics(synthetic(loose, fall_at_s=0.05), loose)
    assert m["fell_at_s"] == pytest.approx(0.05) and m["com_rms_error_m"] is not None
    json.dumps(m, allow_nan=False)


@pytest.fixture(scope="module")
def stance_run(scenario: Scenario) -> tuple[RunResult, Scenario]:
    sc = scenario.model_copy(update={"duration_s": 0.3})
    return run_inprocess(sc), sc


def test_real_stance_run(stance_run: tuple[RunResult, Scenario]) -> None:
    result, sc = stance_run
    m = body_metrics(result, sc)
    json.dumps(m, allow_nan=False)
    assert m["fell"] is False and m["passed"] is True
    assert m["trace_sha256"] == result.trace.sha256
    assert 0 < m["com_rms_error_m"] < 0.005  # standing still: mm
    assert 0 <= m["torso_rms_error_rad"] < 0.02
    assert 0 <= m["max_foot_slip_m"] < 0.002
    for name in ("staged", "kinematic"):
        for k, v in m["estimators"][name].items():
            assert v is not None and math.isfinite(v) and v >= 0, (name, k)
        assert m["estimators"][name]["base_position_rms_m"] < 0.02
        assert m["estimators"][name]["yaw_rms_rad"] < 0.05
    for k in ("wbc_solve_ms", "estimator_ms"):
        assert 0 < m[k]["median"] <= m[k]["p99"] and m[k]["n"] == 300
