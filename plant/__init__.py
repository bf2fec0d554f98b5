"""The robot's body: MuJoCo physics, actuator physics, raw sensors, pushes, the hand.

One plant for every robot (:class:`Plant`, configured by one :class:`PlantConfig`). Knows
about ``bus`` only (never ``boards``, ``pc_controller`` or ``hil``).
"""

from __future__ import annotations

from plant.actuator_array import ActuatorArray
from plant.config import (
    ActuatorGroup,
    ActuatorParams,
    ActuatorsConfig,
    ContactsConfig,
    FtParams,
    HandConfig,
    HandPhase,
    ImuParams,
    InitialState,
    PlantConfig,
    PushConfig,
    RigConfig,
    SensorParams,
)
from plant.errors import PlantInputError
from plant.hand import Hand
from plant.plant import Plant
from plant.robots.rig import build_model, link_inertia_about_axis
from plant.sensor_arrays import JointSensorArray
from plant.signals import JOINT_SIGNALS

__all__ = [
    "JOINT_SIGNALS",
    "ActuatorArray",
    "ActuatorGroup",
    "ActuatorParams",
    "ActuatorsConfig",
    "ContactsConfig",
    "FtParams",
    "Hand",
    "HandConfig",
    "HandPhase",
    "ImuParams",
    "InitialState",
    "JointSensorArray",
    "Plant",
    "PlantConfig",
    "PlantInputError",
    "PushConfig",
    "RigConfig",
    "SensorParams",
    "build_model",
    "link_inertia_about_axis",
]
