"""Pushes on the COMAN model: the impulse they give equals the momentum the robot gains."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from bus.messages import Push
from plant.errors import PlantInputError
from plant.push import PushApplier
from plant.robots.coman import MJCF


def _floating_coman() -> tuple[mujoco.MjModel, mujoco.MjData]:
    m = mujoco.MjModel.from_xml_path(str(MJCF))
    m.opt.gravity[:] = 0.0
    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT  # also the explicit sole pairs
    return m, mujoco.MjData(m)


def test_push_impulse_equals_momentum_gained() -> None:
    m, d = _floating_coman()
    push = Push(
        at_s=0.01, duration_s=0.1, force_n=60.0, direction=(0.0, 1.0, 0.0), point_m=(0.0, 0.0, 0.1)
    )
    pa = PushApplier(m, [push])
    mass = float(np.sum(m.body_mass))
    active_steps = 0
    while d.time < 0.2:
        active_steps += pa.apply(d.time, d)
        mujoco.mj_step(m, d)
    mujoco.mj_forward(m, d)  # derived quantities of the final state
    mujoco.mj_subtreeVel(m, d)
    momentum = mass * d.subtree_linvel[1]
    impulse = 60.0 * active_steps * m.opt.timestep
    assert impulse == pytest.approx(6.0, rel=0.01)
    # equal up to the integrator's discretisation while the body rotates (< 1 % of the impulse)
    assert momentum == pytest.approx([0.0, impulse, 0.0], abs=0.01 * impulse)
    assert np.linalg.norm(d.qvel[3:6]) > 0  # pushed above the CoM: the base also rotates


def test_bad_push_is_rejected_and_counted() -> None:
    m, _ = _floating_coman()
    pa = PushApplier(m)
    with pytest.raises(PlantInputError, match="needs a body of the model"):
        pa.add(Push(at_s=0.0, duration_s=0.1, force_n=10.0, body="Tail"))
    with pytest.raises(PlantInputError):
        pa.add(Push(at_s=0.0, duration_s=0.1, force_n=10.0, direction=(0.0, 0.0, 0.0)))
    assert pa.rejected == 2 and pa.pushes == []
