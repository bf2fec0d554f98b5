"""``hil bench`` with tiny settings: the JSON's structure and that every figure is real.

Behaviour only: the figures must exist, be finite and positive, never meet a speed."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import pytest

from hil.bench import TARGETS, TRANSPORTS, body_tables, run_bench, tables


def _positive(x: Any) -> bool:
    return isinstance(x, int | float) and math.isfinite(x) and x > 0


def test_bench_writes_a_complete_summary(tmp_path: Path) -> None:
    summary = run_bench(
        tmp_path,
        repeats=1,
        sim_s=0.2,
        n_frames=300,
        round_trip_n=20,
        body_sim_s=0.1,
        body_timing_n=30,
        endpoint_ticks=50,
        realtime_sim_s=0.2,
        realtime_body_sim_s=0.1,
    )
    on_disk = json.loads((tmp_path / "bench.json").read_text())
    assert on_disk.keys() == summary.keys()
    keys = ("rtf", "inprocess_us_per_tick", "multiprocess_us_per_tick", "can_frames_per_s",
            "round_trip_us", "can_endpoint_us", "whole_body", "targets", "machine",
            "realtime")  # fmt: skip
    for key in keys:
        assert key in on_disk, key
    assert isinstance(on_disk["machine"]["cpu"], str) and on_disk["machine"]["cpu"]

    for name in ("inprocess", "inprocess_virtual_can", "multiprocess"):
        r = on_disk["rtf"][name]
        assert len(r["runs"]) == 1 and all(_positive(r[k]) for k in ("median", "min", "max"))
        assert r["min"] <= r["median"] <= r["max"]
    assert on_disk["traces_identical"] is True and len(on_disk["trace_sha256"]) == 1

    per_tick = on_disk["inprocess_us_per_tick"]
    assert set(per_tick) == {"plant", "boards/rig", "pc", "trace", "total"}
    assert all(_positive(v) for v in per_tick.values())
    assert per_tick["total"] >= max(v for k, v in per_tick.items() if k != "total")
    body = on_disk["whole_body"]
    for mp in (on_disk["multiprocess_us_per_tick"], body["multiprocess_us_per_tick"]):
        assert set(mp) == {"plant", "boards", "pc"}  # the default processes
        for figures in mp.values():
            assert figures.keys() == {
                "wall_us_per_tick",
                "cpu_us_per_tick",
                "main_thread_cpu_us_per_tick",
            }
            assert all(_positive(v) for v in figures.values())

    real = on_disk["realtime"]
    assert set(real) == {"single_joint_inprocess", "single_joint_multiprocess", "body_multiprocess"}
    for name, c in real.items():
        assert c["ticks"] == round(c["sim_s"] * 1000), name
        assert 0 <= c["deadline_misses"] <= c["ticks"]
        assert c["deadline_miss_rate"] == pytest.approx(c["deadline_misses"] / c["ticks"])
        j = c["jitter_us"]
        assert 0 <= j["p50"] <= j["p99"] <= j["max"] and _positive(c["achieved_rate_hz"])
    assert isinstance(real["body_multiprocess"]["fell"], bool)
    assert real["single_joint_inprocess"]["ticks_skipped"] == {}  # one loop: nobody is driven
    for name in ("single_joint_multiprocess", "body_multiprocess"):
        skipped = real[name]["ticks_skipped"]
        assert {"pc"} <= set(skipped), name  # the driven processes (the plant is the master)
        assert all(0 <= n < real[name]["ticks"] for n in skipped.values()), name

    can = on_disk["can_frames_per_s"]
    assert set(can) == set(TRANSPORTS)
    for name, r in can.items():
        if "skipped" in r:
            assert name == "socketcan" and r["skipped"]  # a reason, never a fake figure
        else:
            assert _positive(r["frames_per_s"]) and r["frames"] == 300

    rt = on_disk["round_trip_us"]
    assert set(rt) == {
        "hil_zenoh_frame",
        "bare_zenoh_frame",
        "hil_zenoh_frame_polled",
        "hil_zenoh_batch",
        "hil_zenoh_batch_polled",
        "bare_zenoh",
        "bare_zenoh_polled",
    }
    for r in rt.values():
        assert r["n"] == 20 and _positive(r["median_us"]) and r["median_us"] <= r["p99_us"]
    for roles in on_disk["can_endpoint_us"].values():
        for r in roles.values():
            assert _positive(r["median_us"]) and r["median_us"] <= r["p99_us"]

    assert body["traces_identical"] is True and set(body["rtf"]) == {"inprocess", "multiprocess"}
    nodes = body["inprocess_us_per_tick"]
    assert {"plant", "pc", "trace", "total"} <= set(nodes)
    assert sum(k.startswith("boards/") for k in nodes) == 5  # one board host per bus
    bd = body["breakdown_us_per_tick"]
    assert bd["plant"] == nodes["plant"] and bd["pc"] == nodes["pc"]
    assert bd["boards (all hosts, with their CAN)"] == pytest.approx(
        sum(v for k, v in nodes.items() if k.startswith("boards/"))
    )
    loop = body["pc_in_loop_ms"]
    assert bd["  pc: both estimators"] == pytest.approx(loop["estimators_ms"]["median_ms"] * 1e3)
    iso = body["isolated_ms"]
    for key in ("estimator_staged", "estimator_kinematic", "wbc_update", "wbc_build_solve"):
        assert _positive(iso[key]["median_ms"]) and iso[key]["median_ms"] <= iso[key]["p99_ms"]
    assert body["pc_step_ms"] == pytest.approx(
        sum(
            iso[k]["median_ms"]
            for k in ("estimator_staged", "estimator_kinematic", "wbc_update", "wbc_build_solve")
        )
    )

    tel = body["telemetry"]  # in-process RTF without and with --rerun save, side by side
    for key in ("rtf_off", "rtf_save"):
        assert len(tel[key]["runs"]) == 1 and _positive(tel[key]["median"])
    assert tel["cost"] == pytest.approx(1 - tel["rtf_save"]["median"] / tel["rtf_off"]["median"])
    assert _positive(tel["sink_us_per_tick"]) and tel["rate_3d_hz"] == 60.0
    assert tel["traces_identical"] is True  # telemetry never changes a run

    assert rt["hil_zenoh_frame"]["payload_bytes"] == rt["bare_zenoh_frame"]["payload_bytes"]
    tg = on_disk["targets"]
    assert set(tg) == set(TARGETS)
    assert tg["hil_zenoh_frame_rtt_ratio"]["value"] == rt["hil_zenoh_frame"]["ratio_to_bare"]
    assert tg["body_inprocess_rtf"]["value"] == body["rtf"]["inprocess"]["median"]
    assert tg["single_joint_multiprocess_rtf"]["value"] == on_disk["rtf"]["multiprocess"]["median"]
    assert tg["telemetry_rtf_cost"]["value"] == tel["cost"]
    miss = real["body_multiprocess"]["deadline_miss_rate"]
    assert tg["body_realtime_miss_rate"]["value"] == miss
    for x in tg.values():
        assert x["met"] == (x["value"] >= x["target"] if x["kind"] == "min" else
                            x["value"] <= x["target"])  # fmt: skip
    assert len(tables(summary)) == 5 and len(body_tables(summary)) == 6
