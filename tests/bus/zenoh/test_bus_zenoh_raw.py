"""The raw path of ``hil_zenoh`` (``send_frames``/``drain_frames``) on real Zenoh sessions."""

from __future__ import annotations

import uuid
from collections.abc import Iterator

import can
import pytest

from bus.can.endpoint import CanEndpoint
from bus.can.message import data_message
from bus.can.wire import (
    decode_batch,
    decode_batch_raw,
    encode_batch,
    encode_frame,
    encode_records,
)
from bus.config import CanBusConfig, LinkConfig, ZenohConfig
from bus.messages import CanFrame
from bus.zenoh.can_bus import ZenohCanBus
from bus.zenoh.session import close_session, loopback_endpoint, open_session

MS = 1_000_000
SIM = {"batch": True, "preserve_timestamps": True}  # as the emulator's nodes open their buses


@pytest.fixture(params=["callback", "polled"])
def zpair(request) -> Iterator[tuple[ZenohCanBus, ZenohCanBus]]:
    ep = loopback_endpoint()
    sa = open_session(ZenohConfig(listen=(ep,)))
    sb = open_session(ZenohConfig(connect=(ep,)))
    ch = f"raw_{uuid.uuid4().hex[:8]}"
    polled = request.param == "polled"
    a = ZenohCanBus(ch, node="pc", session=sa, polled=polled, **SIM)
    b = ZenohCanBus(ch, node="boards", session=sb, polled=polled, **SIM)
    a.wait_for_nodes(["boards"])
    b.wait_for_nodes(["pc"])
    yield a, b
    a.shutdown()
    b.shutdown()
    close_session(sb)
    close_session(sa)


def _flush_and_wait(tx: ZenohCanBus, rx: ZenohCanBus) -> None:
    seq = tx.flush_batch()
    rx.wait_for_batches([tx.node], seq, 10.0)


def test_records_in_are_records_out_in_order(zpair) -> None:
    a, b = zpair
    recs = [(0.001, 0x201 + i, bytes(range(i)), i % 2 == 0) for i in range(12)]
    recs += [(1.5e-9 * 7, 0x7FF, b"\xff" * 64, True), (-0.25, 0x000, b"", False)]
    a.send_frames(recs)
    _flush_and_wait(a, b)
    got = b.drain_frames()
    assert got == [(round(t * 1e9) / 1e9, i, d, fd) for t, i, d, fd in recs]
    assert all(type(f) is tuple and type(f[2]) is bytes for f in got)
    assert b.drain_frames() == []
    assert a.stats()["frames_sent"] == len(recs)


def test_raw_and_message_sends_mix_in_order(zpair) -> None:
    a, b = zpair
    a.send_frames([(0.002, 0x181, b"\x01\x02", True)])
    a.send(data_message(0x182, b"\x03", False, 0.002))
    a.send(can.Message(arbitration_id=0x183, data=b"\x04", is_fd=True, timestamp=0.003))  # no BRS
    a.send_frames([(0.004, 0x184, b"\x05" * 8, False)])
    _flush_and_wait(a, b)
    got = b.drain_frames()
    assert got[0] == (0.002, 0x181, b"\x01\x02", True)
    assert got[1] == (0.002, 0x182, b"\x03", False)  # data_message's frame: a record
    assert isinstance(got[2], can.Message) and not got[2].bitrate_switch  # kept as sent
    assert (got[2].arbitration_id, got[2].timestamp) == (0x183, 0.003)
    assert got[3] == (0.004, 0x184, b"\x05" * 8, False)


def test_python_can_readers_get_the_same_messages_either_way(zpair) -> None:
    """recv/drain_received return what decode_batch builds, whichever path sent a frame."""
    a, b = zpair
    recs = [(0.005, 0x201, b"\x10\x20", True), (0.005, 0x202, b"\x30", False)]
    a.send_frames(recs)
    for t, i, d, fd in recs:
        a.send(data_message(i, d, fd, t))
    _flush_and_wait(a, b)
    first = b.recv(timeout=1.0)
    rest = b.drain_received()
    msgs = [first, *rest]
    assert all(isinstance(m, can.Message) for m in msgs)
    _, _, want = decode_batch(encode_batch("pc", 0, encode_records(recs) * 2), channel=b.channel)
    for m, w in zip(msgs, want, strict=True):
        assert m.equals(w, timestamp_delta=None) and m.timestamp == w.timestamp
        assert m.channel == b.channel and m.is_rx


