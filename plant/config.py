"""The plant's configuration: one :class:`PlantConfig` for every robot, and its parts.

Plain pydantic models (``bus.config.Frozen``: immutable, unknown keys rejected). Nothing here
reads a file: ``hil.config`` reads the robot's actuator file (``configs/robots/*/actuators.yaml``,
which says where each number comes from) and its MJCF, and builds the config. All quantities
are SI; "output side" means after the harmonic drive.
"""

from __future__ import annotations

from collections.abc import Sequence
from itertools import pairwise

from pydantic import Field, model_validator

from bus.config import Frozen
from bus.messages import Push
from plant.as_built import AsBuiltConfig


class ActuatorParams(Frozen):
    """One COMAN-like series-elastic actuator (ARCHITECTURE.md §6, paper eq. 1).

    Motor: ``L di/dt = v - R_m i - k_e N θ̇``; ``τ_mot = k_t N i`` (output side).
    Rotor: ``J_m N² θ̈ = τ_mot - τ_fric(θ̇) - τ_spring``; ``θ`` is the output-side motor angle.
    Spring: ``τ_spring = k_s (θ - q) + d_s (θ̇ - q̇)`` into the link joint ``q``.
    """

    gear_ratio: float = Field(100.0, gt=0, description="N, harmonic drive ratio")
    torque_constant_nm_a: float = Field(0.04, gt=0, description="k_t, N·m/A (motor side)")
    back_emf_v_s_rad: float = Field(0.04, gt=0, description="k_e, V·s/rad (motor side)")
    resistance_ohm: float = Field(2.0, gt=0, description="R_m, armature resistance")
    inductance_h: float = Field(5e-4, ge=0, description="L, armature inductance")
    rotor_inertia_kg_m2: float = Field(8e-6, gt=0, description="J_m, rotor + wave generator")
    coulomb_friction_nm: float = Field(0.8, ge=0, description="τ_co, output side")
    viscous_friction_nm_s_rad: float = Field(0.5, ge=0, description="τ_v, output side")
    stribeck_extra_nm: float = Field(0.0, ge=0, description="extra static friction at rest")
    stribeck_velocity_rad_s: float = Field(0.02, gt=0, description="Stribeck velocity")
    friction_smoothing_rad_s: float = Field(
        1e-6,
        gt=0,
        description="tanh width of sign(θ̇); numerical, far below one motor-encoder count per "
        "tick, so that a stuck rotor stays stuck instead of creeping",
    )
    spring_stiffness_nm_rad: float = Field(200.0, gt=0, description="k_s")
    spring_damping_nm_s_rad: float = Field(0.5, ge=0, description="d_s")
    supply_voltage_v: float = Field(24.0, gt=0, description="PWM saturates at ±supply")
    current_limit_a: float = Field(8.0, gt=0, description="driver current limit")
    torque_limit_nm: float = Field(30.0, gt=0, description="joint torque limit (boards, WBC)")


class SensorParams(Frozen):
    """Raw sensors of one joint. Noise is Gaussian, seeded per joint."""

    motor_encoder_counts_per_rev: int = Field(16384, gt=0, description="per motor revolution")
    link_encoder_counts_per_rev: int = Field(4096, gt=0, description="per link revolution")
    torque_resolution_nm: float = Field(0.02, gt=0)
    torque_noise_std_nm: float = Field(0.02, ge=0)
    current_resolution_a: float = Field(1e-3, gt=0)
    current_noise_std_a: float = Field(5e-3, ge=0)


class ActuatorGroup(Frozen):
    """The actuator and sensors shared by a group of joints (e.g. hip/knee, ankle, arm)."""

    actuator: ActuatorParams = Field(default_factory=ActuatorParams)
    sensors: SensorParams = Field(default_factory=SensorParams)
    velocity_limit_rad_s: float = Field(
        5.5, gt=0, description="joint velocity limit for boards and WBC (rad/s, output side)"
    )


_ACTUATOR_FIELDS = frozenset(ActuatorParams.model_fields)


