"""The multi-process runtime: plant, board host and PC (or the external PC's gateway) as
separate OS processes, in lockstep (below) or in real time (``clock: realtime``: the
plant's process paces the run to the wall clock, the others tick on it and wait for no
peer's batch; :mod:`hil.runtime.node_realtime`).

Topology: every node process listens on its own loopback TCP port and connects to every other
one (a full mesh, multicast scouting off). Plant ↔ board host over Zenoh keys
(``plant/sensors``, ``plant/voltages``), board host ↔ PC over CAN carried by the project's
``hil_zenoh`` python-can interface.

Lockstep, by the data itself: a node computes tick k only from its peers' tick k−1 messages
and waits for them (the plant for the voltages of k−1, the board host for the sensors and the
PC's CAN batch of k−1, the PC for the board host's CAN batch of k−1), so no node can be more
than two ticks ahead of another and nothing depends on timing: one barrier per tick, no
extra round trip. The signals each node logs travel in chunks of ticks on ``ack/<node>``
(:mod:`hil.runtime.trace_link`); this supervisor hashes them in (tick, node, signal) order —
the same bytes as the in-process runtime — streams them to Rerun, and acks the ticks it has
hashed on ``ack/supervisor``; the plant never runs more than ``SUPERVISOR_LAG_TICKS`` ahead.
Nodes are started with ``subprocess`` (never ``fork`` after opening Zenoh).

The node graph is :func:`hil.runtime.topology.topology`'s, the same for every robot: trace
nodes ``plant``, ``boards/<bus>``…, ``pc``; one OS process may host several trace nodes (the
board hosts share one "boards" process by default), each still with its own CAN endpoint
and its own trace stream. Five board processes instead of one would each pay their own
Zenoh overhead and add wake-ups to every tick (docs/design-notes.md).
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import zenoh

from bus import keys
from bus.clock import TickClock
from bus.errors import PeerTimeoutError, TransportError
from bus.messages import Ack, encode
from bus.zenoh.session import free_tcp_port, loopback_endpoint, open_session
from hil.config import Scenario
from hil.runtime import realtime as rt
from hil.runtime.interfaces import check_multiprocess
from hil.runtime.result import RunResult
from hil.runtime.timing import (
    EXIT_GRACE_S,
    SINK_FLUSH_TICKS,
    START_TIMEOUT_S,
    SUPERVISOR_TIMEOUT_S,
    TRACE_CHUNK_TICKS,
)
from hil.runtime.topology import topology
from hil.runtime.trace_link import ChunkCollector
from hil.telemetry import RerunMode, RerunSink
from hil.trace import TraceRecorder

SUPERVISOR = "supervisor"


def node_names(scenario: Scenario) -> list[str]:
    """The fixed node order of the trace (the same as in-process)."""
    return topology(scenario).node_names


def process_roles(scenario: Scenario) -> list[str]:
    """The default OS processes of a run (each a ``node_main`` role): ``plant``, ``boards``
    (every board host), ``pc``."""
    return list(topology(scenario).processes)


def node_env() -> dict[str, str]:
    """A node's environment: one BLAS thread; and the supervisor's import path without the
    working directory (``PYTHONSAFEPATH``), so a node imports the same packages as the
    process that started it, wherever it was started from."""
    env = dict(os.environ)
    env.update(OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1")
    env["PYTHONSAFEPATH"] = "1"
    return env


def supervise_external(
    scenario: Scenario,
    *,
    listen: tuple[str, ...] = (),
    connect: tuple[str, ...] = (),
    out_dir: Path | None = None,
    rerun: RerunMode = "none",
) -> RunResult:
    """Supervise nodes started elsewhere (``hil node``, e.g. one container each): wait for
    them, release tick 0, hash the trace. ``listen``/``connect``: this session's endpoints
    (a Zenoh router, or a hub the nodes connect to)."""
    names = node_names(scenario)
    clock = TickClock(scenario.rates.control_hz)
    n_ticks = clock.ticks_for(scenario.duration_s)
    zcfg = scenario.zenoh.model_copy(update={"listen": listen, "connect": connect})
    session = open_session(zcfg)
    try:
        return _supervise(scenario, session, names, n_ticks, clock, {}, {}, out_dir, rerun)
    finally:
        session.close()


def run_multiprocess(
    scenario: Scenario,
    *,
    out_dir: Path | None = None,
    rerun: RerunMode = "none",
    roles: Sequence[str] | None = None,
) -> RunResult:
    """Start one OS process per role (default :func:`process_roles`), supervise, hash.

    ``roles``: the ``node_main`` roles to start; together they must host every trace node of
    :func:`node_names` exactly once (a missing one fails at start: "nodes not ready").
    """
    names = node_names(scenario)
    procs_roles = list(roles) if roles is not None else process_roles(scenario)
    graph = topology(scenario)
    graph.check_roles(procs_roles)
    check_multiprocess(graph.buses)
    if scenario.external_pc:  # the gateway's outside endpoint, chosen and announced here
        ext = scenario.external
        listen = ext.listen or (loopback_endpoint(),)
        scenario = scenario.model_copy(update={"pc": ext.model_copy(update={"listen": listen})})
        from hil.runtime.gateway import announce

        announce(scenario.robot, listen, graph.buses, out_dir, scenario.external.socketcan)
    clock = TickClock(scenario.rates.control_hz)
    n_ticks = clock.ticks_for(scenario.duration_s)
    ports = {n: free_tcp_port() for n in [*procs_roles, SUPERVISOR]}
    endpoints = {n: f"tcp/127.0.0.1:{p}" for n, p in ports.items()}
    with tempfile.TemporaryDirectory(prefix="hil-mp-") as tmp:
        spec = Path(tmp) / "scenario.json"
        spec.write_text(scenario.model_dump_json())
        procs: dict[str, subprocess.Popen[bytes]] = {}
        logs: dict[str, Path] = {}
        zcfg = scenario.zenoh.model_copy(
            update={
                "listen": (endpoints[SUPERVISOR],),
                "connect": tuple(endpoints[n] for n in procs_roles),
            }
        )
        session = None
        try:
            for n in procs_roles:
                logs[n] = Path(tmp) / (n.replace("/", "_") + ".log")
                others = [endpoints[m] for m in [*procs_roles, SUPERVISOR] if m != n]
                cmd = [
                    sys.executable, "-m", "hil.runtime.node_main", n,
                    "--scenario", str(spec), "--ticks", str(n_ticks),
                    "--listen", endpoints[n], *[a for e in others for a in ("--connect", e)],
                    "--stats", str(_stats_path(tmp, n)),
                ]  # fmt: skip
                with logs[n].open("wb") as log:
                    procs[n] = subprocess.Popen(
                        cmd, stdout=log, stderr=subprocess.STDOUT, env=node_env()
                    )
            session = open_session(zcfg)
            result = _supervise(
                scenario, session, names, n_ticks, clock, procs, logs, out_dir, rerun
            )
            stats = {n: _read_stats(_stats_path(tmp, n)) for n in procs_roles}
            realtime = {n: s.pop("realtime", None) for n, s in stats.items()}
            result.extra["nodes"] = stats
            if scenario.clock == "realtime":
                result.extra["realtime"] = _realtime_summary(realtime)
                result.wall_time_s = result.extra["realtime"].get("wall_s", result.wall_time_s)
            return result
        finally:
            for p in procs.values():
                if p.poll() is None:
                    p.terminate()
                    if hasattr(signal, "SIGCONT"):  # a stopped node takes SIGTERM only then
                        p.send_signal(signal.SIGCONT)
            for p in procs.values():
                try:
                    p.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    p.kill()
            if session is not None:
                session.close()


def _stats_path(tmp: str, node: str) -> Path:
    return Path(tmp) / (node.replace("/", "_") + ".stats.json")


def _read_stats(path: Path) -> dict[str, Any]:
    """A node's NodeStats as per-tick figures (µs), or {} if it wrote none; in real time
    also its loop's figures (``realtime``)."""
    if not path.exists():
        return {}
    s = json.loads(path.read_text())
    n = max(int(s["ticks"]), 1)
    out: dict[str, Any] = {
        "wall_us_per_tick": s["wall_s"] / n * 1e6,
        "cpu_us_per_tick": s["process_cpu_s"] / n * 1e6,
        "main_thread_cpu_us_per_tick": s["main_thread_cpu_s"] / n * 1e6,
    }
    if s.get("realtime") is not None:
        out["realtime"] = s["realtime"]
    return out


