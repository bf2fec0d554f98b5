"""The loader: every shipped config validates; a broken file names the file and the field."""

from __future__ import annotations

from pathlib import Path

import pytest

from bus.errors import ConfigError
from hil.config import CONFIG_DIR, load_scenario

SCENARIOS = sorted(p for p in CONFIG_DIR.glob("single_joint*.yaml"))


@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.name)
def test_shipped_scenarios_validate(path: Path) -> None:
    s = load_scenario(path)
    # the board's model defaults to the actuator's data-sheet values
    assert s.board.torque_law.model.resistance_ohm == s.actuators.actuator.resistance_ohm


def test_bad_field_names_file_field_and_expectation(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text(
        (CONFIG_DIR / "single_joint.yaml")
        .read_text()
        .replace("kp_v_per_nm: 4.0", "kp_v_per_nm: -1")
    )
    (tmp_path / "actuators.yaml").write_text((CONFIG_DIR / "actuators.yaml").read_text())
    with pytest.raises(ConfigError) as e:
        load_scenario(bad)
    msg = str(e.value)
    assert (
        str(bad) in msg
        and "board.torque_law.kp_v_per_nm" in msg
        and "greater than or equal to 0" in msg
    )


def test_unknown_key_and_bad_include(tmp_path: Path) -> None:
    f = tmp_path / "s.yaml"
    f.write_text("kind: single_joint\nactuators: missing.yaml\n")
    with pytest.raises(ConfigError, match=r"missing\.yaml: cannot read"):
        load_scenario(f)
    (tmp_path / "a.yaml").write_text("actuator: {resistance_ohm: zero}\n")
    f.write_text("kind: single_joint\nactuators: a.yaml\nbogus: 1\n")
    with pytest.raises(ConfigError, match=r"(?s)a.yaml.*actuator.resistance_ohm"):
        load_scenario(f)
    (tmp_path / "a.yaml").write_text("actuator: {}\n")
    with pytest.raises(ConfigError, match=r"bogus: Extra inputs are not permitted"):
        load_scenario(f)


def test_yaml_syntax_error(tmp_path: Path) -> None:
    f = tmp_path / "s.yaml"
    f.write_text("kind: [unclosed\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_scenario(f)
