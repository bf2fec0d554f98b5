"""The in-process runtime gives the same trace over the ``memory`` and ``virtual`` CAN buses."""

from __future__ import annotations

import pytest

from bus.errors import ConfigError
from hil.config import CONFIG_DIR, load_scenario
from hil.runtime import run_scenario
from hil.runtime.inprocess import run_inprocess


def test_memory_and_virtual_can_give_the_same_trace() -> None:
    s = load_scenario(CONFIG_DIR / "single_joint.yaml", duration_s=0.3)
    timings: dict[str, list[float]] = {}
    memory = run_inprocess(s, timings=timings)
    virtual = run_scenario(s, can_interface="virtual")
    assert memory.trace.sha256 == virtual.trace.sha256
    assert memory.trace.names() == virtual.trace.names()
    # the timed loop measured every node and the trace at every tick
    assert set(timings) == {"plant", "boards/rig", "pc", "trace"}
    assert all(len(v) == len(memory.trace.ticks) for v in timings.values())


def test_other_can_interfaces_are_refused_in_process() -> None:
    s = load_scenario(CONFIG_DIR / "single_joint.yaml", duration_s=0.01)
    with pytest.raises(ConfigError, match="memory' or 'virtual"):
        run_inprocess(s, can_interface="hil_zenoh")  # type: ignore[arg-type]
