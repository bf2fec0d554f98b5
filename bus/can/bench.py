"""Throughput and latency of the CAN transports (for ``hil bench`` and the notes).

* :func:`send_rate` — frames/s through ``send`` (+ ``flush_batch`` every ``batch`` frames).
* :func:`through_rate` — frames/s from one bus object to another, every frame received.
* :func:`frame_round_trip` — one CAN frame to an echo program in another OS process and
  back, both on ``hil_zenoh`` with its defaults, written as any python-can program is
  (``send``, then ``recv`` in the main loop); with ``payload_bytes``, the size of that
  frame's Zenoh sample, for :func:`bare_zenoh_round_trip` of the same payload.
* :func:`zenoh_can_round_trip` — a batch of frames to an echo node in another OS process
  and back, over ``hil_zenoh`` as the emulator's nodes use it (batched, simulated time),
  each way one Zenoh sample (what one lockstep tick costs).
* :func:`bare_zenoh_round_trip` — the same ping-pong with bare ``put``/subscriber (the echo
  answers from its callback), for comparison.
* :func:`endpoint_tick` — one :class:`~bus.can.endpoint.CanEndpoint`'s ``receive`` +
  ``send`` per tick on a 6-board bus (memory transport), native or the Python reference.

The round trips receive with a callback (Zenoh's callback thread) or, ``polled=True``, in
the measuring thread itself (:mod:`bus.zenoh.poll`; what the multi-process runtime does).
The echo nodes run as ``python -m bus.can.bench {frame-echo,can-echo,zenoh-echo} --connect
EP`` (started with ``subprocess``: never fork a process that has opened Zenoh).
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import threading
import time
import uuid
from typing import Any

import can

from bus.can.wire import encode_batch, encode_frame
from bus.config import ZenohConfig
from bus.errors import PeerTimeoutError
from bus.zenoh.can_bus import ZenohCanBus
from bus.zenoh.poll import PolledSubscriber
from bus.zenoh.session import close_session, loopback_endpoint, open_session

_STOP = b"stop"
_STOP_ID = 0x7FF  # the frame that ends a frame echo
_SIM = {"batch": True, "preserve_timestamps": True}  # the emulator nodes' settings


def send_rate(bus: can.BusABC, n_frames: int = 20_000, batch: int = 1, n_bytes: int = 8) -> float:
    """Frames per second sent (flushing every ``batch`` frames if the bus batches)."""
    flush = getattr(bus, "flush_batch", None)
    msg = can.Message(arbitration_id=0x201, data=bytes(n_bytes), is_extended_id=False,
                      is_fd=n_bytes > 8, timestamp=0.0)  # fmt: skip
    t0 = time.perf_counter()
    for i in range(n_frames):
        bus.send(msg)
        if flush is not None and (i + 1) % batch == 0:
            flush()
    return n_frames / (time.perf_counter() - t0)


def through_rate(
    tx: can.BusABC,
    rx: can.BusABC,
    n_frames: int = 20_000,
    batch: int = 1,
    n_bytes: int = 8,
    timeout_s: float = 30.0,
) -> float:
    """Frames per second from ``tx`` to ``rx``: ``n_frames`` sent (flushed every ``batch``
    if the bus batches), the clock stops when ``rx`` has received the last one."""
    flush = getattr(tx, "flush_batch", None)
    drain = getattr(rx, "drain_received", None)
    msg = can.Message(arbitration_id=0x201, data=bytes(n_bytes), is_extended_id=False,
                      is_fd=n_bytes > 8, timestamp=0.0)  # fmt: skip

    def take() -> int:
        if drain is not None:
            return len(drain())
        n = 0
        while rx.recv(timeout=0) is not None:
            n += 1
        return n

    got = 0
    t0 = time.perf_counter()
    for i in range(n_frames):
        tx.send(msg)
        if (i + 1) % batch == 0 or i + 1 == n_frames:
            if flush is not None:
                flush()
            got += take()
    deadline = time.monotonic() + timeout_s
    while got < n_frames:
        m = rx.recv(timeout=max(deadline - time.monotonic(), 0.0))
        if m is None:
            raise PeerTimeoutError(f"through_rate: {got} of {n_frames} frames arrived")
        got += 1 + take()
    return n_frames / (time.perf_counter() - t0)


def endpoint_tick(
    n_ticks: int = 5000, boards: int = 6, fd: bool = True, reference: bool = False
) -> dict[str, dict[str, float]]:
    """Wall time per tick of ``receive(t)`` + ``send(frames, t)`` of each endpoint of one
    bus with ``boards`` boards (the PC sends one COMMAND per board, each board its STATUS
    frames), lockstep over the ``memory`` transport: ``{"pc": stats, "boards": stats}``,
    µs. ``reference``: the Python endpoint (:mod:`bus.can.endpoint_reference`) instead."""
    from bus.can import codec
    from bus.can.endpoint import CanEndpoint
    from bus.can.endpoint_reference import ReferenceCanEndpoint
    from bus.can.memory import MemoryCanBus
    from bus.config import CanBusConfig
    from bus.messages import BoardState, Command, Fault, Mode, Status

    cls: Any = ReferenceCanEndpoint if reference else CanEndpoint
    cfg = CanBusConfig(name="bench", fd=fd)
    channel = f"bench-{uuid.uuid4().hex}"
    pc_bus, boards_bus = MemoryCanBus(channel, fd=fd), MemoryCanBus(channel, fd=fd)
    period = 1_000_000
    eps = {
        "pc": cls(pc_bus, cfg, "pc", 1, period),
        "boards": cls(boards_bus, cfg, "boards", 1, period),
    }
    nodes = range(1, boards + 1)
    status = [
        Status(n, 0, BoardState.ENABLED, Mode.TORQUE, Fault.NONE, 0.1, 0.1, 0.0, 1.0, 0.5, 2.0)
        for n in nodes
    ]
    out = {
        "pc": [codec.encode_command(Command(n, Mode.TORQUE, 0, 0.5, 0.1)) for n in nodes],
        "boards": [f for st in status for f in codec.encode_status(st, fd=fd)],
    }
    samples: dict[str, list[float]] = {"pc": [], "boards": []}
    clock = time.perf_counter
    try:
        for k in range(n_ticks):
            t = k * period
            for role, ep in eps.items():
                t0 = clock()
                ep.receive(t)
                ep.send(out[role], t)
                samples[role].append(clock() - t0)
    finally:
        pc_bus.shutdown()
        boards_bus.shutdown()
    warm = n_ticks // 10
    return {role: _stats(s[warm:]) for role, s in samples.items()}


def _stats(samples_s: list[float]) -> dict[str, float]:
    us = sorted(s * 1e6 for s in samples_s)
    return {
        "median_us": statistics.median(us),
        "p99_us": us[min(len(us) - 1, round(0.99 * (len(us) - 1)))],
        "n": len(us),
    }


def _spawn(kind: str, ep: str, channel: str, polled: bool) -> subprocess.Popen[str]:
    cmd = [sys.executable, "-m", "bus.can.bench", kind, "--connect", ep, "--channel", channel]
    cmd += ["--polled"] if polled else []
    return subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


def _default_bus(endpoint: str, channel: str, polled: bool = False) -> can.BusABC:
    """A ``hil_zenoh`` bus with the interface's defaults but the rendezvous endpoint (and
    python-can's config files ignored, so that the figure is this machine's, not a user's)."""
    extra = {"polled": True} if polled else {}
    return can.Bus(interface="hil_zenoh", channel=channel, endpoint=endpoint,
                   ignore_config=True, **extra)  # fmt: skip


