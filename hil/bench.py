"""``hil bench``: how fast the bench runs here, every figure measured side by side in one run.

* the single joint (``configs/single_joint.yaml``): real-time factor of the in-process
  lockstep runtime (``memory`` CAN, and python-can's ``virtual``) and of the multi-process
  one, median, min and max over ``repeats`` runs of ``sim_s`` simulated seconds each (every
  run must give the same ``trace_sha256``: checked and reported); per-node cost per tick
  in-process (wall time of each node's tick and of the trace, median µs) and multi-process
  (CPU per tick of each node process, all its threads and its main thread alone, and wall);
* the whole body (``configs/scenarios/stance.yaml``): the same figures for ``body_sim_s``
  runs, with the in-process cost per tick broken down: plant, each board host (firmware,
  codecs and the CAN endpoint: the emulated hardware side), the PC node and within it both
  estimators, the WBC (model update, eq. 13 build and solve) and the rest (joint state from
  STATUS, commands, CAN endpoints, records), medians µs per tick; beside them the
  controller's step isolated on a standing COMAN (:func:`hil.bench_controller.
  controller_timings`: each estimator, the WBC's update, build, solve, medians and p99 over
  ``body_timing_n`` steps) and ``pc_step_ms``, the sum of the isolated medians of both
  estimators and the WBC's update + build + solve;
* frames/s through each CAN transport (``virtual``, ``memory``, ``hil_zenoh`` over loopback
  TCP with one Zenoh sample per ``frames_per_batch`` frames; ``socketcan`` where the kernel
  has it, else skipped with the reason); round trips across OS processes: one CAN frame
  over ``hil_zenoh`` with its defaults (:func:`bus.zenoh.round_trip.frame_vs_bare`: python-can's
  ``send`` and ``recv``) beside a bare Zenoh ping-pong of the same payload, their ratio
  (``ratio_to_bare``), the frame polled, and a ``hil_zenoh`` batch as the emulator's
  nodes send it beside bare Zenoh, callback and polled;
  one CAN endpoint's ``receive`` + ``send`` per tick on a 6-board CAN FD bus, the native
  core beside the Python reference (:func:`bus.can.bench.endpoint_tick`).

* real time (:mod:`hil.bench_realtime`): deadline misses, miss rate, tick jitter, the
  achieved rate and the ticks each driven process skipped, of the single joint in both
  runtimes and of the whole body with its PC in its own process, ``realtime_sim_s`` /
  ``realtime_body_sim_s`` each;

* the whole body's in-process RTF without telemetry and with ``--rerun save`` (3D at 60 Hz),
  alternating run by run, and the sink's own time per tick (:func:`telemetry_cost`).

``targets`` (issue #16's): single joint in-process RTF ≥ 30 and multi-process ≥ 1; whole body
in-process RTF ≥ 1.5 and multi-process ≥ 1.2; PC controller step ≤ 0.45 ms; WBC build +
solve median ≤ 0.3 ms and p99 ≤ 0.8 ms; each estimator ≤ 0.1 ms; issue #17's: a ``hil_zenoh``
frame round trip ≤ 1.5× bare Zenoh's, the whole body in real time (multi-process) with < 0.5 %
deadline misses; issue #19's: telemetry (``save``) costs at most 10 % of
the whole body's in-process RTF; each says met or not. The
instruction counts per tick (the figure that does not depend on the machine) come from
``make profile`` (:mod:`hil.profile`).

Wall-clock figures depend on the machine and on what else runs on it: the CPU model and the
1-minute load average before and after are recorded with them.
"""

from __future__ import annotations

import json
import os
import platform
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from rich.table import Table

from bus.can.bench import endpoint_tick, through_rate
from bus.can.transports import open_can_bus, socketcan_status
from bus.config import CanBusConfig, ZenohConfig
from bus.zenoh.round_trip import bare_zenoh_round_trip, frame_vs_bare, zenoh_can_round_trip
from bus.zenoh.session import loopback_endpoint
from hil.bench_controller import controller_timings
from hil.bench_realtime import realtime_runs
from hil.config import CONFIG_DIR, Scenario, load_scenario
from hil.machine import cpu_model
from hil.runtime.inprocess import run_inprocess
from hil.runtime.multiprocess import run_multiprocess
from hil.runtime.result import RunResult, json_safe

