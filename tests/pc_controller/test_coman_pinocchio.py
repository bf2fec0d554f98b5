"""Pinocchio built from the same MJCF agrees with MuJoCo: mass, CoM, joint-space mass matrix
and body placements at random configurations (fixed seed)."""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from plant.coman_model import MODEL


@pytest.fixture(scope="module")
def models():
    m = mujoco.MjModel.from_xml_path(str(MODEL))
    p = pin.buildModelFromMJCF(str(MODEL))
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
    """MuJoCo free joint (x y z, w x y z) → Pinocchio free-flyer (x y z, x y z w)."""
    q = q_mj.copy()
    q[3:7] = [q_mj[4], q_mj[5], q_mj[6], q_mj[3]]
    return q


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
