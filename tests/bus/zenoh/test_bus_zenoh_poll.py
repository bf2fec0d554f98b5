"""PolledSubscriber: samples in order, timeouts without a callback thread, clean close."""

from __future__ import annotations

import threading
import time
import uuid
from collections.abc import Iterator

import pytest

from bus.config import ZenohConfig
from bus.zenoh.poll import PolledSubscriber
from bus.zenoh.session import close_session, loopback_endpoint, open_session


@pytest.fixture
def two_sessions() -> Iterator[tuple[object, object, str]]:
    ep = loopback_endpoint()
    a = open_session(ZenohConfig(listen=(ep,)))
    b = open_session(ZenohConfig(connect=(ep,)))
    yield a, b, f"test/poll/{uuid.uuid4().hex[:8]}"
    close_session(b)
    close_session(a)


def _wait_matched(pub, sub: PolledSubscriber) -> None:  # type: ignore[no-untyped-def]
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:
        pub.put(b"probe")
        if sub.recv(0.05) is not None:
            while sub.try_recv() is not None:
                pass
            return
    raise AssertionError("publisher and subscriber never matched")


def test_samples_arrive_in_order(two_sessions) -> None:
    a, b, key = two_sessions
    sub = PolledSubscriber(b, key)
    pub = a.declare_publisher(key)
    try:
        _wait_matched(pub, sub)
        for i in range(50):
            pub.put(i.to_bytes(2, "little"))
        got = [int.from_bytes(sub.recv(5.0).payload.to_bytes(), "little") for _ in range(50)]
        assert got == list(range(50))
        assert sub.try_recv() is None
    finally:
        sub.close()


def test_recv_times_out_then_still_works(two_sessions) -> None:
    a, b, key = two_sessions
    sub = PolledSubscriber(b, key)
    pub = a.declare_publisher(key)
    try:
        _wait_matched(pub, sub)
        t0 = time.monotonic()
        assert sub.recv(0.3) is None  # woken by the watchdog, not hung
        assert 0.25 <= time.monotonic() - t0 < 5.0
        threading.Timer(0.1, lambda: pub.put(b"late")).start()
        s = sub.recv(5.0)
        assert s is not None and s.payload.to_bytes() == b"late"
    finally:
        sub.close()


def test_close_wakes_a_reader_waiting_forever(two_sessions) -> None:
    _, b, key = two_sessions
    sub = PolledSubscriber(b, key)
    out: list[object] = []
    t = threading.Thread(target=lambda: out.append(sub.recv(None)))
    t.start()
    time.sleep(0.1)
    sub.close()
    t.join(5.0)
    assert not t.is_alive() and out == [None]
