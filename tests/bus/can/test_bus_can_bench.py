"""Smoke test of the transport benchmarks (the figures themselves come from ``hil bench``)."""

from __future__ import annotations

from bus.can.bench import send_rate
from bus.can.transports import open_can_bus
from bus.config import CanBusConfig
from bus.zenoh.round_trip import bare_zenoh_round_trip, frame_vs_bare, zenoh_can_round_trip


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


def test_frame_round_trip_beside_bare_zenoh_of_the_same_payload() -> None:
    """Figures only (wall-clock speed is never asserted): every path measured n times, the
    bare ping-pong with the frame's sample size, the ratio the medians'."""
    out = frame_vs_bare(n=30, warmup=5, block=7)
    assert set(out) == {"hil_zenoh_frame", "bare_zenoh_frame", "hil_zenoh_frame_polled"}
    for r in out.values():
        assert r["n"] == 30 and 0 < r["median_us"] <= r["p99_us"] < 1e6
    frame, bare = out["hil_zenoh_frame"], out["bare_zenoh_frame"]
    assert frame["payload_bytes"] == bare["payload_bytes"] > 8 + 14 + 16
    assert frame["ratio_to_bare"] == frame["median_us"] / bare["median_us"]
