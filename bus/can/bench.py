"""Throughput and latency of the CAN transports (for ``hil bench`` and the notes).

* :func:`send_rate` — frames/s through ``send`` (+ ``flush_batch`` every ``batch`` frames).
* :func:`through_rate` — frames/s from one bus object to another, every frame received.
* :func:`endpoint_tick` — one :class:`~bus.can.endpoint.CanEndpoint`'s ``receive`` +
  ``send`` per tick on a 6-board bus (memory transport), native or the Python reference.

Round trips across processes over Zenoh are :mod:`bus.zenoh.round_trip`.
"""

from __future__ import annotations

import statistics
import time
import uuid
from typing import Any

import can

from bus.errors import PeerTimeoutError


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
    return {role: latency_stats(s[warm:]) for role, s in samples.items()}


def latency_stats(samples_s: list[float]) -> dict[str, float]:
    """Median, p99 (µs) and count of latencies given in seconds."""
    us = sorted(s * 1e6 for s in samples_s)
    return {
        "median_us": statistics.median(us),
        "p99_us": us[min(len(us) - 1, round(0.99 * (len(us) - 1)))],
        "n": len(us),
    }
