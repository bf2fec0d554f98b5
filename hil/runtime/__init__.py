"""Runtimes: they wire components and transports and own time."""

from __future__ import annotations

from pathlib import Path

from hil.config import SingleJointScenario
from hil.runtime.result import RunResult
from hil.telemetry import RerunMode


def run_scenario(
    scenario: SingleJointScenario,
    *,
    runtime: str = "inprocess",
    out_dir: Path | None = None,
    rerun: RerunMode = "none",
) -> RunResult:
    """Run ``scenario`` in the named lockstep runtime (``inprocess`` or ``multiprocess``)."""
    if runtime == "inprocess":
        from hil.runtime.inprocess import run_inprocess

        return run_inprocess(scenario, out_dir=out_dir, rerun=rerun)
    from hil.runtime.multiprocess import run_multiprocess

    return run_multiprocess(scenario, out_dir=out_dir, rerun=rerun)


__all__ = ["RunResult", "run_scenario"]
