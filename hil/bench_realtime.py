"""``hil bench``'s real-time figures: deadline misses, tick jitter and the achieved rate of
runs paced to the wall clock (``clock: realtime``, :mod:`hil.runtime.realtime`), the single
joint in both runtimes and the whole body with its PC in its own process (issue #17's claim:
< 0.5 % deadline misses on quiet stance). Each figure is the clock master's
(:meth:`hil.runtime.realtime.Pacer.stats`): a tick is a miss when its work ends after its
deadline (the next tick's start); jitter is the tick's start lateness, µs (p50, p99, max)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from hil.config import CONFIG_DIR, load_scenario
from hil.runtime import run_scenario

CASES: tuple[tuple[str, Path, str], ...] = (
    ("single_joint_inprocess", CONFIG_DIR / "single_joint.yaml", "inprocess"),
    ("single_joint_multiprocess", CONFIG_DIR / "single_joint.yaml", "multiprocess"),
    ("body_multiprocess", CONFIG_DIR / "scenarios" / "stance.yaml", "multiprocess"),
)
"""(name, scenario, runtime) of every real-time case, in the order they run."""


def realtime_runs(sim_s: float, body_sim_s: float) -> dict[str, Any]:
    """Each case of :data:`CASES` run once in real time for ``sim_s`` (the whole body:
    ``body_sim_s``) seconds: its deadline misses, miss rate, jitter, achieved rate, slip,
    late frames, the ticks each driven process skipped, and for the whole body whether it
    fell."""
    from hil.body_metrics import fall

    out: dict[str, Any] = {}
    for name, config, runtime in CASES:
        duration = body_sim_s if name.startswith("body") else sim_s
        s = load_scenario(config, duration_s=duration, clock="realtime")
        r = run_scenario(s, runtime=runtime)
        rt = r.extra["realtime"]
        case = {
            k: rt[k]
            for k in (
                "ticks", "deadline_misses", "deadline_miss_rate", "jitter_us", "overrun_us",
                "achieved_rate_hz", "slip_s", "late_frames_total",
            )
        }  # fmt: skip
        case["ticks_skipped"] = {  # by each driven process (multi-process)
            role: n["ticks_skipped"]
            for role, n in rt.get("nodes", {}).items()
            if "ticks_skipped" in n
        }
        case.update(config=str(config), runtime=runtime, sim_s=duration)
        if name.startswith("body"):
            case["fell"] = fall(r.trace, s.fell_base_height_m)[0]
        out[name] = case
    return out


__all__ = ["CASES", "realtime_runs"]
