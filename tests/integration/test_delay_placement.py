"""``hil experiment delay-placement --quick`` on three delays: every cell present with values
in physical ranges; at 0 ms the placements close, at 7.5 ms one way the PC loop measurably
worse; the PC loop's lag follows the configured delay (0 → 2 ms and 2 → 7.5 ms); a rerun
reads every cell from the cache, and one lost cell is all that runs again."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from hil.cli import app
from hil.experiments.delay_report import COLUMNS

runner = CliRunner()
DELAYS = ("0", "2", "7.5")


@pytest.fixture(scope="module")
def sweep(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("delay_placement")
    args = ["experiment", "delay-placement", "--quick", "--out", str(out), "--workers", "2"]
    r = runner.invoke(app, [*args, *(x for d in DELAYS for x in ("--delay", d))])
    assert r.exit_code == 0, r.output
    assert "39 cells (0 cached, 39 run)" in r.output
    return out


def _rows(out: Path) -> dict[tuple[float, str], dict[str, str]]:
    rows = list(csv.DictReader((out / "results.csv").open()))
    return {(float(r["delay_ms"]), r["placement"]): r for r in rows}


@pytest.mark.slow
def test_every_cell_is_there_with_physical_values(sweep: Path) -> None:
    rows = _rows(sweep)
    assert set(rows) == {(float(d), p) for d in DELAYS for p in ("onboard", "pc")}
    for key, r in rows.items():
        assert list(r) == list(COLUMNS)
        assert r["faults"] == "", (key, r["faults"])
        assert r["stance_fell"] == "False" and r["yaw_fell"] == "False", key
        for k in ("stance_com_rms_error_m", "yaw_com_rms_error_m"):
            assert 0.0 < float(r[k]) < 0.03, (key, k, r[k])
        for k in ("stance_torso_rms_error_rad", "yaw_torso_rms_error_rad"):
            assert 0.0 < float(r[k]) < 0.2, (key, k, r[k])
        for k in ("stance_torque_rms_error_nm", "yaw_torque_rms_error_nm"):
            assert 0.0 < float(r[k]) < 20.0, (key, k, r[k])
        for k in ("push_front_n_s", "push_side_n_s"):
            assert 4.0 <= float(r[k]) <= 64.0, (key, k, r[k])
        assert -20.0 < float(r["yaw_torque_lag_ms_at_1hz"]) < 80.0, key
        assert -10.0 < float(r["joint_phase_lag_ms_at_1hz"]) < 60.0, key
        assert -6.0 < float(r["joint_gain_db_at_1hz"]) < 3.0, key
    md = (sweep / "results.md").read_text()
    assert md.count("\n| ") == 1 + len(rows)  # the header and one line per row
    for plot in ("impulse_vs_delay.png", "phase_lag_vs_delay.png"):
        assert (sweep / plot).stat().st_size > 10_000


@pytest.mark.slow
def test_the_placements_close_at_0ms_and_the_pc_loop_worse_at_7_5ms(sweep: Path) -> None:
    rows = _rows(sweep)
    on, pc = rows[(0.0, "onboard")], rows[(0.0, "pc")]
    assert (
        abs(float(pc["joint_phase_lag_ms_at_1hz"]) - float(on["joint_phase_lag_ms_at_1hz"])) < 5.0
    )
    on, pc = rows[(7.5, "onboard")], rows[(7.5, "pc")]
    assert float(pc["joint_phase_lag_ms_at_1hz"]) - float(on["joint_phase_lag_ms_at_1hz"]) > 10.0
    impulse = {
        k: min(float(r["push_front_n_s"]), float(r["push_side_n_s"]))
        for k, r in (("on", on), ("pc", pc))
    }
    assert impulse["pc"] < impulse["on"], impulse
    claims = json.loads((sweep / "summary.json").read_text())["claims"]
    assert claims["close_at_0ms"]["holds"] is True
    assert claims["pc_worse_at_7_5ms"]["holds"] is True


@pytest.mark.slow
def test_the_pc_loops_lag_follows_the_delay(sweep: Path) -> None:
    rows = _rows(sweep)
    lag = {d: float(rows[(d, "pc")]["joint_phase_lag_ms_at_1hz"]) for d in (0.0, 2.0, 7.5)}
    board = {d: float(rows[(d, "onboard")]["joint_phase_lag_ms_at_1hz"]) for d in (2.0, 7.5)}
    # each ms one way adds 2 ms to the PC loop's round trip; its closed loop (the P term and
    # the θ̇ prediction behind the delay) shows 1–2.5 ms of it, and the board's loop nothing
    for lo, hi in ((0.0, 2.0), (2.0, 7.5)):
        slope = (lag[hi] - lag[lo]) / (hi - lo)
        assert 1.0 <= slope <= 2.5, (lo, hi, lag)
    assert abs(board[7.5] - board[2.0]) < 0.5, board


@pytest.mark.slow
def test_a_rerun_resumes_from_the_cache(sweep: Path) -> None:
    cache = sweep / "cache"
    files = sorted(cache.glob("*.json"))
    assert len(files) == 39  # 30 cells and 3 delays × 3 PC gains tuned
    # an interrupted sweep: one of the (cheap) single-joint cells is lost
    lost = next(f for f in files if "phase_lag_ms_at_1hz" in json.loads(f.read_text()))
    lost.unlink()
    before = (sweep / "results.csv").read_text()
    args = ["experiment", "delay-placement", "--quick", "--out", str(sweep), "--workers", "1"]
    r = runner.invoke(app, [*args, *(x for d in DELAYS for x in ("--delay", d))])
    assert r.exit_code == 0, r.output
    assert "39 cells (38 cached, 1 run)" in r.output
    assert (sweep / "results.csv").read_text() == before  # the same numbers: deterministic
