"""The real-time pacer on a simulated wall clock: deadlines, misses, the run-late policy (no
burst after an overrun), jitter and the achieved rate, exactly."""

from __future__ import annotations

import numpy as np
import pytest

from hil.runtime.realtime import Pacer, late_frames, summary

P = 1_000_000  # ns


class FakeClock:
    """A wall clock that moves only when the loop sleeps (plus ``overshoot`` ns per sleep,
    as an OS waking a thread late) or works (:meth:`work`)."""

    def __init__(self, overshoot: int = 0) -> None:
        self.t = 5_000_000_000
        self.overshoot = overshoot
        self.starts: list[int] = []

    def now(self) -> int:
        return self.t

    def sleep(self, s: float) -> None:
        self.t += round(s * 1e9) + self.overshoot

    def work(self, ns: int) -> None:
        self.t += ns


def _run(clock: FakeClock, works: list[int]) -> Pacer:
    pacer = Pacer(P, len(works), now_ns=clock.now, sleep=clock.sleep)
    for k, w in enumerate(works):
        pacer.begin(k)
        clock.starts.append(clock.t)
        clock.work(w)
    pacer.end()
    return pacer


def test_a_loop_that_keeps_up_runs_at_the_control_rate_without_misses() -> None:
    clock = FakeClock(overshoot=40_000)
    s = _run(clock, [300_000] * 1000).stats()
    assert s["ticks"] == 1000 and s["deadline_misses"] == 0 and s["slip_s"] == 0
    assert s["achieved_rate_hz"] == pytest.approx(1000.0)
    assert s["jitter_us"]["p50"] == pytest.approx(40.0)  # every sleep woke 40 µs late
    assert s["jitter_us"]["max"] == pytest.approx(40.0)
    assert np.all(np.diff(clock.starts) >= P - 40_000)


def test_an_overrunning_loop_misses_every_deadline_and_runs_late_without_bursting() -> None:
    """1.5 periods of work per tick: every tick misses, the schedule re-anchors each time,
    simulated time slips 0.5 P per tick, the loop runs at 2/3 of the rate."""
    clock = FakeClock()
    s = _run(clock, [1_500_000] * 300).stats()
    assert s["deadline_misses"] == 300
    assert s["deadline_miss_rate"] == 1.0
    assert s["slip_s"] == pytest.approx(300 * 0.5e-3)
    assert s["achieved_rate_hz"] == pytest.approx(1000 / 1.5)
    assert np.all(np.diff(clock.starts) == 1_500_000)  # back to back, never faster
    assert s["jitter_us"]["max"] == 0.0  # re-anchored: each tick starts at its deadline


def test_one_stall_is_one_miss_and_the_schedule_goes_on_from_its_end() -> None:
    works = [200_000] * 50
    works[10] = 3_500_000  # a 3.5 ms stall
    clock = FakeClock()
    s = _run(clock, works).stats()
    assert s["deadline_misses"] == 1
    assert s["slip_s"] == pytest.approx(2.5e-3)
    gaps = np.diff(clock.starts)
    assert gaps[10] == 3_500_000  # the tick after the stall starts at once...
    assert np.all(gaps[11:] == P)  # ...and then one per period again: no burst
    assert np.all(gaps[:10] == P)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_figures_are_consistent_on_random_work(seed: int) -> None:
    """misses ≤ ticks; wall = ticks·P + slip exactly; the rate never exceeds the control
    rate; in any window of length W at most W/P + 1 ticks start (no burst)."""
    rng = np.random.default_rng(seed)
    works = [int(w) for w in rng.exponential(600_000, 2000)]
    clock = FakeClock(overshoot=int(rng.integers(0, 100_000)))
    pacer = _run(clock, works)
    s = pacer.stats()
    assert 0 <= s["deadline_misses"] <= s["ticks"] == 2000
    assert pacer.wall_ns == 2000 * P + pacer.slip_ns
    assert s["achieved_rate_hz"] <= 1000.0 + 1e-9
    assert s["achieved_rate_hz"] == pytest.approx(2000 / (2000e-3 + s["slip_s"]))
    starts = np.array(clock.starts)
    for w in (P, 5 * P, 50 * P):
        counts = np.searchsorted(starts, starts + w, side="left") - np.arange(starts.size)
        assert counts.max() <= w // P + 1
    j = s["jitter_us"]
    assert 0 <= j["p50"] <= j["p99"] <= j["max"]


def test_summary_adds_late_frames_per_bus_and_direction() -> None:
    late = late_frames({"b": 3, "a": 0}, {"b": 1, "a": 2})
    assert late == {"a": {"to_boards": 0, "to_pc": 2}, "b": {"to_boards": 3, "to_pc": 1}}
    clock = FakeClock()
    out = summary(_run(clock, [100_000] * 10).stats(), late, {"pc": {"ticks_skipped": 0}})
    assert out["clock"] == "realtime" and out["late_frames_total"] == 6
    assert out["nodes"] == {"pc": {"ticks_skipped": 0}} and out["ticks"] == 10


def test_overruns_are_measured_per_missed_tick() -> None:
    works = [100_000] * 20
    works[3], works[7] = 1_400_000, 3_000_000
    s = _run(FakeClock(), works).stats()
    assert s["deadline_misses"] == 2
    assert s["overrun_us"]["max"] == pytest.approx(2000.0)
    assert s["overrun_us"]["p50"] == pytest.approx(1200.0)  # median of 400 and 2000 µs
