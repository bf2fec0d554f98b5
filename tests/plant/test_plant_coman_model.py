"""The COMAN MJCF: generated from the reference numbers, committed, loadable by MuJoCo."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
import yaml

from plant.robots.coman import MJCF, PARAMS, build_mjcf

P = yaml.safe_load(PARAMS.read_text())


def test_committed_xml_is_the_generators_output() -> None:
    assert MJCF.read_text() == build_mjcf(P), "run: python -m plant.robots.coman"


def test_joints_names_axes_limits_and_mass() -> None:
    m = mujoco.MjModel.from_xml_path(str(MJCF))
    names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, i) for i in range(m.njnt)]
    assert names[0] == "base" and sorted(names[1:]) == sorted(P["actuated_joints"])
    revolute = {j["name"]: j for j in P["joints"] if j["type"] == "revolute"}
    for i, n in enumerate(names[1:], start=1):
        j = revolute[n]
        assert np.allclose(m.jnt_axis[i], np.asarray(j["axis"]) / np.linalg.norm(j["axis"]))
        assert m.jnt_range[i] == pytest.approx([j["limit"]["lower"], j["limit"]["upper"]])
    assert float(np.sum(m.body_mass)) == pytest.approx(P["total_mass_kg"], abs=1e-3)


def test_sole_sites_are_where_the_reference_puts_them() -> None:
    m = mujoco.MjModel.from_xml_path(str(MJCF))
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    waist = d.xpos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "Waist")]
    for side in ("l", "r"):
        sole = d.site_xpos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, f"{side}_sole")]
        assert waist[2] - sole[2] == pytest.approx(0.5168, abs=1e-4)
    lsole = d.site_xpos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "l_sole")]
    rsole = d.site_xpos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "r_sole")]
    assert lsole[1] - rsole[1] == pytest.approx(0.1452, abs=1e-4)


def test_imu_ft_sensors_and_soft_soles() -> None:
    m = mujoco.MjModel.from_xml_path(str(MJCF))
    d = mujoco.MjData(m)
    sensors = {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_SENSOR, i) for i in range(m.nsensor)}
    assert {"imu_accel", "imu_gyro", "imu_quat"} <= sensors
    for s in ("l_ankle", "r_ankle", "l_wrist", "r_wrist"):
        assert {f"{s}_force", f"{s}_torque"} <= sensors
    d.qpos[2] -= 0.001  # 1 mm into the floor
    mujoco.mj_forward(m, d)
    # standing straight, only the two sole pads touch the floor, over the 0.20 × 0.10 m polygon
    floor = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "floor")
    pads = {mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"{s}_sole_pad") for s in ("l", "r")}
    touching = {int(c.geom2 if c.geom1 == floor else c.geom1) for c in d.contact[: d.ncon]}
    assert d.ncon > 0 and touching == pads
    for g in pads:
        assert 2 * m.geom_size[g][:2] == pytest.approx([0.20, 0.10])
        assert m.geom_solref[g][0] > 0.02  # softer than MuJoCo's default contact
