"""Configuration of the whole-body PC controller: joints on buses, tasks, contacts, estimators.

Built by the scenario loader (``hil/config.py``) from ``configs/scenarios/*.yaml``; handed to
:meth:`pc_controller.whole_body.WholeBodyController.reset`.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from boards.config import TorqueLawConfig
from bus.config import Frozen
from pc_controller.estimation.config import EstimatorConfig
from pc_controller.wbc.config import WbcConfig

Vec3 = tuple[float, float, float]


class TaskTrajectory(Frozen):
    """One component of a task's reference, relative to the task's initial value.

    ``move``: ``offset`` (m, or a rotation vector in rad for orientation tasks) reached
    smoothly over ``duration_s``; ``sine``: ``amplitude`` (m or rad) along/about ``axis`` at
    ``frequency_hz``; ``circle``: radius ``amplitude`` (m) in the plane normal to ``axis``.
    """

    kind: Literal["move", "sine", "circle"]
    start_s: float = Field(0.0, ge=0)
    duration_s: float = Field(1.0, gt=0)
    offset: Vec3 = (0.0, 0.0, 0.0)
    axis: Vec3 = (0.0, 0.0, 1.0)
    amplitude: float = 0.0
    frequency_hz: float = Field(0.5, gt=0)
    fade_s: float = Field(1.0, ge=0, description="sine/circle amplitude fades in over this")

    @model_validator(mode="after")
    def _axis(self) -> TaskTrajectory:
        if sum(a * a for a in self.axis) < 1e-12:
            raise ValueError("axis must be a non-zero vector")
        return self


class TaskMotion(Frozen):
    """The reference motion of one WBC task (by the task's name in ``wbc.tasks``), as a sum of
    trajectory components over the task's initial value. A task without motion holds its
    initial value."""

    task: str
    trajectories: tuple[TaskTrajectory, ...] = ()


class ContactEvent(Frozen):
    """At ``at_s`` a contact becomes active/inactive. While a foot (or hand) is not a
    contact, its pose task ``<contact>_swing`` in ``wbc.tasks`` is active instead (and follows
    its motion, e.g. the foot lifted by a ``move``)."""

    at_s: float = Field(ge=0)
    contact: str
    active: bool


class BodyJointConfig(Frozen):
    """One actuated joint as the PC sees it: where its board is and how to read it."""

    name: str
    bus: str
    node_id: int = Field(ge=1, le=8)
    spring_stiffness_nm_rad: float = Field(gt=0, description="data-sheet k_s: q = θ − τ/k_s")
    torque_limit_nm: float = Field(gt=0)
    position_joint: bool = Field(False, description="stiff POSITION control on the board")


class PostureConfig(Frozen):
    """A weak joint-space posture task (keeps the null space of the Cartesian tasks still)."""

    kp: float = Field(20.0, ge=0, description="1/s²")
    kd: float = Field(8.0, ge=0, description="1/s")
    weight: float = Field(1.0, ge=0)


class BodyControllerConfig(Frozen):
    """What :class:`pc_controller.whole_body.WholeBodyController` needs.

    ``joints`` are in the model's actuated-joint order; ``initial_joint_positions_rad`` is the
    standing pose the robot starts in (the estimators' x_c(0), R_c(0) come from it).
    """

    seed: int = 0
    tick_hz: float = Field(1000.0, gt=0)
    robot_mjcf: str
    joints: tuple[BodyJointConfig, ...] = Field(min_length=1)
    bus_fd: dict[str, bool] = Field(default_factory=dict)
    initial_joint_positions_rad: tuple[float, ...]
    estimator_in_loop: Literal["staged", "kinematic"] = "staged"
    initial_contacts: tuple[str, ...] = ("l_foot", "r_foot")
    contact_events: tuple[ContactEvent, ...] = ()
    motions: tuple[TaskMotion, ...] = ()
    posture: PostureConfig = Field(default_factory=PostureConfig)
    estimators: EstimatorConfig = Field(default_factory=EstimatorConfig)
    wbc: WbcConfig = Field(default_factory=WbcConfig)
    stale_after_ms: float = Field(5.0, gt=0)
    board_lost_after_ms: float = Field(
        20.0,
        gt=0,
        description="a board heard from before and silent this long is lost: the PC latches "
        "the fault and commands every other board to DAMPING",
    )
    accel_ref_limit_rad_s2: float = Field(
        2500.0,
        gt=0,
        description="θ̈_ref sent to the boards is clipped to this (the boards reject more than "
        "their accel_limit, 3000 by default: a rejected command feeds no watchdog)",
    )
    kinematic_base_velocity_filter_hz: float = Field(
        0.0,
        ge=0,
        description="first-order low-pass on the kinematic estimator's base twist (0: off); it "
        "has no IMU to blend with, and its leg-chain velocity carries the rotor/spring modes",
    )
    joint_velocity_filter_hz: float = Field(
        0.0, ge=0, description="PC-side first-order low-pass on joint velocities (0: off)"
    )
    start_s: float = Field(0.005, ge=0, description="commands start once boards are enabled")
    joint_damping_nm_s_per_rad: float = Field(
        0.0, ge=0, description="tau_ref -= d qdot on the torque-controlled joints (Fig. 4f)"
    )
    torque_loop: Literal["onboard", "pc"] = Field(
        "onboard",
        description="where the joint torque loops run: on the boards (TORQUE commands) or on "
        "the PC behind the link (VOLTAGE commands; pc_controller.pc_torque_loop)",
    )
    pc_torque_laws: tuple[TorqueLawConfig, ...] = Field(
        (), description="torque_loop pc: each joint's law and motor model (joint order)"
    )
    voltage_limits_v: tuple[float, ...] = Field(
        (), description="torque_loop pc: each joint's supply voltage, V (joint order)"
    )

    @model_validator(mode="after")
    def _consistent(self) -> BodyControllerConfig:
        if len(self.initial_joint_positions_rad) != len(self.joints):
            raise ValueError(
                f"initial_joint_positions_rad has {len(self.initial_joint_positions_rad)} "
                f"values for {len(self.joints)} joints"
            )
        if self.torque_loop == "pc" and not (
            len(self.pc_torque_laws) == len(self.voltage_limits_v) == len(self.joints)
        ):
            raise ValueError(
                "torque_loop pc: pc_torque_laws and voltage_limits_v need one entry per joint"
            )
        seen: set[tuple[str, int]] = set()
        for j in self.joints:
            key = (j.bus, j.node_id)
            if key in seen:
                raise ValueError(f"two joints on bus {j.bus} have node id {j.node_id}")
            seen.add(key)
        tasks = {t.name for t in self.wbc.tasks}
        contacts = {c.name for c in self.wbc.contacts}
        for m in self.motions:
            if m.task not in tasks:
                raise ValueError(f"motion of task {m.task!r}: no such task in wbc.tasks {tasks}")
        for c in (*self.initial_contacts, *(e.contact for e in self.contact_events)):
            if c not in contacts:
                raise ValueError(f"contact {c!r} is not in wbc.contacts {sorted(contacts)}")
        return self
