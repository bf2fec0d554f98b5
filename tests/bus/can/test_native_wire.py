"""The native CAN side (``hw_native``: ``native/src/{can_timing,wire,link,endpoint}.rs``)
against its Python references, side by side on random traffic.

* ``can_frame_time_ns`` = :func:`bus.can.timing.frame_time_ns` for every length and kind;
* ``WireModel`` = :class:`bus.can.bus_model.CanBusModel`: every delivery, report and
  counter after every call, with late arrivals, ties of (time, id) and overloaded cycles;
* ``LinkDraws`` = :class:`bus.link.LinkModel`: the same delays, however chunked;
* :class:`bus.can.endpoint.CanEndpoint` (native core) =
  :class:`bus.can.endpoint_reference.ReferenceCanEndpoint`: the same frames returned and
  the same counters every tick, on the raw path of the memory bus and on python-can's
  ``can.Message`` path, with malformed messages mixed in.
"""

from __future__ import annotations

import math
import uuid
from typing import Any

import bus_exchange_script as script
import can
import hw_native
import pytest
from hypothesis import event, given, settings
from hypothesis import strategies as st

from bus.can.bus_model import CanBusModel
from bus.can.endpoint import CanEndpoint
from bus.can.endpoint_reference import ReferenceCanEndpoint
from bus.can.memory import MemoryCanBus
from bus.can.timing import FD_MAX, frame_time_ns
from bus.config import CanBusConfig, LinkConfig
from bus.errors import FrameLengthError, HilError, NativeModuleError
from bus.link import LinkModel
from bus.messages import CanFrame
from bus.native import missing_native

MS = 1_000_000
RATES = st.sampled_from([125_000, 250_000, 500_000, 1_000_000, 3_000_000, 7_000_000])


# ---------------------------------------------------------------- frame time


@pytest.mark.parametrize("fd", [True, False])
@pytest.mark.parametrize("brs", [True, False])
@pytest.mark.parametrize("stuffing", [True, False])
@pytest.mark.parametrize(
    "rates", [(1_000_000, 5_000_000), (500_000, 2_000_000), (7_000_000, 7_000_000)]
)
def test_frame_time_equals_python(
    fd: bool, brs: bool, stuffing: bool, rates: tuple[int, int]
) -> None:
    for n in range(-2, FD_MAX + 3):
        try:
            want: int | str = frame_time_ns(n, fd, brs, *rates, stuffing)
        except FrameLengthError as e:
            want = str(e)
        try:
            got: int | str = hw_native.can_frame_time_ns(n, fd, brs, *rates, stuffing)
        except FrameLengthError as e:
            got = str(e)
        assert got == want, n


def test_frame_time_refuses_bad_rates() -> None:
    with pytest.raises(ValueError, match="positive"):
        hw_native.can_frame_time_ns(8, True, True, 0, 5_000_000)


# ---------------------------------------------------------------- the wire model


def _delivery(d: Any) -> tuple[Any, ...]:
    return tuple(d)


def _wire_state(m: Any) -> tuple[Any, ...]:
    last = m.last_report
    return (
        m.frames, m.late_frames, m.deadline_misses, m.late_arrivals, m.bus_load,
        m.bus_load_max, m.busy_ns_total, m.backlog, None if last is None else tuple(last),
        [tuple(r) for r in m.reports], dict(m.counters),
    )  # fmt: skip


_op = st.one_of(
    # queue: (offset from the horizon in ns, possibly negative: a late arrival), id, bytes
    st.tuples(
        st.just("q"),
        st.sampled_from([0, 0, 0, 1, 7, 50_000, 400_000, 999_999, -1, -300_000, -2 * MS]),
        st.one_of(st.sampled_from([0x080, 0x100, 0x181, 0x201]), st.integers(0, 0x7FF)),
        st.integers(0, 64),
    ),
    # advance by: a tick, a fraction of one, several, or not at all
    st.tuples(st.just("a"), st.sampled_from([MS, MS, MS, 1, 250_000, 3 * MS, 0, 17 * MS])),
)


