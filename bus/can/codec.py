"""Hot-path codecs for the board protocol, compiled from ``protocol/humanoid_hil.dbc``.

The DBC is the single definition: every message is a precompiled :class:`struct.Struct` with
pack/unpack functions generated from the DBC by :mod:`bus.can.codec_compile` into
:mod:`bus.can.codec_generated` (checked in; the import refuses a generated module whose DBC hash
differs from the DBC's). Tests prove encode/decode byte-identical to cantools and the
generated module up to date.
Fixed-point conventions (see the DBC comment):

* a signed signal's most negative raw value is ``INVALID``: NaN encodes to it, and it decodes
  back to NaN (the board rejects such a command and counts it);
* out-of-range physical values saturate on the wire at the largest representable raw value
  (the board's own limits are tighter, so a saturated command is still rejected as CMD_RANGE).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from operator import itemgetter
from pathlib import Path
from typing import Any, Final, TypeVar, cast

import cantools
import msgspec

from bus.can import codec_generated
from bus.can.codec_compile import PROJECT_DBC, MessageCodec, compile_database, dbc_sha256
from bus.errors import CodecOutOfDateError, FrameLengthError, ProtocolError, UnknownIdError
from bus.messages import (
    BoardState,
    CanFrame,
    Command,
    ConfigParam,
    Enable,
    Estop,
    Fault,
    Mode,
    Status,
    Sync,
)

E = TypeVar("E", BoardState, Mode, Fault)

DBC_PATH = str(PROJECT_DBC)
MAX_NODE_ID: Final = 8

# function codes (bits 10..7 of the 11-bit id)
FC_ESTOP: Final = 0x0
FC_SYNC: Final = 0x1
FC_STATUS: Final = 0x3
FC_CMD_TORQUE: Final = 0x4
FC_CMD_VOLTAGE: Final = 0x5
FC_CMD_POSITION: Final = 0x6
FC_CMD_DAMPING: Final = 0x7
FC_STATUS_A: Final = 0x8
FC_STATUS_B: Final = 0x9
FC_ENABLE: Final = 0xA
FC_CONFIG: Final = 0xC
ESTOP_MAGIC: Final = 0xE5
_CanFrame: Final = CanFrame
_Command: Final = Command
_Status: Final = Status
_astuple: Final = msgspec.structs.astuple
_BoardState: Final = BoardState
_Mode: Final = Mode
_Fault: Final = Fault

_FC_OF_MODE: Final = {
    Mode.TORQUE: FC_CMD_TORQUE,
    Mode.VOLTAGE: FC_CMD_VOLTAGE,
    Mode.POSITION: FC_CMD_POSITION,
    Mode.DAMPING: FC_CMD_DAMPING,
}
_MODE_OF_FC: Final = {v: k for k, v in _FC_OF_MODE.items()}
_TORQUE: Final = Mode.TORQUE  # bound once (an Enum class attribute lookup is slow)
_VALUE_SIGNAL: Final = {
    Mode.TORQUE: "TorqueRef",
    Mode.VOLTAGE: "VoltageRef",
    Mode.POSITION: "PositionRef",
}


def frame_id(function_code: int, node_id: int) -> int:
    """CANopen-style COB-ID: function code in the top 4 bits, node id in the low 7."""
    return (function_code << 7) | node_id


def split_id(arbitration_id: int) -> tuple[int, int]:
    """(function code, node id) of an 11-bit id."""
    return (arbitration_id >> 7) & 0xF, arbitration_id & 0x7F


def load_database() -> cantools.database.Database:
    """The protocol as cantools sees it (for tools, captures and tests)."""
    return cast(cantools.database.Database, cantools.database.load_file(DBC_PATH))


def check_generated(generated_sha256: str, dbc: str = DBC_PATH) -> None:
    """Raise :class:`CodecOutOfDateError` unless the generated codecs were made from ``dbc``."""
    if generated_sha256 != dbc_sha256(Path(dbc)):
        raise CodecOutOfDateError(
            f"bus/can/codec_generated.py was generated from another version of {dbc}: "
            "regenerate it with `python -m bus.can.codec_compile` (or `make codecs`)"
        )


check_generated(codec_generated.DBC_SHA256)
CODECS: Final[dict[int, MessageCodec]] = compile_database(load_database(), vars(codec_generated))


def _codec(arbitration_id: int, length: int) -> MessageCodec:
    codec = CODECS.get(arbitration_id)
    if codec is None:
        fc, node = split_id(arbitration_id)
        raise UnknownIdError(
            f"id 0x{arbitration_id:03X} (function code {fc}, node {node}) is not in the "
            f"protocol; see {DBC_PATH}"
        )
    if length != codec.length:
        raise FrameLengthError(
            f"{codec.name} (id 0x{arbitration_id:03X}) must be {codec.length} bytes, got {length}"
        )
    return codec


def _frame(fc: int, node_id: int, values: dict[str, float], t_ns: int) -> CanFrame:
    fid = frame_id(fc, node_id)
    codec = CODECS.get(fid)
    if codec is None:
        raise UnknownIdError(f"node id {node_id} is outside 1..{MAX_NODE_ID}")
    return CanFrame(fid, codec.pack(values), t_ns, codec.is_fd)


# ----------------------------------------------------------------- encoders


def encode_command(cmd: Command, t_ns: int = 0) -> CanFrame:
    mode = _enum_of(_MODES, _Mode, cmd.mode)
    fc = _FC_OF_MODE.get(mode)
    if fc is None:
        raise UnknownIdError(f"mode {mode.name} has no command frame")
    fid = frame_id(fc, cmd.node_id)
    codec = CODECS.get(fid)
    if codec is None:
        raise UnknownIdError(f"node id {cmd.node_id} is outside 1..{MAX_NODE_ID}")
    accel = cmd.accel_ref_rad_s2 if mode == _TORQUE else 0.0
    values = (cmd.seq & 0xFF, 0, cmd.value, accel, 0)  # in the order of _command_names(fc)
    return _CanFrame(fid, codec.pack_values(*_COMMAND_PICK[fid](values)), t_ns, codec.is_fd)


STATUS_SIGNALS = (
    "MotorPosition",
    "LinkPosition",
    "MotorVelocity",
    "Torque",
    "Current",
    "Voltage",
    "Faults",
    "StateMode",
    "Seq",
    "Rejected",
    "CmdSeq",
)
"""The STATUS signals, in the order of :func:`_status_values` (and of the FD STATUS frame)."""


def _picker(codec: MessageCodec, names: tuple[str, ...]) -> Callable[[tuple[float, ...]], Any]:
    """From values in the order of ``names`` plus a trailing 0, the values of ``codec``'s
    signals in its order (0 for a signal ``names`` lacks, as ``codec.pack`` does)."""
    idx = [names.index(n) if n in names else len(names) for n in codec.names]
    get = itemgetter(*idx)
    return get if len(idx) > 1 else lambda v: (get(v),)


def _command_names(fc: int) -> tuple[str, ...]:
    """A command's fields in the order :func:`encode_command` gives them: seq, flags, the
    mode's value signal (none for DAMPING) and AccelRef (TORQUE only)."""
    mode = _MODE_OF_FC[fc]
    return ("Seq", "Flags", _VALUE_SIGNAL.get(mode, ""), "AccelRef" if mode == _TORQUE else "")


