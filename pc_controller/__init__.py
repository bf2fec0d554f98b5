"""The robot PC: joint-state assembly, outer loop, PC-side torque loop, identification.

Sees the robot only through ``bus`` (CAN frames); never imports ``plant`` or mujoco.
"""

from pc_controller.config import PcControllerConfig
from pc_controller.identification import FittedModel, IdentificationData, fit_motor_model
from pc_controller.joint_state import JointState, JointStateAssembler
from pc_controller.single_joint import SingleJointController

__all__ = [
    "FittedModel",
    "IdentificationData",
    "JointState",
    "JointStateAssembler",
    "PcControllerConfig",
    "SingleJointController",
    "fit_motor_model",
]
