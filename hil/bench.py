"""``hil bench``: how fast the bench runs here, measured in one invocation.

* real-time factor of the in-process (``memory`` CAN, and python-can ``virtual``) and the
  multi-process lockstep runtime on ``configs/single_joint.yaml``: median, min and max over
  ``repeats`` runs of ``sim_s`` simulated seconds each (every run must give the same
  ``trace_sha256``: checked and reported);
* per-node cost per tick: in-process wall time of each node's tick and of the trace (median
  µs over every tick of every run); multi-process CPU per tick of each node process (all
  its threads, and its main thread alone) and wall time per tick (medians over the runs);
* frames/s through each CAN transport, from one bus object to another with every frame
  received (``virtual``, ``memory``, ``hil_zenoh`` over loopback TCP with one Zenoh sample
  per ``frames_per_batch`` frames; ``socketcan`` where the kernel has it, else skipped with
  the reason);
* round trip across OS processes of the project's transport (a ``hil_zenoh`` batch to an
  echo process and back, callback and polled receiving) beside a bare Zenoh put/subscriber
  ping-pong (same two ways) measured in the same run: median and p99;
* one CAN endpoint's ``receive`` + ``send`` per tick on a 6-board CAN FD bus
  (:func:`bus.can_bench.endpoint_tick`), the native core beside the Python reference:
  median and p99 µs per endpoint role.

* the whole-body controller's step costs, side by side in the same run: the WBC's eq. 13
  build + solve (:func:`pc_controller.wbc.bench.time_wbc`, ``build_solve``; its ``update``
  of the model is reported apart) and each estimator's ``step``
  (:func:`pc_controller.estimation.benchmark.time_estimators`), medians and p99 over
  ``body_timing_n`` cycles on a standing COMAN; beside them the same costs inside the loop
  (the PC's per-tick wall times of the stance runs below: ``wbc_ms`` is the whole WBC step,
  model update included, ``estimators_ms`` both estimators);
* real-time factor of the in-process whole-body runtime on
  ``configs/scenarios/stance.yaml`` (median over ``repeats`` runs of ``body_sim_s``, by
  default 1 s or ``sim_s`` if shorter);
* ``builds``: both in-process RTFs again, pure sources beside the compiled tree of
  :mod:`hil.compiled` (when built and fresh), alternating run by run in child processes
  (:mod:`hil.bench_builds`), with their ratio and whether the traces are identical;
  ``builds.controller``: the isolated controller step the same way, in both builds.

Targets (the issue's): WBC build + solve median ≤ 0.3 ms and p99 ≤ 0.8 ms, estimator median
≤ 0.1 ms (each estimator), whole-body in-process RTF ≥ 1.0; ``targets`` says met or not.
Each target is checked against the faster build for its figure, from ``builds`` (the figures
of the build this process runs are reported as they are, beside them), and says which.

Wall-clock figures depend on the machine and on what else runs on it: the 1-minute load
average before and after is recorded with them.
"""

from __future__ import annotations

import json
import os
import platform
import statistics
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from rich.table import Table

from bus.can_bench import bare_zenoh_round_trip, endpoint_tick, through_rate, zenoh_can_round_trip
from bus.can_transports import open_can_bus, socketcan_status
from bus.config import CanBusConfig, ZenohConfig
from bus.zenoh_session import loopback_endpoint
from hil.bench_builds import CONTROLLER, best_build, compare_builds, compare_controller
from hil.bench_controller import controller_timings
from hil.compiled import status
from hil.config import CONFIG_DIR, Scenario, load_scenario
from hil.runtime.inprocess import run_inprocess
from hil.runtime.multiprocess import run_multiprocess
from hil.runtime.result import json_safe

TARGETS = {"inprocess_rtf": 20.0, "multiprocess_rtf": 1.0}
BODY_TARGETS = {
    "wbc_build_solve_median_ms": 0.3,
    "wbc_build_solve_p99_ms": 0.8,
    "estimator_median_ms": 0.1,
    "body_inprocess_rtf": 1.0,
}
BODY_CONFIG = CONFIG_DIR / "scenarios" / "stance.yaml"
TRANSPORTS = ("virtual", "memory", "hil_zenoh", "socketcan")