_COMMAND_PICK: Final = {
    fid: _picker(c, _command_names(split_id(fid)[0]))
    for fid, c in CODECS.items()
    if split_id(fid)[0] in _MODE_OF_FC
}


def _command_fields(fc: int) -> tuple[Mode, int, int, int]:
    """(mode, index of Seq, of the value signal, of AccelRef) in the unpacked values of a
    command frame with function code ``fc``; -1 where the frame has no such signal."""
    names = next(c.names for fid, c in CODECS.items() if split_id(fid)[0] == fc)
    seq, _, value, accel = _command_names(fc)
    seq_i, value_i, accel_i = (names.index(n) if n in names else -1 for n in (seq, value, accel))
    return _MODE_OF_FC[fc], seq_i, value_i, accel_i


_COMMAND_FIELDS: Final = {fc: _command_fields(fc) for fc in _MODE_OF_FC}
# FD STATUS: its signals are STATUS_SIGNALS in order, so its pack takes the values as they are
_FD_STATUS_PACK: Final = {
    fid: c.pack_values
    for fid, c in CODECS.items()
    if split_id(fid)[0] == FC_STATUS and c.names == STATUS_SIGNALS and c.is_fd
}
_STATUS_PICK: Final = {
    fid: _picker(c, STATUS_SIGNALS)
    for fid, c in CODECS.items()
    if split_id(fid)[0] in (FC_STATUS, FC_STATUS_A, FC_STATUS_B)
}


