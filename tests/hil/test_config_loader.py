"""The loader: every shipped config validates; a broken file names the file and the field."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from bus.errors import ConfigError
from hil.config import CONFIG_DIR, load_scenario

SCENARIOS = sorted(p for p in CONFIG_DIR.glob("single_joint*.yaml"))


@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.name)
def test_shipped_scenarios_validate(path: Path) -> None:
    s = load_scenario(path)
    assert s.joint_order == ("joint",)
    assert s.pc.controller == ("external" if s.external_pc else "joint")
    assert s.clock == ("realtime" if s.external_pc else "lockstep")
    # the board's model defaults to the actuator's data-sheet values
    (host,) = s.board_host_configs()
    (board,) = host.boards
    assert board.torque_law.model.resistance_ohm == s.actuator("joint").resistance_ohm


def _rig_copy(tmp_path: Path, text: str) -> Path:
    """``text`` as a scenario in ``tmp_path``, beside copies of the rig's robot files."""
    rig = tmp_path / "robots" / "rig"
    rig.mkdir(parents=True, exist_ok=True)
    for f in ("buses.yaml", "actuators.yaml", "as_built.yaml"):
        shutil.copy(CONFIG_DIR / "robots" / "rig" / f, rig / f)
    p = tmp_path / "bad.yaml"
    p.write_text(text)
    return p


def test_bad_field_names_file_field_and_expectation(tmp_path: Path) -> None:
    text = (CONFIG_DIR / "single_joint.yaml").read_text()
    bad = _rig_copy(tmp_path, text.replace("kp_v_per_nm: 4.0", "kp_v_per_nm: -1"))
    with pytest.raises(ConfigError) as e:
        load_scenario(bad)
    msg = str(e.value)
    assert (
        str(bad) in msg
        and "boards.torque_law.kp_v_per_nm" in msg
        and "greater than or equal to 0" in msg
    )


def test_the_boards_model_is_given_in_one_place(tmp_path: Path) -> None:
    text = (CONFIG_DIR / "single_joint.yaml").read_text()
    bad = _rig_copy(tmp_path, text.replace("law: ffp", "law: ffp\n    model: {gear_ratio: 50}"))
    with pytest.raises(ConfigError, match=r"boards\.torque_law\.model: give .* boards\.model"):
        load_scenario(bad)
    ok = _rig_copy(tmp_path, text.replace("boards:\n", "boards:\n  model: {gear_ratio: 50.0}\n"))
    (host,) = load_scenario(ok).board_host_configs()
    assert host.boards[0].torque_law.model.gear_ratio == 50.0


def test_unknown_key_and_bad_include(tmp_path: Path) -> None:
    text = (CONFIG_DIR / "single_joint.yaml").read_text()
    f = _rig_copy(tmp_path, text.replace("robots/rig/actuators.yaml", "robots/missing.yaml"))
    with pytest.raises(ConfigError, match=r"files\.actuators: .*missing\.yaml does not exist"):
        load_scenario(f)
    f = _rig_copy(tmp_path, text)
    acts = tmp_path / "robots" / "rig" / "actuators.yaml"
    acts.write_text("groups: {rig: {actuator: {resistance_ohm: zero}}}\njoints: {joint: rig}\n")
    with pytest.raises(ConfigError, match=r"(?s)rig/actuators.yaml.*actuator.resistance_ohm"):
        load_scenario(f)
    acts.write_text("groups: {rig: {}}\njoints: {joint: rig}\n")
    f.write_text(text + "bogus: 1\n")
    with pytest.raises(ConfigError, match=r"bogus: Extra inputs are not permitted"):
        load_scenario(f)
    f.write_text(text.replace("controller: joint", "controller: walking"))
    with pytest.raises(ConfigError, match=r"pc: Input tag 'walking'"):
        load_scenario(f)
    f.write_text(text.replace("  rig:\n    link_mass_kg", "  other:\n    link_mass_kg"))
    with pytest.raises(ConfigError, match=r"plant.other: Extra inputs"):
        load_scenario(f)