def _spread(xs: list[float]) -> dict[str, Any]:
    return {"median": statistics.median(xs), "min": min(xs), "max": max(xs), "runs": xs}


def _rtf(
    run: Callable[[], Any], repeats: int, hashes: set[str]
) -> tuple[dict[str, Any], list[Any]]:
    results = [run() for _ in range(repeats)]
    hashes.update(r.trace.sha256 for r in results)
    return _spread([r.rtf for r in results]), results


def runtimes(scenario: Scenario, repeats: int) -> dict[str, Any]:
    """Real-time factors and per-node costs of both lockstep runtimes (see the module doc)."""
    hashes: set[str] = set()
    timings: dict[str, list[float]] = {}
    ip, _ = _rtf(lambda: run_inprocess(scenario, timings=timings), repeats, hashes)
    ipv, _ = _rtf(lambda: run_inprocess(scenario, can_interface="virtual"), repeats, hashes)
    mp, mp_runs = _rtf(lambda: run_multiprocess(scenario), repeats, hashes)
    per_tick = {n: statistics.median(ts) * 1e6 for n, ts in timings.items()}
    per_tick["total"] = sum(per_tick.values())
    nodes: dict[str, dict[str, float]] = {}
    for node in mp_runs[0].extra.get("nodes", {}):
        figures = [r.extra["nodes"][node] for r in mp_runs if r.extra["nodes"].get(node)]
        nodes[node] = {k: statistics.median(f[k] for f in figures) for k in figures[0]}
    return {
        "rtf": {"inprocess": ip, "inprocess_virtual_can": ipv, "multiprocess": mp},
        "inprocess_us_per_tick": per_tick,
        "multiprocess_us_per_tick": nodes,
        "trace_sha256": sorted(hashes),
        "traces_identical": len(hashes) == 1,
    }


def _median_p99(xs: list[float]) -> dict[str, float]:
    arr = np.asarray(xs, dtype=float)
    return {"median_ms": float(np.median(arr)), "p99_ms": float(np.percentile(arr, 99))}


def whole_body(
    repeats: int, sim_s: float = 1.0, n: int = 2000, config: Path = BODY_CONFIG
) -> dict[str, Any]:
    """Whole-body controller step costs and in-process RTF (see the module doc)."""
    from hil.config import load_scenario

    scenario = load_scenario(config)
    scenario = scenario.model_copy(update={"duration_s": sim_s})
    isolated = controller_timings(n, scenario.mjcf, scenario.rates.control_hz)
    results = [run_inprocess(scenario) for _ in range(repeats)]
    loop: dict[str, list[float]] = {"wbc_ms": [], "estimators_ms": []}
    for r in results:
        for k in loop:
            loop[k] += r.extra["pc_timings_ms"][k]
    hashes = {r.trace.sha256 for r in results}
    return {
        "config": str(config),
        "sim_s": sim_s,
        "isolated_ms": isolated,
        "in_loop_ms": {k: _median_p99(v) for k, v in loop.items()},
        "inprocess_rtf": _spread([r.rtf for r in results]),
        "traces_identical": len(hashes) == 1,
    }


