"""Smoke test of the transport benchmarks (the figures themselves come from ``hil bench``)."""

from __future__ import annotations

from bus.can.bench import bare_zenoh_round_trip, send_rate, zenoh_can_round_trip
from bus.can.transports import open_can_bus
from bus.config import CanBusConfig


def test_send_rate_virtual() -> None:
    cfg = CanBusConfig(name="bench")
    a, b = open_can_bus(cfg, "a", namespace="bench"), open_can_bus(cfg, "b", namespace="bench")
    try:
        assert send_rate(a, 500) > 1000
    finally:
        a.shutdown()
        b.shutdown()


def test_round_trips_across_processes() -> None:
    can_rt = zenoh_can_round_trip(n=30, frames_per_batch=6, warmup=5)
    bare = bare_zenoh_round_trip(n=30, warmup=5)
    for r in (can_rt, bare):
        assert r["n"] == 30 and 0 < r["median_us"] <= r["p99_us"] < 1e6
