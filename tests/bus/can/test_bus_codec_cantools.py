"""The hot-path struct codecs are byte-identical to cantools on the DBC, both ways."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bus.can import codec
from bus.errors import FrameLengthError, ProtocolError, UnknownIdError
from bus.messages import BoardState, Command, Fault, Mode, Status

DB = codec.load_database()
MESSAGES = sorted(DB.messages, key=lambda m: m.frame_id)


def _raw_bounds(sig) -> tuple[int, int]:
    """Raw range of a signal inside the DBC's [min, max], INVALID excluded."""
    bits = sig.length
    lo = -(1 << (bits - 1)) + 1 if sig.is_signed else 0
    hi = (1 << (bits - 1)) - 1 if sig.is_signed else (1 << bits) - 1
    if sig.minimum is not None:
        lo = max(lo, math.ceil(round(sig.minimum / sig.scale, 6)))
    if sig.maximum is not None:
        hi = min(hi, math.floor(round(sig.maximum / sig.scale, 6)))
    return lo, hi


def _random_values(msg, rng: np.random.Generator, edge: str | None = None) -> dict[str, float]:
    """Physical values on the raw grid (raw * scale), so both encoders see exact inputs."""
    values = {}
    for s in msg.signals:
        if s.is_float:
            values[s.name] = float(np.float32(rng.normal() * 10.0 ** rng.integers(-3, 6)))
            continue
        lo, hi = _raw_bounds(s)
        raw = {"lo": lo, "hi": hi}.get(edge or "")
        if raw is None:
            raw = int(rng.integers(lo, hi, endpoint=True))
        values[s.name] = raw * s.scale if s.scale != 1 else raw
    return values


@pytest.mark.parametrize("msg", MESSAGES, ids=lambda m: m.name)
def test_encode_decode_byte_identical_to_cantools(msg) -> None:
    rng = np.random.default_rng(msg.frame_id)
    ours = codec.CODECS[msg.frame_id]
    assert ours.length == msg.length
    assert ours.is_fd == bool(msg.is_fd)
    for i in range(60):
        values = _random_values(msg, rng, edge={0: "lo", 1: "hi"}.get(i))
        data = ours.pack(values)
        assert data == DB.encode_message(msg.frame_id, values, strict=True), values
        theirs = DB.decode_message(msg.frame_id, data, decode_choices=False)
        mine = ours.unpack(data)
        assert mine.keys() == theirs.keys()
        for name, v in theirs.items():
            assert mine[name] == float(v) == values[name], name


@pytest.mark.parametrize(
    "msg",
    [m for m in MESSAGES if any(s.is_signed and not s.is_float for s in m.signals)],
    ids=lambda m: m.name,
)
def test_invalid_raw_decodes_to_nan(msg) -> None:
    ours = codec.CODECS[msg.frame_id]
    signed = [s for s in msg.signals if s.is_signed and not s.is_float]
    raws = {s.name: -(1 << (s.length - 1)) for s in signed}
    raws.update({s.name: 0 for s in msg.signals if s.name not in raws})
    data = DB.encode_message(msg.frame_id, raws, scaling=False, strict=False)
    decoded = ours.unpack(data)
    for s in signed:
        assert math.isnan(decoded[s.name]), s.name
        named = DB.decode_message(msg.frame_id, data)[s.name]
        assert str(named) == "INVALID"
    # and NaN encodes to INVALID
    nan_values = {s.name: (math.nan if s in signed else 0) for s in msg.signals}
    assert ours.pack(nan_values) == data


def test_status_roundtrip_through_decode_frame() -> None:
    st = Status(3, 7, 2, Mode.TORQUE, 0, 1.25, -0.5, 2.0, 3.5, -1.0, 12.0, 1)
    (frame,) = codec.encode_status(st, fd=True)
    assert DB.decode_message(frame.arbitration_id, frame.data)["Torque"] == pytest.approx(3.5)
    assert codec.decode_frame(frame.arbitration_id, frame.data) == st