def _realtime_summary(stats: dict[str, dict[str, Any] | None]) -> dict[str, Any]:
    """``metrics.json``'s ``realtime`` from the node processes' figures: the plant's loop
    (the clock master), the late frames of every endpoint, each driven node's skips."""
    master: dict[str, Any] = {}
    boards: dict[str, int] = {}
    pc: dict[str, int] = {}
    nodes: dict[str, dict[str, Any]] = {}
    for role, s in stats.items():
        if not s:
            continue
        late = s.get("late_frames", {})
        boards.update(late.get("boards", {}))
        pc.update(late.get("pc", {}))
        if "ticks_run" in s:
            nodes[role] = {k: s[k] for k in ("ticks_run", "ticks_skipped")}
        else:
            master = {k: v for k, v in s.items() if k not in ("late_frames", "ports")}
        stale = {p: c for p, c in s.get("ports", {}).items() if c["stale"] or c["late"]}
        if stale:
            nodes.setdefault(role, {})["ports"] = stale
    return rt.summary(master, rt.late_frames(boards, pc), nodes)


_EXC_LINE = re.compile(r"^[A-Za-z_][\w.]*(Error|Exception|Exit|Interrupt)\b.*$", re.M)


def _exit_report(procs: dict[str, subprocess.Popen[bytes]], logs: dict[str, Path]) -> str:
    """Why the run failed: the first node that exited (code and log tail) and, after a short
    grace for its peers to fail too (they time out on it), every other exited node's error
    and the nodes still running (a stalled node is the one its peers name)."""
    first = next(n for n, p in procs.items() if p.poll() is not None)
    deadline = time.monotonic() + EXIT_GRACE_S
    while time.monotonic() < deadline and any(p.poll() is None for p in procs.values()):
        time.sleep(0.05)
    tail = logs[first].read_text(errors="replace")[-3000:]
    lines = [f"node '{first}' exited with code {procs[first].returncode}:\n{tail}"]
    for n, p in procs.items():
        if n != first and p.returncode is not None:
            found = list(_EXC_LINE.finditer(logs[n].read_text(errors="replace")))
            why = found[-1].group(0) if found else "(no error in its log)"
            lines.append(f"node '{n}' exited with code {p.returncode}: {why}")
    running = [n for n, p in procs.items() if p.returncode is None]
    if running:
        lines.append(f"still running: {', '.join(running)}")
    return "\n".join(lines)


