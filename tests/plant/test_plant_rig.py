"""The rig's MJCF: valid on its own, and set from RigConfig at load time."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from plant import RigConfig, build_model, link_inertia_about_axis
from plant.robots.rig import MJCF


def test_the_xml_file_is_valid_mjcf_on_its_own() -> None:
    model = mujoco.MjModel.from_xml_path(str(MJCF))
    assert model.nq == 1 and model.nv == 1 and model.nu == 0
    assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "joint") == 0
    assert model.opt.timestep == 0.0005
    data = mujoco.MjData(model)
    mujoco.mj_step(model, data)


def test_link_mass_length_inertia_and_damping_come_from_the_config() -> None:
    rig = RigConfig(
        link_mass_kg=2.0, link_length_m=0.25, link_inertia_kg_m2=0.003, link_damping_nm_s_rad=0.2
    )
    model = build_model(rig, 4000.0)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    link = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "link")
    assert model.body_mass[link] == 2.0
    assert model.opt.timestep == 0.00025
    assert model.dof_damping[0] == 0.2
    # joint-space inertia = I_com + m l²
    m = np.zeros((1, 1))
    mujoco.mj_fullM(model, data, m)
    assert m[0, 0] == pytest.approx(0.003 + 2.0 * 0.25**2)
    assert link_inertia_about_axis(rig) == pytest.approx(m[0, 0])


@pytest.mark.parametrize("q", [0.3, 1.2, -2.0])
def test_gravity_on_is_a_pendulum_and_off_has_no_gravity_torque(q: float) -> None:
    for gravity, expected in ((True, 1.0 * 9.81 * 0.3 * math.sin(q)), (False, 0.0)):
        model = build_model(RigConfig(gravity=gravity), 2000.0)
        data = mujoco.MjData(model)
        data.qpos[0] = q
        mujoco.mj_forward(model, data)
        assert data.qfrc_bias[0] == pytest.approx(expected, abs=1e-12)
