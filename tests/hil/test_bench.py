"""``hil bench`` with tiny settings: the JSON's structure and that every figure is real.

Behaviour only: the figures must exist, be finite and positive, never meet a speed."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from hil.bench import TRANSPORTS, run_bench, tables


def _positive(x: Any) -> bool:
    return isinstance(x, int | float) and math.isfinite(x) and x > 0


def test_bench_writes_a_complete_summary(tmp_path: Path) -> None:
    summary = run_bench(
        tmp_path,
        repeats=1,
        sim_s=0.2,
        n_frames=300,
        round_trip_n=20,
        builds_sim_s=0.3,
        body_timing_n=30,
        endpoint_ticks=50,
    )
    on_disk = json.loads((tmp_path / "bench.json").read_text())
    assert on_disk.keys() == summary.keys()
    for key in ("rtf", "inprocess_us_per_tick", "multiprocess_us_per_tick",
                "can_frames_per_s", "round_trip_us", "can_endpoint_us", "targets",
                "machine"):  # fmt: skip
        assert key in on_disk, key

    for name in ("inprocess", "inprocess_virtual_can", "multiprocess"):
        r = on_disk["rtf"][name]
        assert len(r["runs"]) == 1 and all(_positive(r[k]) for k in ("median", "min", "max"))
        assert r["min"] <= r["median"] <= r["max"]
    assert on_disk["traces_identical"] is True and len(on_disk["trace_sha256"]) == 1

    per_tick = on_disk["inprocess_us_per_tick"]
    assert set(per_tick) == {"plant", "boards/rig", "pc", "trace", "total"}
    assert all(_positive(v) for v in per_tick.values())
    assert per_tick["total"] >= max(v for k, v in per_tick.items() if k != "total")
    mp = on_disk["multiprocess_us_per_tick"]
    assert set(mp) == {"plant", "boards", "pc"}  # the default processes
    for figures in mp.values():
        assert figures.keys() == {
            "wall_us_per_tick",
            "cpu_us_per_tick",
            "main_thread_cpu_us_per_tick",
        }
        assert all(_positive(v) for v in figures.values())

    can = on_disk["can_frames_per_s"]
    assert set(can) == set(TRANSPORTS)
    for name, r in can.items():
        if "skipped" in r:
            assert name == "socketcan" and r["skipped"]  # a reason, never a fake figure
        else:
            assert _positive(r["frames_per_s"]) and r["frames"] == 300

    rt = on_disk["round_trip_us"]
    assert set(rt) == {
        "hil_zenoh_batch",
        "hil_zenoh_batch_polled",
        "bare_zenoh",
        "bare_zenoh_polled",
    }
    for r in rt.values():
        assert r["n"] == 20 and _positive(r["median_us"]) and r["median_us"] <= r["p99_us"]

    assert isinstance(on_disk["targets"]["inprocess_met"], bool)
    ep = on_disk["can_endpoint_us"]
    assert set(ep) == {"native", "reference"}
    for roles in ep.values():
        assert set(roles) == {"pc", "boards"}
        assert all(
            _positive(r["median_us"]) and r["median_us"] <= r["p99_us"] for r in roles.values()
        )
    assert len(tables(summary)) == 5

    builds = on_disk["builds"]  # pure beside compiled (when a fresh tree is built)
    assert on_disk["build"]["build"] in ("pure", "compiled") and builds["compiled_status"]
    for kind in ("single_joint", "whole_body"):
        fig = builds[kind]
        assert fig["traces_identical"] is True
        for b in ("pure", "compiled") if builds["compiled_tree"] else ("pure",):
            assert len(fig[b]["runs"]) == 1 and _positive(fig[b]["median"])
    tg = on_disk["targets"]
    assert tg["inprocess_build"] in builds["single_joint"]
    assert tg["inprocess_rtf"] == builds["single_joint"][tg["inprocess_build"]]["median"]
    ctl = builds["controller"]  # the isolated controller step, in each build too
    names = ("pure", "compiled") if builds["compiled_tree"] else ("pure",)
    for b in names:
        for key in ("estimator_staged", "estimator_kinematic", "wbc_build_solve"):
            x = ctl[b][key]
            assert _positive(x["median_ms"]) and x["median_ms"] <= x["p99_ms"]
        assert ctl[b]["repeats"] == 1 and ctl[b]["n"] == 30
    wt = on_disk["whole_body_targets"]  # each judged on the faster build for it
    for fig, (part, stat) in {
        "estimator_staged_median_ms": ("estimator_staged", "median_ms"),
        "wbc_build_solve_p99_ms": ("wbc_build_solve", "p99_ms"),
    }.items():
        assert wt[fig]["build"] in names
        assert wt[fig]["value"] == min(ctl[b][part][stat] for b in names)
        assert wt[fig]["value"] == ctl[wt[fig]["build"]][part][stat]
    assert wt["body_inprocess_rtf"]["build"] in names
