"""Runtimes: they wire components and transports and own time."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

from bus.errors import ConfigError
from hil.config import ClockMode, Scenario, clock_problem, load_scenario
from hil.runtime.result import RunResult
from hil.telemetry import RerunMode

RUNTIMES = ("inprocess", "multiprocess")


def with_clock(scenario: Scenario, clock: ClockMode | None) -> Scenario:
    """``scenario`` on ``clock`` (None: its own, default lockstep); ConfigError if its PC
    cannot run on it (an external PC needs real time)."""
    if clock is not None and clock != scenario.clock:
        scenario = scenario.model_copy(update={"clock": clock})
    problem = clock_problem(scenario.pc.controller, scenario.clock)
    if problem:
        raise ConfigError(f"scenario {scenario.name!r}: {problem}")
    return scenario


def run_scenario(
    scenario: Scenario,
    *,
    runtime: str = "inprocess",
    out_dir: Path | None = None,
    rerun: RerunMode = "none",
    can_interface: Literal["memory", "virtual"] | None = None,
    clock: ClockMode | None = None,
) -> RunResult:
    """Run ``scenario`` (any robot) in the named runtime (``inprocess`` or ``multiprocess``)
    on ``clock`` (``lockstep`` or ``realtime``; None: the scenario's ``clock``, default
    lockstep).

    ``can_interface``: the in-process CAN bus, ``memory`` (default) or ``virtual``; the
    multi-process runtime always uses ``hil_zenoh`` (:mod:`hil.runtime.interfaces`).
    """
    if runtime not in RUNTIMES:
        raise ConfigError(f"runtime must be one of {list(RUNTIMES)}, got {runtime!r}")
    scenario = with_clock(scenario, clock)
    if runtime == "inprocess":
        from hil.runtime.inprocess import run_inprocess

        return run_inprocess(scenario, out_dir=out_dir, rerun=rerun, can_interface=can_interface)
    if can_interface is not None:
        raise ConfigError(
            f"can_interface {can_interface!r} is for the in-process runtime; the multi-process "
            "runtime carries every bus on hil_zenoh"
        )
    from hil.runtime.multiprocess import run_multiprocess

    return run_multiprocess(scenario, out_dir=out_dir, rerun=rerun)


def scenario_metrics(result: RunResult, scenario: Scenario) -> dict[str, Any]:
    """``metrics.json`` of a run: :meth:`RunResult.metrics` for the joint controller and an
    external PC, :func:`hil.body_metrics.body_run_metrics` for the whole body."""
    if scenario.pc.controller != "whole_body":
        return result.metrics()
    from hil.body_metrics import body_run_metrics

    return body_run_metrics(result, scenario)


def run_file(
    path: str | Path,
    out_dir: Path,
    *,
    runtime: str = "inprocess",
    rerun: RerunMode = "none",
    can_interface: Literal["memory", "virtual"] | None = None,
    clock: ClockMode | None = None,
    **overrides: Any,
) -> dict[str, Any]:
    """Load, run and measure one scenario file; writes ``out_dir/metrics.json`` and returns
    what it wrote (see :func:`scenario_metrics`)."""
    scenario = load_scenario(path, **({"clock": clock} if clock else {}), **overrides)
    result = run_scenario(
        scenario, runtime=runtime, out_dir=out_dir, rerun=rerun, can_interface=can_interface
    )
    return result.write(out_dir, scenario_metrics(result, scenario))


__all__ = [
    "RunResult",
    "load_scenario",
    "run_file",
    "run_scenario",
    "scenario_metrics",
    "with_clock",
]
