"""The single-joint test rig's MuJoCo model, built from ``rig.xml`` (beside this module) and
:class:`plant.config.RigConfig`.

MuJoCo simulates the link: one hinge ``joint`` (axis = the rig frame's y) carrying the ``link``
body, a mass ``m`` whose CoM sits ``l`` from the axis (hanging along −z of the rig frame at
``q = 0``) with inertia ``I_com`` about the CoM; so ``I_link = I_com + m l²`` about the axis.
The motor, gearbox and spring are not in MuJoCo (the plant's actuator array,
:mod:`plant.actuator_array`): their torque enters as ``qfrc_applied`` on the hinge, as on every
robot. The hinge takes the name of the robot's one joint (``joint`` in
``configs/robots/rig/buses.yaml``).

Gravity on: the rig frame is upright, the axis horizontal, the link a pendulum (stable at
``q = 0``, torque ``-m g l sin q``). Gravity off: the rig frame is turned so the axis is vertical
(the way a rig is bolted to a table to remove gravity from torque tests); gravity stays physical.
"""

from __future__ import annotations

import math
from pathlib import Path

import mujoco

from plant.config import RigConfig

MJCF = Path(__file__).resolve().parent / "rig.xml"
JOINT = "joint"
LINK = "link"
RIG = "rig"

# the rig frame's orientation (w, x, y, z): identity = axis horizontal; +90° about x maps
# the hinge axis y onto the world's vertical z
_AXIS_HORIZONTAL = (1.0, 0.0, 0.0, 0.0)
_AXIS_VERTICAL = (math.cos(math.pi / 4), math.sin(math.pi / 4), 0.0, 0.0)


def link_inertia_about_axis(rig: RigConfig) -> float:
    """``I_com + m l²``, kg m²: the link's inertia about the hinge."""
    return rig.link_inertia_kg_m2 + rig.link_mass_kg * rig.link_length_m**2


def build_model(rig: RigConfig, physics_hz: float, joint: str = JOINT) -> mujoco.MjModel:
    """Compile the rig for ``rig`` with timestep ``1/physics_hz`` (Euler integrator), its
    hinge named ``joint``."""
    spec = mujoco.MjSpec.from_file(str(MJCF))
    spec.option.timestep = 1.0 / physics_hz
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_EULER
    spec.body(RIG).quat = _AXIS_HORIZONTAL if rig.gravity else _AXIS_VERTICAL

    link = spec.body(LINK)
    link.explicitinertial = True
    link.mass = rig.link_mass_kg
    link.ipos = [0.0, 0.0, -rig.link_length_m]
    # a tiny floor keeps the inertia positive-definite for MuJoCo when I_com = 0 (point mass)
    i_com = max(rig.link_inertia_kg_m2, 1e-9)
    link.inertia = [i_com, i_com, i_com]
    for geom in link.geoms:
        if geom.name == "link_bar":
            geom.fromto = [0.0, 0.045, 0.0, 0.0, 0.045, -rig.link_length_m]
        elif geom.name == "load":
            geom.pos = [0.0, 0.045, -rig.link_length_m]

    hinge = spec.joint(JOINT)
    hinge.damping[0] = rig.link_damping_nm_s_rad
    hinge.name = joint
    return spec.compile()
