"""The robot's body: MuJoCo physics, actuator physics, raw sensors, the test rig's hand.

Knows about ``bus`` only (never ``boards``, ``pc_controller`` or ``hil``).
"""

from __future__ import annotations

from plant.actuator import ActuatorModel
from plant.actuator_array import ActuatorArray
from plant.body_config import (
    ActuatorGroup,
    BodyActuatorsConfig,
    ComanPlantConfig,
    FtParams,
    InitialState,
    PushConfig,
)
from plant.coman_plant import ComanPlant
from plant.coman_sensors import JointSensorArray
from plant.config import ActuatorParams, HandPhase, PlantConfig, RigConfig, SensorParams
from plant.errors import PlantInputError
from plant.hand import Hand
from plant.rig import MODEL_PATH, build_model, link_inertia_about_axis
from plant.sensors import JointSensors
from plant.single_joint import SIGNALS, SingleJointPlant

__all__ = [
    "MODEL_PATH",
    "SIGNALS",
    "ActuatorArray",
    "ActuatorGroup",
    "ActuatorModel",
    "ActuatorParams",
    "BodyActuatorsConfig",
    "ComanPlant",
    "ComanPlantConfig",
    "FtParams",
    "Hand",
    "HandPhase",
    "InitialState",
    "JointSensorArray",
    "JointSensors",
    "PlantConfig",
    "PlantInputError",
    "PushConfig",
    "RigConfig",
    "SensorParams",
    "SingleJointPlant",
    "build_model",
    "link_inertia_about_axis",
]
