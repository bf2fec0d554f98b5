"""The report's whole-body figures (Fig. 4d–f and Fig. 5), from the runs' series
(:mod:`hil.experiments.report_runs`). Each function writes one PNG and returns its path."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from hil.experiments.plots import Line, Panel, save_panels

TIME = "time (s)"


def _diff(a: list[float | None], b: list[float | None]) -> list[float | None]:
    """a − b wrapped to (−π, π] (None where either is)."""
    out: list[float | None] = []
    for x, y in zip(a, b, strict=True):
        out.append(None if x is None or y is None else math.remainder(x - y, math.tau))
    return out


def genuflection(path: Path, run: dict[str, Any]) -> Path:
    """Fig. 4d: the torso pitch, reference and true."""
    s = run["series"]
    t = s["t_s"]
    lines = [
        Line(t, s["torso_pitch_ref_rad"], "--", "reference"),
        Line(t, s["torso_pitch_rad"], "-", "true (plant)"),
    ]
    return save_panels(
        path, [Panel(lines, "torso pitch (rad)")], xlabel=TIME, title="Fig. 4d: genuflection"
    )


def yaw_estimates(path: Path, run: dict[str, Any]) -> Path:
    """Fig. 4e: the base yaw, true and of each estimator, and their errors."""
    s = run["series"]
    t = s["t_s"]
    yaw = [
        Line(t, s["base_yaw_rad"], "k-", "true"),
        Line(t, s["staged_yaw_rad"], "-", "staged (in the loop)"),
        Line(t, s["kinematic_yaw_rad"], "--", "kinematic (shadow)"),
    ]
    err = [
        Line(t, _diff(s["staged_yaw_rad"], s["base_yaw_rad"]), "-", "staged"),
        Line(t, _diff(s["kinematic_yaw_rad"], s["base_yaw_rad"]), "--", "kinematic"),
    ]
    return save_panels(
        path,
        [Panel(yaw, "base yaw (rad)"), Panel(err, "yaw error (rad)")],
        xlabel=TIME,
        title="Fig. 4e: rotation about the vertical axis at 1 Hz",
        size=(7.0, 6.0),
    )


def rotation_variants(path: Path, runs: dict[str, dict[str, Any]]) -> Path:
    """Fig. 4f: the torso yaw tracking error of each variant at 0.5 Hz."""
    lines = []
    for label, r in runs.items():
        s = r["series"]
        lines.append(Line(s["t_s"], _diff(s["torso_yaw_rad"], s["torso_yaw_ref_rad"]), "-", label))
    ref = next(iter(runs.values()))["series"]
    top = [Line(ref["t_s"], ref["torso_yaw_ref_rad"], "k--", "reference")] + [
        Line(r["series"]["t_s"], r["series"]["torso_yaw_rad"], "-", label)
        for label, r in runs.items()
    ]
    return save_panels(
        path,
        [Panel(top, "torso yaw (rad)"), Panel(lines, "torso yaw error (rad)")],
        xlabel=TIME,
        title="Fig. 4f: rotation at 0.5 Hz, estimator and damping swapped",
        size=(7.0, 6.0),
    )


def com_height(path: Path, run: dict[str, Any], title: str) -> Path:
    """Fig. 5: the CoM height, true and of each estimator, and the soles' tilt."""
    s = run["series"]
    t = s["t_s"]
    com = [
        Line(t, s["com_z_m"], "k-", "true"),
        Line(t, s["staged_com_z_m"], "-", "staged (chain from the CoP)"),
        Line(t, s["kinematic_com_z_m"], "--", "kinematic (chain from the foot centre)"),
    ]
    tilt = [Line(t, s["max_sole_tilt_deg"], "-", None)]
    return save_panels(
        path,
        [Panel(com, "CoM height (m)"), Panel(tilt, "largest sole tilt (deg)")],
        xlabel=TIME,
        title=title,
        size=(7.0, 6.0),
    )
