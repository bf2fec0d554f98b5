"""The reference board host: the **test oracle** of the native host (:mod:`boards.host`).

Plain Python, one :class:`boards.firmware.Board` object per joint, each frame decoded with
``bus.can.codec.decode_frame`` and each STATUS encoded with ``bus.can.codec.encode_status``.
It is the executable specification of the firmware and its dispatch; the production
:class:`boards.host.BoardHost` runs the same semantics natively (``hw_native.BoardHostCore``)
and the property tests of ``tests/boards`` assert both bit-identical, tick by tick. Nothing
in the runtimes uses this class; change the semantics here first, then in ``native/``.

Per tick: decode every input frame, dispatch it by node id, step each board on its joint's
sensor sample, and return the voltages and one STATUS per board (node-id order). Nothing
raises out of :meth:`ReferenceBoardHost.step` for a bad frame:

* wrong length (``FrameLengthError``) → CMD_LENGTH on the addressed board (every board
  for the broadcast ESTOP/SYNC ids);
* an id outside the protocol, or a board frame for a node id that is neither on this host
  nor listed in ``foreign_node_ids`` → UNKNOWN_ID flagged and counted on **every** board of
  the host (no board owns such a frame; each board's CAN controller saw it), plus the
  host counter ``unknown_frames``;
* STATUS frames (other boards' traffic) and frames for ``foreign_node_ids`` → ignored,
  counted in ``foreign_frames``;
* an ESTOP with the wrong magic → CMD_RANGE on every board.

STATUS.voltage_v is the voltage that produced the STATUS' sensor sample (see
:mod:`boards.firmware`); the signal ``board/<joint>/voltage_v`` and ``MotorVoltages`` carry
the present output. ``tau_ref_nm`` is NaN unless the board is ENABLED in TORQUE mode.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Final

import msgspec

from boards.config import BoardHostConfig
from boards.firmware import Board
from boards.signals import HostCounters, host_signal_names
from bus.can.codec import (
    ESTOP_MAGIC,
    FC_STATUS,
    FC_STATUS_A,
    FC_STATUS_B,
    decode_frame,
    encode_status,
    split_id,
)
from bus.component import Component
from bus.errors import FrameLengthError, ProtocolError
from bus.messages import (
    BoardHostInputs,
    BoardHostOutputs,
    CanFrame,
    Command,
    ConfigParam,
    Enable,
    Estop,
    MotorVoltages,
    Sync,
)

_MotorVoltages: Final = MotorVoltages
_BoardHostOutputs: Final = BoardHostOutputs
_encode_status: Final = encode_status
_astuple: Final = msgspec.structs.astuple
_BOARD_TO_PC: Final = frozenset((FC_STATUS, FC_STATUS_A, FC_STATUS_B))


class ReferenceBoardHost(Component[BoardHostConfig, BoardHostInputs, BoardHostOutputs]):
    """The oracle: runs the boards of one bus in Python. ``joint_indices`` are the plant
    joints this host drives; its ``MotorVoltages`` hold 0.0 for every other joint."""

    name = "boards"

    def __init__(self, config: BoardHostConfig | None = None) -> None:
        if config is not None:
            self.reset(config)

    def reset(self, config: BoardHostConfig) -> None:
        self.config = config
        self.name = f"boards/{config.bus}"
        ordered = sorted(config.boards, key=lambda b: b.node_id)
        self.boards: tuple[Board, ...] = tuple(Board(b, config.tick_hz) for b in ordered)
        self._by_node = {b.config.node_id: b for b in self.boards}
        self._foreign = frozenset(config.foreign_node_ids)
        self.joint_indices: tuple[int, ...] = tuple(b.config.joint_index for b in self.boards)
        self.counters = HostCounters()
        self._seq = 0
        self._fd = config.fd
        self._n_joints = config.n_joints  # config numbers read once (pydantic reads are slow)
        self._joint_of = tuple((b, b.config.joint_index) for b in self.boards)
        self._keys = host_signal_names(config)

    def board(self, node_id: int) -> Board:
        return self._by_node[node_id]

    # ------------------------------------------------------------------ frames

    def _unknown(self) -> None:
        self.counters.unknown_frames += 1
        for b in self.boards:
            b.reject_unknown()

    def _dispatch(self, t_ns: int, frame: CanFrame) -> None:
        aid = frame.arbitration_id
        self.counters.frames_in += 1
        if not 0 <= aid <= 0x7FF:
            self._unknown()
            return
        fc, node = split_id(aid)
        if fc in _BOARD_TO_PC:
            self.counters.foreign_frames += 1
            return
        board = self._by_node.get(node)
        try:
            msg = decode_frame(aid, frame.data)
        except FrameLengthError:
            if node == 0:
                for b in self.boards:
                    b.reject_length()
            elif board is not None:
                board.reject_length()
            elif node in self._foreign:
                self.counters.foreign_frames += 1
            else:
                self._unknown()
            return
        except (ProtocolError, ValueError):
            self._unknown()
            return
        # decode_frame returns exactly these types: compare types, not isinstance (a failed
        # isinstance on a msgspec Struct class costs ~0.2 µs, twice per command frame)
        if type(msg) is Command:
            if board is not None:
                board.on_command(t_ns, msg)
                return
        elif type(msg) is Estop:
            for b in self.boards:
                if msg.magic == ESTOP_MAGIC:
                    b.on_estop()
                else:
                    b.reject_range()
            return
        elif type(msg) is Sync:
            for b in self.boards:
                b.on_sync()
            return
        if board is None:
            if node in self._foreign:
                self.counters.foreign_frames += 1
            else:
                self._unknown()
            return
        if type(msg) is Enable:
            board.on_enable(t_ns, msg)
        elif type(msg) is ConfigParam:
            board.on_config(msg)
        else:  # pragma: no cover - every board-bound frame type is handled above
            self._unknown()

    # ------------------------------------------------------------------ the tick

    def step(self, t_ns: int, inputs: BoardHostInputs) -> BoardHostOutputs:
        for frame in inputs.frames:
            self._dispatch(t_ns, frame)
        volts = [0.0] * self._n_joints
        out: list[CanFrame] = []
        fd = self._fd
        sensors = inputs.sensors
        for b, j in self._joint_of:
            volts[j] = b.step(t_ns, sensors)
            out.extend(_encode_status(b.status(), fd, t_ns))
        voltages = _MotorVoltages(t_ns, self._seq, tuple(volts))
        self._seq += 1
        return _BoardHostOutputs(voltages, tuple(out))

    def signals(self) -> Mapping[str, float]:
        return dict(zip(self._keys, self.signal_values(), strict=True))

    @property
    def signal_names(self) -> tuple[str, ...]:
        return self._keys

    def signal_values(self) -> tuple[float, ...]:
        values: list[float] = []
        for b in self.boards:
            # state, mode and faults as reported in this tick's STATUS
            f = _astuple(b.status())  # Status fields: node, seq, state, mode, faults, ...
            values += (
                b.voltage_v,
                b.tau_ref_nm,
                b.torque_nm,
                b.motor_position_rad,
                b.filter.velocity_rad_s,
                b.current_a,
                b.law.friction_estimate_nm,
                float(f[2]),
                float(f[3]),
                float(f[4]),
            )
            values += b.counters.as_floats()
        h = self.counters
        values += (float(h.frames_in), float(h.unknown_frames), float(h.foreign_frames))
        return tuple(values)
