"""Entry point of one node process of the multi-process runtime (also used by docker compose).

``python -m hil.runtime.node_main ROLE --scenario FILE.json --ticks N --listen EP --connect EP…``
ROLE is a process of :func:`hil.runtime.topology.topology` (``plant``, ``boards`` — every
board host in this one process —, ``pc``) or a single node's name (``boards/<bus>``). A
process runs one or more *parts* (:mod:`hil.runtime.node_parts`), each one trace node
with its own wait, tick and trace stream, wired to Zenoh ports and ``hil_zenoh`` CAN:

``plant``
    publishes ``plant/sensors`` (to every board host) and, where the robot has them, ``imu``
    (IMU + F/T, to the PC); reads ``plant/voltages/<bus>`` of tick k−1 from each board host.
``boards/<bus>``
    the board host of one bus; several in one process share one ``plant/sensors``
    subscriber, each keeps its own CAN endpoint, voltages key and trace stream.
``pc``
    sees the robot only through the CAN buses (and the ``imu`` key).
``gateway``
    an external PC's place (:mod:`hil.runtime.gateway`): the PC's CAN endpoints, and the
    outside ``hil_zenoh`` buses on a Zenoh session of their own (``pc.listen``).

Lockstep: tick k of a node waits for its peers' tick k−1 (the ports wait for their
message; the CAN endpoints for the peer's batch k−1). Real time: the plant's process is
the clock master, paced to the wall clock; the others tick on it and wait for nobody else
(:mod:`hil.runtime.node_realtime`). Either way a peer silent for ``deploy.peer_timeout_s``
fails the node naming it, and every change of a fault signal is printed as it happens
(:mod:`hil.runtime.fault_log`).
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
import threading
import time
import traceback
from pathlib import Path
from typing import Any, Literal

import msgspec
import zenoh

from bus import keys
from bus.clock import TickClock
from bus.config import ACL_ROLES, AclRole
from bus.messages import Ack, NodeFailed, encode
from bus.zenoh.can_bus import shutdown_open_buses
from bus.zenoh.security import check_router_enforces
from bus.zenoh.session import close_session, open_session
from hil.config import Scenario
from hil.runtime.fault_log import FaultLog, watched
from hil.runtime.heap import frozen_heap
from hil.runtime.node_parts import NodeSet, build_parts
from hil.runtime.node_realtime import run_driven, run_master
from hil.runtime.realtime import Pacer, tighten_timer_slack
from hil.runtime.timing import START_TIMEOUT_S
from hil.runtime.trace_link import BackgroundSender, ChunkWriter

ZenohMode = Literal["peer", "client"]


class NodeStats(msgspec.Struct, frozen=True):
    """One node process over its tick loop: wall time, CPU of all its threads (Zenoh's
    included) and of its main thread (the node's own work), seconds."""

    role: str
    ticks: int
    wall_s: float
    process_cpu_s: float
    main_thread_cpu_s: float
    realtime: dict[str, Any] | None = None  # real time: the loop's figures


def run_node(
    role: str,
    scenario: Scenario,
    ticks: int,
    *,
    listen: tuple[str, ...] = (),
    connect: tuple[str, ...] = (),
    stats_path: str | None = None,
    mode: ZenohMode = "peer",
) -> int:
    """Run one node of the multi-process runtime until ``ticks`` are done (0 on success).
    ``mode``: ``peer`` (a mesh) or ``client`` (through a router: ``connect`` names it)."""
    zcfg = scenario.zenoh.model_copy(
        update={"mode": mode, "listen": listen, "connect": connect, "role": acl_role(role)}
    )
    check_router_enforces(zcfg, f"node {role}")
    # a client waits for its router (a container may start before the router's)
    session = open_session(zcfg, connect_timeout_s=START_TIMEOUT_S if mode == "client" else None)
    robot = scenario.robot
    go = threading.Event()
    go_sub = session.declare_subscriber(keys.clock(robot), lambda s: go.set())
    ack = BackgroundSender(  # trace chunks and marks, in order, off the tick loop; never dropped
        session.declare_publisher(
            keys.ack(robot, role.replace("/", ".")),
            congestion_control=zenoh.CongestionControl.BLOCK,
        ).put
    )
    logs: list[FaultLog] = []
    try:
        nodes = build_parts(role, scenario, session)
        parts = nodes.parts
        while not go.wait(0.1):
            for p in parts:
                ack.put(encode(Ack(p.name, -1)))
        realtime, t0, cpu0, main0 = _tick_loop(scenario, nodes, ack, ticks, logs)
        if nodes.gate is not None:  # the plant: until its last ticks have reached everyone
            nodes.gate.drain(ticks)
    except Exception as e:  # the last word, for a supervisor on another host; then fail
        _last_word(ack, [(lg.node, lg.tick + 1) for lg in logs] or [(role, 0)], e)
        raise
    for close in nodes.closers:
        close()
    ack.close(START_TIMEOUT_S)  # the last chunks out before the session closes
    if realtime is not None:
        realtime.update(nodes.realtime_stats())
    if stats_path:
        stats = NodeStats(
            role,
            ticks,
            time.perf_counter() - t0,
            time.process_time() - cpu0,
            time.thread_time() - main0,
            realtime,
        )
        Path(stats_path).write_bytes(msgspec.json.encode(stats))
    time.sleep(0.2)  # let the last samples leave before the session closes
    shutdown_open_buses()  # before the session: no CAN callback into interpreter teardown
    go_sub.undeclare()
    close_session(nodes.outside_session)
    session.close()
    return 0


def _last_word(ack: BackgroundSender, where: list[tuple[str, int]], error: Exception) -> None:
    """Publish :class:`NodeFailed` for each ``(trace node, tick)``, at most 1 s: the chunks
    still queued get 0.3 s to leave first, then the last word goes out directly (a queued
    put may hang on a cut link, and a failing node must never hang)."""

    def send() -> None:
        with contextlib.suppress(Exception):  # a put that failed before: nothing to wait for
            ack.close(0.15)
        for name, k in where:
            ack.put_now(encode(NodeFailed(name, k, f"{type(error).__name__}: {error}")))
        time.sleep(0.2)  # let it leave before the process does

    t = threading.Thread(target=send, daemon=True)
    t.start()
    t.join(1.0)


def _tick_loop(scenario: Scenario, nodes: NodeSet, ack: Any, ticks: int, logs: list[FaultLog]):  # type: ignore[no-untyped-def]
    """Every tick of the node's parts (lockstep, the real-time clock master, or driven);
    ``logs`` gets each part's :class:`FaultLog`. Returns the real-time figures (None in
    lockstep) and the wall, process and main-thread clocks at the loop's start."""
    writers = [ChunkWriter(ack.put, p.name) for p in nodes.parts]
    period = TickClock(scenario.rates.control_hz).period_ns
    logs += [FaultLog(p.name, period, tuple(scenario.buses)) for p in nodes.parts]
    steps = [
        (p.wait, p.tick, watched(w.add, lg))
        for p, w, lg in zip(nodes.parts, writers, logs, strict=True)
    ]

    replays = nodes.replays if scenario.clock == "realtime" else []

    def mark() -> None:
        """While waiting: the rows so far, a progress mark after them on the same key, and
        (the real-time clock master) its last tick again (:class:`ReplayPort`)."""
        for w in writers:
            w.flush()
            ack.put(encode(Ack(w.node, w.sent)))
        for replay in replays:
            replay()

    if nodes.gate is not None:
        nodes.gate.mark = mark
    realtime: dict[str, Any] | None = None
    with frozen_heap():
        t0, cpu0, main0 = time.perf_counter(), time.process_time(), time.thread_time()
        if scenario.clock == "lockstep":
            for k in range(ticks):
                for wait, tick, add in steps:
                    wait(k)
                    names, values = tick(k)
                    add(k, names, values)
        elif nodes.newest is None:  # the clock master
            tighten_timer_slack()
            pacer = Pacer(period, ticks)
            run_master(steps, ticks, pacer)
            realtime = pacer.stats()
        else:
            realtime = run_driven(steps, ticks, nodes.newest, nodes.timeout_s, mark)
        for w in writers:
            w.flush()
    return realtime, t0, cpu0, main0


def acl_role(role: str) -> AclRole | None:
    """The access-control role of a node process (``boards/<bus>`` is ``boards``; an external
    PC's ``gateway`` holds the PC's CAN endpoints: ``pc``); None for a role that is none of
    them (:func:`~hil.runtime.node_parts.build_parts` refuses it)."""
    base = role.split("/", 1)[0]
    if base == "gateway":
        return "pc"
    return base if base in ACL_ROLES else None  # type: ignore[return-value]


def load_scenario_json(text: str) -> Scenario:
    """A scenario from its ``model_dump_json`` (what the supervisor hands every node)."""
    return Scenario.model_validate_json(text)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="hil-node", description=__doc__)
    ap.add_argument("role")
    ap.add_argument("--scenario", required=True)
    ap.add_argument("--ticks", type=int, required=True)
    ap.add_argument("--listen", action="append", default=[])
    ap.add_argument("--connect", action="append", default=[])
    ap.add_argument("--mode", choices=["peer", "client"], default="peer")
    ap.add_argument("--stats", help="write this node's timing (JSON) to this file at the end")
    a = ap.parse_args(argv)
    with open(a.scenario) as f:
        scenario = load_scenario_json(f.read())
    return run_node(
        a.role,
        scenario,
        a.ticks,
        listen=tuple(a.listen),
        connect=tuple(a.connect),
        stats_path=a.stats,
        mode=a.mode,
    )


def _main_exiting_at_once() -> None:
    """``main``; on an error print it and leave at once: closing the Zenoh session at exit
    waits for peers, and the peer that made this node fail may be the one not answering."""
    try:
        code = main()
    except Exception:
        traceback.print_exc()
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(1)
    raise SystemExit(code)


if __name__ == "__main__":
    _main_exiting_at_once()
