"""One suite over every CAN transport: virtual, memory, hil_zenoh (Zenoh over loopback; with
callback or polled receiving), socketcan.

The last tests are the determinism property: CanEndpoints over any transport — and across
two OS processes — give exactly the frames, at exactly the ticks, of a transport-free
reference.
"""

from __future__ import annotations

import json
import subprocess
import sys
import uuid
from collections.abc import Callable, Iterator
from pathlib import Path

import bus_exchange_script as script
import can
import pytest

from bus.can.transports import open_can_bus, socketcan_status
from bus.config import CanBusConfig, ZenohConfig
from bus.errors import PeerTimeoutError
from bus.zenoh.can_bus import ZenohCanBus
from bus.zenoh.session import loopback_endpoint

TRANSPORTS = ["virtual", "memory", "hil_zenoh", "hil_zenoh_polled", "socketcan"]
OpenPair = Callable[[CanBusConfig], tuple[can.BusABC, can.BusABC]]


@pytest.fixture(params=TRANSPORTS)
def open_pair(request: pytest.FixtureRequest) -> Iterator[OpenPair]:
    """A factory of (pc bus, boards bus) on one fresh channel of the transport."""
    kind = request.param
    if kind == "socketcan":
        ok, reason = socketcan_status("vcan0")
        if not ok:
            pytest.skip(reason)
    opened: list[can.BusABC] = []

    def factory(cfg: CanBusConfig) -> tuple[can.BusABC, can.BusABC]:
        channel = "vcan0" if kind == "socketcan" else f"t{uuid.uuid4().hex[:10]}"
        polled = kind == "hil_zenoh_polled"
        interface = "hil_zenoh" if polled else kind
        cfg = cfg.model_copy(update={"interface": interface, "channel": channel})
        if interface == "hil_zenoh":
            ep = loopback_endpoint()
            pc = open_can_bus(cfg, "pc", ZenohConfig(listen=(ep,)), "rig", polled=polled)
            opened.append(pc)
            boards = open_can_bus(cfg, "boards", ZenohConfig(connect=(ep,)), "rig", polled=polled)
            opened.append(boards)
            assert isinstance(pc, ZenohCanBus) and isinstance(boards, ZenohCanBus)
            pc.wait_for_nodes(["boards"], 10)
            boards.wait_for_nodes(["pc"], 10)
        else:
            pc = open_can_bus(cfg, "pc")
            opened.append(pc)
            boards = open_can_bus(cfg, "boards")
            opened.append(boards)
        return pc, boards

    factory.kind = kind  # type: ignore[attr-defined]
    yield factory
    for b in opened:
        b.shutdown()


def _flush(bus: can.BusABC) -> None:
    flush = getattr(bus, "flush_batch", None)
    if flush is not None:
        flush()


def _recv_all(bus: can.BusABC, n: int, timeout: float = 5.0) -> list[can.Message]:
    out = []
    while len(out) < n:
        msg = bus.recv(timeout=timeout)
        assert msg is not None, f"got {len(out)} of {n} frames"
        out.append(msg)
    assert bus.recv(timeout=0.05) is None
    return out


FD_BUS = CanBusConfig(name="rt")


def test_round_trip_preserves_id_data_fd_and_timestamp(open_pair: OpenPair) -> None:
    a, b = open_pair(FD_BUS)
    sent = [
        can.Message(arbitration_id=0x181, data=bytes(range(20)), is_fd=True,
                    bitrate_switch=True, is_extended_id=False, timestamp=0.001),
        can.Message(arbitration_id=0x201, data=b"\x01\x02\x03\x04\x05\x06\x07\x08",
                    is_fd=False, is_extended_id=False, timestamp=123.456789012),
        can.Message(arbitration_id=0x080, data=b"", is_fd=True, is_extended_id=False,
                    timestamp=0.0),
    ]  # fmt: skip
    for m in sent:
        a.send(m)
    _flush(a)
    got = _recv_all(b, len(sent))
    for s, r in zip(sent, got, strict=True):
        assert (r.arbitration_id, bytes(r.data), r.is_fd) == (s.arbitration_id, s.data, s.is_fd)
        assert not r.is_extended_id
        if open_pair.kind != "socketcan":  # type: ignore[attr-defined]
            assert r.timestamp == s.timestamp  # exact: simulated time survives
            assert r.bitrate_switch == s.bitrate_switch
    assert a.recv(timeout=0.05) is None  # own frames are not delivered back


def test_ordering_is_preserved(open_pair: OpenPair) -> None:
    a, b = open_pair(FD_BUS)
    ids = [(i * 37) % 0x7FF for i in range(300)]
    for i, fid in enumerate(ids):
        a.send(can.Message(arbitration_id=fid, data=i.to_bytes(2, "little"), is_fd=True,
                           is_extended_id=False, timestamp=i * 1e-3))  # fmt: skip
        if i % 50 == 49:
            _flush(a)
    got = _recv_all(b, len(ids))
    assert [m.arbitration_id for m in got] == ids
    assert [int.from_bytes(m.data, "little") for m in got] == list(range(300))


