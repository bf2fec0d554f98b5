"""The in-process lockstep runtime: every node in one process, deterministic, fast.

CAN runs over the ``memory`` bus by default (no copy per frame); ``can_interface="virtual"``
selects python-can's own in-process bus instead — the trace is the same either way.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, Literal, TypeVar

from bus.can_endpoint import CanEndpoint
from bus.can_transports import open_can_bus
from bus.clock import TickClock
from bus.errors import ConfigError
from bus.messages import MotorVoltages, PlantSensors
from hil.config import SingleJointScenario
from hil.runtime.nodes import BoardsNode, PcNode, PlantNode
from hil.runtime.ports import MemoryPort
from hil.runtime.result import RunResult
from hil.telemetry import RerunMode, RerunSink, telemetry_selection
from hil.trace import TraceRecorder

CHUNK_TICKS = 500
InProcessCan = Literal["memory", "virtual"]
R = TypeVar("R")
#: Wraps a node's ``tick`` (or the trace's ``add_rows``, name ``"trace"``): called once per
#: callable before the loop with ``(name, fn)``, returns what the loop calls instead.
TickHook = Callable[[str, Callable[..., Any]], Callable[..., Any]]


def run_inprocess(
    scenario: SingleJointScenario,
    *,
    out_dir: Path | None = None,
    rerun: RerunMode = "none",
    can_interface: InProcessCan = "memory",
    timings: dict[str, list[float]] | None = None,
    tick_hook: TickHook | None = None,
) -> RunResult:
    """Run ``scenario`` for ``scenario.duration_s`` in lockstep; returns the trace and timing.

    ``timings``: if given, filled with each node's (and the trace's) wall time per tick, s.
    ``tick_hook``: if given, wraps each node's tick and the trace's ``add_rows`` (see
    :data:`TickHook`; e.g. :mod:`hil.profile`'s per-node instruction counts).
    """
    if can_interface not in ("memory", "virtual"):
        raise ConfigError(f"in-process CAN must be 'memory' or 'virtual', got {can_interface!r}")
    clock = TickClock(scenario.rates.control_hz)
    bus_cfg = scenario.bus.model_copy(update={"interface": can_interface})
    ns = f"inprocess-{id(scenario)}-{time.monotonic_ns()}"
    sensors: MemoryPort[PlantSensors] = MemoryPort()
    voltages: MemoryPort[MotorVoltages] = MemoryPort()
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
        return _loop(scenario, clock, nodes, out_dir, rerun, timings, tick_hook)
    finally:
        for b in (bus_boards, bus_pc):
            b.shutdown()


def _timed(fn: Callable[..., R], into: list[float]) -> Callable[..., R]:
    """``fn``, appending the wall time of each call to ``into`` (s)."""
    clock = time.perf_counter

    def timed(*args: Any) -> R:
        t0 = clock()
        out = fn(*args)
        into.append(clock() - t0)
        return out

    return timed


def _loop(scenario, clock, nodes, out_dir, rerun, timings, tick_hook=None) -> RunResult:  # type: ignore[no-untyped-def]
    trace = TraceRecorder([n.name for n in nodes], clock.period_ns)
    sink = RerunSink(rerun, out_dir or Path("."), select=telemetry_selection(scenario))
    n_ticks = clock.ticks_for(scenario.duration_s)
    ticks = [n.tick for n in nodes]
    add = trace.add_rows
    if tick_hook is not None:
        ticks = [tick_hook(n.name, t) for t, n in zip(ticks, nodes, strict=True)]
        add = tick_hook("trace", add)
    if timings is not None:
        ticks = [
            _timed(t, timings.setdefault(n.name, [])) for t, n in zip(ticks, nodes, strict=True)
        ]
        add = _timed(add, timings.setdefault("trace", []))
    t0 = time.perf_counter()
    for k in range(n_ticks):
        add(k, [tick(k) for tick in ticks])
        if (k + 1) % CHUNK_TICKS == 0:
            sink.flush(trace)
    sink.flush(trace)
    trace.sha256  # noqa: B018 - the last chunk is hashed inside the timed run
    wall = time.perf_counter() - t0
    sink.close()
    return RunResult("inprocess", scenario.seed, trace, n_ticks * clock.period_s, wall)


__all__ = ["TickHook", "run_inprocess"]
