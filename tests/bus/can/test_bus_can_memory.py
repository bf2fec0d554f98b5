"""The ``memory`` CAN bus beyond the shared transport suite: blocking, filters, shutdown."""

from __future__ import annotations

import threading
import time
import uuid

import can
import pytest

from bus.can.memory import MemoryCanBus
from bus.can.message import data_message


@pytest.fixture
def pair(memory_pair: tuple[MemoryCanBus, MemoryCanBus]) -> tuple[MemoryCanBus, MemoryCanBus]:
    return memory_pair


def _msg(i: int) -> can.Message:
    return can.Message(arbitration_id=i, data=bytes([i & 0xFF]), is_extended_id=False)


def test_the_message_is_shared_not_copied(pair) -> None:
    a, b = pair
    m = _msg(0x10)
    a.send(m)
    assert b.recv(timeout=0) is m


def test_recv_times_out_and_wakes_on_send(pair) -> None:
    a, b = pair
    t0 = time.monotonic()
    assert b.recv(timeout=0.05) is None
    assert time.monotonic() - t0 >= 0.04
    threading.Timer(0.05, lambda: a.send(_msg(0x20))).start()
    got = b.recv(timeout=5.0)
    assert got is not None and got.arbitration_id == 0x20


def test_shutdown_wakes_a_blocked_reader(pair) -> None:
    _, b = pair
    out: list[object] = []

    def read() -> None:
        try:
            out.append(b.recv(timeout=None))
        except can.CanOperationError as e:
            out.append(e)

    t = threading.Thread(target=read)
    t.start()
    time.sleep(0.05)
    b.shutdown()
    t.join(5.0)
    assert not t.is_alive() and isinstance(out[0], can.CanOperationError)
    with pytest.raises(can.CanOperationError):
        b.send(_msg(1))


def test_drain_received_applies_filters_and_keeps_order(pair) -> None:
    a, b = pair
    b.set_filters([{"can_id": 0x100, "can_mask": 0x700, "extended": False}])
    for i in (0x101, 0x201, 0x102, 0x103):
        a.send(_msg(i))
    assert [m.arbitration_id for m in b.drain_received()] == [0x101, 0x102, 0x103]
    assert b.drain_received() == []


def test_own_frames_only_on_request() -> None:
    channel = uuid.uuid4().hex
    a = MemoryCanBus(channel, receive_own_messages=True)
    b = MemoryCanBus(channel)
    try:
        a.send(_msg(5))
        assert a.recv(timeout=0) is not None and b.recv(timeout=0) is not None
        b.send(_msg(6))
        assert a.recv(timeout=0) is not None and b.recv(timeout=0) is None
    finally:
        a.shutdown()
        b.shutdown()


def test_channels_are_separate_and_freed() -> None:
    from bus.can import memory as can_memory

    x, y = MemoryCanBus("cx-" + uuid.uuid4().hex), MemoryCanBus("cy-" + uuid.uuid4().hex)
    x.send(_msg(1))
    assert y.recv(timeout=0) is None
    for bus in (x, y):
        bus.shutdown()
        assert bus.channel_id not in can_memory._channels


# ---------------------------------------------------------------- the raw path


def _slots(m: can.Message) -> dict[str, object]:
    return {s: getattr(m, s) for s in can.Message.__slots__ if s != "__weakref__"}


def test_a_raw_frame_reads_as_the_message_send_would_have_carried(pair) -> None:
    a, b = pair
    a.send_frame(0x181, bytes(range(20)), True, 1.25)
    a.send_frame(0x201, b"\x01\x02", False, 2.5)
    got = b.recv(timeout=0)
    assert got is not None
    assert _slots(got) == _slots(data_message(0x181, bytes(range(20)), True, 1.25))
    [second] = b.drain_received()
    assert _slots(second) == _slots(data_message(0x201, b"\x01\x02", False, 2.5))


def test_raw_and_message_paths_mix_in_order(pair) -> None:
    a, b = pair
    a.send(_msg(0x10))
    a.send_frame(0x11, b"\x11", True, 0.5)
    a.send(_msg(0x12))
    got = b.drain_frames()
    assert isinstance(got[0], can.Message) and got[0].arbitration_id == 0x10
    assert got[1] == (0.5, 0x11, b"\x11", True)
    assert isinstance(got[2], can.Message) and got[2].arbitration_id == 0x12
    assert b.drain_frames() == [] and b.pending == 0


def test_raw_frames_obey_filters_and_own_message_rules() -> None:
    channel = uuid.uuid4().hex
    a = MemoryCanBus(channel, receive_own_messages=True)
    b = MemoryCanBus(channel)
    try:
        b.set_filters([{"can_id": 0x100, "can_mask": 0x700, "extended": False}])
        for i in (0x101, 0x201, 0x102):
            a.send_frame(i, b"", True, 0.0)
        assert [f[1] for f in b.drain_frames()] == [0x101, 0x102]  # type: ignore[index]
        assert len(a.drain_frames()) == 3  # its own, on request
        b.send_frame(0x103, b"", True, 0.0)
        assert b.drain_frames() == [] and len(a.drain_frames()) == 1
    finally:
        a.shutdown()
        b.shutdown()
    with pytest.raises(can.CanOperationError):
        a.send_frame(0x101, b"", True, 0.0)


def test_registered_as_a_python_can_interface() -> None:
    """``hil_memory`` opens through python-can's own ``can.Bus`` like any interface, and two
    buses on one channel hear each other."""
    a = can.Bus(interface="hil_memory", channel="registered-test", ignore_config=True)
    b = can.Bus(interface="hil_memory", channel="registered-test", ignore_config=True)
    try:
        assert isinstance(a, MemoryCanBus)
        a.send(can.Message(arbitration_id=0x123, data=b"\x01\x02", is_extended_id=False))
        got = b.recv(timeout=1.0)
        assert got is not None and got.arbitration_id == 0x123 and bytes(got.data) == b"\x01\x02"
    finally:
        a.shutdown()
        b.shutdown()
