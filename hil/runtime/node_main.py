"""Entry point of one node process of the multi-process runtime (also used by docker compose).

``python -m hil.runtime.node_main ROLE --scenario FILE.json --ticks N --listen EP --connect EP…``
ROLE is a process of :func:`hil.runtime.topology.topology` (``plant``, ``boards`` — every
board host in this one process —, ``pc``) or a single node's name (``boards/<bus>``). A
process runs one or more *parts*, each one trace node with its own wait, tick and trace
stream, wired to Zenoh ports and ``hil_zenoh`` CAN:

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
(:mod:`hil.runtime.node_realtime`).
"""

from __future__ import annotations

import argparse
import os
import sys
import threading
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple, TypeVar

import msgspec
import zenoh

from bus import keys
from bus.can.endpoint import CanEndpoint, Role
from bus.can.transports import open_can_bus
from bus.clock import TickClock
from bus.config import ZenohConfig
from bus.errors import PeerTimeoutError
from bus.messages import Ack, PlantSensors, decode, encode
from bus.zenoh.can_bus import ZenohCanBus, shutdown_open_buses
from bus.zenoh.session import close_session, open_session, wait_until_matched
from hil.config import Scenario
from hil.runtime import gateway as gw
from hil.runtime.components import make_controller, make_plant
from hil.runtime.heap import frozen_heap
from hil.runtime.interfaces import check_multiprocess
from hil.runtime.multiprocess import SUPERVISOR
from hil.runtime.node_realtime import run_driven, run_master
from hil.runtime.nodes import BoardsNode, PcNode, PlantNode, Signals
from hil.runtime.ports import LatestPort, Port, SharedPort, ZenohPort
from hil.runtime.realtime import Pacer, tighten_timer_slack
from hil.runtime.timing import SUPERVISOR_LAG_TICKS, TICK_TIMEOUT_S, TRACE_CHUNK_TICKS
from hil.runtime.topology import PortSpec, Topology, topology
from hil.runtime.trace_link import ChunkWriter

M = TypeVar("M")


class SupervisorGate:
    """The plant's pacing: it may run at most ``lag`` ticks ahead of the hashed trace."""

    def __init__(self, session, robot: str, lag: int) -> None:  # type: ignore[no-untyped-def]
        self.cv = threading.Condition()
        self.done = 0
        self.lag = lag
        self.sub = session.declare_subscriber(keys.ack(robot, SUPERVISOR), self._on)

    def _on(self, sample) -> None:  # type: ignore[no-untyped-def]
        ack = decode(sample.payload.to_bytes(), Ack)
        with self.cv:
            self.done = max(self.done, ack.tick)
            self.cv.notify_all()

    def wait(self, k: int) -> None:
        with self.cv:
            if not self.cv.wait_for(lambda: self.done >= k - self.lag, timeout=TICK_TIMEOUT_S):
                raise PeerTimeoutError(
                    f"plant at tick {k}: the supervisor has hashed only {self.done} ticks"
                )


Node = Callable[[int], Signals]


class Part(NamedTuple):
    """One trace node run by a node process: before tick k ``wait(k)`` (beyond its ports),
    then ``tick(k)`` gives its logged signals."""

    name: str
    wait: Callable[[int], None]
    tick: Node


class NodeStats(msgspec.Struct, frozen=True):
    """One node process over its tick loop: wall time, CPU of all its threads (Zenoh's
    included) and of its main thread (the node's own work), seconds."""

    role: str
    ticks: int
    wall_s: float
    process_cpu_s: float
    main_thread_cpu_s: float
    realtime: dict[str, Any] | None = None  # real time: the loop's figures


def _publisher(session: Any, spec: PortSpec) -> ZenohPort[Any]:
    port: ZenohPort[Any] = ZenohPort(session, spec.key, spec.message, publish=True, subscribe=False)
    # declarations travel asynchronously: a sample put before the reader's subscription
    # has reached this session is lost (the supervisor's go comes only after every ready)
    assert port._pub is not None
    wait_until_matched(port._pub, timeout_s=TICK_TIMEOUT_S)
    return port


