"""The as-built robot: what the plant runs when it is not exactly the robot on paper.

A real robot differs from its CAD model and data sheets: links weigh a few percent more or
less (cables, fasteners, electronics the CAD leaves out), their centres of mass and inertias
are off, each motor's constants and each gearbox's friction are its own, each spring is
machined within a tolerance, and each joint's zero is set by hand. :class:`AsBuiltConfig`
draws one such robot from ``seed`` within :class:`AsBuiltTolerances` (the robot file
``configs/robots/*/as_built.yaml`` states each half-width and where it comes from); the
plant runs it, the controllers keep the nominal robot (the MJCF and the actuator file).

Every parameter is drawn uniformly in ``nominal · (1 ± rel)`` (or ``nominal ± abs``), from a
stream of its own part: ``rng_for(seed, "as_built/body/<name>")`` for a body (mass, CoM x y z,
inertia, in that order) and ``rng_for(seed, "as_built/joint/<name>")`` for a joint (k_t = k_e,
R, J_m, τ_co, τ_v, k_s, encoder zero, in that order). So a part's draws do not depend on which
other parts the model has, and the same seed gives the same robot in every process.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np
import numpy.typing as npt
from pydantic import Field

from bus.config import Frozen
from bus.seeds import rng_for

if TYPE_CHECKING:  # plant.config holds an AsBuiltConfig
    from plant.config import ActuatorParams

Array = npt.NDArray[np.float64]


class AsBuiltTolerances(Frozen):
    """Half-widths of the uniform draws; ``*_rel`` are fractions of the nominal value."""

    link_mass_rel: float = Field(0.0, ge=0, lt=1, description="each body's mass")
    link_com_offset_m: float = Field(0.0, ge=0, description="each CoM coordinate, m")
    link_inertia_rel: float = Field(
        0.0, ge=0, lt=1, description="each body's principal inertias (one factor per body)"
    )
    torque_constant_rel: float = Field(
        0.0, ge=0, lt=1, description="k_t, and k_e with it (equal in SI: the paper's eq. 1)"
    )
    resistance_rel: float = Field(0.0, ge=0, lt=1, description="R_m")
    rotor_inertia_rel: float = Field(0.0, ge=0, lt=1, description="J_m")
    coulomb_friction_rel: float = Field(0.0, ge=0, lt=1, description="τ_co")
    viscous_friction_rel: float = Field(0.0, ge=0, lt=1, description="τ_v")
    spring_stiffness_rel: float = Field(0.0, ge=0, lt=1, description="k_s")
    encoder_zero_offset_rad: float = Field(
        0.0, ge=0, description="a joint's zero: both encoders read q + offset, rad"
    )


class AsBuiltConfig(Frozen):
    """One as-built robot: the draws of ``seed`` within ``tolerances``."""

    seed: int = 1
    tolerances: AsBuiltTolerances = Field(default_factory=AsBuiltTolerances)


_JOINT_DRAWS = 7  # k_t, R, J_m, τ_co, τ_v, k_s, zero
_BODY_DRAWS = 5  # mass, CoM x, y, z, inertia


def _uniform(seed: int, part: str, n: int) -> Array:
    return rng_for(seed, f"as_built/{part}").uniform(-1.0, 1.0, n)


def built_actuator(
    nominal: ActuatorParams, joint: str, config: AsBuiltConfig
) -> tuple[ActuatorParams, float]:
    """``joint``'s actuator as built, and its encoder zero offset (rad)."""
    t = config.tolerances
    u = _uniform(config.seed, f"joint/{joint}", _JOINT_DRAWS)
    k = 1.0 + t.torque_constant_rel * u[0]
    built = nominal.model_copy(
        update={
            "torque_constant_nm_a": nominal.torque_constant_nm_a * k,
            "back_emf_v_s_rad": nominal.back_emf_v_s_rad * k,
            "resistance_ohm": nominal.resistance_ohm * (1.0 + t.resistance_rel * u[1]),
            "rotor_inertia_kg_m2": nominal.rotor_inertia_kg_m2 * (1.0 + t.rotor_inertia_rel * u[2]),
            "coulomb_friction_nm": nominal.coulomb_friction_nm
            * (1.0 + t.coulomb_friction_rel * u[3]),
            "viscous_friction_nm_s_rad": nominal.viscous_friction_nm_s_rad
            * (1.0 + t.viscous_friction_rel * u[4]),
            "spring_stiffness_nm_rad": nominal.spring_stiffness_nm_rad
            * (1.0 + t.spring_stiffness_rel * u[5]),
        }
    )
    return built, float(t.encoder_zero_offset_rad * u[6])


