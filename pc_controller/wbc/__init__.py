"""Whole-body inverse dynamics (paper §IV): eq. 13 as a QP (build, then piqp solve), the
Cartesian PD of eq. 14, the orientation law of eq. 15–16 and smooth trajectories (§IV.C).

Never imports ``plant`` or mujoco: the robot is seen through
:class:`pc_controller.robot.RobotModel`.
"""

from pc_controller.wbc.config import (
    ContactConfig,
    JointLimitConfig,
    QpSolverConfig,
    SoleRectangle,
    TaskConfig,
    WbcConfig,
    WbcWeights,
)
from pc_controller.wbc.controller import WholeBodyId
from pc_controller.wbc.qp import QpIndex, QpLayout, QpProblem, QpSolution, build_qp
from pc_controller.wbc.results import (
    OrientationReference,
    PoseReference,
    PositionReference,
    QpResult,
    WbcOutput,
)
from pc_controller.wbc.solver import QpSolver, check_problem
from pc_controller.wbc.tasks import cartesian_pd, orientation_pd
from pc_controller.wbc.trajectories import QuaternionSlerp, SmoothTrajectory, smooth_step

__all__ = [
    "ContactConfig",
    "JointLimitConfig",
    "OrientationReference",
    "PoseReference",
    "PositionReference",
    "QpIndex",
    "QpLayout",
    "QpProblem",
    "QpResult",
    "QpSolution",
    "QpSolver",
    "QpSolverConfig",
    "QuaternionSlerp",
    "SmoothTrajectory",
    "SoleRectangle",
    "TaskConfig",
    "WbcConfig",
    "WbcOutput",
    "WbcWeights",
    "WholeBodyId",
    "build_qp",
    "cartesian_pd",
    "check_problem",
    "orientation_pd",
    "smooth_step",
]
