"""The whole-body controller step, isolated: what ``hil bench`` times in each build.

:func:`controller_timings` runs :func:`pc_controller.wbc.bench.time_wbc` and
:func:`pc_controller.estimation.benchmark.time_estimators` on the standing COMAN and returns
their figures under one naming (``wbc_update``, ``wbc_build``, ``wbc_solve``,
``wbc_build_solve``, ``estimator_<name>``: ``{"median_ms", "p99_ms"}``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any


def controller_timings(n: int, mjcf_path: str | Path, tick_hz: float) -> dict[str, Any]:
    """Median and p99 (ms) of each part of the controller step over ``n`` steps."""
    from pc_controller.estimation.benchmark import time_estimators
    from pc_controller.wbc.bench import time_wbc

    wbc = time_wbc(n, mjcf_path=mjcf_path)
    est = time_estimators(n, mjcf_path=mjcf_path, tick_hz=tick_hz)
    out: dict[str, Any] = {
        f"wbc_{k}": {"median_ms": wbc[f"{k}_median_ms"], "p99_ms": wbc[f"{k}_p99_ms"]}
        for k in ("update", "build", "solve", "build_solve")
    }
    out["wbc_build_solve_piqp_every_tick"] = {
        "median_ms": wbc["build_solve_piqp_every_tick_median_ms"],
        "p99_ms": wbc["build_solve_piqp_every_tick_p99_ms"],
    }
    out["wbc_failures"] = wbc["failures"]
    out["wbc_piqp_fraction"] = wbc["piqp_fraction"]
    for name, t in est.items():
        out[f"estimator_{name}"] = t
    out["n"] = n
    return out