class ActuatorsConfig(Frozen):
    """Per-joint actuators (the robot's actuator file): ``groups`` of parameters, a ``joints``
    map joint → group name (every actuated joint of the model), and optional per-joint
    ``overrides`` of single :class:`ActuatorParams` fields."""

    groups: dict[str, ActuatorGroup]
    joints: dict[str, str] = Field(description="joint name → group name, every actuated joint")
    overrides: dict[str, dict[str, float]] = Field(
        default_factory=dict, description="joint name → {ActuatorParams field: value}"
    )

    @model_validator(mode="after")
    def _consistent(self) -> ActuatorsConfig:
        unknown = sorted({g for g in self.joints.values() if g not in self.groups})
        if unknown:
            raise ValueError(
                f"joints map to undefined groups {unknown}; defined: {sorted(self.groups)}"
            )
        for joint, fields in self.overrides.items():
            if joint not in self.joints:
                raise ValueError(f"overrides.{joint}: not a joint of the joints map")
            bad = sorted(set(fields) - _ACTUATOR_FIELDS)
            if bad:
                raise ValueError(
                    f"overrides.{joint}: unknown actuator fields {bad}; known: "
                    f"{sorted(_ACTUATOR_FIELDS)}"
                )
            self.actuator(joint)  # validates the merged values (e.g. a negative stiffness)
        return self

    def actuator(self, joint: str) -> ActuatorParams:
        """The actuator of ``joint``: its group's, with the joint's overrides applied."""
        base = self.groups[self.joints[joint]].actuator
        extra = self.overrides.get(joint)
        if not extra:
            return base
        return ActuatorParams.model_validate({**base.model_dump(), **extra})

    def sensors(self, joint: str) -> SensorParams:
        return self.groups[self.joints[joint]].sensors

    def velocity_limit_rad_s(self, joint: str) -> float:
        return self.groups[self.joints[joint]].velocity_limit_rad_s


class HandPhase(Frozen):
    """The "hand" holding a link (paper Fig. 4b–c): a spring-damper to a held position."""

    start_s: float = Field(ge=0)
    end_s: float = Field(gt=0)
    stiffness_nm_rad: float = Field(40.0, ge=0)
    damping_nm_s_rad: float = Field(1.0, ge=0)
    hold_position_rad: float | None = Field(
        None, description="None: hold where the link is when the hand closes"
    )

    @model_validator(mode="after")
    def _ends_after_start(self) -> HandPhase:
        if self.end_s <= self.start_s:
            raise ValueError(f"end_s ({self.end_s}) must be after start_s ({self.start_s})")
        return self


def check_hand_phases(phases: Sequence[HandPhase]) -> None:
    """Hand phases are sorted and do not overlap (ValueError otherwise)."""
    for before, after in pairwise(phases):
        if after.start_s < before.end_s:
            raise ValueError(
                f"hand phases must be sorted and not overlap: one ends at {before.end_s} s, "
                f"the next starts at {after.start_s} s"
            )


class HandConfig(Frozen):
    """A person's hand on one joint's link (:mod:`plant.hand`), on during its ``phases``."""

    joint: str = Field(description="the actuated joint the hand holds")
    phases: tuple[HandPhase, ...] = ()

    @model_validator(mode="after")
    def _phases_in_order(self) -> HandConfig:
        check_hand_phases(self.phases)
        return self


class RigConfig(Frozen):
    """The single-joint test rig's MuJoCo model (:func:`plant.robots.rig.build_model`): a link of
    adjustable load on one hinge, optionally clamped."""

    link_mass_kg: float = Field(1.0, gt=0)
    link_length_m: float = Field(0.3, gt=0, description="distance joint → link CoM")
    link_inertia_kg_m2: float = Field(0.01, ge=0, description="about the CoM")
    gravity: bool = Field(False, description="False: joint axis vertical, no gravity torque")
    link_damping_nm_s_rad: float = Field(0.01, ge=0)
    clamped: bool = Field(
        False, description="True: the link is locked rigidly at the initial position (stall test)"
    )


class MagneticDisturbance(Frozen):
    """A yaw error the magnetometer fusion picks up near iron or motors (rad), ramped in/out."""

    start_s: float = Field(ge=0)
    end_s: float = Field(gt=0)
    yaw_offset_rad: float
    ramp_s: float = Field(0.2, ge=0)


class ImuParams(Frozen):
    """IMU on the base (ARCHITECTURE.md §6): slower rate, good roll/pitch, drifting yaw. It
    reads the MJCF's ``imu_gyro`` and ``imu_accel`` sensors at ``site``."""

    site: str = "imu"
    rate_hz: float = Field(200.0, gt=0)
    gyro_noise_std_rad_s: float = Field(0.005, ge=0)
    gyro_bias_walk_rad_s_sqrt_s: float = Field(2e-4, ge=0, description="bias random walk")
    accel_noise_std_m_s2: float = Field(0.05, ge=0)
    roll_pitch_noise_std_rad: float = Field(0.002, ge=0)
    yaw_drift_rad_s: float = Field(0.01, description="constant yaw drift of the fusion")
    yaw_noise_std_rad: float = Field(0.005, ge=0)
    magnetic: tuple[MagneticDisturbance, ...] = ()


class FtParams(Frozen):
    """6-axis force/torque sensors (ankles, wrists): white Gaussian noise per axis, seeded per
    sensor, sampled every plant tick, in the sensor site's frame (the MJCF's
    ``<site>_force`` and ``<site>_torque`` sensors)."""

    force_noise_std_n: float = Field(0.3, ge=0, description="chosen, per axis")
    torque_noise_std_nm: float = Field(0.02, ge=0, description="chosen, per axis")
    sites: tuple[str, ...] = ("l_ankle", "r_ankle", "l_wrist", "r_wrist")


