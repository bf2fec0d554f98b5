"""``hil identify --robot coman``: every joint of the as-built robot identified on the rig
within 5 % (k_e included), the fitted models written as a board-model file that a whole-body
scenario runs on."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from bus.errors import ConfigError
from hil.cli import app
from hil.config import CONFIG_DIR, load_scenario
from hil.experiments.common import true_actuator
from hil.runtime import run_scenario, scenario_metrics

STANCE = CONFIG_DIR / "scenarios" / "stance.yaml"
PARAMS = ("k_t", "k_e", "R_m", "J_m", "tau_co", "tau_v")
runner = CliRunner()


@pytest.fixture(scope="module")
def identified(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("identify")
    r = runner.invoke(app, ["identify", "--robot", "coman", "--quick", "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert "largest:" in r.output
    return out


@pytest.mark.slow
def test_every_joint_within_five_percent_of_the_as_built_truth(identified: Path) -> None:
    r = json.loads((identified / "identification.json").read_text())
    stance = load_scenario(STANCE)
    assert list(r["joints"]) == list(stance.joint_order)  # all 23, in model order
    for joint, row in r["joints"].items():
        built = true_actuator(stance, joint)  # what the robot's plant runs for this joint
        assert row["k_t"]["true"] == built.torque_constant_nm_a
        assert row["tau_co"]["true"] == built.coulomb_friction_nm
        assert row["k_t"]["true"] != stance.actuator(joint).torque_constant_nm_a  # not the sheet
        for p in PARAMS:
            assert row[p]["rel_error"] < 0.05, (joint, p, row[p])
            assert row[p]["fitted"] != row[p]["true"], (joint, p)
    md = (identified / "identification.md").read_text()
    assert all(f"| {j} |" in md for j in stance.joint_order)


@pytest.mark.slow
def test_a_scenario_runs_on_the_identified_models(identified: Path, tmp_path: Path) -> None:
    models = yaml.safe_load((identified / "identified.yaml").read_text())["joints"]
    f = tmp_path / "stance_identified.yaml"
    (tmp_path / "identified.yaml").write_text((identified / "identified.yaml").read_text())
    f.write_text(f"extends: {STANCE}\nboards: {{model: identified.yaml}}\n")
    s = load_scenario(f, duration_s=1.0)
    for host in s.board_host_configs():
        for b in host.boards:
            assert b.torque_law.model.model_dump() == models[b.joint_name]  # type: ignore[union-attr]
    m = scenario_metrics(run_scenario(s), s)
    assert m["fell"] is False and m["qp_failures"] == 0
    assert m["faults_raised"] == {}, m["faults_raised"]  # no board raised a fault
    assert m["com_rms_error_m"] < s.bounds.com_rms_error_m  # type: ignore[union-attr]
    # a model file missing a joint is refused, naming the joints
    del models["RKneeSag"]
    (tmp_path / "identified.yaml").write_text(yaml.safe_dump({"joints": models}))
    with pytest.raises(ConfigError, match=r"missing \['RKneeSag'\]"):
        load_scenario(f)
