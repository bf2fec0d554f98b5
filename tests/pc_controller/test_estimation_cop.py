"""Eq. 5: the CoP from the ankle wrench — a hand-computed case, a rotated sensor, the weight
ramp — and the sign convention checked on the plant's own MuJoCo F/T sensors."""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np
import pytest

from bus.floating_base import q_mujoco_to_pinocchio, q_pinocchio_to_mujoco
from pc_controller.estimation import (
    ContactDetectionConfig,
    EstimatorConfig,
    EstimatorInputs,
    KinematicEstimator,
    SensorWrench,
    contact_weight,
    cop_from_wrench,
    standing_configuration,
)
from pc_controller.estimation.chains import ContactGeometry
from pc_controller.robot import RobotModel
from plant.robots.coman import MJCF


def _geometry(R_sensor_to_contact=((1.0, 0, 0), (0, 1.0, 0), (0, 0, 1.0))) -> ContactGeometry:
    """Round numbers: sensor 0.1 m above the centre, 1 kg under it at (0.01, 0, 0.05)."""
    return ContactGeometry(
        name="foot",
        centre_frame_id=0,
        mass_below_sensor_kg=1.0,
        com_below_sensor_in_contact_m=(0.01, 0.0, 0.05),
        sensor_in_contact_m=(0.0, 0.0, 0.1),
        rotation_sensor_to_contact=R_sensor_to_contact,
        cop_bounds_m=(0.1, 0.05),
    )


G10 = np.array((0.0, 0.0, -10.0))


def test_cop_hand_computed() -> None:
    """Ground pushes (0, 0, 100) N at p = (0.05, −0.02). By hand, about the sensor:
    (p − x_s) × f_g = (0.05, −0.02, −0.1) × (0, 0, 100) = (−2, −5, 0);
    (x_sh − x_s) × f_w = (0.01, 0, −0.05) × (0, 0, −10) = (0, 0.1, 0);
    the leg's wrench on the foot balances both: f_s = (0, 0, −90), m_s = (2, 4.9, 0)."""
    cop, fn = cop_from_wrench(_geometry(), (0.0, 0.0, -90.0), (2.0, 4.9, 0.0), G10)
    assert fn == pytest.approx(100.0, abs=1e-12)
    assert cop == pytest.approx([0.05, -0.02], abs=1e-12)


def test_cop_hand_computed_with_tangential_force_and_free_moment() -> None:
    """Same point, ground force (10, 0, 100) N and a free moment 0.3 N·m about the normal:
    (p − x_s) × f_g = (−2, −6, 0.2), so f_s = (−10, 0, −90), m_s = (2, 5.9, −0.5)."""
    cop, fn = cop_from_wrench(_geometry(), (-10.0, 0.0, -90.0), (2.0, 5.9, -0.5), G10)
    assert fn == pytest.approx(100.0, abs=1e-12)
    assert cop == pytest.approx([0.05, -0.02], abs=1e-12)


def test_cop_with_a_sensor_rotated_about_z() -> None:
    """Sensor frame yawed by +90° in {c}: readings are the {c} values rotated by −90°."""
    Rz = ((0.0, -1.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.0, 1.0))  # sensor → contact
    f_c, m_c = np.array((-10.0, 0.0, -90.0)), np.array((2.0, 5.9, -0.5))
    R = np.array(Rz)
    cop, fn = cop_from_wrench(_geometry(Rz), R.T @ f_c, R.T @ m_c, G10)
    assert fn == pytest.approx(100.0, abs=1e-12)
    assert cop == pytest.approx([0.05, -0.02], abs=1e-12)


def test_foot_weight_matters() -> None:
    """Ignoring M_sh (the 1 kg foot CoM 1 cm ahead of the sensor axis) moves the CoP by
    M_sh g × 0.01 / f_n = 1 mm here: eq. 5's term is not negligible for the foot."""
    no_mass = dataclasses.replace(_geometry(), mass_below_sensor_kg=0.0)
    cop, fn = cop_from_wrench(no_mass, (0.0, 0.0, -90.0), (2.0, 4.9, 0.0), G10)
    assert fn == pytest.approx(90.0)
    assert cop[0] == pytest.approx((4.9 - 0.0) / 90.0)  # B_y / f_n without the weight
    assert abs(cop[0] - 0.05) > 5e-4


def test_unloaded_foot_returns_the_centre() -> None:
    cop, fn = cop_from_wrench(_geometry(), (0.0, 0.0, 20.0), (0.3, 0.1, 0.0), G10)
    assert fn < 0  # pulled, not pushed
    assert cop == pytest.approx([0.0, 0.0])


def test_contact_weight_ramp_and_schedule() -> None:
    det = ContactDetectionConfig(force_off_n=10.0, force_full_n=30.0)
    assert contact_weight(5.0, 1.0, det) == 0.0
    assert contact_weight(10.0, 1.0, det) == 0.0
    assert contact_weight(20.0, 1.0, det) == pytest.approx(0.5)
    assert contact_weight(300.0, 1.0, det) == 1.0
    assert contact_weight(300.0, 0.0, det) == 0.0
    assert contact_weight(20.0, 0.5, det) == pytest.approx(0.25)
    with pytest.raises(ValueError):
        ContactDetectionConfig(force_off_n=30.0, force_full_n=30.0)


def test_mujoco_ankle_sensors_give_weight_and_cop_under_the_com() -> None:
    """COMAN standing in MuJoCo (joints held by stiff springs, 2 s to settle): the plant's
    own ``l/r_ankle_force/torque`` sensors, read with this package's convention, give
    normal forces summing to the robot's weight and a combined CoP under the CoM."""
    robot = RobotModel(MJCF)
    m = mujoco.MjModel.from_xml_path(str(MJCF))
    d = mujoco.MjData(m)
    m.opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    q0 = q_pinocchio_to_mujoco(standing_configuration(robot))
    m.qpos_spring[:] = q0
    m.jnt_stiffness[1:] = 300.0
    m.dof_damping[6:] = 20.0
    d.qpos[:] = q0
    for _ in range(4000):
        mujoco.mj_step(m, d)
    assert np.abs(d.qvel).max() < 0.05  # settled

    def sensor(name: str) -> np.ndarray:
        i = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, name)
        return d.sensordata[m.sensor_adr[i] : m.sensor_adr[i] + 3].copy()

    q = q_mujoco_to_pinocchio(d.qpos.copy())
    est = KinematicEstimator(robot)
    est.reset(EstimatorConfig(), q)
    out = est.step(
        EstimatorInputs(
            q[7:].copy(),
            np.zeros(robot.n_joints),
            tuple(
                SensorWrench(sensor(f"{s}_ankle_force"), sensor(f"{s}_ankle_torque"))
                for s in ("l", "r")
            ),
            1e-3,
        )
    )
    weight = robot.total_mass_kg * 9.81
    normals = [c.normal_force_n for c in out.contacts]
    assert sum(normals) == pytest.approx(weight, rel=0.01)
    assert all(n > 0.3 * weight for n in normals)
    cop = sum(c.normal_force_n * c.cop_in_world_m for c in out.contacts) / sum(normals)
    robot.update(q, np.zeros(robot.nv), dynamics=False)
    assert cop[:2] == pytest.approx(robot.com[:2], abs=3e-3)
    for c in out.contacts:
        assert abs(c.cop_in_contact_m[0]) < 0.1 and abs(c.cop_in_contact_m[1]) < 0.05
        assert c.cop_in_world_m[2] == pytest.approx(0.0, abs=2e-3)  # on the floor
    assert math.isfinite(out.yaw_rad)