TARGETS: dict[str, tuple[str, float]] = {
    "single_joint_inprocess_rtf": ("min", 30.0),
    "single_joint_multiprocess_rtf": ("min", 1.0),
    "body_inprocess_rtf": ("min", 1.5),
    "body_multiprocess_rtf": ("min", 1.2),
    "pc_step_median_ms": ("max", 0.45),
    "wbc_build_solve_median_ms": ("max", 0.3),
    "wbc_build_solve_p99_ms": ("max", 0.8),
    "estimator_staged_median_ms": ("max", 0.1),
    "estimator_kinematic_median_ms": ("max", 0.1),
    "telemetry_rtf_cost": ("max", 0.10),
    "hil_zenoh_frame_rtt_ratio": ("max", 1.5),  # issue #17: against bare Zenoh, same payload
    "body_realtime_miss_rate": ("max", 0.005),  # issue #17: PC in its own process, stance
}
"""Each target: (``min``: the figure must reach it, or ``max``: stay under it), value."""
SINGLE_JOINT_CONFIG = CONFIG_DIR / "single_joint.yaml"
BODY_CONFIG = CONFIG_DIR / "scenarios" / "stance.yaml"
TRANSPORTS = ("virtual", "memory", "hil_zenoh", "socketcan")


def _spread(xs: list[float]) -> dict[str, Any]:
    return {"median": statistics.median(xs), "min": min(xs), "max": max(xs), "runs": xs}


def _median_p99(xs: list[float]) -> dict[str, float]:
    arr = np.asarray(xs, dtype=float)
    return {"median_ms": float(np.median(arr)), "p99_ms": float(np.percentile(arr, 99))}


def runtimes(scenario: Scenario, repeats: int, *, virtual_can: bool = True) -> dict[str, Any]:
    """Real-time factors and per-node costs of both lockstep runtimes on ``scenario`` (any
    robot; see the module doc). ``pc_in_loop_ms``: the PC's own per-tick wall times where
    its controller keeps them (the whole body), median and p99 over every run."""
    hashes: set[str] = set()
    timings: dict[str, list[float]] = {}

    def rtf(run: Callable[[], RunResult]) -> tuple[dict[str, Any], list[RunResult]]:
        results = [run() for _ in range(repeats)]
        hashes.update(r.trace.sha256 for r in results)
        return _spread([r.rtf for r in results]), results

    ip, ip_runs = rtf(lambda: run_inprocess(scenario, timings=timings))
    rtfs = {"inprocess": ip}
    if virtual_can:
        rtfs["inprocess_virtual_can"] = rtf(
            lambda: run_inprocess(scenario, can_interface="virtual")
        )[0]
    rtfs["multiprocess"], mp_runs = rtf(lambda: run_multiprocess(scenario))
    per_tick = {n: statistics.median(ts) * 1e6 for n, ts in timings.items()}
    per_tick["total"] = sum(per_tick.values())
    nodes: dict[str, dict[str, float]] = {}
    for node in mp_runs[0].extra.get("nodes", {}):
        figures = [r.extra["nodes"][node] for r in mp_runs if r.extra["nodes"].get(node)]
        nodes[node] = {k: statistics.median(f[k] for f in figures) for k in figures[0]}
    pc: dict[str, list[float]] = {}
    for r in ip_runs:
        for k, v in r.extra.get("pc_timings_ms", {}).items():
            pc.setdefault(k, []).extend(v)
    out: dict[str, Any] = {
        "rtf": rtfs,
        "inprocess_us_per_tick": per_tick,
        "multiprocess_us_per_tick": nodes,
        "trace_sha256": sorted(hashes),
        "traces_identical": len(hashes) == 1,
    }
    if pc:
        out["pc_in_loop_ms"] = {k: _median_p99(v) for k, v in pc.items()}
    return out


