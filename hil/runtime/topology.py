"""The node graph of a run, declared once: nodes, their typed ports, the CAN buses, and which
OS process hosts which node. Every runtime binds this one graph to its transports (memory
ports and the memory CAN bus in-process; Zenoh keys and ``hil_zenoh`` across processes).

For every robot (the single-joint rig is a robot with one joint on one bus):

* nodes, in trace order: ``plant``, one ``boards/<bus>`` per CAN bus (buses sorted by name),
  ``pc`` — or, when the PC is an outside program (``pc.controller: external``), ``gateway``:
  the emulator's end of the PC link, which carries each bus to and from the outside
  (:mod:`hil.runtime.gateway`);
* ports: ``sensors`` (plant → every board host: the joint sensors of all joints, each host
  reads its own), ``voltages/<bus>`` (the host of ``<bus>`` → plant: its joints' voltages),
  and, where the robot has an IMU or F/T sensors and the PC is the project's, ``imu``
  (plant → PC, not CAN); in real time also ``tick`` (plant → PC or gateway: the clock
  master's finished ticks, which the PC's process ticks on; :mod:`hil.runtime.realtime`; the
  in-process runtime, one loop, has no use for it);
* CAN: each bus joins its board host and the PC (or the gateway);
* processes (the default of the multi-process runtime): ``plant``, ``boards`` (every board
  host in one process), ``pc`` (or ``gateway``). A process role is also any single node's
  name, so ``boards/<bus>`` runs one host alone.

At tick ``k`` every node consumes what the others produced at tick ``k − 1``: one barrier per
tick for the whole graph (ARCHITECTURE.md §3); in real time nobody waits for a peer's
batch, each node takes what has arrived by its tick.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Literal, Protocol

from boards.config import BoardHostConfig
from bus import keys
from bus.config import CanBusConfig
from bus.errors import ConfigError
from bus.messages import Ack, ImuFtSample, MotorVoltages, PlantSensors

NodeKind = Literal["plant", "boards", "pc", "gateway"]
BOARDS_GROUP = "boards"
"""The process role that hosts every board host of the robot."""


class GraphScenario(Protocol):
    """What the topology needs of a scenario (both scenario schemas provide it)."""

    @property
    def robot(self) -> str: ...

    @property
    def plant_to_pc(self) -> bool: ...

    @property
    def external_pc(self) -> bool: ...

    @property
    def clock(self) -> str: ...

    def bus_configs(self) -> dict[str, CanBusConfig]: ...

    def board_host_configs(self) -> list[BoardHostConfig]: ...


@dataclass(frozen=True)
class NodeSpec:
    """One node: its trace name, what it is, and its CAN bus (board hosts only)."""

    name: str
    kind: NodeKind
    bus: str | None = None


@dataclass(frozen=True)
class PortSpec:
    """One typed port: a message type from one producer to its consumers, on a Zenoh key."""

    name: str
    key: str
    message: type
    producer: str
    consumers: tuple[str, ...]


@dataclass(frozen=True)
class Topology:
    robot: str
    nodes: tuple[NodeSpec, ...]
    ports: Mapping[str, PortSpec]
    buses: Mapping[str, CanBusConfig]
    hosts: Mapping[str, BoardHostConfig]
    processes: Mapping[str, tuple[str, ...]]

    @property
    def node_names(self) -> list[str]:
        """The trace order of the nodes (the same in every runtime)."""
        return [n.name for n in self.nodes]

    @property
    def bus_names(self) -> tuple[str, ...]:
        return tuple(self.buses)

    def joint_indices(self, bus: str) -> tuple[int, ...]:
        """The plant joints driven by the board host of ``bus``."""
        return tuple(b.joint_index for b in self.hosts[bus].boards)

    def node(self, name: str) -> NodeSpec:
        for n in self.nodes:
            if n.name == name:
                return n
        raise ConfigError(f"no node {name!r} in this robot's graph; nodes: {self.node_names}")

    def nodes_of(self, role: str) -> tuple[NodeSpec, ...]:
        """The nodes an OS process of ``role`` hosts: a default process's, or one node's."""
        if role in self.processes:
            return tuple(self.node(n) for n in self.processes[role])
        if role in self.node_names:
            return (self.node(role),)
        raise ConfigError(
            f"unknown node role {role!r}; expected one of {[*self.processes, *self.node_names]}"
        )

    def process_roles(self, boards: str = "grouped") -> list[str]:
        """The OS processes of a run: ``plant``, the board hosts (``grouped``: one
        ``boards`` process; ``per_bus``: one ``boards/<bus>`` each), ``pc`` or ``gateway``."""
        if boards == "grouped":
            return list(self.processes)
        return [n.name for n in self.nodes]

    def check_roles(self, roles: Sequence[str]) -> None:
        """Refuse a set of process roles that does not host every node exactly once."""
        hosted = [n.name for r in roles for n in self.nodes_of(r)]
        missing = [n for n in self.node_names if n not in hosted]
        twice = sorted({n for n in hosted if hosted.count(n) > 1})
        if missing or twice:
            raise ConfigError(
                f"process roles {list(roles)} must host every node once: "
                f"missing {missing}, twice {twice}"
            )


def topology(scenario: GraphScenario) -> Topology:
    """The node graph of ``scenario`` (see the module doc)."""
    robot = scenario.robot
    buses = dict(sorted(scenario.bus_configs().items()))
    hosts = {h.bus: h for h in scenario.board_host_configs()}
    if set(hosts) != set(buses):
        raise ConfigError(
            f"every CAN bus needs one board host: buses {sorted(buses)}, hosts {sorted(hosts)}"
        )
    boards = tuple(NodeSpec(f"boards/{b}", "boards", b) for b in buses)
    pc = NodeSpec("gateway", "gateway") if scenario.external_pc else NodeSpec("pc", "pc")
    nodes = (NodeSpec("plant", "plant"), *boards, pc)
    ports = [
        PortSpec(
            "sensors",
            keys.plant_sensors(robot),
            PlantSensors,
            "plant",
            tuple(n.name for n in boards),
        )
    ]
    ports += [
        PortSpec(
            f"voltages/{n.bus}",
            keys.plant_voltages_bus(robot, str(n.bus)),
            MotorVoltages,
            n.name,
            ("plant",),
        )
        for n in boards
    ]
    if scenario.plant_to_pc:
        ports.append(PortSpec("imu", keys.imu(robot), ImuFtSample, "plant", (pc.name,)))
    if scenario.clock == "realtime":
        ports.append(PortSpec("tick", keys.tick(robot), Ack, "plant", (pc.name,)))
    processes = {
        "plant": ("plant",),
        BOARDS_GROUP: tuple(n.name for n in boards),
        pc.name: (pc.name,),
    }
    return Topology(robot, nodes, {p.name: p for p in ports}, buses, hosts, processes)


__all__ = ["BOARDS_GROUP", "NodeSpec", "PortSpec", "Topology", "topology"]