def _behind(col: ChunkCollector) -> str:
    """The nodes whose trace has arrived least far, and how far (call with ``col.cv`` held)."""
    ends = {n: st.end for n, st in col._streams.items()}
    low = min(ends.values())
    return ", ".join(f"'{n}' tick {e}" for n, e in ends.items() if e == low)


def _supervise(scenario, session, names, n_ticks, clock, procs, logs, out_dir, rerun) -> RunResult:  # type: ignore[no-untyped-def]
    robot = scenario.robot
    col = ChunkCollector(names)
    sub = session.declare_subscriber(keys.ack_all(robot), col.on_sample)
    block = zenoh.CongestionControl.BLOCK  # never drop the start or an ack
    pub_ack = session.declare_publisher(
        keys.ack(robot, SUPERVISOR), express=True, congestion_control=block
    )
    pub_go = session.declare_publisher(keys.clock(robot), congestion_control=block)
    trace = TraceRecorder(names, clock.period_ns)
    sink = RerunSink(rerun, out_dir or Path("."), scenario=scenario)

    def check() -> None:
        if col.errors:
            raise TransportError("; ".join(col.errors))
        if any(p.poll() is not None for p in procs.values()):
            raise TransportError(_exit_report(procs, logs))

    wait = scenario.external.wait_for_controller_s if scenario.external_pc else 0.0
    deadline = time.monotonic() + START_TIMEOUT_S + wait  # the gateway waits for its PC
    with col.cv:
        while not set(names) <= col.ready:
            col.cv.wait(timeout=0.2)
            check()
            if time.monotonic() > deadline:
                raise PeerTimeoutError(f"nodes not ready: {sorted(set(names) - col.ready)}")
    time.sleep(0.2)  # let late subscription declarations settle across the mesh
    pub_go.put(encode(Ack(SUPERVISOR, -1)))
    t0 = time.perf_counter()
    done = 0
    while done < n_ticks:
        with col.cv:
            last = time.monotonic()
            while col.available() <= done and not col.errors:
                col.cv.wait(timeout=0.5)
                if time.monotonic() - last > SUPERVISOR_TIMEOUT_S:
                    check()
                    raise PeerTimeoutError(
                        f"no trace of tick {done} within {SUPERVISOR_TIMEOUT_S:g} s; the traces "
                        f"stop at {_behind(col)} (in chunks of {TRACE_CHUNK_TICKS} ticks)"
                    )
                if time.monotonic() - last > 1.0:
                    check()
            upto = min(col.available(), n_ticks)
        check()
        for k, rows in col.take(upto):
            trace.add_rows(k, rows)
        pub_ack.put(encode(Ack(SUPERVISOR, upto)))
        if upto // SINK_FLUSH_TICKS > done // SINK_FLUSH_TICKS:
            sink.flush(trace)
        done = upto
    trace.sha256  # noqa: B018 - the last chunk is hashed inside the timed run
    wall = time.perf_counter() - t0
    sink.flush(trace)
    sink.close()
    for p in procs.values():
        p.wait(timeout=30)
    sub.undeclare()
    result = RunResult("multiprocess", scenario.seed, trace, n_ticks * clock.period_s, wall)
    if rerun != "none":
        result.extra["telemetry"] = sink.stats()
    return result