def test_yaml_syntax_error(tmp_path: Path) -> None:
    f = tmp_path / "s.yaml"
    f.write_text("robot: [unclosed\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_scenario(f)


def test_a_pc_of_another_controller_replaces_the_base_pc_instead_of_merging() -> None:
    from hil.config_io import deep_merge

    base = {"pc": {"controller": "whole_body", "wbc": {"a": 1}}, "seed": 1}
    assert deep_merge(base, {"pc": {"controller": "external"}}) == {
        "pc": {"controller": "external"},
        "seed": 1,
    }
    merged = deep_merge(base, {"pc": {"controller": "whole_body", "wbc": {"b": 2}}})
    assert merged["pc"]["wbc"] == {"a": 1, "b": 2}  # the same member still merges
    s = load_scenario(CONFIG_DIR / "stance_external.yaml")
    assert s.pc.controller == "external" and s.clock == "realtime"
    assert s.robot == "coman" and len(s.joint_order) == 23


def test_faults_window_and_external_pc_are_validated(tmp_path: Path) -> None:
    text = (CONFIG_DIR / "single_joint.yaml").read_text()
    for faults, match in (
        ("{pc_silent_until_s: 0.5}", r"faults.*pc_silent_until_s: needs pc_silent_from_s"),
        ("{pc_silent_from_s: 0.5, pc_silent_until_s: 0.5}", r"needs pc_silent_from_s before"),
        ("{estop_at_s: -1}", r"faults\.estop_at_s.*greater than or equal to 0"),
    ):
        bad = _rig_copy(tmp_path, f"{text}\nfaults: {faults}\n")
        with pytest.raises(ConfigError, match=match):
            load_scenario(bad)
    ext = (CONFIG_DIR / "single_joint_external.yaml").read_text()
    bad = _rig_copy(tmp_path, f"{ext}\nfaults: {{estop_at_s: 0.1}}\n")
    with pytest.raises(ConfigError, match=r"faults: the project's PC injects them"):
        load_scenario(bad)
    s = load_scenario(CONFIG_DIR / "single_joint_pc_silent.yaml")
    assert s.faults is not None and s.faults.pc_silent_until_s == 0.8


def test_as_built_takes_the_robot_files_tolerances_under_the_scenarios(tmp_path: Path) -> None:
    text = (CONFIG_DIR / "single_joint.yaml").read_text()
    s = load_scenario(_rig_copy(tmp_path, text))
    assert s.plant.as_built is not None and s.plant.as_built.seed == 1
    assert s.plant.as_built.tolerances.coulomb_friction_rel == 0.30  # the robot file's
    own = text.replace(
        "as_built: {seed: 1}", "as_built: {seed: 4, tolerances: {resistance_rel: 0.2}}"
    )
    t = load_scenario(_rig_copy(tmp_path, own)).plant.as_built
    assert t is not None and t.seed == 4 and t.tolerances.resistance_rel == 0.2
    assert t.tolerances.coulomb_friction_rel == 0.30
    off = load_scenario(_rig_copy(tmp_path, text.replace("as_built: {seed: 1}", "as_built: off")))
    assert off.plant.as_built is None and off.plant_config().as_built is None
    assert load_scenario(_rig_copy(tmp_path, text), as_built="off").plant.as_built is None
    assert load_scenario(_rig_copy(tmp_path, text), as_built=7).plant.as_built.seed == 7  # type: ignore[union-attr]


def test_broken_as_built_configs_name_the_file_and_field(tmp_path: Path) -> None:
    text = (CONFIG_DIR / "single_joint.yaml").read_text()
    no_file = _rig_copy(tmp_path, text.replace("  as_built: robots/rig/as_built.yaml\n", ""))
    with pytest.raises(
        ConfigError, match=r"plant\.as_built: the robot has no tolerance file.*files\.as_built"
    ):
        load_scenario(no_file)
    f = _rig_copy(tmp_path, text)
    tol = tmp_path / "robots" / "rig" / "as_built.yaml"
    tol.write_text(tol.read_text().replace("link_mass_rel: 0.02", "link_mass_rel: -0.02"))
    with pytest.raises(ConfigError) as e:
        load_scenario(f)
    assert str(tol) in str(e.value) and "link_mass_rel" in str(e.value)
    bad = _rig_copy(
        tmp_path,
        text.replace("as_built: {seed: 1}", "as_built: {seed: 1, tolerances: {mass: 0.1}}"),
    )
    shutil.copy(CONFIG_DIR / "robots" / "rig" / "as_built.yaml", tol)
    with pytest.raises(ConfigError, match=r"plant\.as_built\.tolerances\.mass"):
        load_scenario(bad)
