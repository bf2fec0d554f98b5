"""Runtimes: they wire components and transports and own time."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

from bus.errors import ConfigError
from hil.config import SingleJointScenario
from hil.runtime.result import RunResult
from hil.telemetry import RerunMode

if TYPE_CHECKING:
    from hil.body_scenario import BodyScenario

RUNTIMES = ("inprocess", "multiprocess")


def run_scenario(
    scenario: SingleJointScenario | BodyScenario,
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


def load_any_scenario(path: str | Path, **overrides: Any) -> SingleJointScenario | BodyScenario:
    """Load a scenario file of either kind, by its ``kind:`` (after ``extends``; none:
    ``single_joint``). ``overrides`` (e.g. ``duration_s``, ``seed``) replace top-level
    fields before validation. Every problem is a ConfigError naming the file and field."""
    from hil.body_scenario import load_body_scenario, read_with_extends
    from hil.config import load_scenario

    p = Path(path)
    data = read_with_extends(p)
    kind = data.get("kind", "single_joint")
    if kind == "whole_body":
        data.update(overrides)
        return load_body_scenario(p, data=data)
    if kind == "single_joint":
        return load_scenario(p, **overrides)
    raise ConfigError(f"{p}: kind: expected 'single_joint' or 'whole_body', got {kind!r}")


def scenario_metrics(
    result: RunResult, scenario: SingleJointScenario | BodyScenario
) -> dict[str, Any]:
    """``metrics.json`` of a run: :meth:`RunResult.metrics` for a single joint,
    :func:`hil.body_metrics.body_run_metrics` for the whole body."""
    if isinstance(scenario, SingleJointScenario):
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
    scenario = load_any_scenario(path, **overrides)
    result = run_scenario(
        scenario, runtime=runtime, out_dir=out_dir, rerun=rerun, can_interface=can_interface
    )
    return result.write(out_dir, scenario_metrics(result, scenario))


__all__ = [
    "RunResult",
    "load_any_scenario",
    "run_file",
    "run_scenario",
    "scenario_metrics",
]