@settings(max_examples=300, deadline=None)
@given(
    fd=st.booleans(),
    nominal=RATES,
    data=RATES,
    cycle_hz=st.sampled_from([250.0, 1000.0, 2000.0, 3000.0]),
    keep=st.booleans(),
    ops=st.lists(_op, max_size=120),
)
def test_wire_model_equals_can_bus_model(
    fd: bool, nominal: int, data: int, cycle_hz: float, keep: bool, ops: list[Any]
) -> None:
    ref = CanBusModel("b", fd, nominal, data, cycle_hz, keep)
    nat = hw_native.WireModel("b", fd, nominal, data, cycle_hz, keep)
    assert nat.period_ns == ref.period_ns
    horizon = 0
    for i, op in enumerate(ops):
        if op[0] == "q":
            _, off, fid, n = op
            n = n if fd else n % 9
            t = horizon + off  # < horizon: a late arrival
            ref.queue(t, fid, n, i)
            nat.queue(t, fid, n, i)
        else:
            horizon += op[1]
            assert [_delivery(d) for d in nat.advance(horizon)] == [
                _delivery(d) for d in ref.advance(horizon)
            ]
        assert _wire_state(nat) == _wire_state(ref)
    assert [_delivery(d) for d in nat.drain()] == [_delivery(d) for d in ref.drain()]
    assert _wire_state(nat) == _wire_state(ref)


def test_wire_model_schedule_and_errors() -> None:
    frames = [CanFrame(fid, bytes(n), t) for fid, n, t in [(0x300, 8, 0), (0x100, 8, 0),
              (0x200, 3, 5), (0x100, 8, 0), (0x080, 0, 200_000)]]  # fmt: skip
    cfg = CanBusConfig(name="b", fd=False)
    assert hw_native.WireModel.from_config(cfg).schedule(frames) == CanBusModel.from_config(
        cfg
    ).schedule(frames)
    for m in (hw_native.WireModel("b", fd=False), CanBusModel("b", fd=False)):
        with pytest.raises(
            FrameLengthError, match=r"classic CAN frame carries 0\.\.8 bytes, got 9"
        ):
            m.queue(0, 0x100, 9)
    with pytest.raises(FrameLengthError, match="at most 64 bytes, got 65"):
        hw_native.WireModel("b").queue(0, 0x100, 65)
    with pytest.raises(HilError, match="period"):
        hw_native.WireModel("b", cycle_hz=1e10)


# ---------------------------------------------------------------- the link draws


@settings(max_examples=60, deadline=None)
@given(
    latency=st.sampled_from([0, 1, 1_000_000, 7_500_000]),
    jitter=st.sampled_from([0, 1, 999, 400_000]),
    loss=st.sampled_from([0.0, 0.05, 0.5, 0.8]),
    dup=st.sampled_from([0.0, 0.03, 0.09]),
    reorder=st.sampled_from([0.0, 0.04, 0.09]),
    seed=st.integers(0, 2**32),
    chunks=st.lists(st.integers(0, 1500), max_size=6),
)
def test_link_draws_equal_link_model(
    latency: int,
    jitter: int,
    loss: float,
    dup: float,
    reorder: float,
    seed: int,
    chunks: list[int],
) -> None:
    cfg = LinkConfig(
        latency_ns=latency,
        jitter_ns=jitter,
        loss_probability=loss,
        duplicate_probability=dup,
        reorder_probability=reorder,
        reorder_delay_ns=3_000_000,
    )
    ref = LinkModel.for_link(cfg, seed, "l")
    source = LinkModel.for_link(cfg, seed, "l")
    nat = hw_native.LinkDraws(latency, loss, source.draw_block, dup, reorder, 3_000_000)
    for n in chunks:
        assert [nat.next_delivery() for _ in range(n)] == [ref.next_delivery() for _ in range(n)]
    assert (nat.lost, nat.delivered) == (ref.lost, ref.delivered)
    assert (nat.duplicated, nat.reordered) == (ref.duplicated, ref.reordered)


# ---------------------------------------------------------------- the endpoint

