"""Experiment cells (hil.experiments.cells): cached by their config hash so that a sweep
resumes, a broken cell reported and retried, and the same cells run on a Dask cluster of two
workers give the same records as local processes."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from hil.experiments.cells import SchedulerError, cell_key, run_cells
from hil.experiments.delay_placement import bode_scenario, run_cell


def _bode_cells() -> list[dict]:
    out = []
    for d, p in ((0.0, "onboard"), (2.0, "pc")):
        s = bode_scenario(d, p, settle_s=0.5, measure_s=1.0)
        out.append({"delay_ms": d, "placement": p, "kind": "bode", "settle_s": 0.5,
                    "scenario": s.model_dump_json()})  # fmt: skip
    return out


def test_the_key_is_the_configs_hash() -> None:
    a, b = _bode_cells()
    assert cell_key(run_cell, a) == cell_key(run_cell, json.loads(json.dumps(a)))
    assert cell_key(run_cell, a) != cell_key(run_cell, b)
    assert cell_key(run_cell, a) != cell_key(run_cell, {**a, "settle_s": 0.6})


def test_cached_cells_are_not_run_again_and_a_broken_one_is_retried(tmp_path: Path) -> None:
    cells = [*_bode_cells(), {"kind": "nope", "delay_ms": 0.0, "placement": "pc"}]
    first = run_cells(run_cell, cells, tmp_path, workers=2, progress=False)
    assert (first.cached, first.ran) == (0, 3)
    assert "unknown cell kind 'nope'" in first.records[2]["error"]
    for rec in first.records[:2]:
        assert rec["faults_raised"] == {} and -40 < rec["gain_db_at_1hz"] < 10
    assert len(list(tmp_path.glob("*.json"))) == 2  # the broken cell is not cached
    again = run_cells(run_cell, cells, tmp_path, workers=2, progress=False)
    assert (again.cached, again.ran) == (2, 1)
    assert again.records[:2] == first.records[:2]  # read back, wall time included
    (tmp_path / f"{cell_key(run_cell, cells[0])}.json").unlink()  # an interrupted sweep
    resumed = run_cells(run_cell, cells[:2], tmp_path, workers=1, progress=False)
    assert (resumed.cached, resumed.ran) == (1, 1)
    assert resumed.records[0]["phase_lag_ms_at_1hz"] == first.records[0]["phase_lag_ms_at_1hz"]


def test_a_dask_cluster_of_two_workers_runs_the_same_cells(tmp_path: Path) -> None:
    distributed = pytest.importorskip("distributed", reason="the [cluster] extra")
    cells = _bode_cells()
    local = run_cells(run_cell, cells, tmp_path / "local", workers=1, progress=False)
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
        host="127.0.0.1",
    ) as cluster:  # fmt: skip
        remote = run_cells(
            run_cell, cells, tmp_path / "dask", scheduler=cluster.scheduler_address,
            progress=False,
        )  # fmt: skip
        with distributed.Client(cluster) as client:
            assert len(client.scheduler_info()["workers"]) == 2
    assert remote.ran == 2
    for a, b in zip(local.records, remote.records, strict=True):
        assert {k: v for k, v in a.items() if k != "wall_s"} == {
            k: v for k, v in b.items() if k != "wall_s"
        }  # deterministic: the same numbers wherever they ran
    with pytest.raises(SchedulerError, match="no Dask scheduler answers"):
        run_cells(run_cell, cells, tmp_path / "x", scheduler="tcp://127.0.0.1:9", progress=False)


def test_the_pc_gain_of_each_delay_is_the_best_tracking_one_that_stood() -> None:
    from hil.experiments.delay_placement import chosen_gains

    cells = [{"delay_ms": d, "kp_v_per_nm": g} for d in (0.0, 7.5) for g in (0.05, 1.0, 4.0)]
    records = [
        {"fell": False, "torque_rms_error_nm": 0.9},
        {"fell": False, "torque_rms_error_nm": 0.2},
        {"fell": False, "torque_rms_error_nm": 0.1, "faults_raised": {"LKneeSag": ["OVERCURRENT"]}},
        {"fell": False, "torque_rms_error_nm": 4.0},
        {"fell": True, "torque_rms_error_nm": 1.0},
        {"error": "RuntimeError: diverged"},
    ]
    got = chosen_gains(cells, records)
    assert got[0.0]["kp_v_per_nm"] == 1.0  # 4.0 tracked better but raised a board fault
    assert got[7.5]["kp_v_per_nm"] == 0.05  # the only one that stood
    assert [t["fault"] for t in got[0.0]["tried"]] == [None, None, "LKneeSag ['OVERCURRENT']"]
    none = chosen_gains(cells[3:], [{"fell": True, "torque_rms_error_nm": 1.0}] * 3)
    assert none[7.5] == {**none[7.5], "kp_v_per_nm": 0.05, "note": "no gain stood: the smallest"}