def _status_values(st: Status, fd: bool) -> tuple[float, ...]:
    """``st`` as the values of :data:`STATUS_SIGNALS`, then 0 (see :func:`_picker`)."""
    # one C call for every field (an attribute read of a Struct is a generic lookup compiled)
    _node, seq, state, mode, faults, pos, link, vel, tau, cur, volt, rej, cmd_seq = _astuple(st)
    return (
        pos,
        link,
        vel,
        tau,
        cur,
        volt,
        int(faults) & (0xFFFF if fd else 0xFF),
        (int(state) << 4) | int(mode),
        seq & 0xFF,
        min(rej, 255),
        cmd_seq & 0xFF,
        0,
    )


def _status_frame(fc: int, node_id: int, values: tuple[float, ...], t_ns: int) -> CanFrame:
    fid = frame_id(fc, node_id)
    codec = CODECS.get(fid)
    if codec is None:
        raise UnknownIdError(f"node id {node_id} is outside 1..{MAX_NODE_ID}")
    return _CanFrame(fid, codec.pack_values(*_STATUS_PICK[fid](values)), t_ns, codec.is_fd)


def encode_status(st: Status, fd: bool = True, t_ns: int = 0) -> tuple[CanFrame, ...]:
    """One 20-byte STATUS on CAN FD; STATUS_A + STATUS_B (8 bytes each) on classic CAN."""
    values = _status_values(st, fd)
    if fd:
        fid = frame_id(FC_STATUS, st.node_id)
        pack = _FD_STATUS_PACK.get(fid)
        if pack is None:  # not a STATUS id of the protocol: _status_frame says why
            return (_status_frame(FC_STATUS, st.node_id, values, t_ns),)
        v0, v1, v2, v3, v4, v5, v6, v7, v8, v9, v10, _ = values  # positional: no * call
        return (_CanFrame(fid, pack(v0, v1, v2, v3, v4, v5, v6, v7, v8, v9, v10), t_ns, True),)
    return (
        _status_frame(FC_STATUS_A, st.node_id, values, t_ns),
        _status_frame(FC_STATUS_B, st.node_id, values, t_ns),
    )


def encode_enable(msg: Enable, t_ns: int = 0) -> CanFrame:
    values: dict[str, float] = {"Enable": int(msg.enable), "ClearFaults": int(msg.clear_faults)}
    return _frame(FC_ENABLE, msg.node_id, values, t_ns)


def encode_config(msg: ConfigParam, t_ns: int = 0) -> CanFrame:
    values = {"ParamId": msg.param_id, "Seq": msg.seq & 0xFF, "Reserved": 0, "Value": msg.value}
    return _frame(FC_CONFIG, msg.node_id, values, t_ns)


def encode_estop(t_ns: int = 0) -> CanFrame:
    return CanFrame(frame_id(FC_ESTOP, 0), CODECS[0].pack({"Magic": ESTOP_MAGIC}), t_ns)


def encode_sync(counter: int, t_ns: int = 0) -> CanFrame:
    return CanFrame(frame_id(FC_SYNC, 0), CODECS[0x80].pack({"Counter": counter & 0xFF}), t_ns)


# ----------------------------------------------------------------- decoder

Decoded = Command | Status | Enable | ConfigParam | Estop | Sync


