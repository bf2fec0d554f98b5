"""Runtimes: they wire components and transports and own time."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from hil.config import SingleJointScenario
from hil.runtime.result import RunResult
from hil.telemetry import RerunMode


def run_scenario(
    scenario: SingleJointScenario,
    *,
    runtime: str = "inprocess",
    out_dir: Path | None = None,
    rerun: RerunMode = "none",
    can_interface: Literal["memory", "virtual"] = "memory",
) -> RunResult:
    """Run ``scenario`` in the named lockstep runtime (``inprocess`` or ``multiprocess``).

    ``can_interface``: the in-process CAN bus, ``memory`` (default) or ``virtual``; the
    multi-process runtime always uses ``hil_zenoh``.
    """
    if runtime == "inprocess":
        from hil.runtime.inprocess import run_inprocess

        return run_inprocess(scenario, out_dir=out_dir, rerun=rerun, can_interface=can_interface)
    from hil.runtime.multiprocess import run_multiprocess

    return run_multiprocess(scenario, out_dir=out_dir, rerun=rerun)


__all__ = ["RunResult", "run_scenario"]
