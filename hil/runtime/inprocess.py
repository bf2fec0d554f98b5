"""The in-process runtime: every node in one process, in one loop. Lockstep (the default):
deterministic, as fast as possible; real time (``clock: realtime``): the same loop paced to
the wall clock (:mod:`hil.runtime.realtime`).

The node graph is :func:`hil.runtime.topology.topology`'s, bound to memory ports and one
in-process CAN bus per bus: the ``memory`` bus by default (no copy per frame), or
python-can's own ``virtual`` bus with ``can_interface="virtual"`` — the trace is the same
either way (:mod:`hil.runtime.interfaces`: what a scenario may ask for). With an external
PC the ``gateway`` node takes the PC's place and carries every bus to outside programs over
``hil_zenoh`` (:mod:`hil.runtime.gateway`).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, Literal, TypeVar

import can

from bus.can.endpoint import CanEndpoint
from bus.can.transports import open_can_bus
from bus.clock import TickClock
from bus.config import ZenohConfig
from bus.messages import ImuFtSample, MotorVoltages, PlantSensors
from bus.zenoh.session import close_session, loopback_endpoint, open_session
from hil.can_log import open_capture
from hil.runtime import gateway as gw
from hil.runtime.components import make_controller, make_plant
from hil.runtime.faults import scenario_faults, wire_fuzzer
from hil.runtime.heap import frozen_heap
from hil.runtime.interfaces import inprocess_interface
from hil.runtime.nodes import BoardsNode, PcNode, PlantNode
from hil.runtime.ports import MemoryPort
from hil.runtime.realtime import Pacer, late_frames, summary, tighten_timer_slack
from hil.runtime.result import RunResult
from hil.runtime.timing import SINK_FLUSH_TICKS
from hil.runtime.topology import topology
from hil.telemetry import RerunMode, RerunSink
from hil.trace import TraceRecorder

InProcessCan = Literal["memory", "virtual"]
R = TypeVar("R")
TickHook = Callable[[str, Callable[..., Any]], Callable[..., Any]]
"""Wraps a node's ``tick`` (or the trace's ``add_rows``, name ``"trace"``): called once per
callable before the loop with ``(name, fn)``, returns what the loop calls instead."""


def run_inprocess(
    scenario: Any,
    *,
    out_dir: Path | None = None,
    rerun: RerunMode = "none",
    can_interface: InProcessCan | None = None,
    timings: dict[str, list[float]] | None = None,
    tick_hook: TickHook | None = None,
) -> RunResult:
    """Run ``scenario`` (any robot) for ``scenario.duration_s`` on its clock (lockstep or
    real time); returns the trace and timing. Node order of the trace: ``plant``,
    ``boards/<bus>`` (sorted), ``pc`` (or ``gateway``).

    ``can_interface``: ``memory`` or ``virtual`` (default: the scenario's, else ``memory``).
    ``timings``: if given, filled with each node's (and the trace's) wall time per tick, s.
    ``tick_hook``: if given, wraps each node's tick and the trace's ``add_rows`` (see
    :data:`TickHook`; e.g. :mod:`hil.profile`'s per-node instruction counts).
    """
    graph = topology(scenario)
    interface = inprocess_interface(graph.buses, can_interface)
    clock = TickClock(scenario.rates.control_hz)
    period = clock.period_ns
    ns = f"inprocess-{id(scenario)}-{time.monotonic_ns()}"
    sensors: MemoryPort[PlantSensors] = MemoryPort()
    imu_ft: MemoryPort[ImuFtSample] | None = MemoryPort() if "imu" in graph.ports else None
    volts: dict[str, MemoryPort[MotorVoltages]] = {b: MemoryPort() for b in graph.buses}
    opened: list[can.BusABC] = []
    outside_session = None
    board_nodes: list[BoardsNode] = []
    try:
        pc_eps: dict[str, CanEndpoint] = {}
        board_eps: dict[str, CanEndpoint] = {}
        for b, cfg in graph.buses.items():
            cfg = cfg.model_copy(update={"interface": interface})
            bus_b = open_can_bus(cfg, node=f"boards/{b}", namespace=ns, side="boards")
            bus_p = open_can_bus(cfg, node="pc", namespace=ns)
            opened += [bus_b, bus_p]
            board_eps[b] = CanEndpoint(bus_b, cfg, "boards", scenario.seed, period)
            pc_eps[b] = CanEndpoint(bus_p, cfg, "pc", scenario.seed, period)
            capture = open_capture(scenario, b)
            dies = scenario.faults.host_death_tick(b, period) if scenario.faults else None
            fuzz = wire_fuzzer(scenario, graph.hosts[b], "to_pc", period)
            node = BoardsNode(graph.hosts[b], sensors, volts[b], board_eps[b], capture, dies, fuzz)
            board_nodes.append(node)
        indices = {b: graph.joint_indices(b) for b in graph.buses}
        plant = PlantNode(make_plant(scenario), period, sensors, volts, indices, imu_ft)
        pc: PcNode | gw.GatewayNode
        if scenario.external_pc:
            ext = scenario.external
            endpoints = ext.listen or (loopback_endpoint(),)
            outside_session = open_session(ZenohConfig(listen=endpoints))
            outside = gw.open_outside(outside_session, scenario.robot, graph.buses, ext.socketcan)
            opened += outside.values()
            gw.announce(scenario.robot, endpoints, graph.buses, out_dir, ext.socketcan)
            gw.wait_for_controllers(outside, ext.wait_for_controller_s)
            pc = gw.GatewayNode(period, pc_eps, outside)
        else:
            faults = scenario_faults(scenario, graph.hosts, period)
            pc = PcNode(make_controller(scenario), period, pc_eps, imu_ft, faults)
        nodes: list[PlantNode | BoardsNode | PcNode | gw.GatewayNode] = [plant, *board_nodes, pc]
        assert [n.name for n in nodes] == graph.node_names
        hooks = [h for h in (tick_hook, timing_hook(timings) if timings is not None else None) if h]
        if scenario.clock == "realtime":
            result = _realtime_loop(scenario, clock, nodes, out_dir, rerun, hooks)
            result.extra["realtime"] = summary(
                result.extra.pop("pacer"), late_frames(board_eps, pc_eps)
            )
        else:
            result = _loop(scenario, clock, nodes, out_dir, rerun, hooks)
        pc_timings = getattr(getattr(pc, "pc", None), "timings", None)
        if pc_timings is not None:
            result.extra["pc_timings_ms"] = pc_timings
        return result
    finally:
        for node in board_nodes:
            node.close()
        for bus in opened:
            bus.shutdown()
        close_session(outside_session)


def timing_hook(timings: dict[str, list[float]]) -> TickHook:
    """A :data:`TickHook` appending the wall time of each call to ``timings[name]`` (s)."""
    clock = time.perf_counter

    def hook(name: str, fn: Callable[..., R]) -> Callable[..., R]:
        into = timings.setdefault(name, [])

        def timed(*args: Any) -> R:
            t0 = clock()
            out = fn(*args)
            into.append(clock() - t0)
            return out

        return timed

    return hook


def _loop(
    scenario: Any,
    clock: TickClock,
    nodes: Sequence[Any],
    out_dir: Path | None,
    rerun: RerunMode,
    hooks: Sequence[TickHook] = (),
) -> RunResult:
    trace = TraceRecorder([n.name for n in nodes], clock.period_ns)
    pc_timings = getattr(getattr(nodes[-1], "pc", None), "timings", None)
    sink = RerunSink(rerun, out_dir or Path("."), scenario=scenario, timings=pc_timings)
    n_ticks = clock.ticks_for(scenario.duration_s)
    ticks = [n.tick for n in nodes]
    add = trace.add_rows
    for hook in hooks:  # the first hook wraps innermost
        ticks = [hook(n.name, t) for t, n in zip(ticks, nodes, strict=True)]
        add = hook("trace", add)
    with frozen_heap():
        t0 = time.perf_counter()
        for k in range(n_ticks):
            add(k, [tick(k) for tick in ticks])
            if (k + 1) % SINK_FLUSH_TICKS == 0:
                sink.flush(trace)
        sink.flush(trace, final=True)
        trace.sha256  # noqa: B018 - the last chunk is hashed inside the timed run
        wall = time.perf_counter() - t0
    sink.close()
    result = RunResult("inprocess", scenario.seed, trace, n_ticks * clock.period_s, wall)
    if rerun != "none":
        result.extra["telemetry"] = sink.stats()
    return result


def _realtime_loop(
    scenario: Any,
    clock: TickClock,
    nodes: Sequence[Any],
    out_dir: Path | None,
    rerun: RerunMode,
    hooks: Sequence[TickHook] = (),
) -> RunResult:
    """:func:`_loop` paced to the wall clock by a :class:`~hil.runtime.realtime.Pacer`
    (its figures in ``extra["pacer"]``); the wall time is the pacer's."""
    trace = TraceRecorder([n.name for n in nodes], clock.period_ns)
    pc_timings = getattr(getattr(nodes[-1], "pc", None), "timings", None)
    sink = RerunSink(rerun, out_dir or Path("."), scenario=scenario, timings=pc_timings)
    n_ticks = clock.ticks_for(scenario.duration_s)
    ticks = [n.tick for n in nodes]
    add = trace.add_rows
    for hook in hooks:
        ticks = [hook(n.name, t) for t, n in zip(ticks, nodes, strict=True)]
        add = hook("trace", add)
    pacer = Pacer(clock.period_ns, n_ticks)
    tighten_timer_slack()
    with frozen_heap():
        for k in range(n_ticks):
            pacer.begin(k)
            add(k, [tick(k) for tick in ticks])
            if (k + 1) % SINK_FLUSH_TICKS == 0:
                sink.flush(trace)
        pacer.end()
    sink.flush(trace, final=True)
    sink.close()
    stats = pacer.stats()
    result = RunResult("inprocess", scenario.seed, trace, n_ticks * clock.period_s, stats["wall_s"])
    result.extra["pacer"] = stats
    if rerun != "none":
        result.extra["telemetry"] = sink.stats()
    return result


__all__ = ["TickHook", "run_inprocess", "timing_hook"]