def decode_frame(arbitration_id: int, data: bytes) -> Decoded | dict[str, float]:
    """Decode one frame. Classic STATUS_A/STATUS_B come back as raw signal dicts (with key
    ``_fc``) for :func:`merge_classic_status`. Raises UnknownIdError / FrameLengthError."""
    codec = _codec(arbitration_id, len(data))
    fc, node = split_id(arbitration_id)
    if type(data) is not bytes:
        data = bytes(data)
    if fc == FC_STATUS:
        return _status_of(node, codec.unpack_values(data))
    cmd_fields = _COMMAND_FIELDS.get(fc)
    if cmd_fields is not None:
        mode, seq_i, value_i, accel_i = cmd_fields
        r = codec.unpack_values(data)
        value = r[value_i] if value_i >= 0 else 0.0
        accel = r[accel_i] if accel_i >= 0 else 0.0
        return _Command(node, mode, int(r[seq_i]), value, accel)
    v = codec.unpack(data)
    if fc in (FC_STATUS_A, FC_STATUS_B):
        v["_fc"] = fc
        return v
    if fc == FC_ENABLE:
        return Enable(node, bool(v["Enable"]), bool(v["ClearFaults"]))
    if fc == FC_CONFIG:
        return ConfigParam(node, int(v["ParamId"]), v["Value"], int(v["Seq"]))
    if fc == FC_ESTOP:
        return Estop(int(v["Magic"]))
    return Sync(int(v["Counter"]))


def merge_classic_status(node_id: int, a: dict[str, float], b: dict[str, float]) -> Status:
    """Join a classic STATUS_A and STATUS_B pair into one Status (velocity NaN)."""
    v = {**b, **a}
    return _status(
        node_id,
        v["MotorPosition"],
        v["LinkPosition"],
        math.nan,
        v["Torque"],
        v["Current"],
        v["Voltage"],
        v["Faults"],
        v["StateMode"],
        v["Seq"],
        v.get("Rejected", 0),
        v.get("CmdSeq", -1),
    )


_STATES: Final = {int(m): m for m in BoardState}
_MODES: Final = {int(m): m for m in Mode}
_FAULTS: Final[dict[int, Fault]] = {}  # memo of Fault(raw): enum construction is slow


def _enum_of(memo: dict[int, E], cls: type[E], raw: int) -> E:
    """``cls(raw)``, memoised; a :class:`ProtocolError` for a value the enum does not have
    (a STATUS with an invalid state or mode nibble is a malformed frame, not a crash)."""
    m = memo.get(raw)
    if m is None:
        try:
            m = memo[raw] = cls(raw)
        except ValueError:
            raise ProtocolError(f"STATUS: {raw} is not a {cls.__name__}") from None
    return m


def _status_of(node: int, v: tuple[float, ...]) -> Status:
    """A Status from the unpacked values of an FD STATUS (in :data:`STATUS_SIGNALS` order)."""
    sm = int(v[7])
    return _Status(
        node,
        int(v[8]),
        _enum_of(_STATES, _BoardState, sm >> 4),
        _enum_of(_MODES, _Mode, sm & 0xF),
        _enum_of(_FAULTS, _Fault, int(v[6])),
        v[0],
        v[1],
        v[2],
        v[3],
        v[4],
        v[5],
        int(v[9]),
        int(v[10]),
    )


def _status(
    node: int,
    motor_position: float,
    link_position: float,
    velocity: float,
    torque: float,
    current: float,
    voltage: float,
    faults: float,
    state_mode: float,
    seq: float,
    rejected: float,
    cmd_seq: float,
) -> Status:
    """A Status from the values of :data:`STATUS_SIGNALS` (physical, as decoded)."""
    sm = int(state_mode)
    return Status(
        node_id=node,
        seq=int(seq),
        state=_enum_of(_STATES, BoardState, sm >> 4),
        mode=_enum_of(_MODES, Mode, sm & 0xF),
        faults=_enum_of(_FAULTS, Fault, int(faults)),
        motor_position_rad=motor_position,
        link_position_rad=link_position,
        motor_velocity_rad_s=velocity,
        torque_nm=torque,
        current_a=current,
        voltage_v=voltage,
        rejected_count=int(rejected),
        cmd_seq=int(cmd_seq),
    )


for _fid, _c in CODECS.items():  # decode_frame reads FD STATUS by position
    if split_id(_fid)[0] == FC_STATUS and _c.names != STATUS_SIGNALS:
        raise ValueError(f"{_c.name}: signals {_c.names}, bus.can.codec expects {STATUS_SIGNALS}")
