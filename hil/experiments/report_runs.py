"""The whole-body runs of ``hil report``: one cell per run (a scenario, cached by its hash,
:mod:`hil.experiments.cells`), its ``metrics.json`` figures and the few time series the
report plots.

Series (every :data:`SERIES_EVERY` th tick, so 100 Hz at 1 kHz control): ``t_s``; the torso's
reference and true pitch and yaw (rad, ZYX angles of ``pc/ref/<torso task>`` and of the
torso frame by forward kinematics on the true state, as :mod:`hil.body_metrics`); the base
yaw, true and of each estimator (rad); the CoM height, true and of each estimator (m); the
larger of the two soles' tilts while on the floor (deg, the angle of the sole's z axis from
the vertical; a foot in the air has none).

``window``: over ``[from_s, to_s]`` only (Fig. 5 around a push), the largest sole tilt on the
floor, how long a foot was off it (s), and the estimators' CoM-height and yaw RMS errors
(beside the whole run's in ``metrics``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

SERIES_EVERY = 10


def _zyx(R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(pitch, yaw) of rotation matrices ``R`` (n, 3, 3), ZYX convention, rad."""
    pitch = np.arcsin(np.clip(-R[:, 2, 0], -1.0, 1.0))
    yaw = np.arctan2(R[:, 1, 0], R[:, 0, 0])
    return pitch, yaw


def _listed(x: np.ndarray) -> list[float | None]:
    return [float(v) if math.isfinite(v) else None for v in x[::SERIES_EVERY]]


def _max(x: np.ndarray) -> float | None:
    x = x[np.isfinite(x)]
    return float(x.max()) if x.size else None


def run_body(cell: dict[str, Any]) -> dict[str, Any]:
    """One run's record: ``metrics`` (:func:`hil.body_metrics.body_run_metrics`), ``series``
    and, when the cell names a ``window``, ``window`` (in a worker process)."""
    from hil.body_metrics import (
        BASE_QUAT,
        COM,
        ESTIMATORS,
        matrices_from_wxyz,
        rms,
        task_name,
        trace_columns,
        true_frames,
        wrap_angle,
        yaw_from_wxyz,
    )
    from hil.config import Scenario
    from hil.runtime import run_scenario, scenario_metrics
    from hil.runtime.result import json_safe

    s = Scenario.model_validate_json(cell["scenario"])
    result = run_scenario(s)
    metrics = json_safe(scenario_metrics(result, s))
    tr = result.trace
    t = tr.time_s()
    feet = s.plant_config().contacts
    assert feet is not None  # a whole-body robot
    fk = true_frames(tr, s.mjcf, ("torso", *feet.sole_sites))
    torso_task = task_name(s, "orientation", "torso") or "torso"
    q_ref = trace_columns(tr, [f"pc/ref/{torso_task}/q{a}" for a in "wxyz"])
    ok = np.all(np.isfinite(q_ref), axis=1)
    ref_pitch, ref_yaw = np.full(len(t), np.nan), np.full(len(t), np.nan)
    if ok.any():
        ref_pitch[ok], ref_yaw[ok] = _zyx(matrices_from_wxyz(q_ref[ok]))
    pitch, yaw = _zyx(fk["torso"][1])
    tilts = []  # per sole, its tilt while its foot touches the floor (NaN in the air)
    for foot, sole in zip(feet.foot_bodies, feet.sole_sites, strict=True):
        tilt = np.degrees(np.arccos(np.clip(fk[sole][1][:, 2, 2], -1.0, 1.0)))
        touching = trace_columns(tr, [f"plant/contact/{foot}"])[:, 0] > 0.5
        tilts.append(np.where(touching, tilt, np.nan))
    max_tilt = np.fmax(*tilts)
    lifted = np.any([np.isnan(x) for x in tilts], axis=0)  # a foot off the floor this tick
    base_yaw = yaw_from_wxyz(trace_columns(tr, BASE_QUAT))
    com_z = trace_columns(tr, COM)[:, 2]
    series: dict[str, list[float | None]] = {
        "t_s": _listed(t),
        "torso_pitch_ref_rad": _listed(ref_pitch),
        "torso_pitch_rad": _listed(pitch),
        "torso_yaw_ref_rad": _listed(ref_yaw),
        "torso_yaw_rad": _listed(yaw),
        "base_yaw_rad": _listed(base_yaw),
        "com_z_m": _listed(com_z),
        "max_sole_tilt_deg": _listed(max_tilt),
    }
    est = {}
    for name in ESTIMATORS:
        est_yaw = tr.column(f"pc/est/{name}/yaw_rad")
        est_com = tr.column(f"pc/est/{name}/com_z_m")
        series[f"{name}_yaw_rad"] = _listed(est_yaw)
        series[f"{name}_com_z_m"] = _listed(est_com)
        est[name] = (wrap_angle(est_yaw - base_yaw), est_com - com_z)
    rec: dict[str, Any] = {"metrics": metrics, "series": series}
    if "window" in cell:
        a, b = cell["window"]
        w = (t >= a) & (t <= b)
        rec["window"] = {
            "from_s": a,
            "to_s": b,
            "max_sole_tilt_deg": _max(max_tilt[w]),
            "foot_left_floor_s": float(np.count_nonzero(lifted[w])) * tr.period_ns * 1e-9,
            **{
                name: {"yaw_rms_rad": rms(e_yaw[w]), "com_height_rms_m": rms(e_com[w])}
                for name, (e_yaw, e_com) in est.items()
            },
        }
    return rec
