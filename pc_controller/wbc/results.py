"""The WBC's per-tick records as frozen msgspec Structs: task references, the solver's result
and the controller's output (eq. 13–16; units in each docstring).

A Struct's ``__init__`` runs in C, where a frozen dataclass's generated ``__init__`` is
interpreted Python (~1 µs per object, several per tick).
"""

from __future__ import annotations

from collections.abc import Mapping

import msgspec
import numpy as np

_ZERO3 = np.zeros(3)
_ZERO3.flags.writeable = False


class PositionReference(msgspec.Struct, frozen=True):
    """Reference of a CoM or position task, world axes: m, m/s, m/s²."""

    position_m: np.ndarray
    velocity_m_s: np.ndarray = msgspec.field(default_factory=lambda: _ZERO3)
    acceleration_m_s2: np.ndarray = msgspec.field(default_factory=lambda: _ZERO3)


class OrientationReference(msgspec.Struct, frozen=True):
    """Reference of an orientation task: rotation world ← frame, world-axes rad/s, rad/s²."""

    rotation: np.ndarray
    angular_velocity_rad_s: np.ndarray = msgspec.field(default_factory=lambda: _ZERO3)
    angular_acceleration_rad_s2: np.ndarray = msgspec.field(default_factory=lambda: _ZERO3)


class PoseReference(msgspec.Struct, frozen=True):
    position: PositionReference
    orientation: OrientationReference


TaskReference = PositionReference | OrientationReference | PoseReference


class WbcOutput(msgspec.Struct, frozen=True):
    """One step. ``torque_joint_nm`` is what to send (the last safe torques if ``ok`` is
    False), zero for the joints whose torque is not commanded (``torque_commanded``); the
    other arrays are this step's solution (None when it failed)."""

    ok: bool
    status: str
    torque_joint_nm: np.ndarray
    torque_commanded: np.ndarray  # bool per joint: False for stiff joints
    qp_failures: int
    joint_acceleration: np.ndarray | None = None
    torque_solution_nm: np.ndarray | None = None  # all joints, incl. what stiff ones supply
    contact_wrench: Mapping[str, np.ndarray] = msgspec.field(default_factory=dict)
    task_acceleration: Mapping[str, np.ndarray] = msgspec.field(default_factory=dict)
    task_slack: Mapping[str, np.ndarray] = msgspec.field(default_factory=dict)
    iterations: int = 0
    build_ms: float = 0.0
    solve_ms: float = 0.0

    @property
    def fault(self) -> bool:
        return not self.ok


class QpResult(msgspec.Struct, frozen=True):
    """Outcome of one solve: ``ok`` iff an optimum was found and x is finite."""

    ok: bool
    status: str
    x: np.ndarray
    iterations: int
    solve_time_ms: float
    used_piqp: bool
