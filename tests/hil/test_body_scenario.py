"""The whole-body scenario files: every one loads, builds its component configs, and broken
files fail with the file and the field."""

from __future__ import annotations

from pathlib import Path

import pytest

from bus.errors import ConfigError
from hil.config import CONFIG_DIR, load_scenario
from hil.config_io import read_with_extends
from hil.experiments.common import deep_update

SCENARIOS = sorted(p for p in (CONFIG_DIR / "scenarios").glob("*.yaml") if p.stem != "defaults")
EXPECTED = {
    "stance", "push_front", "push_back", "push_side", "single_foot", "squat", "genuflect",
    "yaw_0p5hz", "yaw_1hz", "yaw_1hz_kinematic", "circle_hands",
}  # fmt: skip


def test_the_papers_scenarios_are_there() -> None:
    assert {p.stem for p in SCENARIOS} >= EXPECTED


@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.stem)
def test_scenario_loads_and_builds_every_component_config(path: Path) -> None:
    s = load_scenario(path)
    assert s.name == path.stem
    hosts = s.board_host_configs()
    assert sorted(h.bus for h in hosts) == sorted(s.buses)
    assert sum(len(h.boards) for h in hosts) == 23 == len(s.joint_order)
    pc = s.pc_config()
    assert [j.name for j in pc.joints] == list(s.joint_order)
    assert set(pc.wbc.stiff_joints) == set(s.pc.position_joints)
    plant = s.plant_config()
    assert plant.seed == s.seed and plant.tick_hz == s.rates.control_hz
    assert s.duration_s == 10.0  # the issue's 10 s of simulated time


def test_kinematic_variant_inherits_yaw_1hz() -> None:
    a = load_scenario(CONFIG_DIR / "scenarios" / "yaw_1hz.yaml")
    b = load_scenario(CONFIG_DIR / "scenarios" / "yaw_1hz_kinematic.yaml")
    assert a.pc.motions == b.pc.motions
    assert (a.pc.estimator_in_loop, b.pc.estimator_in_loop) == ("staged", "kinematic")


def _write(tmp: Path, name: str, text: str) -> Path:
    p = tmp / name
    p.write_text(text)
    return p


def _defaults(tmp: Path) -> None:
    src = (CONFIG_DIR / "scenarios" / "defaults.yaml").read_text()
    src = src.replace("../../plant", str(CONFIG_DIR.parent / "plant"))
    src = src.replace("../robots", str(CONFIG_DIR / "robots"))
    _write(tmp, "defaults.yaml", src)


def test_a_bad_field_names_file_and_field(tmp_path: Path) -> None:
    _defaults(tmp_path)
    p = _write(
        tmp_path,
        "bad.yaml",
        "extends: defaults.yaml\nbounds: {com_rms_error_m: -1, torso_rms_error_rad: 0.1, "
        "max_foot_slip_m: 0.01}\n",
    )
    with pytest.raises(ConfigError) as e:
        load_scenario(p)
    assert "bad.yaml" in str(e.value) and "bounds.com_rms_error_m" in str(e.value)


def test_unknown_joint_and_unknown_task_are_rejected(tmp_path: Path) -> None:
    _defaults(tmp_path)
    bounds = "bounds: {com_rms_error_m: 0.01, torso_rms_error_rad: 0.1, max_foot_slip_m: 0.01}\n"
    p = _write(
        tmp_path, "j.yaml", "extends: defaults.yaml\npc: {position_joints: [Tail]}\n" + bounds
    )
    with pytest.raises(ConfigError, match="Tail"):
        load_scenario(p)
    p = _write(
        tmp_path,
        "t.yaml",
        "extends: defaults.yaml\npc: {motions: [{task: nose, trajectories: []}]}\n" + bounds,
    )
    with pytest.raises(ConfigError, match="nose"):
        load_scenario(p)


def test_extends_loop_is_reported(tmp_path: Path) -> None:
    _write(tmp_path, "a.yaml", "extends: b.yaml\n")
    _write(tmp_path, "b.yaml", "extends: a.yaml\n")
    with pytest.raises(ConfigError, match="loops"):
        read_with_extends(tmp_path / "a.yaml")


def test_classic_can_is_rejected_for_the_legs(tmp_path: Path) -> None:
    _defaults(tmp_path)
    p = _write(
        tmp_path,
        "c.yaml",
        "extends: defaults.yaml\nbus_overrides: {fd: false}\nbounds: {com_rms_error_m: 0.01, "
        "torso_rms_error_rad: 0.1, max_foot_slip_m: 0.01}\n",
    )
    with pytest.raises(ConfigError, match="leg"):
        load_scenario(p)


def test_robot_files_are_relative_to_the_file_that_names_them(tmp_path: Path) -> None:
    defaults = CONFIG_DIR / "scenarios" / "defaults.yaml"
    p = _write(
        tmp_path,
        "mine.yaml",
        f"extends: {defaults}\nname: mine\nbounds: {{com_rms_error_m: 0.01, "
        "torso_rms_error_rad: 0.1, max_foot_slip_m: 0.01}\n",
    )
    s = load_scenario(p)
    assert Path(s.files.mjcf).is_file() and Path(s.files.mjcf).name == "coman.xml"


def test_joint_damping_reaches_the_controller_and_is_checked(tmp_path: Path) -> None:
    s = load_scenario(CONFIG_DIR / "scenarios" / "yaw_0p5hz.yaml")
    assert s.pc_config().joint_damping_nm_s_per_rad == 0.0  # the paper's pure torque control
    damped = deep_update(s, {"pc.joint_damping_nm_s_per_rad": 1.5})
    assert damped.pc_config().joint_damping_nm_s_per_rad == 1.5
    bad = _write(tmp_path, "bad.yaml", f"extends: {CONFIG_DIR}/scenarios/stance.yaml\n"
                 "pc: {joint_damping_nm_s_per_rad: -1}\n")  # fmt: skip
    with pytest.raises(ConfigError, match="joint_damping_nm_s_per_rad"):
        load_scenario(bad)
