"""Motor-board firmware (ARCHITECTURE.md §7): state machine, modes, torque laws, watchdog,
validation; and the host that runs the boards of one CAN bus.

Imports only ``bus`` (never ``plant``, ``pc_controller`` or ``hil``). The torque laws and the
joint filter are shared with the PC-side torque loop.
"""

from boards.config import BoardConfig, BoardHostConfig, MotorModel, TorqueLawConfig
from boards.firmware import COUNTER_NAMES, Board, BoardCounters
from boards.host import BoardHost
from boards.params import LAW_CODES, PARAM_IDS, apply_param
from boards.torque_laws import (
    LAWS,
    FeedForwardLaw,
    FeedForwardPLaw,
    JointFilter,
    LeTienLaw,
    PiLaw,
    TorqueLaw,
    TorqueMeasurement,
    make_torque_law,
)

__all__ = [
    "COUNTER_NAMES",
    "LAWS",
    "LAW_CODES",
    "PARAM_IDS",
    "Board",
    "BoardConfig",
    "BoardCounters",
    "BoardHost",
    "BoardHostConfig",
    "FeedForwardLaw",
    "FeedForwardPLaw",
    "JointFilter",
    "LeTienLaw",
    "MotorModel",
    "PiLaw",
    "TorqueLaw",
    "TorqueLawConfig",
    "TorqueMeasurement",
    "apply_param",
    "make_torque_law",
]
