"""The generated pack/unpack functions mean exactly the per-signal reference semantics."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from bus.can import codec, codec_generated
from bus.can.codec_compile import (
    GENERATED,
    PROJECT_DBC,
    MessageCodec,
    compile_database,
    generated_source,
)
from bus.errors import CodecOutOfDateError

CODECS = sorted(codec.CODECS.values(), key=lambda c: c.name)


def _values(c: MessageCodec, rng: np.random.Generator) -> dict[str, float]:
    """Hard physical values: off-grid, exact halves of the raw step, out of range, NaN."""
    out: dict[str, float] = {}
    for s in c.signals:
        if s.is_float:
            out[s.name] = float(rng.normal() * 1e3)
        elif s.plain_int:
            out[s.name] = int(rng.integers(0, 1 << s.bits))
        else:
            lo, hi = s.raw_bounds
            kind = rng.integers(0, 5)
            raw = float(rng.integers(lo, hi + 1))
            if kind == 0:
                out[s.name] = (raw + 0.5) * s.scale  # a tie: round half to even
            elif kind == 1:
                out[s.name] = float(rng.uniform(lo, hi)) * s.scale
            elif kind == 2:
                out[s.name] = (hi + 10.0 ** rng.integers(0, 6)) * s.scale * rng.choice([-1, 1])
            elif kind == 3 and s.signed:
                out[s.name] = math.nan
            else:
                out[s.name] = raw * s.scale
    return out


@pytest.mark.parametrize("c", CODECS, ids=lambda c: c.name)
def test_generated_code_equals_the_reference(c: MessageCodec) -> None:
    rng = np.random.default_rng(len(c.name) * 7919 + c.length)
    for _ in range(200):
        values = _values(c, rng)
        data = c.pack(values)
        assert data == c.pack_reference(values), values
        mine, ref = c.unpack(data), c.unpack_reference(data)
        assert list(mine) == list(ref)
        for name, v in ref.items():
            assert (math.isnan(v) and math.isnan(mine[name])) or mine[name] == v, name


@pytest.mark.parametrize("c", CODECS, ids=lambda c: c.name)
def test_missing_signals_encode_as_zero(c: MessageCodec) -> None:
    assert c.pack({}) == c.pack_reference({}) == bytes(c.length)


def test_infinite_value_raises_like_the_reference() -> None:
    status = codec.CODECS[0x181]
    for fn in (status.pack, status.pack_reference):
        with pytest.raises(OverflowError):
            fn({"Torque": math.inf})


def test_generated_source_is_kept_for_inspection() -> None:
    status = codec.CODECS[0x181]
    assert "def pack_" in status.source and "def unpack_" in status.source
    assert "MotorPosition" in status.source
    assert status.source in GENERATED.read_text()  # the functions bus.can.codec runs


def test_the_generated_module_is_up_to_date_with_the_dbc_and_the_generator() -> None:
    assert GENERATED.read_text() == generated_source(), "run `make codecs`"


def test_generated_codecs_of_another_dbc_are_refused(tmp_path) -> None:
    codec.check_generated(codec_generated.DBC_SHA256)  # the checked-in one matches
    other = tmp_path / "edited.dbc"
    other.write_bytes(PROJECT_DBC.read_bytes() + b"\n")
    with pytest.raises(CodecOutOfDateError, match="make codecs"):
        codec.check_generated(codec_generated.DBC_SHA256, str(other))


def test_messages_of_one_layout_share_their_functions() -> None:
    by_layout: dict[tuple[str, tuple], set[int]] = {}
    for c in codec.CODECS.values():
        by_layout.setdefault((c.layout.format, c.signals), set()).add(id(c.pack_values))
    assert all(len(ids) == 1 for ids in by_layout.values())
    assert len(by_layout) < len(codec.CODECS)


def test_in_memory_generation_equals_the_module() -> None:
    fresh = compile_database(codec.load_database())  # generated and executed now
    for fid, c in codec.CODECS.items():
        assert fresh[fid].source == c.source and fresh[fid].layout.format == c.layout.format


@pytest.mark.parametrize("c", CODECS, ids=lambda c: c.name)
def test_positional_forms_equal_the_dict_forms(c: MessageCodec) -> None:
    rng = np.random.default_rng(len(c.name) * 104729 + c.length)
    assert c.names == tuple(s.name for s in c.signals)
    for _ in range(200):
        values = _values(c, rng)
        data = c.pack(values)
        assert c.pack_values(*(values[n] for n in c.names)) == data
        by_name, by_position = c.unpack(data), c.unpack_values(data)
        assert len(by_position) == len(c.names)
        for v, w in zip(by_name.values(), by_position, strict=True):
            assert (math.isnan(v) and math.isnan(w)) or (v == w and type(v) is type(w))


_HALVES = st.integers(-(2**60), 2**60).map(lambda i: i / 2)  # exact halves, near ties too


@given(st.floats(allow_nan=False, allow_infinity=False) | _HALVES)
def test_generated_rounding_is_round_half_to_even(x: float) -> None:
    assert codec_generated._rne(x) == round(x)


def test_generated_rounding_refuses_infinity_like_round() -> None:
    for x in (math.inf, -math.inf):
        with pytest.raises(OverflowError):
            codec_generated._rne(x)
    ties = (0.5, 1.5, 2.5, -0.5, -1.5, -2.5)
    assert [codec_generated._rne(x) for x in ties] == [0, 2, 2, 0, -2, -2]
