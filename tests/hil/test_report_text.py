"""The report's verdicts (hil.experiments.report_text) decided from records shaped as the
runs write them: a claim the numbers contradict is reported as not agreeing."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from hil.experiments import report_body


def _run(
    tilt_deg: float, staged_m: float, kinematic_m: float, fell: bool = False
) -> dict[str, Any]:
    t = [0.01 * i for i in range(50)]
    series = {k: [0.5] * len(t) for k in ("com_z_m", "staged_com_z_m", "kinematic_com_z_m")}
    series.update(t_s=t, max_sole_tilt_deg=[tilt_deg] * len(t))
    return {
        "metrics": {"fell": fell, "feet": {"LFoot": {"contact_ticks": 50, "cop_reach_max": 1.0,
                                                    "max_tilt_rad": 0.0}}},
        "series": series,
        "impulse_n_s": 10.0,
        "window": {"from_s": 0.3, "to_s": 1.4, "max_sole_tilt_deg": tilt_deg,
                   "foot_left_floor_s": 0.0,
                   "staged": {"com_height_rms_m": staged_m, "yaw_rms_rad": 0.0},
                   "kinematic": {"com_height_rms_m": kinematic_m, "yaw_rms_rad": 0.0}},
    }  # fmt: skip


def _yaw() -> dict[str, Any]:
    r = _run(0.2, 0.003, 0.003)
    del r["window"], r["impulse_n_s"]
    r["metrics"]["estimators"] = {
        k: {"com_height_rms_m": 0.003, "yaw_rms_rad": 0.001} for k in ("staged", "kinematic")
    }
    return r


def _fig5(tmp_path: Path, **pushes: dict[str, Any]) -> dict[str, Any]:
    return report_body.fig5({"fig6": {"yaw_1hz": _yaw()}, "fig5": pushes}, tmp_path)


def test_fig5_agrees_only_when_the_staged_estimator_wins_every_roll(tmp_path: Path) -> None:
    ok = _fig5(tmp_path, a=_run(20.0, 0.004, 0.04), b=_run(5.0, 0.003, 0.005))
    assert ok["agree"] and ok["numbers"]["staged_wins"] == ["a", "b"]
    mixed = _fig5(tmp_path, a=_run(20.0, 0.004, 0.04), b=_run(5.0, 0.005, 0.003))
    assert not mixed["agree"] and mixed["numbers"]["rolled"] == ["a", "b"]
    assert (tmp_path / "fig5.png").stat().st_size > 10_000


def test_fig5_without_a_roll_does_not_agree(tmp_path: Path) -> None:
    flat = _fig5(tmp_path, a=_run(0.5, 0.003, 0.04))
    assert not flat["agree"] and flat["numbers"]["rolled"] == []
    fallen = _fig5(tmp_path, a=_run(20.0, 0.003, 0.04, fell=True))  # a fall is not a roll
    assert not fallen["agree"]


def test_fig6_counts_a_scenario_that_raised_as_failed(tmp_path: Path) -> None:
    ok = {"fell": False, "fell_at_s": None, "passed": True, "within_bounds": {
        k: {"value": 0.01, "bound": 0.02, "ok": True}
        for k in ("com_rms_error_m", "torso_rms_error_rad", "max_foot_slip_m")}}  # fmt: skip
    s = report_body.fig6(
        {"fig6": {"stance": {"metrics": ok}, "squat": {"error": "boom"}}}, tmp_path
    )
    assert not s["agree"] and "error: boom" in s["table"]
    assert report_body.fig6({"fig6": {"stance": {"metrics": ok}}}, tmp_path)["agree"]
