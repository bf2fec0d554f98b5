"""The issue's whole-body must-holds on the real scenario files, 10 s each, as ``hil scenarios``
runs them (in-process, on-board FF+P loops, sensor noise and IMU yaw drift on, seed 1):
the paper's estimator claims (Fig. 4e, Fig. 4f hold; Fig. 5 is pinned as not reproduced) and
squat within its bounds (the scenario where a 57 Hz limit cycle through the knees' on-board
loops once set in)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from hil.cli import app
from hil.paper_claims import paper_claims

runner = CliRunner()


def _metrics(yaw: tuple[float, float], comz: tuple[float, float], torso: float, com: float):  # type: ignore[no-untyped-def]
    est = {
        "staged": {"yaw_rms_rad": yaw[0], "com_height_rms_m": comz[0]},
        "kinematic": {"yaw_rms_rad": yaw[1], "com_height_rms_m": comz[1]},
    }
    return {"estimators": est, "torso_rms_error_rad": torso, "com_rms_error_m": com}


def test_claims_are_decided_from_the_numbers() -> None:
    staged = _metrics((0.003, 0.004), (0.0012, 0.0011), 0.01, 0.002)
    kin = _metrics((0.003, 0.004), (0.0013, 0.0011), 0.05, 0.001)
    c = paper_claims({"yaw_1hz": staged, "yaw_1hz_kinematic": kin})
    assert c["fig4e_yaw"]["holds"] is True and c["fig4e_yaw"]["ratio"] == pytest.approx(0.75)
    assert c["fig5_com_height"]["holds"] is False  # 1.2 mm staged vs 1.1 mm kinematic
    assert c["fig4f_torso"]["holds"] is True
    assert c["fig4f_com"]["holds"] is False  # CoM better with the kinematic one in the loop
    assert set(paper_claims({"yaw_1hz": staged})) == {"fig4e_yaw", "fig5_com_height"}
    assert paper_claims({"stance": staged}) == {}
    assert paper_claims({"yaw_1hz": {"error": "boom"}, "yaw_1hz_kinematic": kin}) == {}


@pytest.mark.slow
def test_paper_claims_and_squat_hold_over_10_s(tmp_path: Path) -> None:
    out = tmp_path / "sweep"
    args = ["scenarios", "--out", str(out), "--duration", "10", "--jobs", "2"]
    only = ["--only", "yaw_1hz", "--only", "yaw_1hz_kinematic", "--only", "squat"]
    r = runner.invoke(app, [*args, *only])
    assert r.exit_code == 0, r.output
    summary = json.loads((out / "summary.json").read_text())
    for name, row in summary.items():
        assert "error" not in row, (name, row)
        assert row["fell"] is False, (name, row)
        assert row["passed"] is True, (name, row["within_bounds"])
        assert row["qp_failures"] == 0, (name, row)
    claims = json.loads((out / "paper_claims.json").read_text())
    assert set(claims) == {"fig4e_yaw", "fig5_com_height", "fig4f_torso", "fig4f_com"}
    robust = ("fig4e_yaw", "fig4f_torso", "fig4f_com")  # hold at seeds 1, 2 and 3 alike
    failed = {k: claims[k] for k in robust if not claims[k]["holds"]}
    assert not failed, failed
    assert claims["fig4e_yaw"]["ratio"] < 0.9 and claims["fig4f_torso"]["ratio"] < 0.5
    # Fig. 5 is not reproduced beyond noise: the feet stay flat (CoP well inside the soles),
    # both CoM heights carry the same ~1.05 mm sole compression and differ by < 3 %, staged
    # lower at seed 1, higher at seeds 2 and 3. This pins the finding; feet that tilt (the
    # paper's mechanism) should make the staged estimator clearly lower and fail this
    # (tests/plant/test_plant_sole_pad.py shows why the pad does not do it).
    assert 0.95 < claims["fig5_com_height"]["ratio"] < 1.05, claims["fig5_com_height"]
    # ... and the run says why: the paper's condition is absent. The CoPs stay within ~35 %
    # of the way to the sole borders and the feet tilt ~0.2° (the pads' static sink).
    feet = claims["fig5_com_height"]["feet"]
    assert feet["feet_at_border"] is False and feet["cop_reach_max"] < 0.6, feet
    assert feet["max_tilt_deg"] < 0.5, feet
    assert "fig5_com_height" in r.output and "never at the border" in r.output
