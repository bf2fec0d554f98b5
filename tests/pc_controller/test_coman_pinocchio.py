"""Pinocchio built from the same MJCF agrees with MuJoCo: mass, CoM, joint-space mass matrix
and body placements at random configurations (fixed seed)."""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from bus.floating_base import (
    q_mujoco_to_pinocchio,
    q_pinocchio_to_mujoco,
    v_mujoco_to_pinocchio,
    v_pinocchio_to_mujoco,
    velocity_map,
)
from plant.robots.coman import MJCF


@pytest.fixture(scope="module")
def models():
    m = mujoco.MjModel.from_xml_path(str(MJCF))
    p = pin.buildModelFromMJCF(str(MJCF))
    return m, mujoco.MjData(m), p, p.createData()


def _configs(m, n: int = 5):
    rng = np.random.default_rng(7)
    for _ in range(n):
        q = np.zeros(m.nq)
        q[:3] = rng.normal(0, 0.3, 3)
        quat = rng.normal(size=4)
        q[3:7] = quat / np.linalg.norm(quat)
        lo, hi = m.jnt_range[1:, 0], m.jnt_range[1:, 1]
        q[7:] = rng.uniform(lo, hi)
        yield q


def to_pinocchio(q_mj: np.ndarray) -> np.ndarray:
    return q_mujoco_to_pinocchio(q_mj)


def test_same_joint_order_and_total_mass(models) -> None:
    m, _, p, _ = models
    mj_names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, i) for i in range(m.njnt)]
    assert list(p.names)[1:] == mj_names
    assert pin.computeTotalMass(p) == pytest.approx(float(np.sum(m.body_mass)), rel=1e-12)


def test_com_mass_matrix_and_placements_agree(models) -> None:
    m, d, p, pd = models
    for q in _configs(m):
        d.qpos[:] = q
        mujoco.mj_forward(m, d)
        qp = to_pinocchio(q)
        com = pin.centerOfMass(p, pd, qp)
        assert com == pytest.approx(d.subtree_com[1], abs=1e-9)
        M_mj = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, M_mj)
        M_pin = pin.crba(p, pd, qp)
        M_pin = np.triu(M_pin) + np.triu(M_pin, 1).T
        # the joint-joint block does not depend on the free-flyer velocity convention
        assert np.allclose(M_pin[6:, 6:], M_mj[6:, 6:], atol=1e-9)
        pin.framesForwardKinematics(p, pd, qp)
        for b in range(1, m.nbody):
            name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b)
            fid = p.getFrameId(name)
            assert pd.oMf[fid].translation == pytest.approx(d.xpos[b], abs=1e-9), name


def test_floating_base_conversion_maps_mass_matrix_and_momentum(models) -> None:
    m, d, p, pd = models
    rng = np.random.default_rng(11)
    for q in _configs(m, 4):
        assert q_pinocchio_to_mujoco(q_mujoco_to_pinocchio(q)) == pytest.approx(q)
        v_mj = rng.normal(size=m.nv)
        v_pin = v_mujoco_to_pinocchio(q, v_mj)
        assert v_pinocchio_to_mujoco(q, v_pin) == pytest.approx(v_mj)
        d.qpos[:], d.qvel[:] = q, v_mj
        mujoco.mj_forward(m, d)
        M_mj = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, M_mj)
        qp = q_mujoco_to_pinocchio(q)
        M_pin = pin.crba(p, pd, qp)
        M_pin = np.triu(M_pin) + np.triu(M_pin, 1).T
        T = velocity_map(q, m.nv)
        assert np.allclose(M_pin, T.T @ M_mj @ T, atol=1e-9)
        # the same motion has the same kinetic energy in both conventions
        assert 0.5 * v_pin @ M_pin @ v_pin == pytest.approx(0.5 * v_mj @ M_mj @ v_mj, rel=1e-9)
        # and the same linear momentum of the whole robot
        pin.computeCentroidalMomentum(p, pd, qp, v_pin)
        com_vel_pin = pd.hg.linear / pin.computeTotalMass(p)
        mujoco.mj_subtreeVel(m, d)
        assert com_vel_pin == pytest.approx(d.subtree_linvel[1], abs=1e-9)
