"""The PC's CAN frames of one tick as arrays: every FD STATUS decoded at once, every TORQUE and
POSITION command encoded at once.

The layouts are not written down here: each comes from the DBC's own message layout
(:data:`bus.can.codec.CODECS`: the struct format and each signal's scale), so the DBC stays the
one definition of the protocol. The fixed-point rules are those of
:meth:`bus.can.codec_compile.Sig.to_raw` / ``to_phys``: round half to even, saturate at the
largest raw value, NaN to and from the most negative raw value of a signed scaled signal.
``tests/pc_controller/test_can_batch.py`` proves bytes and values identical to
:func:`bus.can.codec.encode_command` and :func:`bus.can.codec.decode_frame`.

Per tick the frames are laid end to end: one numpy record view decodes them, one
:mod:`struct` call packs them; the scaling is numpy on a (frames × signals) matrix.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence

import numpy as np

from bus.can.codec import (
    CODECS,
    FC_CMD_POSITION,
    FC_CMD_TORQUE,
    FC_CMD_VOLTAGE,
    FC_STATUS,
    frame_id,
    split_id,
)
from bus.can.codec_compile import Sig

# struct format character -> numpy scalar type
_NUMPY_TYPE = {"b": "i1", "B": "u1", "h": "i2", "H": "u2", "i": "i4", "I": "u4", "f": "f4"}


def _no_invalid(sig: Sig) -> float:
    """The raw value that decodes to NaN, or 0.5 (never a raw value) when there is none."""
    return float(sig.invalid) if sig.signed and not sig.is_float else 0.5


class StatusDecoder:
    """FD STATUS frames (the full 20-byte frame of function code STATUS) -> physical values.

    :meth:`decode` returns a (frames × signals) float matrix; ``column[name]`` is the column
    of a signal (``MotorPosition``, ``LinkPosition`` rad, ``MotorVelocity`` rad/s, ``Torque``
    N·m, ``Current`` A, ``Voltage`` V, and the integer fields ``Faults``, ``StateMode``,
    ``Seq``, … as floats)."""

    def __init__(self) -> None:
        codec = CODECS[frame_id(FC_STATUS, 1)]
        fmt = codec.layout.format.removeprefix("<")
        if len(fmt) != len(codec.signals):
            raise ValueError(
                f"{codec.name}: layout {codec.layout.format!r} is not one code a signal"
            )
        self.length = codec.length
        self.ids = frozenset(fid for fid in CODECS if split_id(fid)[0] == FC_STATUS)
        self.column = {s.name: k for k, s in enumerate(codec.signals)}
        # the wire layout as a numpy record, and the same fields as float64
        self._wire = np.dtype(
            [(sig.name, "<" + _NUMPY_TYPE[ch]) for sig, ch in zip(codec.signals, fmt, strict=True)]
        )
        if self._wire.itemsize != codec.length:
            raise ValueError(f"{codec.name}: the layout {codec.layout.format!r} is not packed")
        self._float = np.dtype([(sig.name, np.float64) for sig in codec.signals])
        self._scale = np.array([1.0 if s.plain_int else s.scale for s in codec.signals])
        self._invalid = np.array([_no_invalid(s) for s in codec.signals])

    def decode(self, payloads: Sequence[bytes]) -> np.ndarray:
        wire = np.frombuffer(b"".join(payloads), dtype=self._wire)
        raw = wire.astype(self._float).view(np.float64).reshape(len(payloads), -1)
        phys = raw * self._scale
        phys[raw == self._invalid] = np.nan
        return phys


# what fills each signal of a command frame: a column of the per-slot raw matrix in encode
_ROLE = {
    "Seq": 0,
    "Flags": 1,
    "TorqueRef": 2,
    "PositionRef": 2,
    "VoltageRef": 2,
    "AccelRef": 3,
    "Reserved": 4,
}


class CommandEncoder:
    """The TORQUE (τ_ref N·m, θ̈_ref rad/s²), POSITION (rad) or VOLTAGE (V) command of every
    board slot.

    ``node_ids[i]``: the board of slot i; ``position_mode[i]``: slot i sends POSITION
    commands (stiff joints), else ``voltage_mode[i]``: VOLTAGE (the torque loop on the PC),
    else TORQUE. ``ids[i]`` is the arbitration id of slot i's command and :meth:`encode`
    returns all slots' payloads end to end, ``length`` bytes each.

    The two scaled signals of every slot (the reference, AccelRef) are converted as one
    (2 × slots) matrix in preallocated buffers: six numpy calls per tick for all frames.
    """

    def __init__(
        self,
        node_ids: Sequence[int],
        position_mode: Sequence[bool],
        voltage_mode: Sequence[bool] | None = None,
    ) -> None:
        volt = voltage_mode if voltage_mode is not None else [False] * len(node_ids)
        fcs = [
            FC_CMD_POSITION if p else FC_CMD_VOLTAGE if v else FC_CMD_TORQUE
            for p, v in zip(position_mode, volt, strict=True)
        ]
        codecs = [CODECS[frame_id(fc, node)] for fc, node in zip(fcs, node_ids, strict=True)]
        lengths = {c.length for c in codecs}
        if len(lengths) != 1:
            raise ValueError("TORQUE and POSITION commands must have the same length")
        self.length = lengths.pop()
        self.is_fd = codecs[0].is_fd if codecs else False
        self.ids = [frame_id(fc, n) for fc, n in zip(fcs, node_ids, strict=True)]
        self._packer = struct.Struct("<" + "".join(c.layout.format[1:] for c in codecs))
        # per slot, row 0: the reference signal (TorqueRef or PositionRef), row 1: AccelRef
        value = [next(s for s in c.signals if _ROLE[s.name] == 2) for c in codecs]
        accel = next(s for s in CODECS[frame_id(FC_CMD_TORQUE, 1)].signals if _ROLE[s.name] == 3)
        signals = (value, [accel] * len(codecs))
        self._scale = np.array([[s.scale for s in row] for row in signals]).reshape(2, -1)
        bounds = np.array([[s.raw_bounds for s in row] for row in signals], dtype=float)
        self._raw_lo = bounds[..., 0].reshape(2, -1)
        self._raw_hi = bounds[..., 1].reshape(2, -1)
        self._raw_invalid = np.array([[s.invalid for s in row] for row in signals], dtype=float)
        self._raw_invalid = self._raw_invalid.reshape(2, -1)
        self._physical = np.zeros((2, len(codecs)))
        self._scaled = np.zeros((2, len(codecs)))
        self._is_nan = np.zeros((2, len(codecs)), dtype=bool)
        # the raw values of every frame, in wire order, as positions in the (slots × 5) matrix
        self._order = np.array(
            [i * len(_ROLE) + _ROLE[s.name] for i, c in enumerate(codecs) for s in c.signals]
        )
        self._raw = np.zeros((len(codecs), len(_ROLE)), dtype=np.int64)

    def encode(self, seq: np.ndarray, value: np.ndarray, accel_rad_s2: np.ndarray) -> bytes:
        """``value[i]``: slot i's τ_ref (N·m), position (rad) or voltage (V);
        ``accel_rad_s2[i]``: θ̈_ref (TORQUE slots only); ``seq`` the sequence numbers (0–255)."""
        phys, x = self._physical, self._scaled
        phys[0] = value
        phys[1] = accel_rad_s2
        lo, hi, invalid = self._raw_lo, self._raw_hi, self._raw_invalid
        _fixed_point(phys, self._scale, lo, hi, invalid, x, self._is_nan)
        raw = self._raw
        raw[:, 0] = seq
        raw[:, 2:4] = x.T  # whole numbers: the cast to int64 is exact
        return self._packer.pack(*raw.ravel()[self._order].tolist())


def _fixed_point(
    value: np.ndarray,
    scale: np.ndarray,
    raw_lo: np.ndarray,
    raw_hi: np.ndarray,
    invalid: np.ndarray,
    out: np.ndarray,
    is_nan: np.ndarray,
) -> None:
    """Physical -> raw into ``out`` (float, whole numbers): round half to even, saturated at
    ``[raw_lo, raw_hi]``; NaN -> ``invalid``. ``is_nan`` is scratch of value's shape."""
    np.divide(value, scale, out=out)
    np.maximum(out, raw_lo, out=out)  # with the next line np.clip's result, without its wrapper
    np.minimum(out, raw_hi, out=out)
    np.rint(out, out=out)
    np.isnan(value, out=is_nan)
    np.copyto(out, invalid, where=is_nan)