def breakdown(body: dict[str, Any]) -> dict[str, float]:
    """The whole body's in-process cost per tick by part (µs, medians; see the module doc)."""
    per = body["inprocess_us_per_tick"]
    loop = body.get("pc_in_loop_ms", {})
    boards = sum(v for k, v in per.items() if k.startswith("boards/"))
    pc_parts = {k: loop[k]["median_ms"] * 1e3 for k in ("estimators_ms", "wbc_ms") if k in loop}
    out = {"plant": per["plant"], "boards (all hosts, with their CAN)": boards}
    out["pc"] = per["pc"]
    out["  pc: both estimators"] = pc_parts.get("estimators_ms", float("nan"))
    out["  pc: WBC (update, build, solve)"] = pc_parts.get("wbc_ms", float("nan"))
    out["  pc: the rest (frames, CAN, records)"] = per["pc"] - sum(pc_parts.values())
    out["trace"] = per["trace"]
    out["total"] = per["total"]
    return out


def telemetry_cost(scenario: Scenario, repeats: int) -> dict[str, Any]:
    """The in-process RTF without telemetry and with ``--rerun save`` (the scenario's
    telemetry settings: 3D at 60 Hz for the whole body), alternating run by run; ``cost`` is
    ``1 - median(on) / median(off)``; ``sink_us_per_tick``: the sink's own wall time per tick
    (median); the traces must not differ."""
    off: list[float] = []
    on: list[float] = []
    sink_us: list[float] = []
    hashes: set[str] = set()
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(repeats):
            a = run_inprocess(scenario)
            b = run_inprocess(scenario, out_dir=Path(tmp), rerun="save")
            off.append(a.rtf)
            on.append(b.rtf)
            tel = b.extra["telemetry"]
            sink_us.append(tel["busy_s"] / max(tel["ticks"], 1) * 1e6)
            hashes.update((a.trace.sha256, b.trace.sha256))
    return {
        "rtf_off": _spread(off),
        "rtf_save": _spread(on),
        "cost": 1.0 - statistics.median(on) / statistics.median(off),
        "sink_us_per_tick": statistics.median(sink_us),
        "rate_3d_hz": scenario.telemetry.rate_3d_hz,
        "plot_hz": scenario.telemetry.plot_hz,
        "traces_identical": len(hashes) == 1,
    }


def whole_body(repeats: int, sim_s: float, n: int, config: Path = BODY_CONFIG) -> dict[str, Any]:
    """The whole body's runtimes, breakdown and isolated controller step (see the module doc)."""
    scenario = load_scenario(config, duration_s=sim_s)
    out = runtimes(scenario, repeats, virtual_can=False)
    out["telemetry"] = telemetry_cost(scenario, repeats)
    out["config"] = str(config)
    out["sim_s"] = sim_s
    out["breakdown_us_per_tick"] = breakdown(out)
    iso = controller_timings(n, scenario.mjcf, scenario.rates.control_hz)
    out["isolated_ms"] = iso
    out["pc_step_ms"] = sum(
        iso[k]["median_ms"]
        for k in ("estimator_staged", "estimator_kinematic", "wbc_update", "wbc_build_solve")
    )
    return out


