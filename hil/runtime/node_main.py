"""Entry point of one node process of the multi-process runtime (also used by docker compose).

``python -m hil.runtime.node_main ROLE --scenario FILE.json --ticks N --listen EP --connect EP…``
ROLE is ``plant``, ``boards/<bus>`` or ``pc``.
"""

from __future__ import annotations

import argparse
import threading
import time
from collections.abc import Callable, Mapping

from bus.can_endpoint import CanEndpoint
from bus.can_transports import open_can_bus
from bus.clock import TickClock
from bus.config import ZenohConfig
from bus.errors import PeerTimeoutError
from bus.messages import MotorVoltages, PlantSensors, TickRecord, decode, encode
from bus import keys
from bus.zenoh_session import open_session
from hil.config import SingleJointScenario
from hil.runtime.multiprocess import SUPERVISOR, SUPERVISOR_LAG_TICKS, TICK_TIMEOUT_S, node_names
from hil.runtime.nodes import BoardsNode, PcNode, PlantNode
from hil.runtime.ports import ZenohPort


class AckWaiter:
    """The plant's side of the lockstep: waits until every node has acked tick k−1."""

    def __init__(self, session, robot: str, nodes: list[str]) -> None:  # type: ignore[no-untyped-def]
        self.cv = threading.Condition()
        self.last = {n: -1 for n in nodes}
        self.sub = session.declare_subscriber(keys.ack_all(robot), self._on)

    def _on(self, sample) -> None:  # type: ignore[no-untyped-def]
        rec = decode(bytes(sample.payload.to_bytes()), TickRecord)
        with self.cv:
            if rec.node in self.last and rec.tick > self.last[rec.node]:
                self.last[rec.node] = rec.tick
                self.cv.notify_all()

    def wait(self, k: int) -> None:
        def done() -> bool:
            return all(
                t >= (k - SUPERVISOR_LAG_TICKS if n == SUPERVISOR else k - 1)
                for n, t in self.last.items()
            )

        with self.cv:
            if not self.cv.wait_for(done, timeout=TICK_TIMEOUT_S):
                late = [n for n, t in self.last.items() if t < k - 1]
                raise PeerTimeoutError(f"plant at tick {k}: no ack of tick {k - 1} from {late}")


def build_node(role: str, scenario: SingleJointScenario, session) -> tuple[object, Callable[[int], None]]:  # type: ignore[no-untyped-def]
    robot = scenario.robot
    period = TickClock(scenario.rates.control_hz).period_ns
    names = node_names(scenario)
    boards_name = names[1]

    def nowait(k: int) -> None:
        return None

    if role == "plant":
        sensors = ZenohPort(session, keys.plant_sensors(robot), PlantSensors, publish=True, subscribe=False)
        volts = ZenohPort(
            session, keys.plant_voltages(robot), MotorVoltages, publish=False, subscribe=True,
            peer=boards_name, timeout_s=TICK_TIMEOUT_S,
        )  # fmt: skip
        waiter = AckWaiter(session, robot, [n for n in names if n != "plant"] + [SUPERVISOR])
        return PlantNode(scenario, sensors, volts), lambda k: waiter.wait(k) if k > 0 else None
    bus_cfg = scenario.bus.model_copy(update={"interface": "hil_zenoh"})
    bus = open_can_bus(bus_cfg, node=role.replace("/", "."), zenoh=session, robot=robot)
    peer = "pc" if role == boards_name else boards_name.replace("/", ".")

    ep = CanEndpoint(bus, bus_cfg, "boards" if role == boards_name else "pc", scenario.seed, period)
    bus.wait_for_nodes([peer], timeout_s=TICK_TIMEOUT_S)  # no batch may leave before its reader

    def wait_can(k: int) -> None:
        if k > 0:
            ep.wait_for([peer], k - 1, TICK_TIMEOUT_S)

    if role == boards_name:
        sensors = ZenohPort(
            session, keys.plant_sensors(robot), PlantSensors, publish=False, subscribe=True,
            peer="plant", timeout_s=TICK_TIMEOUT_S,
        )  # fmt: skip
        volts = ZenohPort(session, keys.plant_voltages(robot), MotorVoltages, publish=True, subscribe=False)
        return BoardsNode(scenario, sensors, volts, ep), wait_can
    if role == "pc":
        return PcNode(scenario, ep), wait_can
    raise SystemExit(f"unknown role {role!r}; expected one of {names}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="hil-node", description=__doc__)
    ap.add_argument("role")
    ap.add_argument("--scenario", required=True)
    ap.add_argument("--ticks", type=int, required=True)
    ap.add_argument("--listen", action="append", default=[])
    ap.add_argument("--connect", action="append", default=[])
    a = ap.parse_args(argv)
    with open(a.scenario) as f:
        scenario = SingleJointScenario.model_validate_json(f.read())
    zcfg = ZenohConfig(listen=tuple(a.listen), connect=tuple(a.connect), robot=scenario.robot)
    session = open_session(zcfg)
    robot = scenario.robot
    go = threading.Event()
    go_sub = session.declare_subscriber(keys.clock(robot), lambda s: go.set())
    ack = session.declare_publisher(keys.ack(robot, a.role.replace("/", ".")), express=True)
    node, wait = build_node(a.role, scenario, session)
    while not go.wait(0.1):
        ack.put(encode(TickRecord(a.role, -1, (), ())))
    tick: Callable[[int], Mapping[str, float]] = node.tick  # type: ignore[attr-defined]
    for k in range(a.ticks):
        wait(k)
        sig = tick(k)
        ack.put(encode(TickRecord(a.role, k, tuple(sig), tuple(float(v) for v in sig.values()))))
    time.sleep(0.2)  # let the last samples leave before the session closes
    go_sub.undeclare()
    session.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
