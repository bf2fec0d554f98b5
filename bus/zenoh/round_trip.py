"""Round trips across OS processes over Zenoh (for ``hil bench``; see docs/design-notes.md).

* :func:`frame_vs_bare` — the figure of issue #17, side by side: one CAN frame to an echo
  program and back over ``hil_zenoh`` with its defaults, written as any python-can program
  is (``send``, then ``recv`` in the main loop), and a bare Zenoh ``put`` to an echo that
  answers from its subscriber callback, with the same payload (the frame's Zenoh sample);
  both echoes run at once and the two are measured in alternating blocks, so that both see
  the same machine load; beside them the frame with both buses ``polled``.
* :func:`zenoh_can_round_trip` — a batch of frames to an echo node and back, over
  ``hil_zenoh`` as the emulator's nodes use it (batched, simulated time), each way one
  Zenoh sample (what one lockstep tick costs).
* :func:`bare_zenoh_round_trip` — the bare ping-pong alone.

Receiving is with a callback (Zenoh's callback thread) or, ``polled``, in the measuring
thread itself (:mod:`bus.zenoh.poll`; what the multi-process runtime does). The echoes run
as ``python -m bus.zenoh.round_trip {frame-echo,can-echo,zenoh-echo} --connect EP``
(started with ``subprocess``: never fork a process that has opened Zenoh).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import threading
import time
import uuid
from typing import Any

import can

from bus.can.bench import latency_stats
from bus.can.wire import encode_batch, encode_frame
from bus.config import ZenohConfig
from bus.errors import PeerTimeoutError
from bus.zenoh.can_bus import ZenohCanBus
from bus.zenoh.poll import PolledSubscriber
from bus.zenoh.session import close_session, loopback_endpoint, open_session

_STOP = b"stop"
_STOP_ID = 0x7FF  # the frame that ends a frame echo
_SIM: dict[str, Any] = {"batch": True, "preserve_timestamps": True}  # the emulator nodes' settings
_START_S = 20.0  # an echo process's time to start and answer


def _spawn(kind: str, ep: str, channel: str, polled: bool) -> subprocess.Popen[str]:
    cmd = [sys.executable, "-m", "bus.zenoh.round_trip", kind, "--connect", ep]
    cmd += ["--channel", channel] + (["--polled"] if polled else [])
    return subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


def _stop(child: subprocess.Popen[str]) -> None:
    try:
        child.wait(timeout=10)
    except subprocess.TimeoutExpired:
        child.kill()
        child.wait()


def _default_bus(endpoint: str, channel: str, polled: bool = False) -> can.BusABC:
    """A ``hil_zenoh`` bus with the interface's defaults but the rendezvous endpoint (and
    python-can's config files ignored: the figure is this machine's, not a user's)."""
    extra: dict[str, Any] = {"polled": True} if polled else {}
    return can.Bus(interface="hil_zenoh", channel=channel, endpoint=endpoint,
                   ignore_config=True, **extra)  # fmt: skip


class _FramePing:
    """A default ``hil_zenoh`` bus here, its echo in another process."""

    def __init__(self, polled: bool = False, n_bytes: int = 8) -> None:
        ep, channel = loopback_endpoint(), f"bench{uuid.uuid4().hex[:8]}"
        self.bus = _default_bus(ep, channel, polled)
        self.child = _spawn("frame-echo", ep, channel, polled)
        fd = n_bytes > 8
        self.msg = can.Message(arbitration_id=0x201, data=bytes(n_bytes), is_extended_id=False,
                               is_fd=fd, bitrate_switch=fd)  # fmt: skip
        node: str = self.bus.node  # type: ignore[attr-defined]
        self.payload_bytes = len(encode_batch(node, 0, [encode_frame(self.msg, 0)]))

    def ready(self) -> None:
        deadline = time.monotonic() + _START_S
        while True:  # until the echo answers
            self.bus.send(self.msg)
            if self.bus.recv(timeout=0.05) is not None:
                break
            if time.monotonic() > deadline or self.child.poll() is not None:
                raise PeerTimeoutError("hil_zenoh echo process did not answer")
        time.sleep(0.1)  # let the answers to extra probes arrive before measuring
        while self.bus.recv(timeout=0) is not None:
            pass

    def once(self) -> float:
        t0 = time.perf_counter()
        self.bus.send(self.msg)
        if self.bus.recv(timeout=5.0) is None:
            raise PeerTimeoutError("hil_zenoh echo stopped answering")
        return time.perf_counter() - t0

    def close(self) -> None:
        try:
            self.bus.send(can.Message(arbitration_id=_STOP_ID, data=_STOP, is_extended_id=False))
        finally:
            self.bus.shutdown()
            _stop(self.child)