def test_wire_bytes_of_records_equal_those_of_messages() -> None:
    recs = [(0.001, 0x201, b"\x01\x02\x03", True), (0.001, 0x7FF, b"", False)]
    msgs = [data_message(i, d, fd, t) for t, i, d, fd in recs]
    assert encode_records(recs) == [encode_frame(m, round(m.timestamp * 1e9)) for m in msgs]
    payload = encode_batch("n", 3, encode_records(recs))
    assert decode_batch_raw(payload) == ("n", 3, recs)


def test_receive_own_raw_frames_and_filters() -> None:
    ep = loopback_endpoint()
    s = open_session(ZenohConfig(listen=(ep,)))
    ch = f"raw_{uuid.uuid4().hex[:8]}"
    bus = ZenohCanBus(ch, node="solo", session=s, receive_own_messages=True, **SIM)
    try:
        bus.set_filters([{"can_id": 0x200, "can_mask": 0x700}])
        bus.send_frames([(0.001, 0x201, b"\x01", True), (0.001, 0x101, b"\x02", True)])
        bus.flush_batch()
        assert bus.drain_frames() == [(0.001, 0x201, b"\x01", True)]
    finally:
        bus.shutdown()
        close_session(s)


def test_classic_bus_refuses_fd_records() -> None:
    ep = loopback_endpoint()
    s = open_session(ZenohConfig(listen=(ep,)))
    bus = ZenohCanBus(f"raw_{uuid.uuid4().hex[:8]}", node="c", session=s, fd=False)
    try:
        with pytest.raises(can.CanOperationError):
            bus.send_frames([(0.0, 0x201, b"\x01", True)])
    finally:
        bus.shutdown()
        close_session(s)


def test_endpoints_use_the_raw_path_and_keep_times(zpair, monkeypatch) -> None:
    a, b = zpair
    cfg = CanBusConfig(name="b", pc_link=LinkConfig(latency_ns=0))
    pc, boards = CanEndpoint(a, cfg, "pc", 1, MS), CanEndpoint(b, cfg, "boards", 1, MS)

    def no_messages(*args, **kwargs):  # type: ignore[no-untyped-def]
        raise AssertionError("a can.Message was built on the raw path")

    monkeypatch.setattr(a, "send", no_messages)
    monkeypatch.setattr(b, "drain_received", no_messages)
    frames = [CanFrame(0x201 + i, bytes([i]) * (i + 1)) for i in range(6)]
    for k in range(4):
        if k:
            boards.wait_for(["pc"], k - 1, 10.0)
        got = boards.receive(k * MS)
        if k:
            assert [(f.arbitration_id, bytes(f.data), f.t_ns) for f in got] == [
                (f.arbitration_id, bytes(f.data), (k - 1) * MS) for f in frames
            ]
        boards.send([], k * MS)
        pc.send(frames, k * MS)
    assert boards.frames_received == 18 and boards.malformed == 0


def test_malformed_frames_are_counted_by_the_endpoint(zpair) -> None:
    a, b = zpair
    cfg = CanBusConfig(name="b", pc_link=LinkConfig(latency_ns=0))
    pc, boards = CanEndpoint(a, cfg, "pc", 1, MS), CanEndpoint(b, cfg, "boards", 1, MS)
    a.send_frames([(0.0, 0x800, b"\x00", True), (0.0, 0x201, bytes(65), True)])  # raw, bad
    for bad in (  # messages, bad
        can.Message(arbitration_id=0x1234567, is_extended_id=True, data=b"\x00", timestamp=0),
        can.Message(is_error_frame=True, timestamp=0),
        can.Message(arbitration_id=0x201, is_remote_frame=True, is_extended_id=False, dlc=8),
    ):
        a.send(bad)
    pc.send([CanFrame(0x201, bytes(8))], 0)  # flushes batch 0
    boards.wait_for(["pc"], 0, 10.0)
    got = boards.receive(MS)
    assert [f.arbitration_id for f in got] == [0x201]
    assert boards.counters["malformed"] == 5
