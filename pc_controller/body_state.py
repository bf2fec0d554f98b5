"""Joint state of the whole robot from the STATUS frames of every bus (paper §III inputs).

As on COMAN: joint POSITIONS for the kinematics come from the post-spring (link) encoders,
joint VELOCITIES from the high-resolution pre-spring (motor) encoders, differentiated on the
board (STATUS.motor_velocity, "assuming stiff springs"); the measured joint torque comes from
the torque sensor. Node ids are per bus, so each bus has its own assembler.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Final

import msgspec
import numpy as np

from bus.messages import BoardState, CanFrame, Fault
from pc_controller.body_config import BodyJointConfig
from pc_controller.joint_state import JointState, JointStateAssembler

_FAULTS: Final[dict[int, Fault]] = {0: Fault.NONE}  # Fault(raw), memoised
_ENABLED: Final = int(BoardState.ENABLED)
_astuple: Final = msgspec.structs.astuple


class BodyJointState:
    """Arrays in model joint order, refreshed by :meth:`update` each PC tick.

    ``position_rad`` (link encoder), ``velocity_rad_s`` (motor side), ``torque_nm``,
    ``motor_position_rad``; ``enabled``/``valid`` flags per joint; ``faults`` is the OR of
    every board's fault bits. A joint without any STATUS yet keeps its initial position.
    """

    def __init__(
        self,
        joints: Sequence[BodyJointConfig],
        initial_positions_rad: Sequence[float] | np.ndarray,
        stale_after_ns: int,
        velocity_filter_hz: float = 0.0,
        dt_s: float = 1e-3,
    ) -> None:
        self.joints = tuple(joints)
        # first-order low-pass on the velocities (0: off): alpha = dt / (dt + 1/(2π f))
        self._alpha = (
            dt_s / (dt_s + 1.0 / (2.0 * np.pi * velocity_filter_hz)) if velocity_filter_hz else 1.0
        )
        buses = sorted({j.bus for j in joints})
        self.assemblers = {
            b: JointStateAssembler([j.node_id for j in joints if j.bus == b], stale_after_ns)
            for b in buses
        }
        self._slots: list[JointState] = [self.assemblers[j.bus].joints[j.node_id] for j in joints]
        n = len(joints)
        self.position_rad = np.array(initial_positions_rad, dtype=float)
        self.motor_position_rad = self.position_rad.copy()
        self.velocity_rad_s = np.zeros(n)
        self.torque_nm = np.zeros(n)
        self.valid = np.zeros(n, dtype=bool)
        self.enabled = np.zeros(n, dtype=bool)
        self.state = np.full(n, -1, dtype=int)
        self.faults = Fault.NONE
        # the same per joint as Python lists (the loop in update works on these)
        self._pos: list[float] = self.position_rad.tolist()
        self._mpos: list[float] = self.motor_position_rad.tolist()
        self._vel: list[float] = self.velocity_rad_s.tolist()
        self._tau: list[float] = self.torque_nm.tolist()
        self._valid: list[bool] = [False] * n
        self._enabled: list[bool] = [False] * n
        self._state: list[int] = [-1] * n

    def update(self, t_ns: int, frames_by_bus: Mapping[str, Sequence[CanFrame]]) -> None:
        for bus, frames in frames_by_bus.items():
            asm = self.assemblers.get(bus)
            if asm is not None:
                asm.update(t_ns, frames)
        # per joint in Python floats (one numpy write per array below, not ~7 per joint:
        # each numpy scalar read or write costs ~0.1 µs); the same IEEE arithmetic
        pos, mpos, vel, tau = self._pos, self._mpos, self._vel, self._tau
        state, enabled, valid = self._state, self._enabled, self._valid
        alpha = self._alpha
        enabled_state = _ENABLED
        faults = 0  # an int: Fault's own | builds an enum member per call (µs each)
        for i, js in enumerate(self._slots):
            st = js.status
            if st is None:
                continue
            valid[i] = True
            # Status fields (one C call: a Struct attribute read is a generic lookup compiled):
            # node, seq, state, mode, faults, motor pos, link pos, motor vel, torque, ...
            fs = _astuple(st)
            # a NaN field (a board still booting reports no sample) keeps the previous value
            x = fs[6]
            if x == x:
                pos[i] = x
            x = fs[5]
            if x == x:
                mpos[i] = x
            w = js.velocity_rad_s
            if w == w:
                v = vel[i]
                vel[i] = v + alpha * (w - v)
            x = fs[8]
            if x == x:
                tau[i] = x
            s = int(fs[2])
            state[i] = s
            enabled[i] = s == enabled_state
            faults |= int(fs[4])
        self.position_rad[:] = pos
        self.motor_position_rad[:] = mpos
        self.velocity_rad_s[:] = vel
        self.torque_nm[:] = tau
        self.valid[:] = valid
        self.enabled[:] = enabled
        self.state[:] = state
        f = _FAULTS.get(faults)
        if f is None:
            f = _FAULTS[faults] = Fault(faults)
        self.faults = f

    def state_list(self) -> list[int]:
        """Each joint's last board state (``int(BoardState)``, -1 before any STATUS): the
        same as :attr:`state`, as a list the caller must not modify."""
        return self._state

    def enabled_list(self) -> list[bool]:
        """:attr:`enabled` as a list the caller must not modify."""
        return self._enabled

    def status_of(self, index: int) -> JointState:
        return self._slots[index]

    def counters(self) -> dict[str, int]:
        """Totals over the buses: malformed frames, stale ticks, unknown nodes, seq gaps."""
        out = {"malformed_frames": 0, "stale_ticks": 0, "unknown_nodes": 0, "seq_gaps": 0}
        for asm in self.assemblers.values():
            c = asm.counters
            out["malformed_frames"] += c.malformed_frames
            out["stale_ticks"] += c.stale_ticks
            out["unknown_nodes"] += c.unknown_nodes
        out["seq_gaps"] = sum(js.seq_gaps for js in self._slots)
        return out
