"""The trace signals of a board host, shared by the production host and the oracle.

Per board, in this order: :data:`BOARD_SIGNALS` (state, mode and faults as reported in the
tick's STATUS; counters in :data:`boards.firmware.COUNTER_NAMES` order), then the host
counters of :class:`HostCounters`.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

from boards.config import BoardHostConfig
from boards.firmware import COUNTER_NAMES

BOARD_SIGNALS: tuple[str, ...] = (
    "voltage_v",
    "tau_ref_nm",
    "torque_nm",
    "motor_position_rad",
    "motor_velocity_rad_s",
    "current_a",
    "friction_estimate_nm",
    "state",
    "mode",
    "faults",
    *COUNTER_NAMES,
)


@dataclass(slots=True)
class HostCounters:
    """Frames a host saw: all, with an id outside the protocol or this bus, and other
    hosts' or boards' traffic."""

    frames_in: int = 0
    unknown_frames: int = 0
    foreign_frames: int = 0


HOST_COUNTER_NAMES: tuple[str, ...] = tuple(f.name for f in fields(HostCounters))


def host_signal_names(config: BoardHostConfig) -> tuple[str, ...]:
    """``board/<joint>/<signal>`` for every board in node-id order, then
    ``boardhost/<bus>/<counter>``."""
    keys: list[str] = []
    for b in sorted(config.boards, key=lambda b: b.node_id):
        keys += [f"board/{b.joint_name}/{s}" for s in BOARD_SIGNALS]
    keys += [f"boardhost/{config.bus}/{n}" for n in HOST_COUNTER_NAMES]
    return tuple(keys)