def frame_round_trip(
    n: int = 1000, warmup: int = 50, n_bytes: int = 8, polled: bool = False
) -> dict[str, float]:
    """Median/p99 of one ``n_bytes`` frame to an echo process and back, both buses opened
    with ``hil_zenoh``'s defaults (they meet on a rendezvous endpoint of their own: a free
    loopback port); ``payload_bytes``: the size of one such frame's Zenoh sample."""
    ep, channel = loopback_endpoint(), f"bench{uuid.uuid4().hex[:8]}"
    bus = _default_bus(ep, channel)
    child = _spawn("frame-echo", ep, channel, polled)
    msg = can.Message(arbitration_id=0x201, data=bytes(n_bytes), is_extended_id=False,
                      is_fd=n_bytes > 8, bitrate_switch=n_bytes > 8)  # fmt: skip
    try:
        deadline = time.monotonic() + 20.0
        while True:  # until the echo answers
            bus.send(msg)
            if bus.recv(timeout=0.05) is not None:
                break
            if time.monotonic() > deadline or child.poll() is not None:
                raise PeerTimeoutError("hil_zenoh echo process did not answer")
        time.sleep(0.1)  # let the answers to extra probes arrive before measuring
        while bus.recv(timeout=0) is not None:
            pass
        times = []
        for i in range(warmup + n):
            t0 = time.perf_counter()
            bus.send(msg)
            if bus.recv(timeout=5.0) is None:
                raise PeerTimeoutError("hil_zenoh echo stopped answering")
            if i >= warmup:
                times.append(time.perf_counter() - t0)
        bus.send(can.Message(arbitration_id=_STOP_ID, data=_STOP, is_extended_id=False))
        out = _stats(times)
        out["payload_bytes"] = len(encode_batch(bus.node, 0, [encode_frame(msg, 0)]))  # type: ignore[attr-defined]
        return out
    finally:
        bus.shutdown()
        _stop(child)