def body_targets(
    body: dict[str, Any],
    builds: dict[str, Any] | None = None,
    controller: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Each whole-body target beside its figure, met or not, and the build it was judged on:
    for each figure the faster build's, as for the RTF targets — the RTF from ``builds`` (a
    :func:`hil.bench_builds.compare_builds` entry), the step figures from ``controller``
    (:func:`hil.bench_builds.compare_controller`), if given; otherwise this process's own."""
    own: str = "compiled" if status().compiled else "pure"
    step = {
        "wbc_build_solve_median_ms": ("wbc_build_solve", "median_ms"),
        "wbc_build_solve_p99_ms": ("wbc_build_solve", "p99_ms"),
        "estimator_staged_median_ms": ("estimator_staged", "median_ms"),
        "estimator_kinematic_median_ms": ("estimator_kinematic", "median_ms"),
    }
    figures: dict[str, tuple[float, str]] = {}
    for name, (part, stat) in step.items():
        if controller is None:
            figures[name] = (body["isolated_ms"][part][stat], own)
        else:
            by = {b: controller[b][part][stat] for b in ("pure", "compiled") if b in controller}
            fastest = min(by, key=lambda b: by[b])
            figures[name] = (by[fastest], fastest)
    if builds is None:
        figures["body_inprocess_rtf"] = (body["inprocess_rtf"]["median"], own)
    else:
        rtf_build, rtf = best_build(builds)
        figures["body_inprocess_rtf"] = (rtf, rtf_build)
    out: dict[str, Any] = {}
    for k in ("wbc_build_solve_median_ms", "wbc_build_solve_p99_ms", "body_inprocess_rtf",
              "estimator_staged_median_ms", "estimator_kinematic_median_ms"):  # fmt: skip
        v, build = figures[k]
        key = "estimator_median_ms" if k.startswith("estimator_") else k
        target = BODY_TARGETS[key]
        is_min = k.endswith("rtf")
        out[k] = {
            "value": v,
            "target": target,
            "kind": "min" if is_min else "max",
            "met": v >= target if is_min else v <= target,
            "build": build,
        }
    return out


def _pair(kind: str, channel: str) -> tuple[Any, Any]:
    if kind == "socketcan":
        channel = "vcan0"
    cfg = CanBusConfig(name="bench", interface=kind, channel=channel)  # type: ignore[arg-type]
    if kind != "hil_zenoh":
        return open_can_bus(cfg, "tx", namespace=channel), open_can_bus(
            cfg, "rx", namespace=channel
        )
    ep = loopback_endpoint()
    tx = open_can_bus(cfg, "tx", ZenohConfig(listen=(ep,)), "bench")
    rx = open_can_bus(cfg, "rx", ZenohConfig(connect=(ep,)), "bench", polled=True)
    tx.wait_for_nodes(["rx"], 20.0)  # type: ignore[attr-defined]
    rx.wait_for_nodes(["tx"], 20.0)  # type: ignore[attr-defined]
    return tx, rx


def transports(n_frames: int, frames_per_batch: int) -> dict[str, Any]:
    """Frames/s from one bus object to another, per transport (see the module doc)."""
    out: dict[str, Any] = {}
    for kind in TRANSPORTS:
        if kind == "socketcan":
            ok, reason = socketcan_status("vcan0")
            if not ok:
                out[kind] = {"skipped": reason}
                continue
        tx, rx = _pair(kind, f"bench{os.getpid()}{kind}")
        try:
            batch = frames_per_batch if kind == "hil_zenoh" else 1
            rate = through_rate(tx, rx, n_frames, batch=batch)
            out[kind] = {"frames_per_s": rate, "frames": n_frames, "frames_per_batch": batch}
        finally:
            tx.shutdown()
            rx.shutdown()
    return out


