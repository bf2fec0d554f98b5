"""The in-process lockstep runtime: every node in one process, deterministic, fast."""

from __future__ import annotations

import time
from pathlib import Path



from bus.can_endpoint import CanEndpoint
from bus.can_transports import open_can_bus
from bus.clock import TickClock
from hil.config import SingleJointScenario
from hil.runtime.nodes import BoardsNode, PcNode, PlantNode
from hil.runtime.ports import MemoryPort
from hil.runtime.result import RunResult
from hil.telemetry import RerunMode, RerunSink
from hil.trace import TraceRecorder

CHUNK_TICKS = 500


def run_inprocess(
    scenario: SingleJointScenario,
    *,
    out_dir: Path | None = None,
    rerun: RerunMode = "none",
) -> RunResult:
    """Run ``scenario`` for ``scenario.duration_s`` in lockstep; returns the trace and timing."""
    clock = TickClock(scenario.rates.control_hz)
    bus_cfg = scenario.bus.model_copy(update={"interface": "virtual"})
    ns = f"inprocess-{id(scenario)}-{time.monotonic_ns()}"
    sensors, voltages = MemoryPort(), MemoryPort()
    bus_boards = open_can_bus(bus_cfg, node=f"boards/{bus_cfg.name}", namespace=ns)
    bus_pc = open_can_bus(bus_cfg, node="pc", namespace=ns)
    try:
        ep_boards = CanEndpoint(bus_boards, bus_cfg, "boards", scenario.seed, clock.period_ns)
        ep_pc = CanEndpoint(bus_pc, bus_cfg, "pc", scenario.seed, clock.period_ns)
        nodes = [
            PlantNode(scenario, sensors, voltages),
            BoardsNode(scenario, sensors, voltages, ep_boards),
            PcNode(scenario, ep_pc),
        ]
        return _loop(scenario, clock, nodes, out_dir, rerun)
    finally:
        for b in (bus_boards, bus_pc):
            b.shutdown()


def _loop(scenario, clock, nodes, out_dir, rerun) -> RunResult:  # type: ignore[no-untyped-def]
    trace = TraceRecorder([n.name for n in nodes], clock.period_ns)
    sink = RerunSink(rerun, out_dir or Path("."))
    n_ticks = clock.ticks_for(scenario.duration_s)
    t0 = time.perf_counter()
    for k in range(n_ticks):
        recs = {}
        for node in nodes:
            sig = node.tick(k)
            recs[node.name] = (tuple(sig), tuple(float(v) for v in sig.values()))
        trace.add_tick(k, recs)
        if (k + 1) % CHUNK_TICKS == 0:
            sink.flush(trace)
    wall = time.perf_counter() - t0
    sink.flush(trace)
    sink.close()
    return RunResult("inprocess", scenario.seed, trace, n_ticks * clock.period_s, wall)


__all__ = ["run_inprocess"]