def zenoh_can_round_trip(
    n: int = 1000, frames_per_batch: int = 6, warmup: int = 50, polled: bool = False
) -> dict[str, float]:
    """Median/p99 of one batched round trip to an echo process over ``hil_zenoh``."""
    ep, channel = loopback_endpoint(), f"bench{uuid.uuid4().hex[:8]}"
    bus = ZenohCanBus(
        channel, node="ping", zenoh_config=ZenohConfig(listen=(ep,)), polled=polled, **_SIM
    )
    child = _spawn("can-echo", ep, channel, polled)
    try:
        bus.wait_for_nodes(["echo"], 20.0)
        msg = can.Message(arbitration_id=0x201, data=bytes(8), is_extended_id=False)
        times = []
        for i in range(warmup + n):
            t0 = time.perf_counter()
            for _ in range(frames_per_batch):
                bus.send(msg)
            bus.flush_batch()
            bus.wait_for_batches(["echo"], i, 5.0)
            for _ in range(frames_per_batch):
                assert bus.recv(timeout=0) is not None
            if i >= warmup:
                times.append(time.perf_counter() - t0)
        out = _stats(times)
        out["frames_per_batch"] = frames_per_batch
        return out
    finally:
        bus.shutdown()
        _stop(child)


class _Inbox:
    """The pong side of a bare ping-pong: a callback setting an event, or polled."""

    def __init__(self, session: Any, key: str, polled: bool) -> None:
        self._poll = PolledSubscriber(session, key) if polled else None
        self._got = threading.Event()
        self._sub = None if polled else session.declare_subscriber(key, self._on)

    def _on(self, sample: Any) -> None:
        self._got.set()

    def wait(self, timeout_s: float) -> bool:
        """One sample arrived within ``timeout_s`` (then it is consumed)."""
        if self._poll is not None:
            return self._poll.recv(timeout_s) is not None
        ok = self._got.wait(timeout_s)
        self._got.clear()
        return ok

    def flush(self) -> None:
        if self._poll is not None:
            while self._poll.try_recv() is not None:
                pass
        self._got.clear()

    def close(self) -> None:
        if self._poll is not None:
            self._poll.close()
        if self._sub is not None:
            self._sub.undeclare()


