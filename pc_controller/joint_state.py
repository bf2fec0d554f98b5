"""Joint-state assembly from STATUS frames, with timestamps and staleness."""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Final

from bus.can.codec import FC_STATUS_A, FC_STATUS_B, decode_frame, merge_classic_status
from bus.errors import ProtocolError
from bus.messages import CanFrame, Fault, Status

_Status: Final = Status


@dataclass
class JointState:
    """Latest decoded STATUS of one joint, as the PC knows it.

    ``t_ns``: the board's send time of that STATUS; ``received_t_ns``: the PC tick that
    first used it. ``velocity_rad_s`` comes from STATUS on CAN FD, or from differencing
    the motor position on classic CAN.
    """

    node_id: int
    status: Status | None = None
    t_ns: int = -1
    received_t_ns: int = -1
    velocity_rad_s: float = 0.0
    updates: int = 0
    seq_gaps: int = 0

    @property
    def valid(self) -> bool:
        return self.status is not None

    def age_ns(self, now_ns: int) -> int:
        return now_ns - self.t_ns if self.t_ns >= 0 else 1 << 62


@dataclass
class AssemblerCounters:
    status_frames: int = 0
    foreign_frames: int = 0
    malformed_frames: int = 0
    unknown_nodes: int = 0
    stale_ticks: int = 0
    pending_classic: dict[int, dict[int, dict[str, float]]] = field(default_factory=dict)


class JointStateAssembler:
    """Builds a :class:`JointState` per configured node id from the frames of each PC tick."""

    def __init__(self, node_ids: Sequence[int], stale_after_ns: int) -> None:
        self.joints = {n: JointState(n) for n in node_ids}
        self.stale_after_ns = stale_after_ns
        self.counters = AssemblerCounters()

    def update(self, t_ns: int, frames: Iterable[CanFrame]) -> None:
        c = self.counters
        for f in frames:
            try:
                d = decode_frame(f.arbitration_id, f.data)
            except ProtocolError:
                c.malformed_frames += 1
                continue
            if isinstance(d, dict):  # classic STATUS_A / STATUS_B halves
                node = f.arbitration_id & 0x7F
                halves = c.pending_classic.setdefault(node, {})
                halves[int(d["_fc"])] = d
                if FC_STATUS_A in halves and FC_STATUS_B in halves:
                    st = merge_classic_status(node, halves[FC_STATUS_A], halves[FC_STATUS_B])
                    halves.clear()
                    self._accept(t_ns, f.t_ns, st)
                continue
            if isinstance(d, _Status):
                self._accept(t_ns, f.t_ns, d)
            else:
                c.foreign_frames += 1
        for j in self.joints.values():
            if j.age_ns(t_ns) > self.stale_after_ns:
                c.stale_ticks += 1

    def _accept(self, now_ns: int, sent_ns: int, st: Status) -> None:
        j = self.joints.get(st.node_id)
        if j is None:
            self.counters.unknown_nodes += 1
            return
        self.counters.status_frames += 1
        if j.status is not None:
            if (st.seq - j.status.seq) & 0xFF != 1:
                j.seq_gaps += 1
            if math.isnan(st.motor_velocity_rad_s) and sent_ns > j.t_ns:
                dt = (sent_ns - j.t_ns) * 1e-9
                j.velocity_rad_s = (st.motor_position_rad - j.status.motor_position_rad) / dt
        if not math.isnan(st.motor_velocity_rad_s):
            j.velocity_rad_s = st.motor_velocity_rad_s
        j.status, j.t_ns, j.received_t_ns = st, sent_ns, now_ns
        j.updates += 1

    def faults(self) -> Fault:
        out = Fault.NONE
        for j in self.joints.values():
            if j.status is not None:
                out |= j.status.faults
        return out
