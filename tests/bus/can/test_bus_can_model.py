"""The CAN bus model: arbitration by id, load, lateness, capacity check."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bus.can.bus_model import CanBusModel, cycle_capacity_check
from bus.can.timing import frame_time_ns
from bus.config import CanBusConfig
from bus.errors import BusCapacityError
from bus.messages import CanFrame

MS = 1_000_000
CLASSIC = CanBusConfig(name="left_leg", fd=False)
FD = CanBusConfig(name="right_arm", fd=True)


def test_lowest_id_wins_arbitration() -> None:
    m = CanBusModel.from_config(CLASSIC)
    frames = [CanFrame(fid, bytes(8), 0) for fid in (0x300, 0x100, 0x200, 0x080)]
    ends = m.schedule(frames)
    t8 = frame_time_ns(8, False)
    assert ends == [4 * t8, 2 * t8, 3 * t8, 1 * t8]


def test_frame_on_the_wire_is_not_preempted() -> None:
    m = CanBusModel.from_config(CLASSIC)
    t8 = frame_time_ns(8, False)
    ends = m.schedule([CanFrame(0x700, bytes(8), 0), CanFrame(0x001, bytes(8), 10)])
    assert ends == [t8, 2 * t8]


def test_ties_go_to_earlier_queue_time_then_insertion() -> None:
    m = CanBusModel("b", fd=False)
    t8 = frame_time_ns(8, False)
    m.queue(0, 0x400, 8, "first")  # occupies the bus until t8
    m.queue(5, 0x200, 8, "early")
    m.queue(7, 0x200, 8, "late")
    m.queue(7, 0x200, 8, "later")
    order = [d.tag for d in m.drain()]
    assert order == ["first", "early", "late", "later"]
    assert m.frames == 4 and t8 > 7


def test_schedule_is_independent_of_input_order() -> None:
    rng = np.random.default_rng(7)
    frames = [
        CanFrame(int(rng.integers(1, 0x7FF)), bytes(int(rng.integers(0, 9))), int(t))
        for t in rng.integers(0, 5 * MS, 300)
    ]
    ref = CanBusModel.from_config(CLASSIC).schedule(frames)
    for _ in range(3):
        perm = rng.permutation(len(frames))
        got = CanBusModel.from_config(CLASSIC).schedule([frames[i] for i in perm])
        assert [got[j] for j in np.argsort(perm)] == ref


def test_incremental_advance_equals_one_shot() -> None:
    """Splitting the work into per-tick calls changes nothing (what endpoints rely on)."""
    rng = np.random.default_rng(3)
    ticks = [
        [(int(rng.integers(1, 0x7FF)), int(rng.integers(0, 9))) for _ in range(rng.integers(0, 12))]
        for _ in range(40)
    ]
    one = CanBusModel.from_config(CLASSIC, keep_reports=True)
    for k, frames in enumerate(ticks):
        for fid, n in sorted(frames):
            one.queue(k * MS, fid, n)
    ref = [(d.arbitration_id, d.start_ns, d.end_ns) for d in one.drain()]

    inc = CanBusModel.from_config(CLASSIC, keep_reports=True)
    got = []
    for k, frames in enumerate(ticks):
        got += inc.advance(k * MS)  # decided with frames of ticks < k
        for fid, n in sorted(frames):
            inc.queue(k * MS, fid, n)
    got += inc.drain()
    assert [(d.arbitration_id, d.start_ns, d.end_ns) for d in got] == ref
    assert inc.late_arrivals == 0
    assert inc.reports == one.reports
    assert (inc.late_frames, inc.deadline_misses) == (one.late_frames, one.deadline_misses)


def _lockstep_vs_one_shot(ticks: list[list[tuple[int, int, int]]]) -> None:
    """Queue ``ticks[k]`` = [(offset ns, id, n_bytes)] tick by tick (advance to each tick
    first, as an endpoint does) and all at once; the schedules, reports and counters must
    agree."""
    one = CanBusModel.from_config(CLASSIC, keep_reports=True)
    for k, frames in enumerate(ticks):
        for off, fid, n in sorted(frames):
            one.queue(k * MS + off, fid, n, (k, off, fid))
    ref = [(d.tag, d.start_ns, d.end_ns, d.late) for d in one.drain()]
    inc = CanBusModel.from_config(CLASSIC, keep_reports=True)
    got = []
    for k, frames in enumerate(ticks):
        got += inc.advance(k * MS)
        for off, fid, n in sorted(frames):
            inc.queue(k * MS + off, fid, n, (k, off, fid))
    got += inc.drain()
    assert [(d.tag, d.start_ns, d.end_ns, d.late) for d in got] == ref
    end = (len(ticks) + 40) * MS  # both past every frame: the same cycles reported
    one.advance(end)
    inc.advance(end)
    assert inc.reports == one.reports
    assert inc.counters == one.counters


_tick = st.lists(
    st.tuples(st.sampled_from([0, 0, 0, 0, 1, 50_000]), st.integers(1, 0x7FF), st.integers(0, 8)),
    max_size=14,
)


@settings(max_examples=150, deadline=None)
@given(st.lists(_tick, min_size=1, max_size=12))
def test_lockstep_batches_schedule_as_the_general_path(ticks: list) -> None:
    """The model's fast path (a batch queued at one instant on an idle bus) gives exactly
    the schedule of the general two-heap loop that a one-shot drain takes: with frames at
    one instant, at several, and cycles too full to finish (up to 14 classic frames a tick,
    ~16 fit), so the batch is cut at the horizon and carried over."""
    _lockstep_vs_one_shot(ticks)


def test_lockstep_batch_leaves_nothing_pending() -> None:
    """A lockstep batch that fits its cycle is decided whole by the next advance."""
    m = CanBusModel.from_config(CLASSIC)
    for fid in (0x300, 0x100, 0x200):
        m.queue(0, fid, 8)
    assert m.backlog == 3
    ds = m.advance(MS)
    assert [d.arbitration_id for d in ds] == [0x100, 0x200, 0x300]
    assert [d.start_ns for d in ds] == [0, ds[0].end_ns, ds[1].end_ns]
    assert m.backlog == 0


def test_load_is_sum_of_frame_times_over_period() -> None:
    m = CanBusModel.from_config(FD, keep_reports=True)
    sizes = [8, 8, 20, 20, 1]
    for i, n in enumerate(sizes):
        m.queue(0, 0x100 + i, n)
    m.advance(2 * MS)
    first = m.reports[0]
    busy = sum(frame_time_ns(n, True) for n in sizes)
    assert first.busy_ns == busy
    assert first.load == pytest.approx(busy / MS)
    assert first.frames == 5 and first.late_frames == 0
    assert m.reports[1].load == 0.0
    assert m.bus_load == 0.0 and m.bus_load_max == pytest.approx(busy / MS)
    assert m.late_frames == m.deadline_misses == 0


def test_over_full_cycle_shows_late_frames_never_loss() -> None:
    """20 joints x (8-byte command + two 8-byte classic statuses) at 1 kHz on 1 Mbit/s."""
    m = CanBusModel.from_config(CLASSIC, keep_reports=True)
    cycles, joints = 5, 20
    delivered = []
    for k in range(cycles):
        delivered += m.advance(k * MS)
        for j in range(1, joints + 1):
            for fc in (0x4, 0x8, 0x9):
                m.queue(k * MS, (fc << 7) | j, 8)
    delivered += m.advance(cycles * MS) + m.drain()
    assert len(delivered) == m.frames == cycles * joints * 3  # nothing lost
    assert m.deadline_misses == cycles
    assert m.late_frames == sum(d.late for d in delivered) > 0
    assert all(r.load == pytest.approx(1.0) for r in m.reports[:cycles])
    assert m.bus_load_max == pytest.approx(1.0)
    assert max(d.end_ns for d in delivered) == cycles * joints * 3 * frame_time_ns(8, False)
    # arbitration starves the high ids: fresh low-id commands overtake the backlog
    assert any(not d.late and d.queued_ns == (cycles - 1) * MS for d in delivered)
    worst = max(delivered, key=lambda d: d.end_ns - d.queued_ns)
    assert worst.arbitration_id >> 7 == 0x9 and worst.end_ns - worst.queued_ns > 2 * MS


def test_capacity_error_names_the_bus() -> None:
    with pytest.raises(BusCapacityError) as e:
        cycle_capacity_check([(8, 20), (8, 40)], CLASSIC)
    msg = str(e.value)
    assert "'left_leg'" in msg and "8100.0 µs" in msg and "1000.0 µs" in msg
    assert "CAN FD" in msg


def test_fd_fits_six_joints_classic_does_not() -> None:
    six_fd = [(8, 6), (20, 6)]
    needed = cycle_capacity_check(six_fd, FD)
    assert needed == 6 * (frame_time_ns(8, True) + frame_time_ns(20, True)) < MS
    with pytest.raises(BusCapacityError, match="'left_leg'"):
        cycle_capacity_check([(8, 6), (8, 12)], CLASSIC)  # STATUS_A + STATUS_B on classic
    with pytest.raises(BusCapacityError, match="fewer joints"):
        cycle_capacity_check([(8, 8), (20, 8)], FD)
