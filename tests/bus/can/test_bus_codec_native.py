"""The native codecs (``hw_native``, ``native/src/codec.rs``) are byte-identical to the Python
codecs of ``bus.can.codec`` (themselves identical to cantools on the DBC), both ways, including
NaN, ±inf, out-of-range and rounding-boundary values; where Python raises, native raises."""

from __future__ import annotations

import math
import struct
import subprocess
import sys

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from bus.can import codec
from bus.can.codec_compile import Sig
from bus.native import hw_native

FRAME_IDS = sorted(codec.CODECS)
NATIVE = {
    fid: (name, length, fd, sigs) for name, fid, length, fd, sigs in hw_native.codec_messages()
}


def _bits(values: tuple[float, ...]) -> bytes:
    """Floats as their IEEE bits (NaN-exact comparison)."""
    return struct.pack(f"<{len(values)}d", *values)


def test_the_native_table_is_the_dbc() -> None:
    assert sorted(NATIVE) == FRAME_IDS
    for fid, c in codec.CODECS.items():
        name, length, fd, sigs = NATIVE[fid]
        assert (name, length, fd) == (c.name, c.length, c.is_fd)
        assert [(s.name, s.scale, s.bits, s.signed, s.is_float) for s in c.signals] == sigs


def _edge_values(s: Sig) -> st.SearchStrategy[float]:
    """Values where encoders differ if they differ at all: NaN, ±inf, the saturation bounds,
    half-way points of the rounding, just outside the raw range, huge values."""
    lo, hi = s.raw_bounds
    k = st.integers(lo - 3, hi + 3)
    return st.one_of(
        st.sampled_from([math.nan, math.inf, -math.inf, 0.0, -0.0, 1e300, -1e300, 3.4e38, 3.5e38]),
        k.map(lambda r: r * s.scale),
        k.map(lambda r: (r + 0.5) * s.scale),
        k.map(lambda r: (r - 0.5) * s.scale),
        k.map(float),
        st.floats(allow_nan=True, allow_infinity=True),
        st.floats(-(hi + 10) * s.scale, (hi + 10) * s.scale),
    )


@st.composite
def _frame_values(draw: st.DrawFn) -> tuple[int, list[float]]:
    fid = draw(st.sampled_from(FRAME_IDS))
    return fid, [draw(_edge_values(s)) for s in codec.CODECS[fid].signals]


def _python_pack(fid: int, values: list[float]) -> bytes | None:
    try:
        return codec.CODECS[fid].pack_values(*values)
    except (ValueError, OverflowError, struct.error):
        return None


def _native_pack(fid: int, values: list[float]) -> bytes | None:
    try:
        return hw_native.pack_values(fid, values)
    except (ValueError, OverflowError):
        return None


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(_frame_values(), min_size=1, max_size=30))
def test_pack_is_byte_identical_and_raises_where_python_raises(
    frames: list[tuple[int, list[float]]],
) -> None:
    for fid, values in frames:
        assert _native_pack(fid, values) == _python_pack(fid, values), (hex(fid), values)


@st.composite
def _frame_bytes(draw: st.DrawFn) -> tuple[int, bytes]:
    fid = draw(st.sampled_from(FRAME_IDS))
    return fid, draw(
        st.binary(min_size=codec.CODECS[fid].length, max_size=codec.CODECS[fid].length)
    )


@settings(max_examples=300, deadline=None)
@given(st.lists(_frame_bytes(), min_size=1, max_size=30))
def test_unpack_is_bit_identical(frames: list[tuple[int, bytes]]) -> None:
    for fid, data in frames:
        mine = hw_native.unpack_values(fid, data)
        theirs = codec.CODECS[fid].unpack_values(data)
        assert _bits(mine) == _bits(theirs), (hex(fid), data.hex())


def test_every_raw_value_of_every_16_bit_field_round_trips() -> None:
    """Exhaustive for one 16-bit scaled field of each scale: INVALID, bounds, every raw."""
    for fid in (0x181, 0x201, 0x481):
        c = codec.CODECS[fid]
        for raw in range(-32768, 32768):
            data = struct.pack("<h", raw)
            if fid == 0x181:
                data = bytes(4) + data + bytes(14)  # LinkPosition
            elif fid == 0x201:
                data = bytes(2) + data + bytes(4)  # TorqueRef
            else:
                data = bytes(2) + data + bytes(4)  # Current
            mine = hw_native.unpack_values(fid, data)
            assert _bits(mine) == _bits(c.unpack_values(data))
            if raw != -32768:
                assert hw_native.pack_values(fid, list(mine)) == c.pack_values(*mine) == data


def test_unknown_ids_and_wrong_lengths_raise() -> None:
    with pytest.raises(ValueError, match="not in the protocol"):
        hw_native.unpack_values(0x7FF, bytes(8))
    with pytest.raises(ValueError, match="must be 8 bytes"):
        hw_native.unpack_values(0x201, bytes(7))
    with pytest.raises(ValueError, match="not in the protocol"):
        hw_native.pack_values(0x209, [0.0] * 5)  # node 9: no such message
    with pytest.raises(ValueError, match="expected 5"):
        hw_native.pack_values(0x201, [0.0] * 4)


@settings(max_examples=200, deadline=None)
@given(st.lists(_frame_bytes(), max_size=12))
def test_batch_codecs_equal_the_single_ones(frames: list[tuple[int, bytes]]) -> None:
    ids = [f for f, _ in frames]
    datas = [d for _, d in frames]
    unpacked = hw_native.unpack_batch(ids, datas)
    assert [_bits(u) for u in unpacked] == [_bits(hw_native.unpack_values(f, d)) for f, d in frames]
    finite = [[0.0 if v != v else v for v in u] for u in unpacked]
    packed = hw_native.pack_batch(ids, finite)
    assert packed == [codec.CODECS[f].pack_values(*v) for f, v in zip(ids, finite, strict=True)]


def test_a_missing_native_module_says_to_run_make_setup() -> None:
    code = (
        "import sys; sys.modules['hw_native'] = None\n"
        "from bus.errors import NativeModuleError\n"
        "try:\n    import boards.host\n"
        "except NativeModuleError as e:\n    print('OK', e)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.startswith("OK") and "make setup" in out.stdout


def test_a_scaled_value_whose_quotient_overflows_raises_as_in_python() -> None:
    """3.6e305 N·m / 0.002 overflows to inf: Python's round(inf) raises, so must native."""
    values = [math.nan, 3.595386269724632e305, 0.0, 0.0]  # STATUS_A_1: position, torque, ...
    assert _python_pack(0x401, values) is None
    with pytest.raises(OverflowError, match="Torque"):
        hw_native.pack_values(0x401, values)