def test_batch_of_n_frames_is_one_sample(open_pair: OpenPair) -> None:
    a, b = open_pair(FD_BUS)
    n = 64
    before = b.stats()["batches_received"] if isinstance(b, ZenohCanBus) else 0
    for i in range(n):
        a.send(can.Message(arbitration_id=0x100 + i, data=bytes([i] * 8), is_fd=True,
                           is_extended_id=False, timestamp=0.002))  # fmt: skip
    if isinstance(a, ZenohCanBus):
        assert b.recv(timeout=0.1) is None  # nothing leaves before the flush
        assert a.flush_batch() == 0
        assert isinstance(b, ZenohCanBus)
        b.wait_for_batches(["pc"], 0, 5.0)
        assert b.stats()["batches_received"] - before == 1
        assert b.pending == n
        a.flush_batch()  # an empty batch is published too
        b.wait_for_batches(["pc"], 1, 5.0)
    got = _recv_all(b, n)
    assert [m.arbitration_id for m in got] == [0x100 + i for i in range(n)]


def test_wait_for_batches_timeout_names_the_peer(open_pair: OpenPair) -> None:
    a, b = open_pair(FD_BUS)
    if not isinstance(b, ZenohCanBus):
        pytest.skip(f"{open_pair.kind} has no batches to wait for")  # type: ignore[attr-defined]
    assert isinstance(a, ZenohCanBus)
    a.flush_batch()
    b.wait_for_batches(["pc"], 0, 5.0)
    with pytest.raises(PeerTimeoutError, match=r"'ghost' \(last none\)") as e:
        b.wait_for_batches(["pc", "ghost"], 0, 0.2)
    assert "'pc'" not in str(e.value)
    with pytest.raises(PeerTimeoutError, match=r"no batch 5 .*'pc' \(last 0\)"):
        b.wait_for_batches(["pc"], 5, 0.2)
    with pytest.raises(PeerTimeoutError, match="ghost"):
        b.wait_for_nodes(["pc", "ghost"], 0.2)


def test_can_bus_entry_point_gives_the_plugin() -> None:
    ep = loopback_endpoint()
    bus = can.Bus(interface="hil_zenoh", channel="ep_test", node="n", listen=ep,
                  ignore_config=True)  # fmt: skip
    try:
        assert isinstance(bus, ZenohCanBus)
        assert bus.key == "hil/rig/can/ep_test"
        assert bus.protocol == can.CanProtocol.CAN_FD
    finally:
        bus.shutdown()


@pytest.mark.parametrize("cfg_name", sorted(script.CFGS))
def test_endpoints_over_transport_match_the_reference(open_pair: OpenPair, cfg_name: str) -> None:
    """The determinism property: same frames at the same ticks, same counters. Not on
    SocketCAN: a kernel frame carries no simulated send time (the kernel stamps it, and the
    endpoint takes the previous tick), so a lockstep exchange cannot be bit-identical there."""
    if open_pair.kind == "socketcan":  # type: ignore[attr-defined]
        pytest.skip("SocketCAN carries no simulated send time: lockstep equality does not apply")
    ref = script.reference(cfg_name)
    cfg = script.CFGS[cfg_name]
    pc, boards = open_pair(cfg)
    got = script.run_pair(pc, boards, cfg, wait=isinstance(pc, ZenohCanBus))
    assert json.loads(json.dumps(got)) == json.loads(json.dumps(ref))
    c = ref["pc"]["counters"]
    assert c["frames_received"] > 0 and c["frames_delivered"] > 0
    if cfg_name == "fd":
        assert ref["pc"]["counters"]["frames_lost"] > 0  # the lossy link did lose some
    else:
        assert c["late_frames"] > 0 and c["deadline_misses"] > 0 and c["bus_load_max"] == 1.0
    # both ends of the bus modelled the same wire
    for k in ("late_frames", "deadline_misses", "bus_load", "bus_load_max", "backlog_frames"):
        assert ref["pc"]["counters"][k] == ref["boards"]["counters"][k]


def test_endpoints_across_two_processes_match_the_reference() -> None:
    """PC here, boards in a subprocess (never fork after opening Zenoh), over hil_zenoh."""
    cfg_name = "fd"
    ref = script.reference(cfg_name)
    channel = f"x{uuid.uuid4().hex[:10]}"
    ep = loopback_endpoint()
    cfg = script.CFGS[cfg_name].model_copy(update={"interface": "hil_zenoh", "channel": channel})
    pc = open_can_bus(cfg, "pc", ZenohConfig(listen=(ep,)), "rig")
    child = subprocess.Popen(
        [sys.executable, str(Path(script.__file__)), "--role", "boards", "--cfg", cfg_name,
         "--channel", channel, "--connect", ep],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )  # fmt: skip
    try:
        assert isinstance(pc, ZenohCanBus)
        pc.wait_for_nodes(["boards"], 20)
        mine = script.run_side(pc, cfg, "pc")
        out, err = child.communicate(timeout=30)
    finally:
        if child.poll() is None:
            child.kill()
            child.communicate()
        pc.shutdown()
    assert child.returncode == 0, err
    theirs = json.loads(out.strip().splitlines()[-1])
    assert json.loads(json.dumps(mine)) == json.loads(json.dumps(ref["pc"]))
    assert theirs == json.loads(json.dumps(ref["boards"]))
