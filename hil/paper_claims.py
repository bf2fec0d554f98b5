"""The paper's estimator claims (§V.B, Fig. 4e–f and Fig. 5) checked on a scenario sweep.

* Fig. 4e: in ``yaw_1hz`` (staged estimator in the loop, feet tilting under the 1 Hz yaw) the
  staged estimator's yaw RMS error is lower than the kinematic one's (run in the shadow);
* Fig. 5: in ``yaw_1hz`` its CoM-height RMS error is lower too;
* Fig. 4f: with the kinematic estimator in the loop (``yaw_1hz_kinematic``) torso and CoM
  tracking are worse than in ``yaw_1hz``.

Each claim is reported with the numbers it is decided from, so a reader sees the margin.
The two ``yaw_1hz`` claims also carry ``feet``: how far the run had the paper's condition,
feet tilting as the CoP reaches a border (:mod:`hil.foot_metrics`; the largest over both
feet), and ``feet_at_border``: whether a CoP reached :data:`~hil.foot_metrics.BORDER_REACH`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from hil.foot_metrics import BORDER_REACH

STAGED, KINEMATIC = "yaw_1hz", "yaw_1hz_kinematic"


def _lower(name: str, a_label: str, a: float, b_label: str, b: float) -> dict[str, Any]:
    return {"holds": bool(a < b), "metric": name, a_label: a, b_label: b, "ratio": a / b}


def feet_condition(metrics: Mapping[str, Any]) -> dict[str, Any] | None:
    """The feet figures of one run's metrics, the largest over its feet (None if absent)."""
    feet = [f for f in (metrics.get("feet") or {}).values() if f.get("contact_ticks")]
    if not feet:
        return None
    reach = max(float(f["cop_reach_max"]) for f in feet)
    return {
        "max_tilt_deg": math.degrees(max(float(f["max_tilt_rad"]) for f in feet)),
        "cop_reach_max": reach,
        "cop_at_border_fraction": max(float(f["cop_at_border_fraction"]) for f in feet),
        "feet_at_border": reach >= BORDER_REACH,
    }


def paper_claims(metrics: Mapping[str, Mapping[str, Any]]) -> dict[str, Any]:
    """The claims decidable from ``metrics`` (scenario name → its ``metrics.json``); a claim
    whose scenario is missing or errored is left out."""
    out: dict[str, Any] = {}
    staged = metrics.get(STAGED)
    if staged is not None and "estimators" in staged:
        e = staged["estimators"]
        for key, metric in (("fig4e_yaw", "yaw_rms_rad"), ("fig5_com_height", "com_height_rms_m")):
            out[key] = _lower(
                f"{metric} in {STAGED}",
                "staged",
                float(e["staged"][metric]),
                "kinematic",
                float(e["kinematic"][metric]),
            )
            feet = feet_condition(staged)
            if feet is not None:
                out[key]["feet"] = feet
    kin = metrics.get(KINEMATIC)
    if staged is not None and kin is not None and "estimators" in staged and "estimators" in kin:
        for key, metric in (
            ("fig4f_torso", "torso_rms_error_rad"),
            ("fig4f_com", "com_rms_error_m"),
        ):
            out[key] = _lower(
                f"{metric}, staged in the loop vs kinematic in the loop",
                STAGED,
                float(staged[metric]),
                KINEMATIC,
                float(kin[metric]),
            )
    return out