# a frame: (id, length, data variant, send-time offset back from the tick in ns)
_frame = st.tuples(
    st.one_of(st.sampled_from([0x081, 0x181, 0x201, 0x201, 0x7FF]), st.integers(0, 0x7FF)),
    st.integers(0, 64),
    st.integers(0, 2),
    st.sampled_from([0, 0, 0, 0, 0, 1, 250_000, MS, 3 * MS]),
)
# malformed messages: extended id, error frame, remote frame, too long, id > 11 bits, NaN time
_BAD = ("ext", "err", "rtr", "long", "bigid", "nan")
_tick = st.tuples(
    st.lists(_frame, max_size=10),  # the PC's frames
    st.lists(_frame, max_size=14),  # the boards' frames (bursts overload a classic cycle)
    st.lists(st.sampled_from(_BAD), max_size=2),
    st.booleans(),  # which side steps first
)


def _frames(spec: list[tuple[int, int, int, int]], fd: bool) -> list[tuple[int, CanFrame]]:
    """(send offset, frame) per spec; lengths fit the bus."""
    out = []
    for fid, n, variant, off in spec:
        n = n if fd else n % 9
        data = bytes((variant * 37 + i) & 0xFF for i in range(n))
        out.append((off, CanFrame(fid, data)))
    return out


def _inject(bus: can.BusABC, kind: str, t_s: float) -> None:
    """One malformed message sent on ``bus``, at send time ``t_s``."""
    raw = getattr(bus, "send_frame", None)
    if kind == "ext":
        bus.send(can.Message(arbitration_id=0x1234567, is_extended_id=True, data=b"\x01",
                             timestamp=t_s))  # fmt: skip
    elif kind == "err":
        bus.send(can.Message(is_error_frame=True, timestamp=t_s))
    elif kind == "rtr":
        bus.send(can.Message(arbitration_id=0x201, is_remote_frame=True, is_extended_id=False,
                             dlc=8, timestamp=t_s))  # fmt: skip
    elif kind == "long" and raw is not None:
        raw(0x201, bytes(65), True, t_s)
    elif kind == "bigid" and raw is not None:
        raw(0x800, b"\x00", True, t_s)
    elif kind == "nan":
        bus.send(can.Message(arbitration_id=0x202, is_extended_id=False, data=b"\x02",
                             timestamp=math.nan))  # fmt: skip
    else:  # the same kinds as messages where the bus has no raw path
        fid, n = (0x201, 65) if kind == "long" else (0x800, 1)
        m = can.Message(arbitration_id=fid, is_extended_id=False, is_fd=True, data=bytes(n),
                        timestamp=t_s, check=False)  # fmt: skip
        bus.send(m)


def _bus_pair(kind: str) -> tuple[can.BusABC, can.BusABC]:
    if kind == "memory":
        channel = uuid.uuid4().hex
        return MemoryCanBus(channel), MemoryCanBus(channel)
    return script.memory_pair()  # python-can's recv path, can.Message only


def _state(ep: Any) -> tuple[Any, ...]:
    m = ep.model
    last = m.last_report
    return (
        ep.counter_values(), ep.pending, m.frames, m.busy_ns_total,
        None if last is None else tuple(last), [tuple(r) for r in m.reports],
    )  # fmt: skip