class ContactsConfig(Frozen):
    """What the plant reports of the robot's contacts with the world: each foot's floor
    contact and centre of pressure (``foot_bodies`` with their ``sole_sites``), the other
    bodies touching the floor, and the normal force on the supports (world geoms other than
    ``floor_geom``)."""

    floor_geom: str = "floor"
    foot_bodies: tuple[str, ...] = ("LFoot", "RFoot")
    sole_sites: tuple[str, ...] = ("l_sole", "r_sole")

    @model_validator(mode="after")
    def _pairs(self) -> ContactsConfig:
        if len(self.foot_bodies) != len(self.sole_sites):
            raise ValueError("foot_bodies and sole_sites pair up: give as many of each")
        return self


class PushConfig(Frozen):
    """A scripted push: ``force_n`` along world ``direction`` at ``point_m`` (body frame) of
    ``body`` for ``duration_s`` from ``at_s`` (see ``bus.messages.Push``)."""

    at_s: float = Field(ge=0)
    duration_s: float = Field(ge=0)
    force_n: float
    direction: tuple[float, float, float] = (1.0, 0.0, 0.0)
    body: str = "Waist"
    point_m: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def message(self) -> Push:
        return Push(**self.model_dump())


def _default_pose() -> dict[str, float]:
    """COMAN standing with bent knees (hip + knee + ankle pitch = 0: soles flat), elbows bent."""
    return {
        "RHipSag": -0.25,
        "LHipSag": -0.25,
        "RKneeSag": 0.5,
        "LKneeSag": 0.5,
        "RAnkSag": -0.25,
        "LAnkSag": -0.25,
        "RElbj": -0.3,
        "LElbj": -0.3,
    }


class InitialState(Frozen):
    """The state at ``reset``: at rest, joint angles given (the others 0). A floating base is
    placed at ``base_xy_m``, ``base_yaw_rad`` and so that the lowest colliding point is
    ``sole_height_m`` above the floor (a fixed base stays where the model puts it)."""

    joint_positions_rad: dict[str, float] = Field(default_factory=_default_pose)
    base_xy_m: tuple[float, float] = (0.0, 0.0)
    base_yaw_rad: float = 0.0
    sole_height_m: float = Field(
        0.0, description="0: soles resting on the floor; > 0: the robot starts in the air"
    )
    relax_springs: bool = Field(
        True,
        description="True, for a floating base standing on its feet (sole_height_m <= 0): "
        "motor angles θ = q + τ_g / k_s with τ_g the static joint torques of the pose with both "
        "feet carrying the robot, so that the springs hold the pose at t = 0; otherwise (and "
        "always for a fixed base or a robot in the air) θ = q, springs unloaded",
    )


class PlantConfig(Frozen):
    """What :meth:`plant.plant.Plant.reset` needs, for any robot.

    The MuJoCo model is exactly one of ``mjcf_path`` (the plant reads that one file;
    ``hil.config`` resolves it), ``mjcf_xml`` or ``rig`` (the test rig's generated model,
    :func:`plant.robots.rig.build_model`). Its hinges are the actuated joints, each with its
    actuator and sensors from ``actuators``; a free joint, if any, is the floating base. The
    IMU, the F/T sensors, the contact report, pushes and the hand are there when given here.
    ``as_built``: the plant runs the robot drawn from it (:mod:`plant.as_built`) instead of
    the model and actuators as given, which stay the controllers' nominal robot.
    ``detailed_signals``: also trace each joint's motor torque, friction torque and raw encoder
    and current readings (the rig's scenarios do; the whole body's trace is large enough).
    """

    seed: int = 0
    physics_hz: float = Field(2000.0, gt=0)
    tick_hz: float = Field(1000.0, gt=0, description="the plant's publish/lockstep rate")
    mjcf_path: str | None = None
    mjcf_xml: str | None = None
    rig: RigConfig | None = None
    actuators: ActuatorsConfig
    initial: InitialState = Field(default_factory=InitialState)
    imu: ImuParams | None = None
    ft: FtParams | None = None
    contacts: ContactsConfig | None = None
    pushes: tuple[PushConfig, ...] = ()
    hand: HandConfig | None = None
    detailed_signals: bool = False
    as_built: AsBuiltConfig | None = Field(
        None, description="run a robot built within tolerances (plant.as_built); None: nominal"
    )

    @model_validator(mode="after")
    def _one_model(self) -> PlantConfig:
        given = [k for k in ("mjcf_path", "mjcf_xml", "rig") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError(f"give exactly one of mjcf_path, mjcf_xml and rig, got {given}")
        return self
