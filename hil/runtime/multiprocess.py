"""The multi-process runtime: plant, board host and PC (or the external PC's gateway) as
separate OS processes, in lockstep (below) or in real time (``clock: realtime``: the
plant's process paces the run to the wall clock, the others tick on it and wait for no
peer's batch; :mod:`hil.runtime.node_realtime`).

Topology: every node process listens on its own loopback TCP port and connects to every other
one (a full mesh, multicast scouting off); or, given a router endpoint, a Zenoh router
process (``hil router``) comes first and every node joins it as a client, talking only
through it (what ``hil up`` and the compose files do). The processes are started, logged
and stopped by :class:`hil.runtime.launch.ProcessGroup`. Plant ↔ board host over Zenoh keys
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
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Literal

import zenoh

from bus import keys
from bus.clock import TickClock
from bus.errors import PeerTimeoutError, TransportError
from bus.messages import Ack, encode
from bus.zenoh.security import check_router_enforces
from bus.zenoh.session import loopback_endpoint, open_session
from hil.config import Scenario
from hil.runtime import realtime as rt
from hil.runtime.interfaces import check_multiprocess
from hil.runtime.launch import LineSink, ProcessGroup, wait_listening
from hil.runtime.result import RunResult
from hil.runtime.timing import (
    EXIT_GRACE_S,
    SINK_FLUSH_TICKS,
    START_TIMEOUT_S,
    TRACE_CHUNK_TICKS,
    supervisor_timeout_s,
)
from hil.runtime.topology import topology
from hil.runtime.trace_link import ChunkCollector
from hil.telemetry import RerunMode, RerunSink
from hil.trace import TraceRecorder

SUPERVISOR = "supervisor"
ROUTER = "router"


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
    mode: Literal["peer", "client"] = "peer",
    monitor: RunMonitor | None = None,
) -> RunResult:
    """Supervise nodes started elsewhere (``hil node``, e.g. one container each): wait for
    them, release tick 0, hash the trace. ``listen``/``connect``: this session's endpoints
    (a Zenoh router, or a hub the nodes connect to)."""
    names = node_names(scenario)
    clock = TickClock(scenario.rates.control_hz)
    n_ticks = clock.ticks_for(scenario.duration_s)
    zcfg = scenario.zenoh.model_copy(
        update={"mode": mode, "listen": listen, "connect": connect, "role": SUPERVISOR}
    )
    check_router_enforces(zcfg, "hil supervise")
    session = open_session(zcfg, connect_timeout_s=START_TIMEOUT_S if mode == "client" else None)
    try:
        return _supervise(
            scenario, session, names, n_ticks, clock, None, out_dir, rerun, monitor or RunMonitor()
        )
    finally:
        session.close()


class RunMonitor:
    """What a multi-process run reports as it goes (``hil up`` shows it; the default shows
    nothing): each process started, each node ready (the health handshake), the trace's
    progress after every chunk the supervisor hashed."""

    def started(self, name: str, pid: int) -> None:
        """Process ``name`` runs with ``pid``."""

    def ready(self, node: str) -> None:
        """Trace node ``node`` reported ready (tick 0 waits for every node)."""

    def progress(self, trace: TraceRecorder, ticks: int, n_ticks: int, wall_s: float) -> None:
        """``ticks`` of ``n_ticks`` are hashed, ``wall_s`` after tick 0 was released."""

    def trace_gap(self, node: str, first: int, ticks: int) -> None:
        """Real time: ``ticks`` of ``node``'s trace from tick ``first`` were lost on the way
        (a cut link, a router restarted); they are NaN rows. Called in a Zenoh callback."""


def run_multiprocess(
    scenario: Scenario,
    *,
    out_dir: Path | None = None,
    rerun: RerunMode = "none",
    roles: Sequence[str] | None = None,
    router: str | None = None,
    on_line: LineSink | None = None,
    monitor: RunMonitor | None = None,
) -> RunResult:
    """Start one OS process per role (default :func:`process_roles`), supervise, hash.

    ``roles``: the ``node_main`` roles to start; together they must host every trace node of
    :func:`node_names` exactly once (a missing one fails at start: "nodes not ready").
    ``router``: start a Zenoh router (``hil router``) listening on this endpoint first (its
    port must accept connections before any node starts); every node and the supervisor then
    join it as clients and talk only through it. None: a loopback full mesh.
    ``on_line``: each line a process prints, with its name (always also in its log).
    """
    names = node_names(scenario)
    procs_roles = list(roles) if roles is not None else process_roles(scenario)
    graph = topology(scenario)
    graph.check_roles(procs_roles)
    check_multiprocess(graph.buses)
    monitor = monitor or RunMonitor()
    if scenario.external_pc:  # the gateway's outside endpoint, chosen and announced here
        ext = scenario.external
        listen = ext.listen or (loopback_endpoint(),)
        scenario = scenario.model_copy(update={"pc": ext.model_copy(update={"listen": listen})})
        from hil.runtime.gateway import announce

        announce(scenario.robot, listen, graph.buses, out_dir, scenario.external.socketcan)
    if router is None and scenario.zenoh.access_control.enabled:
        check_router_enforces(scenario.zenoh, "the multi-process runtime")
    clock = TickClock(scenario.rates.control_hz)
    n_ticks = clock.ticks_for(scenario.duration_s)
    with tempfile.TemporaryDirectory(prefix="hil-mp-") as tmp:
        spec = Path(tmp) / "scenario.json"
        spec.write_text(scenario.model_dump_json())
        group = ProcessGroup(Path(tmp), node_env(), on_line)
        session = None
        try:
            if router is not None:
                monitor.started(
                    ROUTER, group.start(ROUTER, router_command(router, spec), service=True)
                )
                wait_listening(router, START_TIMEOUT_S, lambda: not group.any_exited())
                if group.any_exited():
                    raise TransportError(group.exit_report())
                links = {n: ["--connect", router, "--mode", "client"] for n in procs_roles}
                zcfg = scenario.zenoh.model_copy(
                    update={
                        "mode": "client",
                        "listen": (),
                        "connect": (router,),
                        "role": SUPERVISOR,
                    }
                )
            else:
                endpoints = {n: loopback_endpoint() for n in [*procs_roles, SUPERVISOR]}
                links = {
                    n: [
                        "--listen", endpoints[n],
                        *[a for m, e in endpoints.items() if m != n for a in ("--connect", e)],
                    ]
                    for n in procs_roles
                }  # fmt: skip
                zcfg = scenario.zenoh.model_copy(
                    update={
                        "listen": (endpoints[SUPERVISOR],),
                        "connect": tuple(endpoints[n] for n in procs_roles),
                    }
                )
            for n in procs_roles:
                cmd = [
                    sys.executable, "-m", "hil.runtime.node_main", n,
                    "--scenario", str(spec), "--ticks", str(n_ticks), *links[n],
                    "--stats", str(_stats_path(tmp, n)),
                ]  # fmt: skip
                monitor.started(n, group.start(n, cmd))
            session = open_session(zcfg)
            result = _supervise(
                scenario, session, names, n_ticks, clock, group, out_dir, rerun, monitor
            )
            stats = {n: _read_stats(_stats_path(tmp, n)) for n in procs_roles}
            realtime = {n: s.pop("realtime", None) for n, s in stats.items()}
            result.extra["nodes"] = stats
            if scenario.clock == "realtime":
                result.extra["realtime"] = _realtime_summary(realtime)
                result.wall_time_s = result.extra["realtime"].get("wall_s", result.wall_time_s)
            return result
        finally:
            group.stop()
            if session is not None:
                session.close()


def router_command(listen: str, spec: Path) -> list[str]:
    """The command line of a router process (``hil router``) listening on ``listen``, with
    the zenoh section (access control, TLS) of the scenario JSON ``spec``."""
    return [sys.executable, "-m", "hil.runtime.router", "--listen", listen, "--scenario", str(spec)]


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


def _behind(col: ChunkCollector) -> str:
    """The nodes whose trace has arrived least far, and how far (call with ``col.cv`` held)."""
    ends = {n: st.end for n, st in col._streams.items()}
    low = min(ends.values())
    return ", ".join(f"'{n}' tick {e}" for n, e in ends.items() if e == low)


def _supervise(
    scenario, session, names, n_ticks, clock, group, out_dir, rerun, monitor
) -> RunResult:  # type: ignore[no-untyped-def]
    robot = scenario.robot
    realtime = scenario.clock == "realtime"
    col = ChunkCollector(names, fill_gaps=realtime, on_gap=monitor.trace_gap)
    sub = session.declare_subscriber(keys.ack_all(robot), col.on_sample)
    block = zenoh.CongestionControl.BLOCK  # never drop the start or an ack
    pub_ack = session.declare_publisher(
        keys.ack(robot, SUPERVISOR), express=True, congestion_control=block
    )
    pub_go = session.declare_publisher(keys.clock(robot), congestion_control=block)
    trace = TraceRecorder(names, clock.period_ns)
    sink = RerunSink(rerun, out_dir or Path("."), scenario=scenario)

    peer_timeout = scenario.deploy.peer_timeout_s
    failed_at: list[float] = []
    started: list[float] = []

    def check() -> None:
        if col.errors:
            raise TransportError("; ".join(col.errors))
        if group is not None and group.any_exited():
            raise TransportError(group.exit_report())
        with col.cv:
            if col.failed:  # a node said it failed (its last word): wait for its peers'
                failed_at[:1] = failed_at[:1] or [time.monotonic()]
                if time.monotonic() - failed_at[0] >= EXIT_GRACE_S:
                    raise PeerTimeoutError(
                        f"{col.failure_report()}\nthe traces stop at {_behind(col)}"
                    )
            silent = col.silent(started[0], peer_timeout) if started and realtime else []
            if silent:
                raise PeerTimeoutError(
                    f"no trace from {', '.join(repr(n) for n in silent)} for "
                    f"{peer_timeout:g} s (deploy.peer_timeout_s) while the others went on: is "
                    f"that node running and connected? The traces stop at {_behind(col)}"
                )

    wait = scenario.external.wait_for_controller_s if scenario.external_pc else 0.0
    deadline = time.monotonic() + START_TIMEOUT_S + wait  # the gateway waits for its PC
    seen: set[str] = set()
    with col.cv:
        while not set(names) <= col.ready:
            col.cv.wait(timeout=0.2)
            for n in sorted(col.ready - seen, key=names.index):
                monitor.ready(n)
            seen |= col.ready
            check()
            if time.monotonic() > deadline:
                raise PeerTimeoutError(f"nodes not ready: {sorted(set(names) - col.ready)}")
    time.sleep(0.2)  # let late subscription declarations settle across the mesh
    pub_go.put(encode(Ack(SUPERVISOR, -1)))
    started.append(time.monotonic())
    t0 = time.perf_counter()
    done = 0
    patience = supervisor_timeout_s(peer_timeout)
    while done < n_ticks:
        with col.cv:
            last = time.monotonic()
            while col.available() <= done and not col.errors:
                col.cv.wait(timeout=0.5)
                if time.monotonic() - last > patience:
                    check()
                    raise PeerTimeoutError(
                        f"no trace of tick {done} within {patience:g} s; the traces "
                        f"stop at {_behind(col)} (in chunks of {TRACE_CHUNK_TICKS} ticks)"
                    )
                if time.monotonic() - last > 1.0:
                    check()
            upto = min(col.available(), n_ticks)
        check()
        for k, rows in col.take(upto):
            trace.add_rows(k, rows)
        pub_ack.put(encode(Ack(SUPERVISOR, upto)))
        monitor.progress(trace, upto, n_ticks, time.perf_counter() - t0)
        if upto // SINK_FLUSH_TICKS > done // SINK_FLUSH_TICKS:
            sink.flush(trace)
        done = upto
    trace.sha256  # noqa: B018 - the last chunk is hashed inside the timed run
    wall = time.perf_counter() - t0
    sink.flush(trace, final=True)
    sink.close()
    if group is not None:
        group.wait_nodes(30)
    sub.undeclare()
    result = RunResult("multiprocess", scenario.seed, trace, n_ticks * clock.period_s, wall)
    if realtime:  # trace ticks lost on the way, per node (NaN rows)
        result.extra["trace_ticks_lost"] = {n: col.lost.get(n, 0) for n in names}
    if rerun != "none":
        result.extra["telemetry"] = sink.stats()
    return result