@settings(max_examples=120, deadline=None)
@given(
    fd=st.booleans(),
    transport=st.sampled_from(["memory", "message"]),
    latency=st.sampled_from([0, 1_000_000, 1_500_000, 7_500_000]),
    jitter=st.sampled_from([0, 400_000, 2_000_000]),
    loss=st.sampled_from([0.0, 0.05, 0.3]),
    dup_reorder=st.sampled_from([(0.0, 0.0), (0.1, 0.0), (0.0, 0.1), (0.05, 0.2)]),
    cycle_hz=st.sampled_from([500.0, 1000.0, 2000.0]),
    sim_ts=st.booleans(),
    keep=st.booleans(),
    seed=st.integers(0, 1000),
    ticks=st.lists(_tick, min_size=1, max_size=40),
)
def test_endpoint_equals_reference(
    fd: bool,
    transport: str,
    latency: int,
    jitter: int,
    loss: float,
    dup_reorder: tuple[float, float],
    cycle_hz: float,
    sim_ts: bool,
    keep: bool,
    seed: int,
    ticks: list[Any],
) -> None:
    dup, reorder = dup_reorder
    link = LinkConfig(
        latency_ns=latency,
        jitter_ns=jitter,
        loss_probability=loss,
        duplicate_probability=dup,
        reorder_probability=reorder,
        reorder_delay_ns=2_500_000,
    )
    cfg = CanBusConfig(name="b", fd=fd, cycle_hz=cycle_hz, pc_link=link)
    sides: dict[str, dict[str, Any]] = {}
    buses: list[can.BusABC] = []
    for impl, cls in (("ref", ReferenceCanEndpoint), ("nat", CanEndpoint)):
        a, b = _bus_pair(transport)
        buses += [a, b]
        sides[impl] = {
            "pc": cls(a, cfg, "pc", seed, MS, keep_reports=keep),
            "boards": cls(b, cfg, "boards", seed, MS, keep_reports=keep, sim_timestamps=sim_ts),
        }
    try:
        for k, (pc_spec, boards_spec, bad, pc_first) in enumerate(
            [*ticks, *[([], [], [], True)] * 30]
        ):
            t = k * MS
            order = ("pc", "boards") if pc_first else ("boards", "pc")
            spec = {"pc": pc_spec, "boards": boards_spec}
            got: dict[str, Any] = {}
            for impl, eps in sides.items():
                for kind in bad:  # malformed messages from the PC's bus object, sent at t-1 ms
                    _inject(eps["pc"].bus, kind, (t - MS) / 1e9)
                for role in order:
                    ep = eps[role]
                    got[impl, role] = ep.receive(t)
                    # frames stamped up to 3 ms in the past: late arrivals on the far end
                    by_off: dict[int, list[CanFrame]] = {}
                    for off, f in _frames(spec[role], fd):
                        by_off.setdefault(off, []).append(f)
                    for off, frames in sorted(by_off.items()):
                        ep.send(frames, t - off)
                    if not by_off:
                        ep.send([], t)
            for role in ("pc", "boards"):
                assert got["nat", role] == got["ref", role], (k, role)
                assert _state(sides["nat"][role]) == _state(sides["ref"][role]), (k, role)
        for role in ("pc", "boards"):
            c = sides["nat"][role].counters
            assert c == sides["ref"][role].counters
            names = ("frames_lost", "frames_duplicated", "frames_reordered", "late_frames")
            for name in (*names, "late_arrivals", "malformed"):
                event(f"{name} > 0" if c[name] > 0 else f"{name} = 0")
    finally:
        for bus in buses:
            bus.shutdown()


def test_endpoint_returns_canframes_with_bytes(memory_pair) -> None:
    a, b = memory_pair
    cfg = CanBusConfig(name="b", pc_link=LinkConfig(latency_ns=0))
    pc, boards = CanEndpoint(a, cfg, "pc", 1, MS), CanEndpoint(b, cfg, "boards", 1, MS)
    pc.send([CanFrame(0x201, bytearray(b"\x01\x02"))], 0)  # type: ignore[arg-type]
    (f,) = boards.receive(MS)
    assert type(f) is CanFrame and type(f.data) is bytes
    assert f == CanFrame(0x201, b"\x01\x02", 0, True)
    load = frame_time_ns(2, True) / MS
    assert boards.counter_values() == (0, 1, 1, 0, 0, 0, 0, 0, load, load, 0, 0, 0)
    assert pc.receive(MS) == ()  # own frames never come back
    assert pc.counter_values() == (1, 0, 0, 0, 0, 0, 0, 0, load, load, 0, 0, 0)


def test_send_error_keeps_the_frames_before_it(memory_pair) -> None:
    a, b = memory_pair
    cfg = CanBusConfig(name="b", fd=False)
    for cls in (CanEndpoint, ReferenceCanEndpoint):
        ep = cls(a, cfg, "pc", 1, MS)
        with pytest.raises(
            FrameLengthError, match=r"bus b: 9-byte frame 0x201 exceeds the 8 bytes of classic CAN"
        ):
            ep.send([CanFrame(0x200, b"ok"), CanFrame(0x201, bytes(9)), CanFrame(0x202, b"")], 0)
        assert ep.frames_sent == 1
    assert [f[1] for f in b.drain_frames()] == [0x200, 0x200]  # type: ignore[index]


def test_missing_native_module_says_run_make_setup() -> None:
    err = missing_native("NoSuchClass", ImportError("cannot import name 'NoSuchClass'"))
    assert isinstance(err, NativeModuleError) and isinstance(err, HilError)
    assert "make setup" in str(err) and "NoSuchClass" in str(err)
