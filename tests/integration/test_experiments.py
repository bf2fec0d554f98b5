"""The paper's single-joint experiments, end to end (quick settings where offered)."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from hil.experiments.bode import run_bode
from hil.experiments.holding import run_holding
from hil.experiments.identify import run_identify

CONTROLLERS = ("pi_onboard", "ff_onboard", "ffp_onboard", "ffp_pc_15ms")


@pytest.fixture(scope="module")
def bode(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:
    out = tmp_path_factory.mktemp("bode")
    return out, run_bode(out, quick=True)


def test_bode_writes_its_files(bode) -> None:
    out, _ = bode
    on_disk = json.loads((out / "summary.json").read_text())
    for key in CONTROLLERS:
        for field in ("bandwidth_hz", "phase_lag_ms_at_1hz", "gain_db_at_1hz"):
            assert isinstance(on_disk[key][field], float)
    rows = list(csv.DictReader((out / "bode.csv").open()))
    assert {r["controller"] for r in rows} == set(CONTROLLERS)
    assert (out / "bode.png").stat().st_size > 10_000


def test_bode_lags_match_the_paper(bode) -> None:
    _, s = bode
    onboard, pc = s["ffp_onboard"]["phase_lag_ms_at_1hz"], s["ffp_pc_15ms"]["phase_lag_ms_at_1hz"]
    assert abs(onboard) <= 5.0
    assert pc >= 15.0 and pc - onboard >= 12.0
    assert (
        s["claims"]["ffp_onboard_lag_at_most_5ms"]
        and s["claims"]["pc_loop_lags_15ms_and_12ms_more"]
    )


def test_bode_gains_are_best_of_documented_sweeps(bode) -> None:
    _, s = bode
    for name, key in (("pi_sweep", "pi_onboard"), ("ffp_sweep", "ffp_onboard")):
        rows = s[name]["rows"]
        assert len(rows) >= 3
        ok = [r for r in rows if r["peak_gain_db"] <= 3.0]
        best = max(ok, key=lambda r: (r["bandwidth_hz"], r["gain_db_at_1hz"]))
        for gain, value in s[name]["chosen"].items():
            assert best[gain] == value
        # the chosen controller's re-measured response equals its sweep row (deterministic)
        assert s[key]["bandwidth_hz"] == pytest.approx(best["bandwidth_hz"])
    ratio = s["ffp_onboard"]["bandwidth_hz"] / s["pi_onboard"]["bandwidth_hz"]
    assert s["bandwidth_ratio_ffp_over_pi"] == pytest.approx(ratio)
    assert s["claims"]["ffp_bandwidth_above_pi"] == (ratio > 1.0)
    assert s["bandwidth_ratio_is_lower_bound"] == (not s["ffp_onboard"]["bandwidth_within_range"])


def test_bode_fig4a_claim_holds_on_the_moving_link(bode) -> None:
    """The paper's condition (a joint tracking a trajectory, θ̈_ref given): the best PI of the
    sweep has the lower bandwidth; the back-EMF it does not model costs it 3 dB at 1 Hz."""
    _, s = bode
    assert s["load"] == "free"
    assert s["claims"]["ffp_bandwidth_above_pi"], s["bandwidth_ratio_ffp_over_pi"]
    assert s["pi_onboard"]["gain_db_at_1hz"] < -2.0 < s["ffp_onboard"]["gain_db_at_1hz"]


def test_holding_compares_fairly_and_states_the_claim(tmp_path: Path) -> None:
    s = run_holding(tmp_path)
    sweep = s["le_tien"]["gain_sweep"]
    assert len(sweep) >= 4
    best = min(sweep, key=lambda r: r["rms_torque_error_nm"])
    assert s["le_tien"]["observer_gain_rad_s"] == best["gain"]
    assert s["le_tien"]["rms_torque_error_nm"] == best["rms_torque_error_nm"]
    claim = s["claim"]
    assert claim["holds"] == (abs(s["paper"]["lag_ms"]) < abs(s["le_tien"]["lag_ms"]))
    # the diagnostic run without θ̈_ref tracks the held link with almost no delay
    assert abs(s["paper_without_accel_ref"]["lag_ms"]) < 5.0
    assert (tmp_path / "holding.png").exists()
    assert json.loads((tmp_path / "summary.json").read_text())["claim"]["holds"] == claim["holds"]


def test_identification_within_five_percent_with_noise(tmp_path: Path) -> None:
    r = run_identify(tmp_path)
    (joint,) = r["joints"]
    row = r["joints"][joint]
    for p in ("k_t", "k_e", "R_m", "J_m", "tau_co", "tau_v"):
        assert row[p]["rel_error"] < 0.05, (p, row[p])
        assert row[p]["fitted"] != row[p]["true"]  # a real fit on noisy data, not a copy
    # the truth is the as-built actuator the plant ran, not the data sheet's 0.04 N·m/A
    on_disk = json.loads((tmp_path / "identification.json").read_text())
    assert on_disk["joints"][joint]["k_t"]["true"] != 0.04
    assert on_disk["as_built"]["seed"] == 1