def _subscriber(session: Any, spec: PortSpec, period_ns: int | None = None) -> ZenohPort[Any]:
    """A subscribed port. Its messages' tick: ``seq`` (lockstep: one message per tick), or
    with ``period_ns`` (real time, where a node may skip ticks) ``t_ns // period_ns``; the
    clock master's announcements carry their tick."""
    if spec.message is Ack:
        tick_of: Callable[[Any], int] = lambda m: m.tick  # noqa: E731
    elif period_ns is not None:
        tick_of = lambda m: m.t_ns // period_ns  # noqa: E731
    else:
        tick_of = lambda m: m.seq  # noqa: E731
    return ZenohPort(
        session,
        spec.key,
        spec.message,
        publish=False,
        subscribe=True,
        peer=spec.producer,
        timeout_s=TICK_TIMEOUT_S,
        tick_of=tick_of,
    )


def _can_node(side: Role, bus: str) -> str:
    """The sender name on a bus: ``pc`` or ``boards.<bus>``."""
    return "pc" if side == "pc" else f"boards.{bus}"


def _other(side: Role) -> Role:
    return "boards" if side == "pc" else "pc"


@dataclass
class NodeSet:
    """What a node process runs: its parts, and in real time what drives them (``newest``:
    the clock master's newest finished tick, None for the master itself), its CAN
    endpoints by side (for the late frames) and its subscribed ports (for their counts)."""

    parts: list[Part]
    newest: Callable[[int, float], int] | None = None
    endpoints: dict[str, dict[str, CanEndpoint]] = field(default_factory=dict)
    ports: dict[str, ZenohPort[Any]] = field(default_factory=dict)
    outside_session: Any = None

    def realtime_stats(self) -> dict[str, Any]:
        """Late frames per side and bus, and the ports' stale/late counts."""
        out: dict[str, Any] = {
            "late_frames": {
                side: {b: int(ep.model.late_arrivals) for b, ep in eps.items()}
                for side, eps in self.endpoints.items()
            }
        }
        out["ports"] = {n: {"stale": p.stale, "late": p.late} for n, p in self.ports.items()}
        return out