@dataclass(frozen=True)
class BodyChange:
    """One body as built beside its nominal values (kg, m in the body frame, kg m²)."""

    name: str
    mass_kg: tuple[float, float]
    com_m: tuple[tuple[float, ...], tuple[float, ...]]
    inertia_kg_m2: tuple[tuple[float, ...], tuple[float, ...]]


def build_bodies(model: mujoco.MjModel, config: AsBuiltConfig) -> tuple[BodyChange, ...]:
    """Change ``model``'s body masses, CoMs and inertias in place to the as-built robot's and
    recompute its derived constants (``mj_setConst``). Bodies without mass are left alone."""
    t = config.tolerances
    changes = []
    for b in range(1, model.nbody):
        if model.body_mass[b] <= 0.0:
            continue
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b) or f"body{b}"
        u = _uniform(config.seed, f"body/{name}", _BODY_DRAWS)
        mass0, com0, inertia0 = (
            float(model.body_mass[b]),
            tuple(model.body_ipos[b].tolist()),
            tuple(model.body_inertia[b].tolist()),
        )
        model.body_mass[b] = mass0 * (1.0 + t.link_mass_rel * u[0])
        model.body_ipos[b] = np.asarray(com0) + t.link_com_offset_m * u[1:4]
        # one factor for the three principal moments keeps them a physical (triangle) triple
        model.body_inertia[b] = np.asarray(inertia0) * (1.0 + t.link_inertia_rel * u[4])
        changes.append(
            BodyChange(
                name,
                (mass0, float(model.body_mass[b])),
                (com0, tuple(model.body_ipos[b].tolist())),
                (inertia0, tuple(model.body_inertia[b].tolist())),
            )
        )
    mujoco.mj_setConst(model, mujoco.MjData(model))
    return tuple(changes)


@dataclass(frozen=True)
class AsBuilt:
    """The robot the plant runs: per joint its actuator and encoder zero, per body its
    inertial changes; ``report()`` gives the nominal and built values side by side."""

    config: AsBuiltConfig | None
    joints: tuple[str, ...]
    nominal: tuple[ActuatorParams, ...]
    actuators: tuple[ActuatorParams, ...]
    encoder_offsets_rad: Array
    bodies: tuple[BodyChange, ...]

    def report(self) -> dict[str, Any]:
        """JSON-ready: ``{"seed", "tolerances", "joints": {name: {field: [nominal, built]}},
        "bodies": {name: {"mass_kg": [nominal, built], ...}}}`` (None when off)."""
        if self.config is None:
            return {"as_built": None}
        fields = (
            "torque_constant_nm_a",
            "back_emf_v_s_rad",
            "resistance_ohm",
            "rotor_inertia_kg_m2",
            "coulomb_friction_nm",
            "viscous_friction_nm_s_rad",
            "spring_stiffness_nm_rad",
        )
        joints: dict[str, Any] = {}
        for name, n, b, off in zip(
            self.joints, self.nominal, self.actuators, self.encoder_offsets_rad, strict=True
        ):
            row = {f: [getattr(n, f), getattr(b, f)] for f in fields}
            row["encoder_zero_offset_rad"] = [0.0, float(off)]
            joints[name] = row
        bodies = {
            c.name: {
                "mass_kg": list(c.mass_kg),
                "com_m": [list(c.com_m[0]), list(c.com_m[1])],
                "inertia_kg_m2": [list(c.inertia_kg_m2[0]), list(c.inertia_kg_m2[1])],
            }
            for c in self.bodies
        }
        return {
            "seed": self.config.seed,
            "tolerances": self.config.tolerances.model_dump(),
            "joints": joints,
            "bodies": bodies,
        }


def build(
    model: mujoco.MjModel,
    joints: tuple[str, ...],
    nominal: tuple[ActuatorParams, ...],
    config: AsBuiltConfig | None,
) -> AsBuilt:
    """The as-built robot of ``config`` (the nominal one when None): changes ``model``'s
    bodies in place and returns the actuators and encoder offsets to run."""
    if config is None:
        return AsBuilt(None, joints, nominal, nominal, np.zeros(len(joints)), ())
    built = [built_actuator(p, j, config) for p, j in zip(nominal, joints, strict=True)]
    bodies = build_bodies(model, config)
    return AsBuilt(
        config,
        joints,
        nominal,
        tuple(a for a, _ in built),
        np.array([off for _, off in built]),
        bodies,
    )
