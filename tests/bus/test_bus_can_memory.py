"""The ``memory`` CAN bus beyond the shared transport suite: blocking, filters, shutdown."""

from __future__ import annotations

import threading
import time
import uuid
from collections.abc import Iterator

import can
import pytest

from bus.can_memory import MemoryCanBus


@pytest.fixture
def pair() -> Iterator[tuple[MemoryCanBus, MemoryCanBus]]:
    channel = uuid.uuid4().hex
    a, b = MemoryCanBus(channel), MemoryCanBus(channel)
    yield a, b
    a.shutdown()
    b.shutdown()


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
    from bus import can_memory

    x, y = MemoryCanBus("cx-" + uuid.uuid4().hex), MemoryCanBus("cy-" + uuid.uuid4().hex)
    x.send(_msg(1))
    assert y.recv(timeout=0) is None
    for bus in (x, y):
        bus.shutdown()
        assert bus.channel_id not in can_memory._channels