def test_wrong_length_raises_frame_length_error() -> None:
    frame = codec.encode_command(Command(1, Mode.TORQUE, 1, 0.5, 0.0))
    with pytest.raises(FrameLengthError, match="must be 8 bytes, got 7"):
        codec.decode_frame(frame.arbitration_id, frame.data[:7])
    with pytest.raises(FrameLengthError):
        codec.decode_frame(frame.arbitration_id, frame.data + b"\x00")


@pytest.mark.parametrize("fid", [0x7FF, 0x100, 0x189, 0x001])
def test_unknown_id_raises_unknown_id_error(fid: int) -> None:
    with pytest.raises(UnknownIdError, match=f"0x{fid:03X}"):
        codec.decode_frame(fid, bytes(8))


def _status_dict(st: Status, fd: bool) -> dict[str, float]:
    """STATUS as signal values by name (what encode_status packs)."""
    return {
        "MotorPosition": st.motor_position_rad,
        "LinkPosition": st.link_position_rad,
        "MotorVelocity": st.motor_velocity_rad_s,
        "Torque": st.torque_nm,
        "Current": st.current_a,
        "Voltage": st.voltage_v,
        "Faults": int(st.faults) & (0xFFFF if fd else 0xFF),
        "StateMode": (int(st.state) << 4) | int(st.mode),
        "Seq": st.seq & 0xFF,
        "Rejected": min(st.rejected_count, 255),
        "CmdSeq": st.cmd_seq & 0xFF,
    }


@pytest.mark.parametrize("fd", [True, False])
def test_encode_status_equals_packing_the_signals_by_name(fd: bool) -> None:
    rng = np.random.default_rng(11)
    for _ in range(300):
        st = Status(
            int(rng.integers(1, codec.MAX_NODE_ID + 1)),
            int(rng.integers(0, 1000)),
            int(rng.integers(0, 5)),
            Mode(int(rng.integers(0, 5))),
            int(rng.integers(0, 512)),
            *(float(x) for x in rng.normal(0, 5, 6)),
            int(rng.integers(0, 400)),
            int(rng.integers(-1, 300)),
        )
        frames = codec.encode_status(st, fd=fd, t_ns=7)
        fcs = (codec.FC_STATUS,) if fd else (codec.FC_STATUS_A, codec.FC_STATUS_B)
        assert len(frames) == len(fcs)
        for f, fc in zip(frames, fcs, strict=True):
            fid = codec.frame_id(fc, st.node_id)
            c = codec.CODECS[fid]
            assert (f.arbitration_id, f.t_ns, f.is_fd) == (fid, 7, c.is_fd)
            assert f.data == c.pack(_status_dict(st, fd))
        if fd:  # and the positional decoder reads it back as the signals by name say
            v = c.unpack(frames[0].data)
            assert codec.decode_frame(fid, frames[0].data) == Status(
                st.node_id,
                int(v["Seq"]),
                BoardState(int(v["StateMode"]) >> 4),
                Mode(int(v["StateMode"]) & 0xF),
                Fault(int(v["Faults"])),
                v["MotorPosition"],
                v["LinkPosition"],
                v["MotorVelocity"],
                v["Torque"],
                v["Current"],
                v["Voltage"],
                int(v["Rejected"]),
                int(v["CmdSeq"]),
            )


@pytest.mark.parametrize("state_mode", [0x70, 0xF0, 0x0F, 0x2E])
def test_status_with_an_invalid_state_or_mode_nibble_is_a_protocol_error(state_mode: int) -> None:
    # a corrupted STATUS must be rejected like any malformed frame (counted), never a ValueError
    st = Status(3, 7, 2, Mode.TORQUE, 0, 1.25, -0.5, 2.0, 3.5, -1.0, 12.0, 1)
    (frame,) = codec.encode_status(st, fd=True)
    msg = DB.get_message_by_frame_id(frame.arbitration_id)
    values = {**DB.decode_message(frame.arbitration_id, frame.data), "StateMode": state_mode}
    data = msg.encode(values, scaling=True, strict=False)
    with pytest.raises(ProtocolError, match=r"STATUS: .* is not a (BoardState|Mode)"):
        codec.decode_frame(frame.arbitration_id, data)
