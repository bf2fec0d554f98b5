"""Throughput and latency of the CAN transports (for ``hil bench`` and the notes).

* :func:`send_rate` — frames/s through ``send`` (+ ``flush_batch`` every ``batch`` frames).
* :func:`zenoh_can_round_trip` — a batch of frames to an echo node in another OS process
  and back, over ``hil_zenoh``, each way one Zenoh sample (what one lockstep tick costs).
* :func:`bare_zenoh_round_trip` — the same ping-pong with bare ``put``/subscriber, for
  comparison.

The echo nodes run as ``python -m bus.can_bench {can-echo,zenoh-echo} --connect EP``
(started with ``subprocess``: never fork a process that has opened Zenoh).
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

from bus.config import ZenohConfig
from bus.errors import PeerTimeoutError
from bus.zenoh_can import ZenohCanBus
from bus.zenoh_session import close_session, loopback_endpoint, open_session

_STOP = b"stop"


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


def _stats(samples_s: list[float]) -> dict[str, float]:
    us = sorted(s * 1e6 for s in samples_s)
    return {
        "median_us": statistics.median(us),
        "p99_us": us[min(len(us) - 1, round(0.99 * (len(us) - 1)))],
        "n": len(us),
    }


def _spawn(kind: str, ep: str, channel: str) -> subprocess.Popen[str]:
    cmd = [sys.executable, "-m", "bus.can_bench", kind, "--connect", ep, "--channel", channel]
    return subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


def zenoh_can_round_trip(
    n: int = 1000, frames_per_batch: int = 6, warmup: int = 50
) -> dict[str, float]:
    """Median/p99 of one batched round trip to an echo process over ``hil_zenoh``."""
    ep, channel = loopback_endpoint(), f"bench{uuid.uuid4().hex[:8]}"
    bus = ZenohCanBus(channel, node="ping", zenoh_config=ZenohConfig(listen=(ep,)))
    child = _spawn("can-echo", ep, channel)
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


def bare_zenoh_round_trip(n: int = 1000, payload: int = 100, warmup: int = 50) -> dict[str, float]:
    """Median/p99 of a bare Zenoh put → echo process → put back."""
    ep, channel = loopback_endpoint(), f"bench{uuid.uuid4().hex[:8]}"
    session = open_session(ZenohConfig(listen=(ep,)))
    child = _spawn("zenoh-echo", ep, channel)
    got = threading.Event()
    sub = session.declare_subscriber(f"bench/{channel}/pong", lambda s: got.set())
    pub = session.declare_publisher(f"bench/{channel}/ping")
    try:
        deadline = time.monotonic() + 20.0
        while True:  # until the echo answers
            got.clear()
            pub.put(b"hello")
            if got.wait(0.05):
                break
            if time.monotonic() > deadline:
                raise TimeoutError("zenoh echo process did not answer")
        time.sleep(0.1)  # let the answers to extra hellos arrive before measuring
        data, times = bytes(payload), []
        for i in range(warmup + n):
            got.clear()
            t0 = time.perf_counter()
            pub.put(data)
            if not got.wait(5.0):
                raise TimeoutError("zenoh echo stopped answering")
            if i >= warmup:
                times.append(time.perf_counter() - t0)
        pub.put(_STOP)
        return _stats(times)
    finally:
        sub.undeclare()
        pub.undeclare()
        close_session(session)
        _stop(child)


def _stop(child: subprocess.Popen[str]) -> None:
    try:
        child.wait(timeout=10)
    except subprocess.TimeoutExpired:
        child.kill()
        child.wait()


def _can_echo(ep: str, channel: str) -> None:
    bus = ZenohCanBus(channel, node="echo", zenoh_config=ZenohConfig(connect=(ep,)))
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
            while (msg := bus.recv(timeout=0)) is not None:
                bus.send(msg)
            bus.flush_batch()
            seq += 1
    finally:
        bus.shutdown()


def _zenoh_echo(ep: str, channel: str) -> None:
    session = open_session(ZenohConfig(connect=(ep,)))
    pub = session.declare_publisher(f"bench/{channel}/pong")
    done = threading.Event()
    last = [time.monotonic()]

    def on(sample: Any) -> None:
        last[0] = time.monotonic()
        payload = sample.payload.to_bytes()
        if payload == _STOP:
            done.set()
        else:
            pub.put(payload)

    sub = session.declare_subscriber(f"bench/{channel}/ping", on)
    try:
        while not done.wait(0.1) and time.monotonic() - last[0] < 20.0:
            pass
    finally:
        sub.undeclare()
        close_session(session)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("kind", choices=["can-echo", "zenoh-echo"])
    p.add_argument("--connect", required=True)
    p.add_argument("--channel", required=True)
    a = p.parse_args(argv)
    (_can_echo if a.kind == "can-echo" else _zenoh_echo)(a.connect, a.channel)
    return 0


if __name__ == "__main__":
    sys.exit(main())
