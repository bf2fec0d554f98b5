"""The whole-body robot in the in-process lockstep runtime: plant, five board hosts, the PC.

Node order of the trace: ``plant``, ``boards/<bus>`` (buses sorted by name), ``pc`` — the
same as the multi-process runtime's.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from bus.can_endpoint import CanEndpoint
from bus.can_transports import open_can_bus
from bus.clock import TickClock
from bus.errors import ConfigError
from bus.messages import ImuFtSample, MotorVoltages, PlantSensors
from hil.body_scenario import BodyScenario
from hil.runtime.body_nodes import BodyBoardsNode, BodyPcNode, BodyPlantNode
from hil.runtime.inprocess import InProcessCan, TickHook, _loop
from hil.runtime.ports import MemoryPort
from hil.runtime.result import RunResult
from hil.telemetry import RerunMode


def body_node_names(scenario: BodyScenario) -> list[str]:
    return ["plant", *(f"boards/{b}" for b in sorted(scenario.buses)), "pc"]


def run_body_inprocess(
    scenario: BodyScenario,
    *,
    out_dir: Path | None = None,
    rerun: RerunMode = "none",
    can_interface: InProcessCan = "memory",
    timings: dict[str, list[float]] | None = None,
    tick_hook: TickHook | None = None,
) -> RunResult:
    """Run the whole-body ``scenario`` in lockstep; ``timings`` and ``tick_hook`` as in
    :func:`hil.runtime.inprocess.run_inprocess`."""
    if can_interface not in ("memory", "virtual"):
        raise ConfigError(f"in-process CAN must be 'memory' or 'virtual', got {can_interface!r}")
    clock = TickClock(scenario.rates.control_hz)
    ns = f"body-{id(scenario)}-{time.monotonic_ns()}"
    sensors: MemoryPort[PlantSensors] = MemoryPort()
    imu_ft: MemoryPort[ImuFtSample] = MemoryPort()
    hosts = {h.bus: h for h in scenario.board_host_configs()}
    buses = sorted(hosts)
    volts: dict[str, MemoryPort[MotorVoltages]] = {b: MemoryPort() for b in buses}
    opened: list[Any] = []
    try:
        pc_eps: dict[str, CanEndpoint] = {}
        board_nodes = []
        for b, cfg in sorted(scenario.bus_configs().items()):
            cfg = cfg.model_copy(update={"interface": can_interface})
            bus_b = open_can_bus(cfg, node=f"boards/{b}", namespace=ns)
            bus_p = open_can_bus(cfg, node="pc", namespace=ns)
            opened += [bus_b, bus_p]
            ep_b = CanEndpoint(bus_b, cfg, "boards", scenario.seed, clock.period_ns)
            pc_eps[b] = CanEndpoint(bus_p, cfg, "pc", scenario.seed, clock.period_ns)
            board_nodes.append(BodyBoardsNode(hosts[b], sensors, volts[b], ep_b))
        indices = {b: tuple(bc.joint_index for bc in hosts[b].boards) for b in buses}
        plant = BodyPlantNode(scenario, sensors, imu_ft, volts, indices)
        pc = BodyPcNode(scenario, imu_ft, pc_eps)
        nodes = [plant, *board_nodes, pc]
        result = _loop(scenario, clock, nodes, out_dir, rerun, timings, tick_hook)
        result.extra["pc_timings_ms"] = pc.pc.timings
        return result
    finally:
        for bus in opened:
            bus.shutdown()
