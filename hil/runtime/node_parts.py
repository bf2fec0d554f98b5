"""The parts of one node process of the multi-process runtime, built from the topology:
each part is one trace node wired to Zenoh ports and ``hil_zenoh`` CAN, with its wait (the
lockstep: its peers' tick k−1) and its tick (see :mod:`hil.runtime.node_main`).

In real time the subscribed ports are read as they are (:class:`~hil.runtime.ports.
LatestPort`), the CAN endpoints wait for no batch, the plant announces each finished tick on
``tick`` and the other processes tick on it (:mod:`hil.runtime.node_realtime`).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, NamedTuple

from bus import keys
from bus.can.endpoint import CanEndpoint, Role
from bus.can.transports import open_can_bus
from bus.clock import TickClock
from bus.config import ZenohConfig
from bus.errors import PeerTimeoutError
from bus.messages import Ack, PlantSensors, decode
from bus.zenoh.can_bus import ZenohCanBus
from bus.zenoh.session import open_session, wait_until_matched
from hil.can_log import open_capture
from hil.config import Scenario
from hil.runtime import gateway as gw
from hil.runtime.components import make_controller, make_plant
from hil.runtime.faults import scenario_faults, wire_fuzzer
from hil.runtime.interfaces import check_multiprocess
from hil.runtime.multiprocess import SUPERVISOR
from hil.runtime.nodes import BoardsNode, PcNode, PlantNode, Signals
from hil.runtime.outside_can import PythonCanOutside
from hil.runtime.ports import LatestPort, Port, ReplayPort, SharedPort, ZenohPort
from hil.runtime.timing import (
    MARK_PERIOD_S,
    START_TIMEOUT_S,
    SUPERVISOR_LAG_TICKS,
    TICK_TIMEOUT_S,
    TRACE_CHUNK_TICKS,
)
from hil.runtime.topology import PortSpec, Topology, topology


class SupervisorGate:
    """The plant's pacing: it may run at most ``lag`` ticks ahead of the hashed trace, and
    waits at most ``timeout_s`` for the supervisor to catch up (then fails naming it).

    While it waits it calls ``mark()`` every ``MARK_PERIOD_S`` (the node process sends a
    progress mark after its chunks: in real time the supervisor fills in the chunks lost
    on the way, e.g. in a router restart, instead of waiting for them forever)."""

    def __init__(  # type: ignore[no-untyped-def]
        self, session, robot: str, lag: int, timeout_s: float = TICK_TIMEOUT_S
    ) -> None:
        self.cv = threading.Condition()
        self.done = 0
        self.lag = lag
        self.timeout_s = timeout_s
        self.mark: Callable[[], None] = lambda: None
        self.sub = session.declare_subscriber(keys.ack(robot, SUPERVISOR), self._on)

    def _on(self, sample) -> None:  # type: ignore[no-untyped-def]
        ack = decode(sample.payload.to_bytes(), Ack)
        with self.cv:
            self.done = max(self.done, ack.tick)
            self.cv.notify_all()

    def _error(self, k: int) -> PeerTimeoutError:
        return PeerTimeoutError(
            f"plant at tick {k}: the supervisor has hashed only {self.done} ticks, no ack "
            f"for {self.timeout_s:g} s: it waits for a node's trace, or is gone"
        )

    def _wait_for(self, cond: Callable[[], bool], k: int) -> None:
        deadline = time.monotonic() + self.timeout_s
        with self.cv:
            while not self.cv.wait_for(cond, timeout=MARK_PERIOD_S):
                if time.monotonic() > deadline:
                    raise self._error(k)
                self.mark()

    def wait(self, k: int) -> None:
        self._wait_for(lambda: self.done >= k - self.lag, k)

    def drain(self, ticks: int) -> None:
        """After the last tick: wait until the supervisor has hashed all ``ticks`` (in real
        time the plant may be ahead of what has reached the others: closing the session
        at once would drop its last ticks on the way), failing when no ack came for
        ``timeout_s``."""
        self.mark()
        while self.done < ticks:
            self._wait_for(self._moved(self.done), ticks)

    def _moved(self, seen: int) -> Callable[[], bool]:
        return lambda: self.done > seen


Node = Callable[[int], Signals]


class Part(NamedTuple):
    """One trace node run by a node process: before tick k ``wait(k)`` (beyond its ports),
    then ``tick(k)`` gives its logged signals."""

    name: str
    wait: Callable[[int], None]
    tick: Node


def _publisher(session: Any, spec: PortSpec) -> ZenohPort[Any]:
    port: ZenohPort[Any] = ZenohPort(session, spec.key, spec.message, publish=True, subscribe=False)
    # declarations travel asynchronously: a sample put before the reader's subscription
    # has reached this session is lost (the supervisor's go comes only after every ready)
    assert port._pub is not None
    try:  # part of start-up: the readers may still be importing
        wait_until_matched(port._pub, timeout_s=START_TIMEOUT_S)
    except PeerTimeoutError as e:
        raise PeerTimeoutError(f"{e} (its readers: {', '.join(spec.consumers)})") from e
    return port


def _subscriber(
    session: Any, spec: PortSpec, period_ns: int | None = None, timeout_s: float = TICK_TIMEOUT_S
) -> ZenohPort[Any]:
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
        timeout_s=timeout_s,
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
    timeout_s: float = TICK_TIMEOUT_S
    endpoints: dict[str, dict[str, CanEndpoint]] = field(default_factory=dict)
    ports: dict[str, ZenohPort[Any]] = field(default_factory=dict)
    outside_session: Any = None
    closers: list[Callable[[], None]] = field(default_factory=list)  # at the end of the run
    gate: SupervisorGate | None = None  # the plant's: drained after the last tick
    replays: list[Callable[[], None]] = field(default_factory=list)  # real time, while gated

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
    timeout = scenario.deploy.peer_timeout_s
    out = NodeSet([], timeout_s=timeout)

    def endpoint(bus: str, side: Role) -> CanEndpoint:
        can = open_can_bus(cfgs[bus], _can_node(side, bus), session, robot, polled=True, side=side)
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
                    ep.wait_for(peer, k - 1, timeout)

        return wait_can

    def reader(name: str) -> Port[Any]:
        """A subscribed port: waited for (lockstep) or read as it is (real time)."""
        port = _subscriber(session, graph.ports[name], period if realtime else None, timeout)
        out.ports[name] = port
        return LatestPort(port) if realtime else port

    imu = graph.ports.get("imu")
    sensors_in: Port[PlantSensors] | None = None
    for spec in specs:
        if spec.kind == "plant":
            sensors = ReplayPort(_publisher(session, graph.ports["sensors"]))
            imu_ft = ReplayPort(_publisher(session, imu)) if imu is not None else None
            out.replays += [p.replay for p in (sensors, imu_ft) if p is not None]
            volts = {b: reader(f"voltages/{b}") for b in graph.buses}
            indices = {b: graph.joint_indices(b) for b in graph.buses}
            plant = PlantNode(make_plant(scenario), period, sensors, volts, indices, imu_ft)
            gate = SupervisorGate(session, robot, SUPERVISOR_LAG_TICKS, timeout)
            out.gate = gate

            def pace(k: int, gate: SupervisorGate = gate) -> None:
                if k % TRACE_CHUNK_TICKS == 0:
                    gate.wait(k)

            tick: Node = plant.tick
            if "tick" in graph.ports:  # real time: announce every finished tick
                announce = ReplayPort(_publisher(session, graph.ports["tick"]))
                out.replays.append(announce.replay)
                tick = _announcing(plant.tick, announce)
            out.parts.append(Part(spec.name, pace, tick))
        elif spec.kind == "boards":
            assert spec.bus is not None
            if sensors_in is None:  # one subscriber for every host of this process
                sensors_in = SharedPort(reader("sensors"))
                out.newest = out.ports["sensors"].wait_newer
            volt_out = _publisher(session, graph.ports[f"voltages/{spec.bus}"])
            ep = endpoint(spec.bus, "boards")
            capture = open_capture(scenario, spec.bus)
            fs = scenario.faults
            dies = fs.host_death_tick(spec.bus, period) if fs else None
            host = graph.hosts[spec.bus]
            fuzz = wire_fuzzer(scenario, host, "to_pc", period)
            node = BoardsNode(host, sensors_in, volt_out, ep, capture, dies, fuzz)
            out.closers.append(node.close)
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
                outside = gw.open_outside(out.outside_session, robot, graph.buses, ext.socketcan)
                out.closers += [
                    b.shutdown for b in outside.values() if isinstance(b, PythonCanOutside)
                ]
                gw.wait_for_controllers(outside, ext.wait_for_controller_s)
                gate_node = gw.GatewayNode(period, eps, outside)
                out.parts.append(Part(spec.name, waiter(eps, "pc"), gate_node.tick))
                continue
            faults = scenario_faults(scenario, graph.hosts, period)
            pc = PcNode(make_controller(scenario), period, eps, imu_in, faults)
            out.parts.append(Part(spec.name, waiter(eps, "pc"), pc.tick))
    return out


def _announcing(tick: Node, port: Port[Any]) -> Node:
    """``tick``, then the tick's number on ``port`` (the clock master in real time)."""

    def announced(k: int) -> Signals:
        signals = tick(k)
        port.put(k, Ack("plant", k))
        return signals

    return announced


__all__ = ["Node", "NodeSet", "Part", "SupervisorGate", "build_parts"]
