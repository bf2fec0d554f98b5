"""Checks at reset that refuse what would silently misbehave: an explicit spring coupling too
stiff for the physics rate, a contact friction time constant MuJoCo would silently raise, a
support touching the robot in its initial pose."""

from __future__ import annotations

import math
from collections.abc import Sequence

import mujoco
import numpy as np

from bus.errors import ConfigError
from plant.config import ActuatorParams
from plant.model_setup import Joints, support_geoms

STABILITY_LIMIT = 1.0
"""Largest ω·dt allowed for the explicit spring coupling (the symplectic step is unstable at
2; 1 keeps a margin)."""


def check_stability(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    joints: Joints,
    params: Sequence[ActuatorParams],
    dt: float,
    *,
    locked: bool = False,
    hand: tuple[int, float] | None = None,
) -> None:
    """Refuse springs too stiff (or spring damping too strong) for the physics rate.

    The spring couples the rotor (``J_m N²``) and the link explicitly; the link's inertia is
    the smallest one the joint can see, ``1/(M⁻¹)_jj`` at the initial pose (every other joint
    free). Per joint ``ω² = k_s (1/J_m N² + (M⁻¹)_jj)`` and ``d_s dt (1/J_m N² + (M⁻¹)_jj)``
    must stay within :data:`STABILITY_LIMIT`; then the coupled system (all springs, all
    rotors, the floating body) is checked by its highest mode, named after the joint whose
    spring carries most of that mode's energy. ``locked`` (the clamped rig): the links do not
    move, ``(M⁻¹)_jj = 0``. ``hand``: (joint index, largest stiffness) of a hand holding that
    joint's link, which also needs ``(k_s + k_hand) (M⁻¹)_jj`` within the limit.
    """
    names, dofadr = joints.names, joints.dofadr
    nv = model.nv
    M = np.zeros((nv, nv))
    mujoco.mj_fullM(model, data, M)
    Minv = np.zeros((nv, nv)) if locked else np.linalg.inv(M)
    for j, (name, dof, p) in enumerate(zip(names, dofadr.tolist(), params, strict=True)):
        j_rot = p.rotor_inertia_kg_m2 * p.gear_ratio**2
        mobility = 1.0 / j_rot + Minv[dof, dof]
        w = math.sqrt(p.spring_stiffness_nm_rad * mobility)
        held = ""
        if hand is not None and hand[0] == j:
            w_held = math.sqrt((p.spring_stiffness_nm_rad + hand[1]) * Minv[dof, dof])
            if w_held > w:
                w, held = w_held, f" and the hand's {hand[1]} N·m/rad"
        damp = p.spring_damping_nm_s_rad * dt * mobility
        if w * dt > STABILITY_LIMIT or damp > STABILITY_LIMIT:
            link = (
                "locked"
                if locked
                else f"{1.0 / Minv[dof, dof]:.4g} kg m² (effective, at the initial pose)"
            )
            raise ConfigError(
                f"plant.actuators: joint {name}: spring {p.spring_stiffness_nm_rad} N·m/rad"
                f"{held}, damping {p.spring_damping_nm_s_rad} N·m·s/rad with rotor "
                f"{j_rot:.4g} kg m² and link {link} oscillate at {w:.0f} rad/s "
                f"(ω·dt = {w * dt:.2f}, damping·dt/I = {damp:.2f}), too fast for physics at "
                f"{1.0 / dt:.0f} Hz (need <= {STABILITY_LIMIT}); soften that joint's spring "
                "(overrides) or raise physics_hz"
            )
    if locked:
        return  # the rotors alone: each joint's check above is exact
    # coupled modes: coordinates (link dofs, rotor angles), K from the springs
    n = len(names)
    K = np.zeros((nv + n, nv + n))
    Mt = np.zeros((nv + n, nv + n))
    Mt[:nv, :nv] = M
    for j, (dof, p) in enumerate(zip(dofadr.tolist(), params, strict=True)):
        r = nv + j
        k = p.spring_stiffness_nm_rad
        K[dof, dof] += k
        K[r, r] += k
        K[dof, r] -= k
        K[r, dof] -= k
        Mt[r, r] = p.rotor_inertia_kg_m2 * p.gear_ratio**2
    L = np.linalg.cholesky(Mt)
    Linv = np.linalg.inv(L)
    lam, vec = np.linalg.eigh(Linv @ K @ Linv.T)
    w_max = math.sqrt(max(float(lam[-1]), 0.0))
    if w_max * dt > STABILITY_LIMIT:
        x = Linv.T @ vec[:, -1]  # the mode in (q, θ) coordinates
        energy = [
            p.spring_stiffness_nm_rad * (x[nv + j] - x[dof]) ** 2
            for j, (dof, p) in enumerate(zip(dofadr.tolist(), params, strict=True))
        ]
        worst = names[int(np.argmax(energy))]
        raise ConfigError(
            f"plant.actuators: joint {worst}: the springs' fastest coupled mode oscillates at "
            f"{w_max:.0f} rad/s (ω·dt = {w_max * dt:.2f} > {STABILITY_LIMIT}), mostly in the "
            f"spring of {worst}; soften it (overrides) or raise physics_hz"
        )


def check_friction_time_constants(model: mujoco.MjModel, dt_s: float) -> None:
    """MuJoCo silently raises a constraint time constant below 2 physics steps to 2 steps;
    the sole pairs' friction time constant is a modelling choice, so say it instead."""
    for k in range(model.npair):
        tc = float(model.pair_solreffriction[k][0])
        if 0.0 < tc < 2.0 * dt_s:
            name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_PAIR, k) or f"pair {k}"
            raise ConfigError(
                f"plant.physics_hz: contact pair {name!r} has a friction time constant of "
                f"{tc * 1e3:g} ms, under 2 physics steps ({2e3 * dt_s:g} ms): raise physics_hz "
                f"to at least {2.0 / tc:g} Hz"
            )


def check_supports_clear(model: mujoco.MjModel, data: mujoco.MjData, floor: int) -> None:
    """A support (a geom fixed to the world, not the floor) touching the robot in its initial
    pose would push on it from t = 0: refuse it, naming the support and the body."""
    mujoco.mj_forward(model, data)
    supports = support_geoms(model, floor)
    for c in data.contact[: data.ncon]:
        g1, g2 = int(c.geom[0]), int(c.geom[1])
        for g, other in ((g1, g2), (g2, g1)):
            if g in supports and other not in supports and other != floor:
                name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or f"geom {g}"
                body = mujoco.mj_id2name(
                    model, mujoco.mjtObj.mjOBJ_BODY, int(model.geom_bodyid[other])
                )
                raise ConfigError(
                    f"plant.supports: {name!r} touches the robot's {body} in the initial pose "
                    f"(penetration {max(0.0, -float(c.dist)) * 1e3:.1f} mm); move or shrink it"
                )
