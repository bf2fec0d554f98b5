"""The as-built robot (plant.as_built): drawn within the robot file's tolerances, the same
robot for the same seed, run by the plant, and never seen by the controllers."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest
import yaml

from bus.messages import PlantInputs
from hil.config import load_scenario
from plant import Plant
from plant.as_built import AsBuiltConfig, AsBuiltTolerances

ROOT = Path(__file__).resolve().parents[2]
STANCE = ROOT / "configs" / "scenarios" / "stance.yaml"
RIG = ROOT / "configs" / "single_joint.yaml"
TOLERANCE_FILES = sorted((ROOT / "configs" / "robots").glob("*/as_built.yaml"))

REL = {
    "torque_constant_nm_a": "torque_constant_rel",
    "back_emf_v_s_rad": "torque_constant_rel",
    "resistance_ohm": "resistance_rel",
    "rotor_inertia_kg_m2": "rotor_inertia_rel",
    "coulomb_friction_nm": "coulomb_friction_rel",
    "viscous_friction_nm_s_rad": "viscous_friction_rel",
    "spring_stiffness_nm_rad": "spring_stiffness_rel",
}


@pytest.fixture(scope="module")
def coman() -> tuple[Plant, mujoco.MjModel]:
    s = load_scenario(STANCE)
    assert s.plant.as_built is not None  # on by default
    return Plant(s.plant_config()), mujoco.MjModel.from_xml_path(s.mjcf)


@pytest.mark.parametrize("path", TOLERANCE_FILES, ids=lambda p: p.parent.name)
def test_every_tolerance_is_given_and_says_where_it_comes_from(path: Path) -> None:
    data = yaml.safe_load(path.read_text())["tolerances"]
    assert set(data) == set(AsBuiltTolerances.model_fields)
    assert all(v > 0 for v in data.values())
    for line in path.read_text().splitlines():
        s = line.strip()
        if s and not s.startswith("#") and not s.endswith(":"):
            assert "#" in s and len(s.split("#", 1)[1].strip()) > 5, line


def test_each_joint_is_built_within_its_tolerances(coman) -> None:  # type: ignore[no-untyped-def]
    plant, _ = coman
    built = plant.as_built
    assert built.config is not None
    t = built.config.tolerances
    moved = 0
    for nominal, actual in zip(built.nominal, built.actuators, strict=True):
        for field, tol in REL.items():
            ratio = getattr(actual, field) / getattr(nominal, field)
            assert abs(ratio - 1.0) <= getattr(t, tol) + 1e-12, (field, ratio)
            moved += ratio != 1.0
        # one motor constant: k_e = k_t in SI, built together (the paper's assumption)
        assert actual.back_emf_v_s_rad / nominal.back_emf_v_s_rad == pytest.approx(
            actual.torque_constant_nm_a / nominal.torque_constant_nm_a
        )
        assert actual.gear_ratio == nominal.gear_ratio  # N is known (paper §II.A)
    assert moved == len(REL) * len(built.actuators)
    offsets = built.encoder_offsets_rad
    assert np.all(np.abs(offsets) <= t.encoder_zero_offset_rad) and np.all(offsets != 0.0)
    # the draws spread over the band rather than sitting at one end
    ks = [
        a.spring_stiffness_nm_rad / n.spring_stiffness_nm_rad
        for n, a in zip(built.nominal, built.actuators, strict=True)
    ]
    assert min(ks) < 0.97 and max(ks) > 1.03


def test_the_plant_runs_the_built_links_the_mjcf_keeps_the_nominal_ones(coman) -> None:  # type: ignore[no-untyped-def]
    plant, nominal = coman
    model = plant._model
    t = plant.as_built.config.tolerances  # type: ignore[union-attr]
    massive = [b for b in range(1, nominal.nbody) if nominal.body_mass[b] > 0]
    assert len(plant.as_built.bodies) == len(massive) > 20
    for b in massive:
        r = model.body_mass[b] / nominal.body_mass[b]
        assert r != 1.0 and abs(r - 1.0) <= t.link_mass_rel + 1e-12
        d = model.body_ipos[b] - nominal.body_ipos[b]
        assert np.all(np.abs(d) <= t.link_com_offset_m + 1e-12) and np.any(d != 0.0)
        ri = model.body_inertia[b] / nominal.body_inertia[b]
        assert np.allclose(ri, ri[0]) and abs(ri[0] - 1.0) <= t.link_inertia_rel + 1e-12
    # MuJoCo's derived constants follow: the subtree mass of the base is the built total
    total = float(model.body_mass.sum())
    assert model.body_subtreemass[1] == pytest.approx(total)
    assert total != pytest.approx(float(nominal.body_mass.sum()), rel=1e-6)


def test_the_encoders_read_the_joint_plus_its_zero_offset(coman) -> None:  # type: ignore[no-untyped-def]
    plant, _ = coman
    out = plant.step(0, PlantInputs())
    step = 2 * np.pi / 4096  # the link encoders' count (actuator files)
    truth = plant._q + plant.as_built.encoder_offsets_rad
    link = np.array(out.sensors.link_position_rad)
    assert np.all(np.abs(link - truth) <= step + 1e-12)
    # and not the joint itself, for the joints whose offset is above one count
    big = np.abs(plant.as_built.encoder_offsets_rad) > 1.5 * step
    assert big.any()
    assert np.all(np.abs(link - plant._q)[big] > 0.5 * step)


def test_the_same_seed_builds_the_same_robot_another_seed_another() -> None:
    s = load_scenario(RIG)
    a, b = Plant(s.plant_config()).as_built, Plant(s.plant_config()).as_built
    assert a.report() == b.report()
    other = load_scenario(RIG, as_built=2)
    assert Plant(other.plant_config()).as_built.report()["joints"] != a.report()["joints"]
    off = load_scenario(RIG, as_built="off")
    nominal = Plant(off.plant_config()).as_built
    assert nominal.config is None and nominal.actuators == nominal.nominal
    assert not nominal.encoder_offsets_rad.any() and nominal.report() == {"as_built": None}


def test_controllers_get_the_data_sheet_never_the_built_robot() -> None:
    s = load_scenario(STANCE)
    built = Plant(s.plant_config()).as_built
    built_by_joint = dict(zip(built.joints, built.actuators, strict=True))
    for host in s.board_host_configs():
        for board in host.boards:
            model = board.torque_law.model
            datasheet = s.actuators.actuator(board.joint_name)  # the actuator file
            assert model is not None
            assert model.torque_constant_nm_a == datasheet.torque_constant_nm_a
            assert model.coulomb_friction_nm == datasheet.coulomb_friction_nm
            assert model.resistance_ohm != built_by_joint[board.joint_name].resistance_ohm
    pc = s.pc_config()
    assert Path(pc.robot_mjcf).resolve() == Path(s.mjcf).resolve()  # the nominal MJCF file
    for j in pc.joints:
        assert j.spring_stiffness_nm_rad == s.actuators.actuator(j.name).spring_stiffness_nm_rad


def test_tolerances_bound_the_config() -> None:
    with pytest.raises(ValueError, match="link_mass_rel"):
        AsBuiltConfig.model_validate({"seed": 1, "tolerances": {"link_mass_rel": 1.5}})
