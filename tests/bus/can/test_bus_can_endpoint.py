"""CanEndpoint semantics in simulated time (transport-independent parts)."""

from __future__ import annotations

import uuid
from collections.abc import Iterator

import bus_exchange_script as script
import can
import pytest

from bus.can.endpoint import CanEndpoint
from bus.can.memory import MemoryCanBus
from bus.can.message import _FAST_MESSAGE, data_message
from bus.can.transports import open_can_bus
from bus.config import CanBusConfig, LinkConfig
from bus.errors import ConfigError, FrameLengthError
from bus.messages import CanFrame

MS = 1_000_000


@pytest.fixture
def wires() -> Iterator[tuple[can.BusABC, can.BusABC]]:
    a, b = script.memory_pair()
    yield a, b
    a.shutdown()
    b.shutdown()


def _pair(wires, cfg: CanBusConfig, seed: int = 1) -> tuple[CanEndpoint, CanEndpoint]:
    a, b = wires
    return CanEndpoint(a, cfg, "pc", seed, MS), CanEndpoint(b, cfg, "boards", seed, MS)


def test_frame_of_tick_k_is_usable_at_k_plus_1(wires) -> None:
    pc, boards = _pair(wires, CanBusConfig(name="b", pc_link=LinkConfig(latency_ns=0)))
    cmd = CanFrame(0x201, bytes(8))
    assert boards.receive(0) == ()
    pc.send([cmd], 0)
    assert boards.receive(0) == ()  # sent at this very tick: not yet
    assert pc.receive(MS) == ()  # own frames never come back
    got = boards.receive(MS)
    assert got == (CanFrame(0x201, bytes(8), 0, True),)  # t_ns = the sender's send time
    assert boards.receive(2 * MS) == ()
    assert boards.counters["frames_received"] == boards.counters["frames_delivered"] == 1


def test_link_latency_delays_to_the_next_receiver_tick(wires) -> None:
    """7.5 ms link + 56.6 µs on the wire → usable at the 8 ms tick."""
    cfg = CanBusConfig(name="b", pc_link=LinkConfig(latency_ns=7_500_000))
    pc, boards = _pair(wires, cfg)
    pc.send([CanFrame(0x201, bytes(8))], 0)
    for k in range(1, 8):
        assert boards.receive(k * MS) == (), k
    assert len(boards.receive(8 * MS)) == 1


def test_step_order_within_a_tick_does_not_matter() -> None:
    for cfg_name in ("fd", "classic"):
        ref = script.reference(cfg_name)
        a, b = script.memory_pair()
        other = script.run_pair(a, b, script.CFGS[cfg_name], order=("boards", "pc"))
        a.shutdown()
        b.shutdown()
        assert other == ref


def test_loss_is_counted_never_silent(wires) -> None:
    cfg = CanBusConfig(name="b", pc_link=LinkConfig(latency_ns=0, loss_probability=0.5))
    pc, boards = _pair(wires, cfg, seed=3)
    for k in range(50):
        boards.receive(k * MS)
        pc.send([CanFrame(0x201, bytes(8)), CanFrame(0x202, bytes(8))], k * MS)
    boards.receive(50 * MS)
    c = boards.counters
    assert c["frames_received"] == 100 == c["frames_lost"] + c["frames_delivered"]
    assert 25 < c["frames_lost"] < 75


def test_malformed_messages_are_counted_and_dropped(wires) -> None:
    a, _ = wires
    pc, boards = _pair(wires, CanBusConfig(name="b", pc_link=LinkConfig(latency_ns=0)))
    for bad in (
        can.Message(arbitration_id=0x1234567, is_extended_id=True, data=b"\x00", timestamp=0),
        can.Message(is_error_frame=True, timestamp=0),
        can.Message(arbitration_id=0x201, is_remote_frame=True, is_extended_id=False, dlc=8),
    ):
        a.send(bad)
    pc.send([CanFrame(0x201, bytes(8))], 0)
    got = boards.receive(MS)
    assert [f.arbitration_id for f in got] == [0x201]
    assert boards.counters["malformed"] == 3


def test_malformed_raw_frames_are_counted_and_dropped(memory_pair) -> None:
    """The memory bus's raw path (plain records, no can.Message) gets the same checks."""
    a, _ = memory_pair
    pc, boards = _pair(memory_pair, CanBusConfig(name="b", pc_link=LinkConfig(latency_ns=0)))
    a.send_frame(0x800, b"\x00", True, 0.0)  # beyond 11 bits
    a.send_frame(0x201, bytes(65), True, 0.0)  # longer than CAN FD's 64 bytes
    pc.send([CanFrame(0x201, bytes(8))], 0)
    got = boards.receive(MS)
    assert [f.arbitration_id for f in got] == [0x201]
    assert boards.counters["malformed"] == 2


def test_an_endpoint_on_the_memory_bus_sends_raw_frames_python_can_can_read(
    memory_pair,
) -> None:
    a = memory_pair[0]
    b = MemoryCanBus(a.channel_id)  # a third node on the wire, reading with python-can
    pc, _ = _pair(memory_pair, CanBusConfig(name="b"))
    pc.send([CanFrame(0x201, bytes(range(8)))], 3 * MS)
    [raw] = b.drain_frames()
    assert raw == (0.003, 0x201, bytes(range(8)), True)  # no can.Message was built
    pc.send([CanFrame(0x202, b"\x07")], 4 * MS)
    msg = b.recv(timeout=0)  # python-can's API still gets a Message
    assert isinstance(msg, can.Message)
    assert (msg.arbitration_id, bytes(msg.data), msg.timestamp, msg.is_fd) == (
        0x202, b"\x07", 0.004, True,
    )  # fmt: skip
    b.shutdown()


