"""The whole-body PC integrates over the time that passed: a real-time PC that fell behind
skips ticks, and its estimators must see every millisecond it missed."""

from __future__ import annotations

from typing import Any

import pytest

from bus.messages import PcInputs
from hil.config import CONFIG_DIR, load_scenario
from hil.runtime.components import make_controller

MS = 1_000_000


class _Spy:
    """An estimator that records the ``dt_s`` of every step, then steps the real one."""

    def __init__(self, inner: Any) -> None:
        self.inner, self.dts = inner, []

    def step(self, inputs: Any) -> Any:
        self.dts.append(inputs.dt_s)
        return self.inner.step(inputs)

    def __getattr__(self, name: str) -> Any:  # counters and the rest: the real one's
        return getattr(self.inner, name)


def test_estimators_integrate_over_skipped_ticks() -> None:
    pc = make_controller(load_scenario(CONFIG_DIR / "scenarios" / "stance.yaml"))
    spies = {name: _Spy(est) for name, est in pc.estimators.items()}
    pc.estimators = spies
    for t in (0, 1, 2, 5, 6, 8):  # lockstep, then 3 ms and 2 ms gaps
        pc.step(t * MS, PcInputs())
    for spy in spies.values():
        assert spy.dts == pytest.approx([1e-3, 1e-3, 1e-3, 3e-3, 1e-3, 2e-3], abs=1e-15)
        assert spy.dts[1] == pc.dt_s  # one tick: exactly the clock's period (lockstep bits)
