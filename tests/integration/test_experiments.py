"""The paper's single-joint experiments, end to end (quick settings where offered)."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import pytest

from hil.experiments.identify import run_identify

CONTROLLERS = ("pi_onboard", "ff_onboard", "ffp_onboard", "ffp_pc_15ms")


@pytest.fixture(scope="module")
def bode(quick_report: Path) -> tuple[Path, dict]:
    """``run_bode(out, quick=True)``'s folder and summary, as ``hil report --quick`` ran it."""
    out = quick_report / "fig4a"
    return out, json.loads((out / "summary.json").read_text())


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


@pytest.fixture(scope="module")
def holding(quick_report: Path) -> tuple[Path, dict]:
    """``run_holding(out, quick=True)``'s folder and summary, as ``hil report --quick`` ran it."""
    out = quick_report / "fig4bc"
    return out, json.loads((out / "summary.json").read_text())


# the data sheet (configs/robots/rig/actuators.yaml), what the controllers know
J_M_N2 = 8.0e-6 * 100.0**2  # rotor inertia at the output, kg m²
KT_N_OVER_R = 0.04 * 100.0 / 2.0  # N·m per volt of the model inversion


def test_holding_compares_fairly(holding) -> None:
    out, s = holding
    sweep = s["le_tien"]["gain_sweep"]
    assert len(sweep) >= 4
    best = min(sweep, key=lambda r: r["rms_torque_error_nm"])
    assert s["le_tien"]["observer_gain_rad_s"] == best["gain"]
    assert s["le_tien"]["rms_torque_error_nm"] == best["rms_torque_error_nm"]
    assert s["setup"]["rotor_inertia_model_kg_m2"] == pytest.approx(J_M_N2)  # not the as-built
    assert s["setup"]["as_built"] is not None
    assert (out / "holding.png").stat().st_size > 10_000
    on_disk = json.loads((out / "summary.json").read_text())
    assert on_disk["claim"] == json.loads(json.dumps(s["claim"]))


def test_holding_lag_is_a_lag_or_says_why_not(holding) -> None:
    """The paper's law's held τ is not a delayed copy of τ_ref: the search's edge (−100 ms
    before issue #20) is reported as not measurable, never as a number."""
    _, s = holding
    paper = s["paper"]
    assert paper["lag_ms"] is None
    assert "edge" in paper["lag_error"]
    assert s["claim"]["paper_lag_ms"] is None and s["claim"]["paper_lag_error"]
    for key in ("le_tien", "paper_without_accel_ref"):
        assert s[key]["lag_error"] is None and s[key]["lag_correlation"] > 0.95
        assert -50.0 < s[key]["lag_ms"] < 50.0
        # the cross-correlation lag agrees with the 1 Hz phase lag where both are a delay
        assert s[key]["lag_ms"] == pytest.approx(s[key]["lag_fundamental_ms"], abs=3.0)


def test_holding_claim_fails_because_the_rotor_is_told_to_accelerate(holding) -> None:
    """Fig. 4b–c on the emulator (as-built seed 1): the paper's law, given the desired
    trajectory's q̈ as θ̈_ref (paper §V.A), tracks the held link worse than Le Tien's observer.
    The link is held, the rotor barely accelerates, and eq. 4's integrator settles on
    τ − τ_ref = J_m (θ̈_ref − θ̈); the observer's P term divides the same error by 1 + kp k_t N/R."""
    _, s = holding
    paper, le_tien, no_acc = s["paper"], s["le_tien"], s["paper_without_accel_ref"]
    # what the PC sends while held: the trajectory's q̈ (0.5 rad at 1 Hz: 19.7 rad/s²) ...
    amp = 0.5 * (2 * math.pi) ** 2
    assert paper["rotor"]["accel_ref_amplitude_held_rad_s2"] == pytest.approx(amp, rel=0.01)
    # ... and what the held rotor does: less than a tenth of it
    assert paper["rotor"]["accel_amplitude_held_rad_s2"] < 0.1 * amp
    assert no_acc["rotor"]["accel_ref_amplitude_held_rad_s2"] == 0.0
    # the paper's held torque error is that rotor term (same shape, most of its size)
    rotor = paper["rotor"]
    assert rotor["error_vs_accel_mismatch_correlation_held"] > 0.95
    assert 0.5 * rotor["accel_mismatch_rms_held_nm"] < paper["rms_torque_error_held_nm"]
    # Le Tien's is the same term divided by 1 + kp k_t N / R (a P loop on it, no integrator)
    predicted = le_tien["rotor"]["accel_mismatch_rms_held_nm"] / (
        1 + le_tien["kp_v_per_nm"] * KT_N_OVER_R
    )
    assert le_tien["rms_torque_error_held_nm"] == pytest.approx(predicted, rel=0.2)
    assert paper["rms_torque_error_held_nm"] > 2.5 * le_tien["rms_torque_error_held_nm"]
    claim = s["claim"]
    assert claim["holds"] is False
    assert claim["checks"] == {"lag_measurable": False, "lags_less": False,
                               "less_error_held": False}  # fmt: skip
    assert len(claim["why_not"]) == 2


def test_holding_without_accel_ref_tracks_the_held_link_and_pays_when_free(holding) -> None:
    _, s = holding
    paper, le_tien, no_acc = s["paper"], s["le_tien"], s["paper_without_accel_ref"]
    assert no_acc["rms_torque_error_held_nm"] < 0.8 * le_tien["rms_torque_error_held_nm"]
    assert abs(no_acc["lag_ms"]) < abs(le_tien["lag_ms"])
    assert s["claim"]["without_accel_ref"]["holds"] is True
    # the rotor's inertia uncompensated on the free link: J_m N² q̈ of error
    assert no_acc["rms_torque_error_free_nm"] > 3.0 * paper["rms_torque_error_free_nm"]


def test_holding_before_the_rotor_inertia_the_order_flips(holding) -> None:
    """On τ + J_m θ̈ against τ_ref + J_m θ̈_ref (what eq. 4 drives to its reference; one
    reading of Fig. 4c's "before the spring") the paper's law beats the observer, whose
    delay leaves the ±100 ms window; the verdict on τ itself (above) does not change."""
    _, s = holding
    paper, le_tien = s["paper"]["motor_side"], s["le_tien"]["motor_side"]
    assert paper["rms_torque_error_held_nm"] < 0.6 * le_tien["rms_torque_error_held_nm"]
    assert paper["lag_ms"] is not None and paper["lag_correlation"] > 0.9
    assert le_tien["lag_ms"] is None and "+100 ms" in le_tien["lag_error"]
    assert s["claim"]["motor_side_reading"]["holds"] is True
    assert s["claim"]["holds"] is False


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
