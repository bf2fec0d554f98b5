"""Configuration of the whole-body plant (:class:`plant.coman_plant.ComanPlant`).

Plain pydantic models (``bus.config.Frozen``: immutable, unknown keys rejected). Nothing here
reads a file: ``hil.config`` reads ``configs/robots/coman_actuators.yaml`` (and the MJCF) and
hands the data to :meth:`ComanPlantConfig.model_validate`. All quantities are SI; "output side"
means after the harmonic drive.
"""

from __future__ import annotations

from pydantic import Field, model_validator

from bus.config import Frozen
from bus.messages import Push
from plant.config import ActuatorParams, ImuParams, SensorParams


class ActuatorGroup(Frozen):
    """The actuator and sensors shared by a group of joints (e.g. hip/knee, ankle, arm)."""

    actuator: ActuatorParams = Field(default_factory=ActuatorParams)
    sensors: SensorParams = Field(default_factory=SensorParams)
    velocity_limit_rad_s: float = Field(
        5.5, gt=0, description="joint velocity limit for boards and WBC (rad/s, output side)"
    )


_ACTUATOR_FIELDS = frozenset(ActuatorParams.model_fields)


class BodyActuatorsConfig(Frozen):
    """Per-joint actuators: ``groups`` of parameters, a ``joints`` map joint → group name, and
    optional per-joint ``overrides`` of single :class:`ActuatorParams` fields."""

    groups: dict[str, ActuatorGroup]
    joints: dict[str, str] = Field(description="joint name → group name, every actuated joint")
    overrides: dict[str, dict[str, float]] = Field(
        default_factory=dict, description="joint name → {ActuatorParams field: value}"
    )

    @model_validator(mode="after")
    def _consistent(self) -> BodyActuatorsConfig:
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


class FtParams(Frozen):
    """6-axis force/torque sensors (ankles, wrists): white Gaussian noise per axis, seeded per
    sensor, sampled every plant tick, in the sensor site's frame."""

    force_noise_std_n: float = Field(0.3, ge=0, description="chosen, per axis")
    torque_noise_std_nm: float = Field(0.02, ge=0, description="chosen, per axis")
    sites: tuple[str, ...] = ("l_ankle", "r_ankle", "l_wrist", "r_wrist")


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
    """Standing with bent knees (hip + knee + ankle pitch = 0: soles flat), elbows bent."""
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
    """The state at ``reset``: at rest, joint angles given (the others 0), the base placed so
    that the lowest sole corner is ``sole_height_m`` above the floor."""

    joint_positions_rad: dict[str, float] = Field(default_factory=_default_pose)
    base_xy_m: tuple[float, float] = (0.0, 0.0)
    base_yaw_rad: float = 0.0
    sole_height_m: float = Field(
        0.0, description="0: soles resting on the floor; > 0: the robot starts in the air"
    )
    relax_springs: bool = Field(
        True,
        description="True: motor angles θ = q + τ_g / k_s with τ_g the static joint torques of "
        "the pose (both feet carrying the robot, or gravity alone in the air), so that the "
        "springs hold the pose at t = 0; False: θ = q (springs unloaded)",
    )


class ComanPlantConfig(Frozen):
    """What :meth:`plant.coman_plant.ComanPlant.reset` needs. Give the MJCF as ``mjcf_path``
    (the plant reads that one file; ``hil.config`` resolves it) or as ``mjcf_xml``."""

    seed: int = 0
    physics_hz: float = Field(2000.0, gt=0)
    tick_hz: float = Field(1000.0, gt=0, description="the plant's publish/lockstep rate")
    mjcf_path: str | None = None
    mjcf_xml: str | None = None
    actuators: BodyActuatorsConfig
    imu: ImuParams = Field(default_factory=ImuParams)
    ft: FtParams = Field(default_factory=FtParams)
    initial: InitialState = Field(default_factory=InitialState)
    pushes: tuple[PushConfig, ...] = ()
    base_body: str = "Waist"
    imu_site: str = "imu"
    foot_bodies: tuple[str, ...] = ("LFoot", "RFoot")
    sole_sites: tuple[str, ...] = ("l_sole", "r_sole")
    floor_geom: str = "floor"

    @model_validator(mode="after")
    def _one_model(self) -> ComanPlantConfig:
        if (self.mjcf_path is None) == (self.mjcf_xml is None):
            raise ValueError("give exactly one of mjcf_path and mjcf_xml")
        if len(self.foot_bodies) != len(self.sole_sites):
            raise ValueError("foot_bodies and sole_sites pair up: give as many of each")
        return self
