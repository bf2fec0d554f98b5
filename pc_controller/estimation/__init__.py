"""Base-state estimators of the paper's §III: the simple kinematic one (baseline, fixed foot
centres, no IMU) and the staged one (stage 1: eq. 5–8 QP for velocity and CoP; stage 2:
eq. 9–12 for position and yaw). Both: ``reset(config, q_initial)``, ``step(inputs) ->
BaseEstimate``."""

from pc_controller.estimation.benchmark import (
    standing_configuration,
    standing_wrenches,
    time_estimators,
)
from pc_controller.estimation.config import (
    ContactConfig,
    ContactDetectionConfig,
    EstimatorConfig,
    Stage1Weights,
    Stage2Weights,
)
from pc_controller.estimation.cop import contact_weight, cop_from_wrench, cop_moment_terms
from pc_controller.estimation.kinematic import KinematicEstimator
from pc_controller.estimation.staged import StagedEstimator
from pc_controller.estimation.types import (
    BaseEstimate,
    ContactEstimate,
    EstimatorCounters,
    EstimatorInputs,
    ImuSample,
    SensorWrench,
)

__all__ = [
    "BaseEstimate",
    "ContactConfig",
    "ContactDetectionConfig",
    "ContactEstimate",
    "EstimatorConfig",
    "EstimatorCounters",
    "EstimatorInputs",
    "ImuSample",
    "KinematicEstimator",
    "SensorWrench",
    "Stage1Weights",
    "Stage2Weights",
    "StagedEstimator",
    "contact_weight",
    "cop_from_wrench",
    "cop_moment_terms",
    "standing_configuration",
    "standing_wrenches",
    "time_estimators",
]
