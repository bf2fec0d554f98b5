"""Configuration of the whole-body inverse dynamics layer (paper §IV, eq. 13–16).

Defaults are the paper's where it gives numbers (the eq. 13 weights, §IV.A) and the project's
own elsewhere (torque limit: ``configs/robots/rig/actuators.yaml`` ``torque_limit_nm``
"for boards and WBC"; the sole rectangle of ``plant/robots/coman/coman.xml``). Reading YAML is the
loader's job; these classes only hold values.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from bus.config import Frozen


class WbcWeights(Frozen):
    """Uniform diagonal costs of eq. 13 (§IV.A: Q_q = 1e-2, Q_λ = 1e-2, Q_τ = 10, Q_σ = 1e4
    for floating tasks and 1e7 for contacts). Units are those that make each term of the cost
    commensurate: Q_q on (rad/s²)², Q_λ on N², Q_τ on (N·m)², Q_σ on (m/s²)² or (rad/s²)²."""

    joint_acceleration: float = Field(1e-2, gt=0, description="Q_q")
    contact_force: float = Field(1e-2, gt=0, description="Q_λ")
    torque: float = Field(10.0, gt=0, description="Q_τ")
    floating_task: float = Field(1e4, gt=0, description="Q_σ of CoM, torso, hands")
    contact_task: float = Field(1e7, gt=0, description="Q_σ of contacting points")


class SoleRectangle(Frozen):
    """Support rectangle of a foot in its ``*_sole`` frame, m (the CoP must stay inside)."""

    x_min_m: float = -0.07
    x_max_m: float = 0.13
    y_min_m: float = -0.05
    y_max_m: float = 0.05

    @model_validator(mode="after")
    def _non_empty(self) -> SoleRectangle:
        if not (self.x_min_m < self.x_max_m and self.y_min_m < self.y_max_m):
            raise ValueError(f"sole rectangle is empty: {self}")
        return self


class ContactConfig(Frozen):
    """One contact of eq. 13. ``foot``: a 6-D wrench at ``frame`` in that frame's axes, with
    unilateral normal force, friction pyramid, CoP in ``sole`` and a yaw-moment bound.
    ``point`` (hand tips, §III.A): a 3-D force with a friction pyramid about
    ``normal_in_world`` (the surface normal pushing on the robot)."""

    name: str
    frame: str
    kind: Literal["foot", "point"] = "foot"
    friction_coefficient: float = Field(0.6, gt=0, description="μ of the pyramid")
    min_normal_force_n: float = Field(5.0, ge=0, description="unilateral: f_n ≥ this, N")
    yaw_friction_m: float = Field(
        0.02, ge=0, description="foot only: |m_z| ≤ yaw_friction_m · f_z (torsional friction)"
    )
    sole: SoleRectangle = Field(default_factory=SoleRectangle)
    normal_in_world: tuple[float, float, float] = (0.0, 0.0, 1.0)
    weight: float | None = Field(None, gt=0, description="Q_σ override; None: contact_task")


class TaskConfig(Frozen):
    """A floating task of eq. 13 with its PD gains (eq. 14 for positions and the CoM, eq. 15
    for orientations). ``pose`` = position rows then orientation rows of ``frame``."""

    name: str
    kind: Literal["com", "position", "orientation", "pose"]
    frame: str | None = Field(None, description="frame of position/orientation/pose tasks")
    weight: float | None = Field(None, gt=0, description="Q_σ override; None: floating_task")
    kp_per_s2: float = Field(100.0, ge=0, description="K of eq. 14/15, 1/s²")
    kd_per_s: float = Field(20.0, ge=0, description="D of eq. 14/15, 1/s")

    @model_validator(mode="after")
    def _frame_given(self) -> TaskConfig:
        if self.kind != "com" and not self.frame:
            raise ValueError(f"task {self.name!r} of kind {self.kind} needs a frame")
        return self


def _default_contacts() -> tuple[ContactConfig, ...]:
    return (
        ContactConfig(name="l_foot", frame="l_sole"),
        ContactConfig(name="r_foot", frame="r_sole"),
    )


def _default_tasks() -> tuple[TaskConfig, ...]:
    return (
        TaskConfig(name="com", kind="com"),
        TaskConfig(name="torso", kind="orientation", frame="torso"),
        TaskConfig(name="l_hand", kind="position", frame="l_wrist"),
        TaskConfig(name="r_hand", kind="position", frame="r_wrist"),
    )


class QpSolverConfig(Frozen):
    """piqp settings used by :class:`pc_controller.wbc.solver.QpSolver`."""

    max_iter: int = Field(60, ge=1)
    eps_abs: float = Field(1e-7, gt=0)
    eps_rel: float = Field(1e-8, gt=0)
    preconditioner_iter: int = Field(
        0,
        ge=0,
        description="piqp's Ruiz scaling passes; on COMAN's eq. 13 scaling (piqp's default 10) "
        "doubled the iterations (6–8 → 13–15) for the same optimum",
    )
    unconstrained_shortcut: bool = Field(
        True,
        description="first try the minimiser without inequalities (one Cholesky solve); if "
        "it satisfies every bound and row it is the QP's optimum (convexity) and piqp is "
        "skipped",
    )


class JointLimitConfig(Frozen):
    """The model's joint position limits as bounds on the joint accelerations (eq. 13 has
    none; a torque-controlled joint driven into its end stop bounces on it). A joint within
    ``zone_rad`` of a limit (at the position it would reach in ``horizon_s`` at its current
    velocity) gets ``q̈ ≤ 2 (q_max − q − q̇ h) / h²`` (and the mirror bound at q_min): it stops
    at the limit within the horizon. Bounds are clipped to ±``max_acceleration_rad_s2``."""

    horizon_s: float = Field(0.1, gt=0, description="h, s")
    zone_rad: float = Field(0.15, ge=0, description="bounds only within this of a limit")
    max_acceleration_rad_s2: float = Field(500.0, gt=0)


class WbcConfig(Frozen):
    """What :class:`pc_controller.wbc.controller.WholeBodyId` needs."""

    weights: WbcWeights = Field(default_factory=WbcWeights)
    contacts: tuple[ContactConfig, ...] = Field(default_factory=_default_contacts)
    tasks: tuple[TaskConfig, ...] = Field(default_factory=_default_tasks)
    torque_limit_nm: float = Field(
        30.0, gt=0, description="|τ| limit of every joint (configs/robots/rig/actuators.yaml), N·m"
    )
    joint_torque_limits_nm: dict[str, float] = Field(
        default_factory=dict, description="per-joint overrides of torque_limit_nm, N·m"
    )
    stiff_joints: tuple[str, ...] = Field(
        (), description="joints in stiff position control on the boards: q̈ = 0, τ free"
    )
    contact_kp_per_s2: float = Field(
        0.0, ge=0, description="PD pulling a contact back to where it was made (0: ẍ_c = 0)"
    )
    contact_kd_per_s: float = Field(0.0, ge=0)
    joint_limits: JointLimitConfig | None = Field(
        default_factory=lambda: JointLimitConfig(),
        description="joint position limits as bounds on q̈ (None: eq. 13 as in the paper)",
    )
    solver: QpSolverConfig = Field(default_factory=QpSolverConfig)

    @model_validator(mode="after")
    def _unique_names(self) -> WbcConfig:
        names = [c.name for c in self.contacts] + [t.name for t in self.tasks]
        if len(set(names)) != len(names):
            raise ValueError(f"contact and task names must be unique, got {names}")
        for joint, limit in self.joint_torque_limits_nm.items():
            if limit <= 0:
                raise ValueError(f"torque limit of {joint} must be > 0, got {limit}")
        return self
