"""Motor-board firmware (ARCHITECTURE.md §7): state machine, modes, torque laws, watchdog,
validation; and the host that runs the boards of one CAN bus.

:class:`BoardHost` runs natively (``hw_native``, ``native/``); :class:`ReferenceBoardHost` with
:class:`Board` is the Python reference implementation, the test oracle of the native one.

Imports only ``bus`` (never ``plant``, ``pc_controller`` or ``hil``). The torque laws and the
joint filter are shared with the PC-side torque loop.
"""

from boards.config import BoardConfig, BoardHostConfig, MotorModel, TorqueLawConfig
from boards.firmware import COUNTER_NAMES, Board, BoardCounters
from boards.host import BoardHost, BoardView
from boards.params import LAW_CODES, PARAM_IDS, apply_param
from boards.reference import ReferenceBoardHost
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
    "BoardView",
    "FeedForwardLaw",
    "FeedForwardPLaw",
    "JointFilter",
    "LeTienLaw",
    "MotorModel",
    "PiLaw",
    "ReferenceBoardHost",
    "TorqueLaw",
    "TorqueLawConfig",
    "TorqueMeasurement",
    "apply_param",
    "make_torque_law",
]
