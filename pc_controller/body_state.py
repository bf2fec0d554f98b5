"""Joint state of the whole robot from the STATUS frames of every bus (paper §III inputs).

As on COMAN: joint POSITIONS for the kinematics come from the post-spring (link) encoders,
joint VELOCITIES from the high-resolution pre-spring (motor) encoders, differentiated on the
board (STATUS.motor_velocity, "assuming stiff springs"); the measured joint torque comes from
the torque sensor. Node ids are per bus.

Per tick the FD STATUS frames of all buses are decoded in one batch
(:class:`pc_controller.can_batch.StatusDecoder`) and applied to per-joint arrays; classic CAN
STATUS_A/B halves and anything unusual go frame by frame through :func:`bus.can.codec.decode_frame`
with the same rules as :class:`pc_controller.joint_state.JointStateAssembler` (sequence gaps,
velocity by differencing when STATUS carries none, staleness, bad frames counted).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Final

import numpy as np

from bus.can.codec import (
    FC_STATUS,
    FC_STATUS_A,
    FC_STATUS_B,
    decode_frame,
    frame_id,
    merge_classic_status,
)
from bus.errors import ProtocolError
from bus.messages import BoardState, CanFrame, Fault, Status
from pc_controller.body_config import BodyJointConfig
from pc_controller.can_batch import StatusDecoder

_any: Final = np.logical_or.reduce  # ndarray.any adds a Python-level wrapper
_or: Final = np.bitwise_or.reduce
_sum: Final = np.add.reduce
_ALL: Final = slice(None)  # every joint, as an index
#: The names of :meth:`BodyJointState.counters`, in order.
COUNTERS: Final = ("malformed_frames", "stale_ticks", "unknown_nodes", "seq_gaps")


class BodyJointState:
    """Arrays in model joint order, refreshed by :meth:`update` each PC tick.

    ``position_rad`` (link encoder), ``velocity_rad_s`` (motor side, low-passed),
    ``torque_nm``, ``motor_position_rad``; ``valid`` (a STATUS was received), ``enabled``
    (its board is ENABLED), ``state`` (``int(BoardState)``, -1 before any STATUS) per joint;
    ``faults`` is the OR of every board's fault bits. A joint without any STATUS yet keeps
    its initial position. A NaN field (a board still booting has no sample) keeps the
    previous value.
    """

    def __init__(
        self,
        joints: Sequence[BodyJointConfig],
        initial_positions_rad: Sequence[float] | np.ndarray,
        stale_after_ns: int,
        velocity_filter_hz: float = 0.0,
        dt_s: float = 1e-3,
        fd_buses: Sequence[str] = (),
    ) -> None:
        self.joints = tuple(joints)
        self.fd_buses = frozenset(fd_buses)  # their boards send FD STATUS: a classic half is bad
        n = len(self.joints)
        self.stale_after_ns = int(stale_after_ns)
        # first-order low-pass on the velocities (0: off): alpha = dt / (dt + 1/(2π f))
        self._alpha = (
            dt_s / (dt_s + 1.0 / (2.0 * np.pi * velocity_filter_hz)) if velocity_filter_hz else 1.0
        )
        self.buses = tuple(sorted({j.bus for j in self.joints}))
        self._decoder = dec = StatusDecoder()
        # per bus: joint index by the arbitration id of its board's FD STATUS
        self._joint_of_status_id: dict[str, dict[int, int]] = {b: {} for b in self.buses}
        self._joint_of_node: dict[str, dict[int, int]] = {b: {} for b in self.buses}
        for i, j in enumerate(self.joints):
            self._joint_of_status_id[j.bus][frame_id(FC_STATUS, j.node_id)] = i
            self._joint_of_node[j.bus][j.node_id] = i
        self._bus_of_joint = np.array([self.buses.index(j.bus) for j in self.joints])
        # the last STATUS of each joint as decoded, one row per signal (the decoder's columns)
        # and one column per joint; NaN before the first one, except a state of -1 and no
        # faults. ``_held``: the same with a NaN field keeping the previous value.
        c = dec.column
        self._col_state, self._col_faults, self._col_seq = c["StateMode"], c["Faults"], c["Seq"]
        self._col_motor, self._col_velocity = c["MotorPosition"], c["MotorVelocity"]
        self._status = np.full((len(c), n), np.nan)
        self._status[self._col_state] = -16.0  # state -1 in the high nibble
        self._status[self._col_faults] = 0.0
        self._held = self._status.copy()
        self._held[c["LinkPosition"]] = self._held[c["MotorPosition"]] = initial_positions_rad
        self._held[c["Torque"]] = 0.0
        self._not_nan = np.zeros(self._status.shape, dtype=bool)
        self.status_t_ns = np.full(n, -1, dtype=np.int64)  # the board's send time
        self.received_t_ns = np.full(n, -1, dtype=np.int64)  # the PC tick that took it
        self.updates = np.zeros(n, dtype=np.int64)
        self.seq_gaps = np.zeros(n, dtype=np.int64)
        self._raw_velocity = np.zeros(n)  # STATUS velocity, or differenced (classic CAN)
        # what the PC uses: views of the held rows
        self.position_rad = self._held[c["LinkPosition"]]
        self.motor_position_rad = self._held[c["MotorPosition"]]
        self.torque_nm = self._held[c["Torque"]]
        self.voltage_v = self._held[c["Voltage"]]  # what the board applied (the PC's loop)
        self.cmd_seq = self._held[c["CmdSeq"]]  # the command it applied it for
        self.velocity_rad_s = np.zeros(n)
        self.valid = np.zeros(n, dtype=bool)
        self.enabled = np.zeros(n, dtype=bool)
        self.state = np.full(n, -1, dtype=np.int64)
        self.faults = Fault.NONE
        self._counts = {"malformed_frames": 0, "stale_ticks": 0, "unknown_nodes": 0}
        self.foreign_frames = 0
        self._pending_classic: dict[tuple[str, int], dict[int, dict[str, float]]] = {}
        self._fault_memo: dict[int, Fault] = {0: Fault.NONE}
        # the joints of the last full batch in arrival order, and their order (_joint_order)
        self._batch_joints: list[int] = []
        self._batch_order: list[int] = []

    # ------------------------------------------------------------------ per tick

    def update(self, t_ns: int, frames_by_bus: Mapping[str, Sequence[CanFrame]]) -> None:
        """Take this tick's frames (per bus) and refresh every array."""
        joints: list[int] = []
        payloads: list[bytes] = []
        sent: list[int] = []
        others: list[tuple[str, CanFrame]] = []
        length = self._decoder.length
        polled = 0
        for bus, frames in frames_by_bus.items():
            by_id = self._joint_of_status_id.get(bus)
            if by_id is None:
                continue
            polled += 1
            for f in frames:
                j = by_id.get(f.arbitration_id)
                if j is not None and len(f.data) == length:
                    joints.append(j)
                    payloads.append(f.data)
                    sent.append(f.t_ns)
                else:
                    others.append((bus, f))
        if joints:
            distinct = len(set(joints)) == len(joints)
            if distinct and len(joints) == len(self.joints):  # every board once: joint order
                order = self._joint_order(joints)
                rows = self._decoder.decode([payloads[k] for k in order])
                self._accept(t_ns, _ALL, [sent[k] for k in order], rows)
            else:  # some boards, or some more than once (a late PC tick, duplicates)
                self._accept_rounds(t_ns, joints, sent, self._decoder.decode(payloads))
        for bus, f in others:
            self._other_frame(t_ns, bus, f)
        self._count_stale(t_ns, frames_by_bus, polled)
        self._refresh()

    def _joint_order(self, joints: list[int]) -> list[int]:
        """The positions in ``joints`` (every joint once) in joint order; the boards send in
        the same order every tick, so the last answer is kept."""
        if joints != self._batch_joints:
            self._batch_joints = joints
            self._batch_order = sorted(range(len(joints)), key=joints.__getitem__)
        return self._batch_order

    def _accept_rounds(
        self, t_ns: int, joints: list[int], sent_ns: list[int], rows: np.ndarray
    ) -> None:
        """Frames of some joints, in arrival order, a joint possibly more than once: round r
        takes the r-th frame of every joint that has one, so each board's frames apply in
        the order they came, in one batch per round (a late PC tick's two STATUS of every
        board cost two batches, not one per frame)."""
        seen: dict[int, int] = {}
        rounds: list[list[int]] = []
        for k, j in enumerate(joints):
            r = seen.get(j, 0)
            seen[j] = r + 1
            if r == len(rounds):
                rounds.append([])
            rounds[r].append(k)
        for ks in rounds:
            self._accept(
                t_ns, np.array([joints[k] for k in ks]), [sent_ns[k] for k in ks], rows[ks]
            )

    def _accept(
        self, t_ns: int, j: np.ndarray | slice, sent_ns: list[int], rows: np.ndarray
    ) -> None:
        """Take decoded STATUS rows (frames × signals) for the joints ``j`` (distinct indices,
        or ``_ALL``: every joint, rows in joint order)."""
        sent = np.array(sent_ns, dtype=np.int64)
        had = self.updates[j] > 0
        seq_step = rows[:, self._col_seq] - self._status[self._col_seq, j]
        self.seq_gaps[j] += had & (np.mod(seq_step, 256.0) != 1.0)
        velocity = rows[:, self._col_velocity]
        no_velocity = np.isnan(velocity)
        if _any(no_velocity):
            # classic CAN has no velocity: difference the motor position over the send times
            prev_sent = self.status_t_ns[j]
            differenced = had & no_velocity & (sent > prev_sent)
            dt = np.where(differenced, (sent - prev_sent) * 1e-9, 1.0)
            step = rows[:, self._col_motor] - self._status[self._col_motor, j]
            held = np.where(differenced, step / dt, self._raw_velocity[j])
            velocity = np.where(no_velocity, held, velocity)
        self._raw_velocity[j] = velocity
        self._status[:, j] = rows.T
        self.status_t_ns[j] = sent
        self.received_t_ns[j] = t_ns
        self.updates[j] += 1

    def _other_frame(self, t_ns: int, bus: str, f: CanFrame) -> None:
        """One frame that is not a known board's FD STATUS: classic halves, foreign,
        unknown or malformed."""
        try:
            d = decode_frame(f.arbitration_id, f.data)
        except ProtocolError:
            self._counts["malformed_frames"] += 1
            return
        if isinstance(d, dict):  # classic STATUS_A / STATUS_B halves
            if bus in self.fd_buses:  # not what a board of a CAN FD bus sends
                self._counts["malformed_frames"] += 1
                return
            node = f.arbitration_id & 0x7F
            halves = self._pending_classic.setdefault((bus, node), {})
            halves[int(d["_fc"])] = d
            if FC_STATUS_A in halves and FC_STATUS_B in halves:
                st = merge_classic_status(node, halves[FC_STATUS_A], halves[FC_STATUS_B])
                halves.clear()
                self._accept_status(t_ns, bus, f.t_ns, st)
        elif isinstance(d, Status):
            self._accept_status(t_ns, bus, f.t_ns, d)
        else:
            self.foreign_frames += 1

    def _accept_status(self, t_ns: int, bus: str, sent_ns: int, st: Status) -> None:
        j = self._joint_of_node[bus].get(st.node_id)
        if j is None:
            self._counts["unknown_nodes"] += 1
            return
        c = self._decoder.column
        row = np.zeros((1, len(c)))
        row[0, c["Seq"]] = st.seq
        row[0, c["MotorPosition"]] = st.motor_position_rad
        row[0, c["MotorVelocity"]] = st.motor_velocity_rad_s
        row[0, c["LinkPosition"]] = st.link_position_rad
        row[0, c["Torque"]] = st.torque_nm
        row[0, c["StateMode"]] = (int(st.state) << 4) | int(st.mode)
        row[0, c["Faults"]] = int(st.faults)
        self._accept(t_ns, np.array([j]), [sent_ns], row)

    def _count_stale(
        self, t_ns: int, frames_by_bus: Mapping[str, Sequence[CanFrame]], polled: int
    ) -> None:
        """Every joint of a bus polled this tick whose last STATUS is older than the limit
        (or that has none: a send time of -1) counts one stale tick."""
        # sent < 0 or t - sent > limit, in integers: sent < max(0, t - limit)
        stale = self.status_t_ns < max(0, t_ns - self.stale_after_ns)
        if polled != len(self.buses):
            buses = [self.buses.index(b) for b in frames_by_bus if b in self._joint_of_node]
            stale &= np.isin(self._bus_of_joint, buses)
        self._counts["stale_ticks"] += int(np.count_nonzero(stale))

    def _refresh(self) -> None:
        """The arrays the PC uses, from each joint's last STATUS (every tick: the velocity
        low-pass runs on the last raw velocity also when no new STATUS came)."""
        np.greater(self.updates, 0, out=self.valid)
        not_nan = self._not_nan
        np.isnan(self._status, out=not_nan)
        np.invert(not_nan, out=not_nan)
        np.copyto(self._held, self._status, where=not_nan)
        w, v = self._raw_velocity, self.velocity_rad_s
        np.copyto(v, v + self._alpha * (w - v), where=~np.isnan(w))
        np.floor_divide(self._status[self._col_state], 16.0, out=self.state, casting="unsafe")
        np.equal(self.state, int(BoardState.ENABLED), out=self.enabled)
        raw = int(_or(self._status[self._col_faults].astype(np.int64)))
        f = self._fault_memo.get(raw)
        if f is None:
            f = self._fault_memo[raw] = Fault(raw)
        self.faults = f

    def counters(self) -> dict[str, int]:
        """Totals over the buses: malformed frames, stale ticks, unknown nodes, seq gaps."""
        return dict(zip(COUNTERS, self.counter_values(), strict=True))

    def counter_values(self) -> tuple[int, int, int, int]:
        """:meth:`counters`' values, in :data:`COUNTERS` order."""
        c = self._counts
        gaps = int(_sum(self.seq_gaps))
        return (c["malformed_frames"], c["stale_ticks"], c["unknown_nodes"], gaps)
