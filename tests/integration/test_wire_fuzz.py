"""10 s of the whole robot under wire fuzzing (``faults.fuzz``): every bus, both ways, one
frame per tick that its receiver must reject (unknown ids, every DBC id with a wrong length,
a bad ESTOP magic, NaN and out-of-range commands, classic STATUS halves on CAN FD, STATUS of
nodes on no board, bit flips of the tick's real frames' lengths), in lockstep and in real
time: no node stops, every rejected frame lands in the counter of its reason — exactly as
many as were injected for it — and the robot stands."""

from __future__ import annotations

from typing import Any

import pytest

from hil.body_metrics import fall
from hil.config import CONFIG_DIR, FaultsSection, FuzzSection, load_scenario
from hil.runtime import run_scenario
from hil.trace import TraceRecorder

DURATION_S = 10.0


def _injected(tr: TraceRecorder) -> dict[str, float]:
    """What the fuzzers injected, summed by receiver counter (``fuzz/<bus>/<dir>/<c>``)."""
    out: dict[str, float] = {}
    for n in tr.names():
        if n.startswith("fuzz/"):
            counter = n.split("/", 3)[3].replace(".", "/")
            out[counter] = out.get(counter, 0.0) + tr.last(n)
    return out


@pytest.mark.slow
@pytest.mark.parametrize("clock", ["lockstep", "realtime"])
def test_ten_seconds_of_fuzz_are_rejected_counted_by_reason_and_the_robot_stands(
    clock: str,
) -> None:
    s = load_scenario(CONFIG_DIR / "scenarios" / "stance.yaml", duration_s=DURATION_S, clock=clock)
    fuzz = FuzzSection(frames_per_tick=1, from_s=0.05, until_s=DURATION_S - 0.1)
    s = s.model_copy(update={"faults": FaultsSection(fuzz=fuzz)})
    r = run_scenario(s)
    tr = r.trace
    hz = s.rates.control_hz
    assert len(tr.ticks) == round(DURATION_S * hz)  # no node stopped
    injected = _injected(tr)
    boards = [b.joint_name for h in s.board_host_configs() for b in h.boards]
    reasons = {c.rsplit("/", 1)[1] for c in injected}
    assert reasons >= {"rejected_length", "rejected_nan", "rejected_range", "unknown_frames"}
    assert {"malformed_frames", "unknown_nodes"} <= reasons
    assert len(injected) == 3 * len(boards) + len(s.buses) + 2  # every receiver counter fed
    counted = {c: tr.last(c) for c in injected}
    assert counted == injected
    assert min(injected.values()) > 50 and sum(injected.values()) > 80_000
    fell, _ = fall(tr, s.fell_base_height_m)
    assert not fell
    z = tr.column("plant/base/position_z_m")
    assert abs(z[-1] - z[0]) < 0.02  # still standing where it started
    if clock == "realtime":
        rt: dict[str, Any] = r.extra["realtime"]
        assert rt["ticks"] == len(tr.ticks)
