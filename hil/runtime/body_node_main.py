"""The node processes of the whole-body robot in the multi-process lockstep runtime.

Built by :func:`hil.runtime.node_main.build_parts` for a ``whole_body`` scenario, around the
same node classes as in-process (:mod:`hil.runtime.body_nodes`), with Zenoh ports and
``hil_zenoh`` CAN instead of memory ports and memory CAN. Roles:

``plant``
    publishes ``plant/sensors`` (to every board host) and ``imu`` (IMU + F/T, to the PC);
    reads ``plant/voltages/<bus>`` of tick k−1 from each board host.
``boards/<bus>``
    the board host of one bus, alone in its process.
``boards``
    every board host in one process (buses sorted by name, stepped one after the other);
    each host keeps its own CAN endpoint on its own bus, its own voltages key and its own
    trace stream ``boards/<bus>``; the hosts share one subscriber of ``plant/sensors``.
``pc``
    sees the robot only through the five CAN buses and the ``imu`` key.

Lockstep as for the single-joint bench: tick k of a node waits for its peers' tick k−1 (the
ports wait for their message; the CAN endpoints for the peer's batch k−1).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar

from bus import keys
from bus.can_endpoint import CanEndpoint, Role
from bus.can_transports import open_can_bus
from bus.clock import TickClock
from bus.messages import ImuFtSample, MotorVoltages, PlantSensors
from bus.zenoh_can import ZenohCanBus
from bus.zenoh_session import wait_until_matched
from hil.body_scenario import BodyScenario
from hil.runtime.body_multiprocess import BOARDS_GROUP, body_node_names
from hil.runtime.body_nodes import BodyBoardsNode, BodyPcNode, BodyPlantNode
from hil.runtime.multiprocess import SUPERVISOR_LAG_TICKS, TICK_TIMEOUT_S
from hil.runtime.node_main import Part, SupervisorGate
from hil.runtime.ports import Port, SharedPort, ZenohPort
from hil.runtime.trace_link import CHUNK_TICKS

M = TypeVar("M")


def _publisher(session: Any, key: str, type_: type[M]) -> ZenohPort[M]:
    port: ZenohPort[M] = ZenohPort(session, key, type_, publish=True, subscribe=False)
    # declarations travel asynchronously: a sample put before the reader's subscription
    # has reached this session is lost (the supervisor's go comes only after every ready)
    assert port._pub is not None
    wait_until_matched(port._pub, timeout_s=TICK_TIMEOUT_S)
    return port


def _subscriber(session: Any, key: str, type_: type[M], peer: str) -> ZenohPort[M]:
    return ZenohPort(
        session, key, type_, publish=False, subscribe=True, peer=peer, timeout_s=TICK_TIMEOUT_S
    )


def _can_node(side: Role, bus: str) -> str:
    """The sender name on a bus: ``pc`` or ``boards.<bus>``."""
    return "pc" if side == "pc" else f"boards.{bus}"


def _other(side: Role) -> Role:
    return "boards" if side == "pc" else "pc"


def build_body_parts(role: str, scenario: BodyScenario, session: Any) -> list[Part]:
    """The trace nodes of ``role`` (see the module doc), wired to Zenoh and ``hil_zenoh``."""
    robot = scenario.robot
    period = TickClock(scenario.rates.control_hz).period_ns
    hosts = {h.bus: h for h in scenario.board_host_configs()}
    buses = sorted(hosts)
    cfgs = {
        b: c.model_copy(update={"interface": "hil_zenoh"})
        for b, c in scenario.bus_configs().items()
    }

    if role == "plant":
        sensors = _publisher(session, keys.plant_sensors(robot), PlantSensors)
        imu_ft = _publisher(session, keys.imu(robot), ImuFtSample)
        volts: dict[str, Port[MotorVoltages]] = {
            b: _subscriber(session, keys.plant_voltages_bus(robot, b), MotorVoltages, f"boards/{b}")
            for b in buses
        }
        indices = {b: tuple(bc.joint_index for bc in hosts[b].boards) for b in buses}
        plant = BodyPlantNode(scenario, sensors, imu_ft, volts, indices)
        gate = SupervisorGate(session, robot, SUPERVISOR_LAG_TICKS)

        def pace(k: int) -> None:
            if k % CHUNK_TICKS == 0:
                gate.wait(k)

        return [Part("plant", pace, plant.tick)]

    def endpoint(bus: str, side: Role) -> CanEndpoint:
        can = open_can_bus(
            cfgs[bus], node=_can_node(side, bus), zenoh=session, robot=robot, polled=True
        )
        assert isinstance(can, ZenohCanBus)
        # no batch may leave before its reader's subscription has arrived
        can.wait_for_nodes([_can_node(_other(side), bus)], timeout_s=TICK_TIMEOUT_S)
        return CanEndpoint(can, cfgs[bus], side, scenario.seed, period)

    def waiter(eps: dict[str, CanEndpoint], side: Role) -> Callable[[int], None]:
        """Before tick k: the peer's CAN batch k−1 on every bus of ``eps``."""
        peers = [(ep, [_can_node(_other(side), b)]) for b, ep in eps.items()]

        def wait_can(k: int) -> None:
            if k > 0:
                for ep, peer in peers:
                    ep.wait_for(peer, k - 1, TICK_TIMEOUT_S)

        return wait_can

    if role == "pc":
        imu_in = _subscriber(session, keys.imu(robot), ImuFtSample, "plant")
        eps = {b: endpoint(b, "pc") for b in buses}
        pc = BodyPcNode(scenario, imu_in, eps)
        return [Part("pc", waiter(eps, "pc"), pc.tick)]

    if role == BOARDS_GROUP:
        mine = buses
    elif role.startswith("boards/") and role.removeprefix("boards/") in hosts:
        mine = [role.removeprefix("boards/")]
    else:
        known = ["plant", BOARDS_GROUP, *body_node_names(scenario)]
        raise SystemExit(f"unknown role {role!r}; expected one of {known}")
    sensors_in: Port[PlantSensors] = SharedPort(
        _subscriber(session, keys.plant_sensors(robot), PlantSensors, "plant")
    )
    parts = []
    for b in mine:
        out = _publisher(session, keys.plant_voltages_bus(robot, b), MotorVoltages)
        ep = endpoint(b, "boards")
        node = BodyBoardsNode(hosts[b], sensors_in, out, ep)
        parts.append(Part(node.name, waiter({b: ep}, "boards"), node.tick))
    return parts
