"""Entry point of one node process of the multi-process runtime (also used by docker compose).

``python -m hil.runtime.node_main ROLE --scenario FILE.json --ticks N --listen EP --connect EP…``
ROLE is ``plant``, ``boards/<bus>`` or ``pc``; for a whole-body scenario (``"kind":
"whole_body"`` in the JSON) also ``boards`` (every board host in this one process, see
:mod:`hil.runtime.body_node_main`). A process runs one or more *parts*, each one trace node
with its own wait, tick and trace stream.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import threading
import time
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import NamedTuple

import msgspec
import zenoh

from bus import keys
from bus.can_endpoint import CanEndpoint
from bus.can_transports import open_can_bus
from bus.clock import TickClock
from bus.config import ZenohConfig
from bus.errors import PeerTimeoutError
from bus.messages import Ack, MotorVoltages, PlantSensors, decode, encode
from bus.zenoh_can import ZenohCanBus, shutdown_open_buses
from bus.zenoh_session import open_session
from hil.config import SingleJointScenario
from hil.runtime.multiprocess import (
    SUPERVISOR,
    SUPERVISOR_LAG_TICKS,
    TICK_TIMEOUT_S,
    Scenario,
    node_names,
)
from hil.runtime.nodes import BoardsNode, PcNode, PlantNode, Signals
from hil.runtime.ports import ZenohPort
from hil.runtime.trace_link import CHUNK_TICKS, ChunkWriter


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


def build_node(
    role: str, scenario: SingleJointScenario, session
) -> tuple[Node, Callable[[int], None]]:  # type: ignore[no-untyped-def]
    """The node's tick function and what it waits for before tick k (beyond its ports)."""
    robot = scenario.robot
    period = TickClock(scenario.rates.control_hz).period_ns
    names = node_names(scenario)
    boards_name = names[1]

    if role == "plant":
        sensors = ZenohPort(
            session, keys.plant_sensors(robot), PlantSensors, publish=True, subscribe=False
        )
        volts = ZenohPort(
            session, keys.plant_voltages(robot), MotorVoltages, publish=False, subscribe=True,
            peer=boards_name, timeout_s=TICK_TIMEOUT_S,
        )  # fmt: skip
        gate = SupervisorGate(session, robot, SUPERVISOR_LAG_TICKS)

        def pace(k: int) -> None:
            if k % CHUNK_TICKS == 0:
                gate.wait(k)

        return PlantNode(scenario, sensors, volts).tick, pace
    bus_cfg = scenario.bus.model_copy(update={"interface": "hil_zenoh"})
    bus = open_can_bus(
        bus_cfg, node=role.replace("/", "."), zenoh=session, robot=robot, polled=True
    )
    peer = "pc" if role == boards_name else boards_name.replace("/", ".")

    ep = CanEndpoint(bus, bus_cfg, "boards" if role == boards_name else "pc", scenario.seed, period)
    assert isinstance(bus, ZenohCanBus)
    bus.wait_for_nodes([peer], timeout_s=TICK_TIMEOUT_S)  # no batch may leave before its reader

    def wait_can(k: int) -> None:
        if k > 0:
            ep.wait_for([peer], k - 1, TICK_TIMEOUT_S)

    if role == boards_name:
        sensors = ZenohPort(
            session, keys.plant_sensors(robot), PlantSensors, publish=False, subscribe=True,
            peer="plant", timeout_s=TICK_TIMEOUT_S,
        )  # fmt: skip
        volts = ZenohPort(
            session, keys.plant_voltages(robot), MotorVoltages, publish=True, subscribe=False
        )
        return BoardsNode(scenario, sensors, volts, ep).tick, wait_can
    if role == "pc":
        return PcNode(scenario, ep).tick, wait_can
    raise SystemExit(f"unknown role {role!r}; expected one of {names}")


def build_parts(role: str, scenario: Scenario, session) -> list[Part]:  # type: ignore[no-untyped-def]
    """The trace nodes ``role`` runs, in trace order."""
    if scenario.kind == "whole_body":
        from hil.runtime.body_node_main import build_body_parts

        return build_body_parts(role, scenario, session)
    tick, wait = build_node(role, scenario, session)
    return [Part(role, wait, tick)]


def run_node(
    role: str,
    scenario: Scenario,
    ticks: int,
    *,
    listen: tuple[str, ...] = (),
    connect: tuple[str, ...] = (),
    stats_path: str | None = None,
) -> int:
    """Run one node of the multi-process lockstep until ``ticks`` are done (0 on success)."""
    zcfg = ZenohConfig(listen=listen, connect=connect, robot=scenario.robot)
    session = open_session(zcfg)
    robot = scenario.robot
    go = threading.Event()
    go_sub = session.declare_subscriber(keys.clock(robot), lambda s: go.set())
    ack = session.declare_publisher(  # trace chunks: never dropped
        keys.ack(robot, role.replace("/", ".")), congestion_control=zenoh.CongestionControl.BLOCK
    )
    parts = build_parts(role, scenario, session)
    while not go.wait(0.1):
        for p in parts:
            ack.put(encode(Ack(p.name, -1)))
    writers = [ChunkWriter(ack.put, p.name) for p in parts]
    steps = [(p.wait, p.tick, w.add) for p, w in zip(parts, writers, strict=True)]
    t0, cpu0, main0 = time.perf_counter(), time.process_time(), time.thread_time()
    for k in range(ticks):
        for wait, tick, add in steps:
            wait(k)
            names, values = tick(k)
            add(k, names, values)
    for w in writers:
        w.flush()
    if stats_path:
        stats = NodeStats(
            role,
            ticks,
            time.perf_counter() - t0,
            time.process_time() - cpu0,
            time.thread_time() - main0,
        )
        Path(stats_path).write_bytes(msgspec.json.encode(stats))
    time.sleep(0.2)  # let the last samples leave before the session closes
    shutdown_open_buses()  # before the session: no CAN callback into interpreter teardown
    go_sub.undeclare()
    session.close()
    return 0


def load_scenario_json(text: str) -> Scenario:
    """A scenario from its ``model_dump_json``, of the type its ``kind`` names."""
    if json.loads(text).get("kind") == "whole_body":
        from hil.body_scenario import BodyScenario

        return BodyScenario.model_validate_json(text)
    return SingleJointScenario.model_validate_json(text)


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