def build_parts(role: str, scenario: Scenario, session: Any) -> NodeSet:
    """The trace nodes ``role`` runs, in trace order (see the module doc)."""
    graph: Topology = topology(scenario)
    specs = graph.nodes_of(role)  # a ConfigError for an unknown role
    robot = scenario.robot
    realtime = scenario.clock == "realtime"
    period = TickClock(scenario.rates.control_hz).period_ns
    check_multiprocess(graph.buses)
    cfgs = {b: c.model_copy(update={"interface": "hil_zenoh"}) for b, c in graph.buses.items()}
    out = NodeSet([])

    def endpoint(bus: str, side: Role) -> CanEndpoint:
        can = open_can_bus(
            cfgs[bus], node=_can_node(side, bus), zenoh=session, robot=robot, polled=True
        )
        assert isinstance(can, ZenohCanBus)
        # no batch may leave before its reader's subscription has arrived
        can.wait_for_nodes([_can_node(_other(side), bus)], timeout_s=TICK_TIMEOUT_S)
        ep = CanEndpoint(can, cfgs[bus], side, scenario.seed, period)
        out.endpoints.setdefault(side, {})[bus] = ep
        return ep

    def waiter(eps: dict[str, CanEndpoint], side: Role) -> Callable[[int], None]:
        """Before tick k: the peer's CAN batch k−1 on every bus of ``eps`` (lockstep)."""
        peers = [(ep, [_can_node(_other(side), b)]) for b, ep in eps.items()]

        def wait_can(k: int) -> None:
            if k > 0 and not realtime:
                for ep, peer in peers:
                    ep.wait_for(peer, k - 1, TICK_TIMEOUT_S)

        return wait_can

    def reader(name: str) -> Port[Any]:
        """A subscribed port: waited for (lockstep) or read as it is (real time)."""
        port = _subscriber(session, graph.ports[name], period if realtime else None)
        out.ports[name] = port
        return LatestPort(port) if realtime else port

    imu = graph.ports.get("imu")
    sensors_in: Port[PlantSensors] | None = None
    for spec in specs:
        if spec.kind == "plant":
            sensors = _publisher(session, graph.ports["sensors"])
            imu_ft = _publisher(session, imu) if imu is not None else None
            volts = {b: reader(f"voltages/{b}") for b in graph.buses}
            indices = {b: graph.joint_indices(b) for b in graph.buses}
            plant = PlantNode(make_plant(scenario), period, sensors, volts, indices, imu_ft)
            gate = SupervisorGate(session, robot, SUPERVISOR_LAG_TICKS)

            def pace(k: int, gate: SupervisorGate = gate) -> None:
                if k % TRACE_CHUNK_TICKS == 0:
                    gate.wait(k)

            tick: Node = plant.tick
            if "tick" in graph.ports:  # real time: announce every finished tick
                tick = _announcing(plant.tick, _publisher(session, graph.ports["tick"]))
            out.parts.append(Part(spec.name, pace, tick))
        elif spec.kind == "boards":
            assert spec.bus is not None
            if sensors_in is None:  # one subscriber for every host of this process
                sensors_in = SharedPort(reader("sensors"))
                out.newest = out.ports["sensors"].wait_newer
            volt_out = _publisher(session, graph.ports[f"voltages/{spec.bus}"])
            ep = endpoint(spec.bus, "boards")
            node = BoardsNode(graph.hosts[spec.bus], sensors_in, volt_out, ep)
            out.parts.append(Part(spec.name, waiter({spec.bus: ep}, "boards"), node.tick))
        else:
            imu_in = reader("imu") if imu is not None else None
            if realtime:
                reader("tick")
                out.newest = out.ports["tick"].wait_newer
            eps = {b: endpoint(b, "pc") for b in graph.buses}
            if spec.kind == "gateway":
                ext = scenario.external
                out.outside_session = open_session(ZenohConfig(listen=ext.listen))
                outside = gw.open_outside(out.outside_session, robot, graph.buses)
                gw.wait_for_controllers(outside, ext.wait_for_controller_s)
                gate_node = gw.GatewayNode(period, eps, outside)
                out.parts.append(Part(spec.name, waiter(eps, "pc"), gate_node.tick))
                continue
            pc = PcNode(make_controller(scenario), period, eps, imu_in)
            out.parts.append(Part(spec.name, waiter(eps, "pc"), pc.tick))
    return out


def _announcing(tick: Node, port: ZenohPort[Any]) -> Node:
    """``tick``, then the tick's number on ``port`` (the clock master in real time)."""

    def announced(k: int) -> Signals:
        signals = tick(k)
        port.put(k, Ack("plant", k))
        return signals

    return announced


def run_node(
    role: str,
    scenario: Scenario,
    ticks: int,
    *,
    listen: tuple[str, ...] = (),
    connect: tuple[str, ...] = (),
    stats_path: str | None = None,
) -> int:
    """Run one node of the multi-process runtime until ``ticks`` are done (0 on success)."""
    zcfg = ZenohConfig(listen=listen, connect=connect, robot=scenario.robot)
    session = open_session(zcfg)
    robot = scenario.robot
    go = threading.Event()
    go_sub = session.declare_subscriber(keys.clock(robot), lambda s: go.set())
    ack = session.declare_publisher(  # trace chunks: never dropped
        keys.ack(robot, role.replace("/", ".")), congestion_control=zenoh.CongestionControl.BLOCK
    )
    nodes = build_parts(role, scenario, session)
    parts = nodes.parts
    while not go.wait(0.1):
        for p in parts:
            ack.put(encode(Ack(p.name, -1)))
    writers = [ChunkWriter(ack.put, p.name) for p in parts]
    steps = [(p.wait, p.tick, w.add) for p, w in zip(parts, writers, strict=True)]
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
            pacer = Pacer(TickClock(scenario.rates.control_hz).period_ns, ticks)
            run_master(steps, ticks, pacer)
            realtime = pacer.stats()
        else:
            realtime = run_driven(steps, ticks, nodes.newest)
        for w in writers:
            w.flush()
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