def bare_zenoh_round_trip(
    n: int = 1000, payload: int = 100, warmup: int = 50, polled: bool = False
) -> dict[str, float]:
    """Median/p99 of a bare Zenoh put → echo process → put back."""
    ep, channel = loopback_endpoint(), f"bench{uuid.uuid4().hex[:8]}"
    session = open_session(ZenohConfig(listen=(ep,)))
    child = _spawn("zenoh-echo", ep, channel, polled)
    inbox = _Inbox(session, f"bench/{channel}/pong", polled)
    pub = session.declare_publisher(f"bench/{channel}/ping", express=True)
    try:
        deadline = time.monotonic() + 20.0
        while True:  # until the echo answers
            pub.put(b"hello")
            if inbox.wait(0.05):
                break
            if time.monotonic() > deadline:
                raise TimeoutError("zenoh echo process did not answer")
        time.sleep(0.1)  # let the answers to extra hellos arrive before measuring
        inbox.flush()
        data, times = bytes(payload), []
        for i in range(warmup + n):
            t0 = time.perf_counter()
            pub.put(data)
            if not inbox.wait(5.0):
                raise TimeoutError("zenoh echo stopped answering")
            if i >= warmup:
                times.append(time.perf_counter() - t0)
        pub.put(_STOP)
        out = _stats(times)
        out["payload_bytes"] = payload
        return out
    finally:
        inbox.close()
        pub.undeclare()
        close_session(session)
        _stop(child)


def _stop(child: subprocess.Popen[str]) -> None:
    try:
        child.wait(timeout=10)
    except subprocess.TimeoutExpired:
        child.kill()
        child.wait()


def _can_echo(ep: str, channel: str, polled: bool) -> None:
    bus = ZenohCanBus(
        channel, node="echo", zenoh_config=ZenohConfig(connect=(ep,)), polled=polled, **_SIM
    )
    try:
        bus.wait_for_nodes(["ping"], 20.0)
        seq = 0
        while True:
            try:
                bus.wait_for_batches(["ping"], seq, 0.2)
            except PeerTimeoutError:
                if "ping" in bus.peers:
                    continue
                return  # the pinger has gone
            for msg in bus.drain_received():
                bus.send(msg)
            bus.flush_batch()
            seq += 1
    finally:
        bus.shutdown()


def _frame_echo(ep: str, channel: str, polled: bool) -> None:
    bus = _default_bus(ep, channel, polled)
    try:
        while (msg := bus.recv(timeout=20.0)) is not None and msg.arbitration_id != _STOP_ID:
            bus.send(msg)
    finally:
        bus.shutdown()


def _zenoh_echo(ep: str, channel: str, polled: bool) -> None:
    session = open_session(ZenohConfig(connect=(ep,)))
    pub = session.declare_publisher(f"bench/{channel}/pong", express=True)
    key = f"bench/{channel}/ping"
    try:
        if polled:
            sub = PolledSubscriber(session, key)
            while (sample := sub.recv(20.0)) is not None:
                payload = sample.payload.to_bytes()
                if payload == _STOP:
                    break
                pub.put(payload)
            sub.close()
            return
        done = threading.Event()
        last = [time.monotonic()]

        def on(sample: Any) -> None:
            last[0] = time.monotonic()
            payload = sample.payload.to_bytes()
            if payload == _STOP:
                done.set()
            else:
                pub.put(payload)

        cb = session.declare_subscriber(key, on)
        while not done.wait(0.1) and time.monotonic() - last[0] < 20.0:
            pass
        cb.undeclare()
    finally:
        close_session(session)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("kind", choices=["frame-echo", "can-echo", "zenoh-echo"])
    p.add_argument("--connect", required=True)
    p.add_argument("--channel", required=True)
    p.add_argument("--polled", action="store_true", help="receive in the main thread")
    a = p.parse_args(argv)
    echo = {"frame-echo": _frame_echo, "can-echo": _can_echo, "zenoh-echo": _zenoh_echo}
    echo[a.kind](a.connect, a.channel, a.polled)
    return 0


if __name__ == "__main__":
    sys.exit(main())
