"""The multi-process lockstep runtime: plant, board host and PC as separate OS processes.

Topology: every node process listens on its own loopback TCP port and connects to every other
one (a full mesh, multicast scouting off). Plant ↔ board host over Zenoh keys
(``plant/sensors``, ``plant/voltages``), board host ↔ PC over CAN carried by the project's
``hil_zenoh`` python-can interface. Each node acks every tick on ``ack/<node>`` with the
signals it logged; this supervisor hashes them in (tick, node, signal) order — the same order
as the in-process runtime — and streams them to Rerun.

Lockstep: a node computes tick k from its peers' tick k−1 messages; the plant additionally waits
for every node's ack of k−1 (and the supervisor's of k−LAG), so no node runs away.
Nodes are started with ``subprocess`` (never ``fork`` after opening Zenoh).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from bus.clock import TickClock
from bus.errors import PeerTimeoutError, TransportError
from bus.messages import TickRecord, decode
from bus import keys
from bus.zenoh_session import free_tcp_port, open_session
from hil.config import SingleJointScenario
from hil.runtime.result import RunResult
from hil.telemetry import RerunMode, RerunSink
from hil.trace import TraceRecorder

SUPERVISOR = "supervisor"
SUPERVISOR_LAG_TICKS = 50
START_TIMEOUT_S = 60.0
TICK_TIMEOUT_S = 20.0


def node_names(scenario: SingleJointScenario) -> list[str]:
    """The fixed node order of the trace (the same as in-process)."""
    return ["plant", f"boards/{scenario.bus.name}", "pc"]


def node_env() -> dict[str, str]:
    env = dict(os.environ)
    env.update(OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1")
    return env


def run_multiprocess(
    scenario: SingleJointScenario,
    *,
    out_dir: Path | None = None,
    rerun: RerunMode = "none",
) -> RunResult:
    names = node_names(scenario)
    clock = TickClock(scenario.rates.control_hz)
    n_ticks = clock.ticks_for(scenario.duration_s)
    ports = {n: free_tcp_port() for n in [*names, SUPERVISOR]}
    endpoints = {n: f"tcp/127.0.0.1:{p}" for n, p in ports.items()}
    with tempfile.TemporaryDirectory(prefix="hil-mp-") as tmp:
        spec = Path(tmp) / "scenario.json"
        spec.write_text(scenario.model_dump_json())
        procs: dict[str, subprocess.Popen[bytes]] = {}
        logs: dict[str, Path] = {}
        zcfg = scenario.zenoh.model_copy(
            update={
                "listen": (endpoints[SUPERVISOR],),
                "connect": tuple(endpoints[n] for n in names),
            }
        )
        session = None
        try:
            for n in names:
                logs[n] = Path(tmp) / (n.replace("/", "_") + ".log")
                others = [endpoints[m] for m in [*names, SUPERVISOR] if m != n]
                cmd = [
                    sys.executable, "-m", "hil.runtime.node_main", n,
                    "--scenario", str(spec), "--ticks", str(n_ticks),
                    "--listen", endpoints[n], *sum((["--connect", e] for e in others), []),
                ]  # fmt: skip
                with logs[n].open("wb") as log:
                    procs[n] = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=node_env())
            session = open_session(zcfg)
            return _supervise(scenario, session, names, n_ticks, clock, procs, logs, out_dir, rerun)
        finally:
            for p in procs.values():
                if p.poll() is None:
                    p.terminate()
            for p in procs.values():
                try:
                    p.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    p.kill()
            if session is not None:
                session.close()


class _Collector:
    """Ack subscriber: stores TickRecords by tick; never blocks the Zenoh session."""

    def __init__(self) -> None:
        self.cv = threading.Condition()
        self.by_tick: dict[int, dict[str, TickRecord]] = {}
        self.ready: set[str] = set()

    def on_ack(self, sample) -> None:  # type: ignore[no-untyped-def]
        rec = decode(bytes(sample.payload.to_bytes()), TickRecord)
        with self.cv:
            if rec.tick < 0:
                self.ready.add(rec.node)
            else:
                self.by_tick.setdefault(rec.tick, {})[rec.node] = rec
            self.cv.notify_all()


def _supervise(scenario, session, names, n_ticks, clock, procs, logs, out_dir, rerun) -> RunResult:  # type: ignore[no-untyped-def]
    robot = scenario.robot
    col = _Collector()
    sub = session.declare_subscriber(keys.ack_all(robot), col.on_ack)
    pub_ack = session.declare_publisher(keys.ack(robot, SUPERVISOR), express=True)
    pub_go = session.declare_publisher(keys.clock(robot))
    trace = TraceRecorder(names, clock.period_ns)
    sink = RerunSink(rerun, out_dir or Path("."))

    def check_alive() -> None:
        for n, p in procs.items():
            if p.poll() is not None:
                tail = logs[n].read_text(errors="replace")[-3000:]
                raise TransportError(f"node '{n}' exited with code {p.returncode}:\n{tail}")

    deadline = time.monotonic() + START_TIMEOUT_S
    with col.cv:
        while not set(names) <= col.ready:
            col.cv.wait(timeout=0.2)
            check_alive()
            if time.monotonic() > deadline:
                raise PeerTimeoutError(f"nodes not ready: {sorted(set(names) - col.ready)}")
    time.sleep(0.2)  # let late subscription declarations settle across the mesh
    from bus.messages import encode

    pub_go.put(encode(TickRecord(SUPERVISOR, -1, (), ())))
    t0 = time.perf_counter()
    for k in range(n_ticks):
        with col.cv:
            last = time.monotonic()
            while len(col.by_tick.get(k, {})) < len(names):
                col.cv.wait(timeout=0.5)
                if time.monotonic() - last > TICK_TIMEOUT_S:
                    missing = sorted(set(names) - set(col.by_tick.get(k, {})))
                    raise PeerTimeoutError(f"tick {k}: no ack from {missing}")
                if time.monotonic() - last > 1.0:
                    check_alive()
            recs = col.by_tick.pop(k)
        trace.add_tick(k, {n: (recs[n].names, recs[n].values) for n in names})
        pub_ack.put(encode(TickRecord(SUPERVISOR, k, (), ())))
        if (k + 1) % 500 == 0:
            sink.flush(trace)
    wall = time.perf_counter() - t0
    sink.flush(trace)
    sink.close()
    for p in procs.values():
        p.wait(timeout=30)
    sub.undeclare()
    return RunResult("multiprocess", scenario.seed, trace, n_ticks * clock.period_s, wall)