def round_trips(n: int, frames_per_batch: int) -> dict[str, Any]:
    """The project's transport beside bare Zenoh, across processes (see the module doc)."""
    warmup = max(5, n // 20)
    return {
        "hil_zenoh_batch": zenoh_can_round_trip(n, frames_per_batch, warmup),
        "hil_zenoh_batch_polled": zenoh_can_round_trip(n, frames_per_batch, warmup, polled=True),
        "bare_zenoh": bare_zenoh_round_trip(n, warmup=warmup),
        "bare_zenoh_polled": bare_zenoh_round_trip(n, warmup=warmup, polled=True),
    }


def run_bench(
    out: Path,
    repeats: int = 5,
    *,
    sim_s: float = 3.0,
    config: Path = CONFIG_DIR / "single_joint.yaml",
    n_frames: int = 20_000,
    frames_per_batch: int = 6,
    round_trip_n: int = 1000,
    body_sim_s: float | None = None,
    body_timing_n: int = 2000,
    builds_sim_s: float = 10.0,
    endpoint_ticks: int = 5000,
) -> dict[str, Any]:
    """Measure everything of the module doc; write ``out/bench.json``; return the summary.
    ``body_sim_s``: whole-body stance run length (None: 1 s, or ``sim_s`` if shorter).
    ``builds_sim_s``: single-joint run length of the builds comparison (a compiled 3 s run
    lasts ~0.15 s of wall time: too short to average out a shared machine's bursts)."""
    if repeats < 1:
        raise ValueError(f"repeats must be at least 1, got {repeats}")
    scenario = load_scenario(config, duration_s=sim_s)
    load0 = os.getloadavg()[0]
    t0 = time.perf_counter()
    summary: dict[str, Any] = {
        "machine": {
            "cpus": os.cpu_count(),
            "python": platform.python_version(),
            "load_avg_1min_before": load0,
        },
        "build": status().as_dict(),
        "config": str(config),
        "sim_s": sim_s,
        "repeats": repeats,
    }
    summary.update(runtimes(scenario, repeats))
    summary["can_frames_per_s"] = transports(n_frames, frames_per_batch)
    summary["round_trip_us"] = round_trips(round_trip_n, frames_per_batch)
    summary["can_endpoint_us"] = {
        impl: endpoint_tick(endpoint_ticks, reference=impl == "reference")
        for impl in ("native", "reference")
    }
    body_s = min(1.0, sim_s) if body_sim_s is None else body_sim_s
    builds = compare_builds(
        {"single_joint": (config, builds_sim_s), "whole_body": (BODY_CONFIG, body_s)}, repeats
    )
    summary["builds"] = builds
    rtf = summary["rtf"]
    ip_build, ip_rtf = best_build(builds["single_joint"])
    summary["targets"] = {
        "inprocess_rtf_min": TARGETS["inprocess_rtf"],
        "inprocess_rtf": ip_rtf,
        "inprocess_build": ip_build,
        "inprocess_met": ip_rtf >= TARGETS["inprocess_rtf"],
        "multiprocess_rtf_min": TARGETS["multiprocess_rtf"],
        "multiprocess_met": rtf["multiprocess"]["median"] >= TARGETS["multiprocess_rtf"],
    }
    summary["whole_body"] = whole_body(repeats, body_s, body_timing_n)
    controller = compare_controller(BODY_CONFIG, body_timing_n, repeats)
    builds[CONTROLLER] = controller
    summary["whole_body_targets"] = body_targets(
        summary["whole_body"], builds["whole_body"], controller
    )
    summary["machine"]["load_avg_1min_after"] = os.getloadavg()[0]
    summary["bench_wall_s"] = time.perf_counter() - t0
    out.mkdir(parents=True, exist_ok=True)
    (out / "bench.json").write_text(json.dumps(json_safe(summary), indent=2))
    return summary


def tables(summary: dict[str, Any]) -> list[Table]:
    """The single-joint and transport part of the summary as rich tables (``hil bench``
    prints these, then :func:`body_tables`)."""
    build = summary.get("build", {}).get("build", "pure")
    rtf = Table(
        title=f"real-time factor, {summary['sim_s']:g} s sim × {summary['repeats']} runs "
        f"({build} build; both builds side by side below)"
    )
    for col in ("runtime", "median", "min", "max", "target"):
        rtf.add_column(col, justify="right" if col != "runtime" else "left")
    targets = {"inprocess": TARGETS["inprocess_rtf"], "multiprocess": TARGETS["multiprocess_rtf"]}
    for name, r in summary["rtf"].items():
        t = targets.get(name)
        rtf.add_row(name, f"{r['median']:.2f}", f"{r['min']:.2f}", f"{r['max']:.2f}",
                    "—" if t is None else f"≥ {t:g}")  # fmt: skip
    nodes = Table(title="cost per tick (µs, medians)")
    for col in ("node", "in-process wall", "multi-process CPU", "of which main thread",
                "multi-process wall"):  # fmt: skip
        nodes.add_column(col, justify="right" if col != "node" else "left")
    mp = summary["multiprocess_us_per_tick"]
    for name, us in summary["inprocess_us_per_tick"].items():
        m = mp.get(name, {})
        cells = [
            m.get(k) for k in ("cpu_us_per_tick", "main_thread_cpu_us_per_tick", "wall_us_per_tick")
        ]
        nodes.add_row(name, f"{us:.1f}", *("" if c is None else f"{c:.1f}" for c in cells))
    can_t = Table(title="CAN frames/s, bus object to bus object")
    can_t.add_column("transport")
    can_t.add_column("frames/s", justify="right")
    can_t.add_column("note")
    for name, r in summary["can_frames_per_s"].items():
        if "skipped" in r:
            can_t.add_row(name, "skipped", r["skipped"])
        else:
            can_t.add_row(
                name, f"{r['frames_per_s']:,.0f}", f"{r['frames_per_batch']} frame(s) per flush"
            )
    rt = Table(title="round trip across processes (µs)")
    for col in ("path", "median", "p99", "n"):
        rt.add_column(col, justify="right" if col != "path" else "left")
    for name, r in summary["round_trip_us"].items():
        rt.add_row(name, f"{r['median_us']:.0f}", f"{r['p99_us']:.0f}", str(r["n"]))
    ep = Table(title="CAN endpoint receive + send per tick, 6-board CAN FD bus (µs)")
    for col in ("endpoint", "role", "median", "p99"):
        ep.add_column(col, justify="left" if col in ("endpoint", "role") else "right")
    for impl, roles in summary["can_endpoint_us"].items():
        for role, r in roles.items():
            ep.add_row(impl, role, f"{r['median_us']:.1f}", f"{r['p99_us']:.1f}")
    return [rtf, nodes, can_t, rt, ep]


def body_tables(summary: dict[str, Any]) -> list[Table]:
    """The whole-body part of the summary: step costs side by side, RTF, targets."""
    body = summary["whole_body"]
    iso, loop = body["isolated_ms"], body["in_loop_ms"]
    t = Table(title=f"whole-body controller step (ms), isolated × {iso['n']} and in the loop")
    for col in ("step", "median", "p99"):
        t.add_column(col, justify="right" if col != "step" else "left")
    rows = [
        ("WBC build + solve (isolated)", iso["wbc_build_solve"]),
        ("  of which build", iso["wbc_build"]),
        ("  of which solve", iso["wbc_solve"]),
        ("WBC build + solve, piqp every tick (isolated)", iso["wbc_build_solve_piqp_every_tick"]),
        ("WBC model update (isolated)", iso["wbc_update"]),
        ("staged estimator (isolated)", iso["estimator_staged"]),
        ("staged, piqp every tick (isolated)", iso["estimator_staged_piqp_every_tick"]),
        ("kinematic estimator (isolated)", iso["estimator_kinematic"]),
        ("WBC step in the loop", loop["wbc_ms"]),
        ("both estimators in the loop", loop["estimators_ms"]),
    ]
    for name, r in rows:
        t.add_row(name, f"{r['median_ms']:.3f}", f"{r['p99_ms']:.3f}")
    by_build = Table(title="controller step by build, isolated (ms; child processes, alternating)")
    for col in ("step", "build", "median", "p99"):
        by_build.add_column(col, justify="left" if col in ("step", "build") else "right")
    ctl = summary.get("builds", {}).get(CONTROLLER, {})
    for name, key in (
        ("staged estimator", "estimator_staged"),
        ("kinematic estimator", "estimator_kinematic"),
        ("WBC build + solve", "wbc_build_solve"),
    ):
        for b in ("pure", "compiled"):
            if b in ctl:
                x = ctl[b][key]
                by_build.add_row(name, b, f"{x['median_ms']:.3f}", f"{x['p99_ms']:.3f}")
    by_build.caption = "each target is judged on the faster build for it (targets below)"
    r = body["inprocess_rtf"]
    tg = Table(title=f"whole-body targets (in-process RTF: {body['sim_s']:g} s stance runs)")
    for col in ("figure", "value", "build", "target", "met"):
        tg.add_column(col, justify="left" if col in ("figure", "build") else "right")
    for name, x in summary["whole_body_targets"].items():
        op = "≥" if x["kind"] == "min" else "≤"
        met = "met" if x["met"] else "NOT met"
        tg.add_row(name, f"{x['value']:.3f}", x.get("build", ""), f"{op} {x['target']:g}", met)
    tg.caption = f"RTF median {r['median']:.3f} (min {r['min']:.3f}, max {r['max']:.3f})"
    return [t, by_build, tg]
