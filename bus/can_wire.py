"""The ``hil_zenoh`` wire format: one batch of CAN frames per Zenoh sample.

Little endian, never pickle::

    header  "HZ" u8 version=1, u8 len(sender), u64 batch seq, u32 frame count, sender utf-8
    frame   u32 arbitration id, u8 flags, u8 data length, i64 timestamp ns, data
    flags   1 FD, 2 BRS, 4 extended id, 8 remote, 16 error frame, 32 ESI

A remote frame carries its DLC in the length byte and no data.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from typing import Any

import can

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
    """(sender, batch seq, messages) of one payload; raises ProtocolError if malformed."""
    try:
        magic, version, n_name, seq, count = _HEADER.unpack_from(payload, 0)
        if magic != _MAGIC or version != _VERSION:
            raise ProtocolError(f"not a hil_zenoh batch (magic {magic!r}, version {version})")
        pos = _HEADER.size + n_name
        sender = payload[_HEADER.size : pos].decode()
        msgs = []
        for _ in range(count):
            fid, flags, length, ts = _FRAME.unpack_from(payload, pos)
            pos += _FRAME.size
            n_data = 0 if flags & F_RTR else length
            data = payload[pos : pos + n_data]
            if len(data) != n_data:
                raise ProtocolError("hil_zenoh batch truncated")
            pos += n_data
            ext, rtr, err, fd, brs, esi = _FLAGS[flags & 63]
            msgs.append(
                can.Message(
                    timestamp=ts / 1e9,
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
    return sender, seq, msgs