class _BarePing:
    """A bare Zenoh session here, its echo (answering from its callback) in another process."""

    def __init__(self, payload: int, polled: bool = False) -> None:
        ep, channel = loopback_endpoint(), f"bench{uuid.uuid4().hex[:8]}"
        self.session = open_session(ZenohConfig(listen=(ep,)))
        self.child = _spawn("zenoh-echo", ep, channel, polled)
        self._poll = PolledSubscriber(self.session, f"bench/{channel}/pong") if polled else None
        self._got = threading.Event()
        pong = f"bench/{channel}/pong"
        self._sub = None if polled else self.session.declare_subscriber(pong, self._on)
        self.pub = self.session.declare_publisher(f"bench/{channel}/ping", express=True)
        self.data = bytes(payload)
        self.payload_bytes = payload

    def _on(self, sample: Any) -> None:
        self._got.set()

    def _wait(self, timeout_s: float) -> bool:
        """One sample arrived within ``timeout_s`` (then it is consumed)."""
        if self._poll is not None:
            return self._poll.recv(timeout_s) is not None
        ok = self._got.wait(timeout_s)
        self._got.clear()
        return ok

    def ready(self) -> None:
        deadline = time.monotonic() + _START_S
        while True:  # until the echo answers
            self.pub.put(b"hello")
            if self._wait(0.05):
                break
            if time.monotonic() > deadline or self.child.poll() is not None:
                raise PeerTimeoutError("zenoh echo process did not answer")
        time.sleep(0.1)  # let the answers to extra hellos arrive before measuring
        if self._poll is not None:
            while self._poll.try_recv() is not None:
                pass
        self._got.clear()

    def once(self) -> float:
        t0 = time.perf_counter()
        self.pub.put(self.data)
        if not self._wait(5.0):
            raise PeerTimeoutError("zenoh echo stopped answering")
        return time.perf_counter() - t0

    def close(self) -> None:
        try:
            self.pub.put(_STOP)
        finally:
            if self._poll is not None:
                self._poll.close()
            if self._sub is not None:
                self._sub.undeclare()
            self.pub.undeclare()
            close_session(self.session)
            _stop(self.child)


def _alternate(pings: dict[str, Any], n: int, warmup: int, block: int) -> dict[str, list[float]]:
    """``n`` round trips of each ping after ``warmup``, in alternating blocks of ``block``."""
    for p in pings.values():
        p.ready()
        for _ in range(warmup):
            p.once()
    times: dict[str, list[float]] = {name: [] for name in pings}
    while any(len(t) < n for t in times.values()):
        for name, p in pings.items():
            times[name] += [p.once() for _ in range(min(block, n - len(times[name])))]
    return times


def frame_vs_bare(n: int = 1000, warmup: int = 50, block: int = 50) -> dict[str, dict[str, float]]:
    """``hil_zenoh_frame`` (defaults; with ``ratio_to_bare``, median over median),
    ``bare_zenoh_frame`` (the same payload, ``payload_bytes``) and ``hil_zenoh_frame_polled``
    (both buses polled), side by side (see the module doc)."""
    pings: dict[str, Any] = {"hil_zenoh_frame": _FramePing()}
    try:
        pings["bare_zenoh_frame"] = _BarePing(pings["hil_zenoh_frame"].payload_bytes)
        pings["hil_zenoh_frame_polled"] = _FramePing(polled=True)
        times = _alternate(pings, n, warmup, block)
    finally:
        for p in pings.values():
            p.close()
    out = {name: {**latency_stats(t), "payload_bytes": pings[name].payload_bytes}
           for name, t in times.items()}  # fmt: skip
    out["hil_zenoh_frame"]["ratio_to_bare"] = (
        out["hil_zenoh_frame"]["median_us"] / out["bare_zenoh_frame"]["median_us"]
    )
    return out


def bare_zenoh_round_trip(
    n: int = 1000, payload: int = 100, warmup: int = 50, polled: bool = False
) -> dict[str, float]:
    """Median/p99 of a bare Zenoh put → echo process → put back."""
    ping = _BarePing(payload, polled)
    try:
        times = _alternate({"bare": ping}, n, warmup, n)["bare"]
    finally:
        ping.close()
    return {**latency_stats(times), "payload_bytes": payload}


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
        bus.wait_for_nodes(["echo"], _START_S)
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
        out = latency_stats(times)
        out["frames_per_batch"] = frames_per_batch
        return out
    finally:
        bus.shutdown()
        _stop(child)


def _frame_echo(ep: str, channel: str, polled: bool) -> None:
    bus = _default_bus(ep, channel, polled)
    try:
        while (msg := bus.recv(timeout=_START_S)) is not None and msg.arbitration_id != _STOP_ID:
            bus.send(msg)
    finally:
        bus.shutdown()


def _can_echo(ep: str, channel: str, polled: bool) -> None:
    bus = ZenohCanBus(
        channel, node="echo", zenoh_config=ZenohConfig(connect=(ep,)), polled=polled, **_SIM
    )
    try:
        bus.wait_for_nodes(["ping"], _START_S)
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


def _zenoh_echo(ep: str, channel: str, polled: bool) -> None:
    session = open_session(ZenohConfig(connect=(ep,)))
    pub = session.declare_publisher(f"bench/{channel}/pong", express=True)
    key = f"bench/{channel}/ping"
    try:
        if polled:
            sub = PolledSubscriber(session, key)
            while (sample := sub.recv(_START_S)) is not None:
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
        while not done.wait(0.1) and time.monotonic() - last[0] < _START_S:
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
