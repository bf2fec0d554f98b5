"""Runtimes: they wire components and transports and own time."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

from bus.errors import ConfigError
from hil.config import Scenario, load_scenario
from hil.runtime.result import RunResult
from hil.telemetry import RerunMode

RUNTIMES = ("inprocess", "multiprocess")


def run_scenario(
    scenario: Scenario,
    *,
    runtime: str = "inprocess",
    out_dir: Path | None = None,
    rerun: RerunMode = "none",
    can_interface: Literal["memory", "virtual"] = "memory",
) -> RunResult:
    """Run ``scenario`` (any robot) in the named lockstep runtime (``inprocess`` or
    ``multiprocess``).

    ``can_interface``: the in-process CAN bus, ``memory`` (default) or ``virtual``; the
    multi-process runtime always uses ``hil_zenoh``.
    """
    if runtime not in RUNTIMES:
        raise ConfigError(f"runtime must be one of {list(RUNTIMES)}, got {runtime!r}")
    if runtime == "inprocess":
        from hil.runtime.inprocess import run_inprocess

        return run_inprocess(scenario, out_dir=out_dir, rerun=rerun, can_interface=can_interface)
    from hil.runtime.multiprocess import run_multiprocess

    return run_multiprocess(scenario, out_dir=out_dir, rerun=rerun)


def scenario_metrics(result: RunResult, scenario: Scenario) -> dict[str, Any]:
    """``metrics.json`` of a run: :meth:`RunResult.metrics` for the joint controller,
    with :func:`hil.body_metrics.body_run_metrics` for the whole body."""
    if scenario.pc.controller == "joint":
        return result.metrics()
    from hil.body_metrics import body_run_metrics

    return body_run_metrics(result, scenario)


def run_file(
    path: str | Path,
    out_dir: Path,
    *,
    runtime: str = "inprocess",
    rerun: RerunMode = "none",
    can_interface: Literal["memory", "virtual"] = "memory",
    **overrides: Any,
) -> dict[str, Any]:
    """Load, run and measure one scenario file; writes ``out_dir/metrics.json`` and returns
    what it wrote (see :func:`scenario_metrics`)."""
    scenario = load_scenario(path, **overrides)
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
]