def test_classic_bus_refuses_an_fd_payload(wires) -> None:
    pc, _ = _pair(wires, CanBusConfig(name="b", fd=False))
    with pytest.raises(FrameLengthError, match="classic CAN"):
        pc.send([CanFrame(0x181, bytes(20))], 0)


def test_virtual_bus_must_preserve_timestamps() -> None:
    bus = can.Bus(interface="virtual", channel=uuid.uuid4().hex, ignore_config=True)
    try:
        with pytest.raises(ConfigError, match="preserve_timestamps"):
            CanEndpoint(bus, CanBusConfig(name="b"), "pc", 0, MS)
    finally:
        bus.shutdown()


def test_virtual_transport_via_open_can_bus() -> None:
    cfg = CanBusConfig(name="leg", pc_link=LinkConfig(latency_ns=0))
    a = open_can_bus(cfg, "pc", namespace="run1")
    b = open_can_bus(cfg, "boards", namespace="run1")
    c = open_can_bus(cfg, "boards", namespace="run2")  # another run: another wire
    try:
        pc = CanEndpoint(a, cfg, "pc", 0, MS)
        boards = CanEndpoint(b, cfg, "boards", 0, MS)
        other = CanEndpoint(c, cfg, "boards", 0, MS)
        pc.send([CanFrame(0x201, bytes(8))], 0)
        assert len(boards.receive(MS)) == 1
        assert other.receive(MS) == ()
    finally:
        for bus in (a, b, c):
            bus.shutdown()


def test_transports_without_sim_timestamps_assume_the_previous_tick(wires) -> None:
    a, b = wires
    cfg = CanBusConfig(name="b", pc_link=LinkConfig(latency_ns=0))
    boards = CanEndpoint(b, cfg, "boards", 0, MS, sim_timestamps=False)
    a.send(can.Message(arbitration_id=0x201, data=bytes(8), is_extended_id=False, timestamp=1e9))
    (f,) = boards.receive(5 * MS)
    assert f.t_ns == 4 * MS


def test_bad_role_and_period() -> None:
    a, _ = script.memory_pair()
    with pytest.raises(ConfigError, match="role"):
        CanEndpoint(a, CanBusConfig(name="b"), "plant", 0, MS)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="period"):
        CanEndpoint(a, CanBusConfig(name="b"), "pc", 0, 0)
    a.shutdown()


@pytest.mark.parametrize("fd", [True, False])
@pytest.mark.parametrize("data", [b"", b"\x01\x02\x03", bytes(range(20))])
def test_data_message_equals_python_cans_constructor_slot_by_slot(fd: bool, data: bytes) -> None:
    assert _FAST_MESSAGE  # python-can's Message still has the slots data_message sets
    fast = data_message(0x181, data, fd, 1.25)
    ref = can.Message(arbitration_id=0x181, data=data, is_fd=fd, bitrate_switch=fd,
                      is_extended_id=False, timestamp=1.25)  # fmt: skip
    for slot in can.Message.__slots__:
        if slot != "__weakref__":
            assert getattr(fast, slot) == getattr(ref, slot), slot
            assert type(getattr(fast, slot)) is type(getattr(ref, slot)), slot
    assert fast.equals(ref, timestamp_delta=0)


@pytest.mark.parametrize("impl", ["native", "reference"])
def test_drops_duplicates_and_reorders_seen_by_the_receiver_match_the_counters(
    wires, impl: str
) -> None:
    """One numbered frame per tick through a link that loses, duplicates and holds back
    frames; the receiver's own view of the numbers — never seen, seen twice, seen after a
    later number — equals the endpoint's counters exactly. (A held-back frame is overtaken
    when one of the frames of the next 4 ticks gets through unheld: with this seed, always.)"""
    from bus.can.endpoint_reference import ReferenceCanEndpoint

    link = LinkConfig(
        latency_ns=1_000_000,
        jitter_ns=300_000,
        loss_probability=0.04,
        duplicate_probability=0.05,
        reorder_probability=0.06,
        reorder_delay_ns=5_000_000,
    )
    cfg = CanBusConfig(name="b", pc_link=link)
    cls = CanEndpoint if impl == "native" else ReferenceCanEndpoint
    a, b = wires
    pc, boards = cls(a, cfg, "pc", 11, MS), cls(b, cfg, "boards", 11, MS)
    n, seen = 3000, []
    for k in range(n + 20):
        seen += [int.from_bytes(f.data[:2], "little") for f in boards.receive(k * MS)]
        if k < n:
            pc.send([CanFrame(0x201, k.to_bytes(2, "little") + bytes(6))], k * MS)
    counts = {i: 0 for i in range(n)}
    late, highest = 0, -1
    for i in seen:
        counts[i] += 1
        if counts[i] == 1:
            late += i < highest
            highest = max(highest, i)
    c = boards.counters
    assert c["frames_received"] == n
    assert c["frames_lost"] == sum(v == 0 for v in counts.values()) > 0
    assert c["frames_duplicated"] == sum(v == 2 for v in counts.values()) > 0
    assert max(counts.values()) == 2
    assert c["frames_reordered"] == late > 0
    assert c["frames_delivered"] == len(seen) == n - c["frames_lost"] + c["frames_duplicated"]
