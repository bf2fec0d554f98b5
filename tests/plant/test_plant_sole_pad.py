"""The soft sole's law under an off-centre load: what it does to the two estimators' contact
assumptions (paper Fig. 3, 5).

A lone foot, the generated model's sole pad (its box and its floor pair's solref, solimp and
friction) carrying half the robot's weight, is held under a pitch moment that puts the CoP at a
fraction of the half-length. The paper's picture is a rigid foot rolling on its edge: the sole
point under the CoP stays on the ground while the foot centre rises, so the kinematic estimator's
fixed centre is wrong and the staged one's CoP chain is right. This pad instead keeps full
contact (the box touches at its four corners) and compresses linearly, so the centre stays put
and the point under the CoP sinks: the kinematic assumption is the better one under this pad.
That is why ``yaw_1hz`` does not reproduce Fig. 5 (``tests/integration/test_paper_claims.py``);
a sole law that makes the feet roll should fail this test.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from plant.robots.coman import MJCF

STEPS = 6000  # 3 s at the plant's 2 kHz: settled to well under a micrometre


def _lone_foot_xml() -> tuple[str, float]:
    m = mujoco.MjModel.from_xml_path(str(MJCF))
    pad = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "l_sole_pad")
    pair = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_PAIR, "l_sole_pad_floor")
    assert pad >= 0 and pair >= 0
    hx, hy, hz = (float(v) for v in m.geom_size[pad])

    def f(a: np.ndarray) -> str:
        return " ".join(repr(float(v)) for v in a)

    mass = float(sum(m.body_mass)) / 2.0  # each foot carries half the robot standing
    xml = f"""<mujoco><option timestep="{m.opt.timestep!r}" cone="elliptic"/><worldbody>
      <geom name="floor" type="plane" size="1 1 0.1" contype="0" conaffinity="0"/>
      <body name="foot" pos="0 0 {hz!r}"><freejoint/>
        <geom name="pad" type="box" size="{hx!r} {hy!r} {hz!r}" mass="{mass!r}"
              contype="0" conaffinity="0"/></body></worldbody>
      <contact><pair geom1="pad" geom2="floor" condim="{int(m.pair_dim[pair])}"
        friction="{f(m.pair_friction[pair])}" solref="{f(m.pair_solref[pair])}"
        solimp="{f(m.pair_solimp[pair])}" solreffriction="{f(m.pair_solreffriction[pair])}"/>
      </contact></mujoco>"""
    return xml, hx


def _settle(reach: float) -> dict[str, float]:
    """Steady state with the CoP at ``reach`` × half-length (x): heights in m, tilt in rad."""
    xml, hx = _lone_foot_xml()
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    body = m.body("foot").id
    weight = float(m.body_mass[body]) * 9.81
    for _ in range(STEPS):
        d.xfrc_applied[body, 4] = weight * reach * hx  # pitch moment: CoP at reach · hx
        d.qvel[:] *= 0.999  # settle the free body without a controller
        mujoco.mj_step(m, d)
    rot = d.xmat[body].reshape(3, 3)
    centre = d.xpos[body] - rot[:, 2] * m.geom_size[m.geom("pad").id][2]  # bottom face centre
    normal = 0.0
    moment = 0.0
    f6 = np.zeros(6)
    for i in range(d.ncon):
        mujoco.mj_contactForce(m, d, i, f6)
        normal += f6[0]
        moment += f6[0] * d.contact[i].pos[0]
    cop_x = moment / normal
    along = (cop_x - centre[0]) / rot[0, 0]  # the CoP's distance along the sole from its centre
    return {
        "cop_reach": (cop_x - centre[0]) / hx,
        "centre_z": float(centre[2]),
        "cop_point_z": float(centre[2] + rot[2, 0] * along),
        "tilt": float(np.arcsin(rot[2, 0])),
        "ncon": float(d.ncon),
    }


def test_the_pad_keeps_the_centre_fixed_and_sinks_under_the_cop() -> None:
    flat = _settle(0.0)
    far = _settle(0.9)
    assert flat["cop_reach"] == pytest.approx(0.0, abs=0.01)
    assert far["cop_reach"] == pytest.approx(0.9, abs=0.02)
    assert flat["centre_z"] < -1e-5  # the pad sinks under the weight
    assert far["ncon"] == flat["ncon"] == 4  # full contact at the box's corners: no rolling
    assert abs(far["tilt"]) > abs(flat["tilt"]) + np.radians(0.05)  # it does tilt
    centre_moved = abs(far["centre_z"] - flat["centre_z"])
    cop_point_sank = flat["cop_point_z"] - far["cop_point_z"]
    # the point under the CoP sinks several times more than the centre moves: a chain from
    # the centre (kinematic) is closer to the truth than one from the CoP (staged) on this pad
    assert cop_point_sank > 4 * centre_moved, (cop_point_sank, centre_moved)