def targets(single: dict[str, Any], body: dict[str, Any]) -> dict[str, Any]:
    """Every target of :data:`TARGETS` beside its figure from this run, met or not."""
    iso = body["isolated_ms"]
    figures = {
        "single_joint_inprocess_rtf": single["rtf"]["inprocess"]["median"],
        "single_joint_multiprocess_rtf": single["rtf"]["multiprocess"]["median"],
        "body_inprocess_rtf": body["rtf"]["inprocess"]["median"],
        "body_multiprocess_rtf": body["rtf"]["multiprocess"]["median"],
        "pc_step_median_ms": body["pc_step_ms"],
        "wbc_build_solve_median_ms": iso["wbc_build_solve"]["median_ms"],
        "wbc_build_solve_p99_ms": iso["wbc_build_solve"]["p99_ms"],
        "estimator_staged_median_ms": iso["estimator_staged"]["median_ms"],
        "estimator_kinematic_median_ms": iso["estimator_kinematic"]["median_ms"],
        "telemetry_rtf_cost": body["telemetry"]["cost"],
        "hil_zenoh_frame_rtt_ratio": single["round_trip_us"]["hil_zenoh_frame"]["ratio_to_bare"],
        "body_realtime_miss_rate": single["realtime"]["body_multiprocess"]["deadline_miss_rate"],
    }
    out: dict[str, Any] = {}
    for name, (kind, target) in TARGETS.items():
        v = figures[name]
        out[name] = {
            "value": v,
            "target": target,
            "kind": kind,
            "met": v >= target if kind == "min" else v <= target,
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
        **frame_vs_bare(n, warmup),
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
    config: Path = SINGLE_JOINT_CONFIG,
    n_frames: int = 20_000,
    frames_per_batch: int = 6,
    round_trip_n: int = 1000,
    body_sim_s: float = 1.0,
    body_timing_n: int = 2000,
    endpoint_ticks: int = 5000,
    realtime_sim_s: float = 3.0,
    realtime_body_sim_s: float = 3.0,
) -> dict[str, Any]:
    """Measure everything of the module doc; write ``out/bench.json``; return the summary."""
    if repeats < 1:
        raise ValueError(f"repeats must be at least 1, got {repeats}")
    scenario = load_scenario(config, duration_s=sim_s)
    load0 = os.getloadavg()[0]
    t0 = time.perf_counter()
    summary: dict[str, Any] = {
        "machine": {
            "cpu": cpu_model(),
            "cpus": os.cpu_count(),
            "python": platform.python_version(),
            "load_avg_1min_before": load0,
        },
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
    summary["whole_body"] = whole_body(repeats, body_sim_s, body_timing_n)
    summary["realtime"] = realtime_runs(realtime_sim_s, realtime_body_sim_s)
    summary["targets"] = targets(summary, summary["whole_body"])
    summary["machine"]["load_avg_1min_after"] = os.getloadavg()[0]
    summary["bench_wall_s"] = time.perf_counter() - t0
    out.mkdir(parents=True, exist_ok=True)
    (out / "bench.json").write_text(json.dumps(json_safe(summary), indent=2))
    return summary


def tables(summary: dict[str, Any]) -> list[Table]:
    """The single-joint and transport part of the summary as rich tables (``hil bench``
    prints these, then :func:`body_tables`)."""
    rtf = Table(
        title=f"single joint, real-time factor, {summary['sim_s']:g} s sim × "
        f"{summary['repeats']} runs"
    )
    for col in ("runtime", "median", "min", "max", "target"):
        rtf.add_column(col, justify="right" if col != "runtime" else "left")
    targets = {
        "inprocess": TARGETS["single_joint_inprocess_rtf"][1],
        "multiprocess": TARGETS["single_joint_multiprocess_rtf"][1],
    }
    for name, r in summary["rtf"].items():
        t = targets.get(name)
        rtf.add_row(name, f"{r['median']:.2f}", f"{r['min']:.2f}", f"{r['max']:.2f}",
                    "—" if t is None else f"≥ {t:g}")  # fmt: skip
    nodes = Table(title="single joint, cost per tick (µs, medians)")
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
    ratio = summary["round_trip_us"]["hil_zenoh_frame"]["ratio_to_bare"]
    rt.caption = f"hil_zenoh frame / bare Zenoh frame (same payload): {ratio:.2f}×"
    ep = Table(title="CAN endpoint receive + send per tick, 6-board CAN FD bus (µs)")
    for col in ("endpoint", "role", "median", "p99"):
        ep.add_column(col, justify="left" if col in ("endpoint", "role") else "right")
    for impl, roles in summary["can_endpoint_us"].items():
        for role, r in roles.items():
            ep.add_row(impl, role, f"{r['median_us']:.1f}", f"{r['p99_us']:.1f}")
    return [rtf, nodes, can_t, rt, ep]


def body_tables(summary: dict[str, Any]) -> list[Table]:
    """The whole-body part of the summary: breakdown, controller step, targets."""
    body = summary["whole_body"]
    r = body["rtf"]
    bd = Table(
        title=f"whole body, in-process cost per tick (µs, medians; {body['sim_s']:g} s stance "
        f"× {summary['repeats']}): RTF {r['inprocess']['median']:.2f} in-process, "
        f"{r['multiprocess']['median']:.2f} multi-process"
    )
    bd.add_column("part")
    bd.add_column("µs per tick", justify="right")
    for name, us in body["breakdown_us_per_tick"].items():
        bd.add_row(name, f"{us:.1f}")
    mp = Table(title="whole body, multi-process cost per tick (µs, medians)")
    for col in ("process", "CPU", "of which main thread", "wall"):
        mp.add_column(col, justify="right" if col != "process" else "left")
    for name, m in body["multiprocess_us_per_tick"].items():
        mp.add_row(
            name,
            *(f"{m[k]:.1f}" for k in ("cpu_us_per_tick", "main_thread_cpu_us_per_tick",
                                       "wall_us_per_tick")),
        )  # fmt: skip
    iso = body["isolated_ms"]
    t = Table(title=f"whole-body controller step, isolated × {iso['n']} (ms)")
    for col in ("step", "median", "p99"):
        t.add_column(col, justify="right" if col != "step" else "left")
    for name, key in (
        ("staged estimator", "estimator_staged"),
        ("kinematic estimator", "estimator_kinematic"),
        ("WBC model update", "wbc_update"),
        ("WBC build (eq. 13)", "wbc_build"),
        ("WBC solve (piqp)", "wbc_solve"),
        ("WBC build + solve", "wbc_build_solve"),
    ):
        t.add_row(name, f"{iso[key]['median_ms']:.3f}", f"{iso[key]['p99_ms']:.3f}")
    t.caption = f"PC step (sum of the medians): {body['pc_step_ms']:.3f} ms"
    tel = body["telemetry"]
    te = Table(
        title=f"whole body, in-process RTF with telemetry (--rerun save, 3D at "
        f"{tel['rate_3d_hz']:g} Hz, plots at {tel['plot_hz'] or 'every tick'} Hz; alternating)"
    )
    for col in ("telemetry", "median", "min", "max"):
        te.add_column(col, justify="right" if col != "telemetry" else "left")
    for name, key in (("off", "rtf_off"), ("save", "rtf_save")):
        r_ = tel[key]
        te.add_row(name, f"{r_['median']:.3f}", f"{r_['min']:.3f}", f"{r_['max']:.3f}")
    te.caption = (
        f"cost {tel['cost'] * 100:.1f} % of the RTF; the sink {tel['sink_us_per_tick']:.0f} µs "
        f"per tick; traces identical: {tel['traces_identical']}"
    )
    rt = Table(title="real time (wall clock), one run each")
    for col in ("case", "ticks", "misses", "miss rate", "jitter p50/p99/max µs", "rate Hz",
                "skipped"):  # fmt: skip
        rt.add_column(col, justify="left" if col == "case" else "right")
    for name, c in summary["realtime"].items():
        j = c["jitter_us"]
        fell = " (fell)" if c.get("fell") else ""
        skipped = ", ".join(f"{r} {n}" for r, n in c.get("ticks_skipped", {}).items()) or "—"
        rt.add_row(
            name + fell, str(c["ticks"]), str(c["deadline_misses"]),
            f"{c['deadline_miss_rate'] * 100:.2f} %",
            f"{j['p50']:.0f} / {j['p99']:.0f} / {j['max']:.0f}", f"{c['achieved_rate_hz']:.0f}",
            skipped,
        )  # fmt: skip
    tg = Table(title=f"targets ({summary['machine']['cpu']})")
    for col in ("figure", "value", "target", "met"):
        tg.add_column(col, justify="left" if col == "figure" else "right")
    for name, x in summary["targets"].items():
        op = "≥" if x["kind"] == "min" else "≤"
        tg.add_row(name, f"{x['value']:.3f}", f"{op} {x['target']:g}",
                   "met" if x["met"] else "NOT met")  # fmt: skip
    return [bd, mp, t, te, rt, tg]
