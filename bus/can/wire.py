"""The ``hil_zenoh`` wire format: one batch of CAN frames per Zenoh sample.

Little endian, never pickle::

    header  "HZ" u8 version=1, u8 len(sender), u64 batch seq, u32 frame count, sender utf-8
    frame   u32 arbitration id, u8 flags, u8 data length, i64 timestamp ns, data
    flags   1 FD, 2 BRS, 4 extended id, 8 remote, 16 error frame, 32 ESI

A remote frame carries its DLC in the length byte and no data.

Two codecs of the same format: :class:`can.Message` (:func:`encode_frame`,
:func:`decode_batch`) and the raw records of :class:`bus.can.endpoint.CanEndpoint`
(:func:`encode_records`, :func:`decode_batch_raw`), which build no message: a
``(timestamp s, id, data, fd)`` record is an 11-bit data frame with BRS = FD and no ESI, as
:func:`bus.can.message.data_message` builds it, so either codec's bytes decode with either.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from typing import Any

import can

from bus.can.message import RawFrame, data_message
from bus.errors import ProtocolError

_HEADER = struct.Struct("<2sBBQI")
_FRAME = struct.Struct("<IBBq")
_MAGIC, _VERSION = b"HZ", 1
F_FD, F_BRS, F_EXT, F_RTR, F_ERR, F_ESI = 1, 2, 4, 8, 16, 32
_FLAGS = [
    tuple(bool(f & bit) for bit in (F_EXT, F_RTR, F_ERR, F_FD, F_BRS, F_ESI)) for f in range(64)
]


def encode_batch(sender: str, seq: int, frames: Sequence[bytes]) -> bytes:
    """One batch payload from already encoded frames (see :func:`encode_frame`)."""
    name = sender.encode()
    return b"".join((_HEADER.pack(_MAGIC, _VERSION, len(name), seq, len(frames)), name, *frames))


def encode_frame(msg: can.Message, timestamp_ns: int) -> bytes:
    flags = (
        (F_FD if msg.is_fd else 0)
        | (F_BRS if msg.bitrate_switch else 0)
        | (F_EXT if msg.is_extended_id else 0)
        | (F_RTR if msg.is_remote_frame else 0)
        | (F_ERR if msg.is_error_frame else 0)
        | (F_ESI if msg.error_state_indicator else 0)
    )
    data = bytes(msg.data)
    length = msg.dlc if msg.is_remote_frame else len(data)
    return _FRAME.pack(msg.arbitration_id, flags, length, timestamp_ns) + data


def encode_one(sender: bytes, seq: int, msg: can.Message, timestamp_ns: int) -> bytes:
    """``encode_batch(sender.decode(), seq, [encode_frame(msg, timestamp_ns)])``: a batch of
    one frame, packed in one go (a plain data frame: an 11-bit id, no RTR, error or ESI)."""
    if msg.is_extended_id or msg.is_remote_frame or msg.is_error_frame or msg.error_state_indicator:
        return encode_batch(sender.decode(), seq, [encode_frame(msg, timestamp_ns)])
    one = _ONE.get(len(sender)) or _ONE.setdefault(
        len(sender), struct.Struct(f"<2sBBQI{len(sender)}sIBBq")
    )
    data = msg.data
    flags = (F_FD if msg.is_fd else 0) | (F_BRS if msg.bitrate_switch else 0)
    return (
        one.pack(_MAGIC, _VERSION, len(sender), seq, 1, sender, msg.arbitration_id, flags,
                 len(data), timestamp_ns)
        + data
    )  # fmt: skip


_ONE: dict[int, struct.Struct] = {}  # header + one frame, by the sender's length
_RAW_FLAGS = (0, F_FD | F_BRS)  # the flags of a record's frame, by fd
_pack_frame = _FRAME.pack
_unpack_frame = _FRAME.unpack_from
_FRAME_SIZE = _FRAME.size


def encode_records(records: Sequence[RawFrame], timestamp_ns: int | None = None) -> list[bytes]:
    """The frames of ``(timestamp s, id, data, fd)`` records (:data:`RawFrame`), encoded as
    :func:`encode_frame` encodes ``data_message(id, data, fd, timestamp)`` with
    ``round(timestamp * 1e9)`` (or with ``timestamp_ns`` for every frame); ``data`` must be
    bytes."""
    out = []
    last_ts: Any = None
    ts_ns = 0 if timestamp_ns is None else timestamp_ns
    for ts, aid, data, fd in records:
        if timestamp_ns is None and ts is not last_ts:  # a tick's records share one object
            ts_ns, last_ts = round(ts * 1e9), ts
        out.append(_pack_frame(aid, 3 if fd else 0, len(data), ts_ns) + data)
    return out


def batch_sender(payload: bytes) -> str:
    """The sender of a batch, from its header alone; raises ProtocolError if malformed."""
    try:
        magic, version, n_name, _, _ = _HEADER.unpack_from(payload, 0)
        if magic != _MAGIC or version != _VERSION:
            raise ProtocolError(f"not a hil_zenoh batch (magic {magic!r}, version {version})")
        return bytes(payload[_HEADER.size : _HEADER.size + n_name]).decode()
    except (struct.error, UnicodeDecodeError) as e:
        raise ProtocolError(f"malformed hil_zenoh batch: {e}") from e


def decode_batch(payload: bytes, channel: Any = None) -> tuple[str, int, list[can.Message]]:
    """(sender, batch seq, messages) of one payload; raises ProtocolError if malformed: the
    frames of :func:`decode_batch_raw`, every record as its message (:func:`record_message`)."""
    sender, seq, frames = decode_batch_raw(payload, channel)
    return sender, seq, [record_message(f, channel) if isinstance(f, tuple) else f for f in frames]


def decode_batch_raw(
    payload: bytes, channel: Any = None, rx_time: float | None = None
) -> tuple[str, int, list[can.Message | RawFrame]]:
    """(sender, batch seq, frames) of one payload, as :func:`decode_batch`, but each frame a
    record ``(ns / 1e9, id, data, fd)`` where it is a standard data frame with BRS = FD and
    no ESI (what :func:`encode_records` and ``data_message`` give), else a
    :class:`can.Message` as :func:`decode_batch` builds it; raises ProtocolError if
    malformed. ``rx_time`` (s): every frame's timestamp instead of its sender's."""
    try:
        magic, version, n_name, seq, count = _HEADER.unpack_from(payload, 0)
        if magic != _MAGIC or version != _VERSION:
            raise ProtocolError(f"not a hil_zenoh batch (magic {magic!r}, version {version})")
        pos = _HEADER.size + n_name
        sender = payload[_HEADER.size : pos].decode()
        out: list[can.Message | RawFrame] = []
        append = out.append
        unpack, size = _unpack_frame, _FRAME_SIZE
        end = len(payload)
        for _ in range(count):
            fid, flags, length, ts = unpack(payload, pos)
            pos += size
            if flags == 3 or flags == 0:
                stop = pos + length
                if stop > end:
                    raise ProtocolError("hil_zenoh batch truncated")
                append(
                    (ts / 1e9 if rx_time is None else rx_time, fid, payload[pos:stop], flags == 3)
                )
                pos = stop
                continue
            n_data = 0 if flags & F_RTR else length
            data = payload[pos : pos + n_data]
            if len(data) != n_data:
                raise ProtocolError("hil_zenoh batch truncated")
            pos += n_data
            ext, rtr, err, fd, brs, esi = _FLAGS[flags & 63]
            append(
                can.Message(
                    timestamp=ts / 1e9 if rx_time is None else rx_time,
                    arbitration_id=fid,
                    is_extended_id=ext,
                    is_remote_frame=rtr,
                    is_error_frame=err,
                    channel=channel,
                    dlc=length,
                    data=data,
                    is_fd=fd,
                    is_rx=True,
                    bitrate_switch=brs,
                    error_state_indicator=esi,
                )
            )
    except (struct.error, UnicodeDecodeError) as e:
        raise ProtocolError(f"malformed hil_zenoh batch: {e}") from e
    return sender, seq, out


def record_message(rec: RawFrame, channel: Any = None) -> can.Message:
    """The :class:`can.Message` :func:`decode_batch` gives for a record's frame."""
    ts, aid, data, fd = rec
    m = data_message(aid, data, fd, ts)
    m.channel = channel
    return m
