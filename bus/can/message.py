"""Building python-can messages fast: the one kind of frame the emulator sends.

:func:`data_message` is ``can.Message(arbitration_id=…, data=…, is_fd=fd,
bitrate_switch=fd, is_extended_id=False, timestamp=…)`` set slot by slot (python-can's
``__init__`` validates every argument and costs about 3× more). It is used only while
python-can's ``Message`` has exactly the slots known here; otherwise it calls the
constructor, and a test compares every slot with the constructor's.
"""

from __future__ import annotations

import can

#: A data frame as a plain record (the memory bus's raw path): (timestamp s, 11-bit id,
#: data, CAN FD).
RawFrame = tuple[float, int, bytes, bool]

_Message = can.Message
_new_object = object.__new__
_MESSAGE_SLOTS = frozenset(
    ("arbitration_id", "bitrate_switch", "channel", "data", "dlc", "error_state_indicator",
     "is_error_frame", "is_extended_id", "is_fd", "is_remote_frame", "is_rx", "timestamp")
)  # fmt: skip
_FAST_MESSAGE = set(getattr(_Message, "__slots__", ())) - {"__weakref__"} == _MESSAGE_SLOTS


def data_message(arbitration_id: int, data: bytes, fd: bool, timestamp: float) -> can.Message:
    """``can.Message(arbitration_id=…, data=…, is_fd=fd, bitrate_switch=fd,
    is_extended_id=False, timestamp=…)``, built slot by slot (python-can's ``__init__`` costs
    about 3× more; used only while the Message's slots are the ones known here, and a test
    compares every slot with the constructor's)."""
    if not _FAST_MESSAGE:
        return _Message(
            arbitration_id=arbitration_id, data=data, is_fd=fd, bitrate_switch=fd,
            is_extended_id=False, timestamp=timestamp,
        )  # fmt: skip
    m: can.Message = _new_object(_Message)
    m.timestamp = timestamp
    m.arbitration_id = arbitration_id
    m.is_extended_id = False
    m.is_remote_frame = False
    m.is_error_frame = False
    m.channel = None
    m.is_fd = fd
    m.is_rx = True
    m.bitrate_switch = fd
    m.error_state_indicator = False
    m.data = bytearray(data)
    m.dlc = len(data)
    return m
