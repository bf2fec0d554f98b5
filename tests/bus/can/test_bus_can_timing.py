"""CAN bit timing with worst-case stuffing (ISO 11898-1:2015 frame formats)."""

from __future__ import annotations

import pytest

from bus.can.timing import (
    FD_SIZES,
    classic_bits,
    fd_bits,
    fd_padded_length,
    frame_bits,
    frame_time_ns,
)
from bus.errors import FrameLengthError


def test_classic_8_bytes_is_135_bit_times_worst_case() -> None:
    assert classic_bits(8) == 135
    assert classic_bits(8, stuffing=False) == 111
    assert frame_time_ns(8, fd=False, nominal_bps=1_000_000) == 135_000
    assert frame_time_ns(8, fd=False, nominal_bps=500_000) == 270_000
    assert frame_time_ns(8, fd=False, nominal_bps=1_000_000, stuffing=False) == 111_000


@pytest.mark.parametrize("n", range(9))
def test_classic_formula(n: int) -> None:
    assert classic_bits(n) == 44 + 8 * n + (34 + 8 * n - 1) // 4 + 3


def test_classic_rejects_long_payloads() -> None:
    with pytest.raises(FrameLengthError, match="CAN FD"):
        classic_bits(9)


def test_fd_padding_and_crc() -> None:
    assert [fd_padded_length(n) for n in (0, 8, 9, 12, 13, 17, 20, 21, 33, 64)] == [
        0,
        8,
        12,
        12,
        16,
        20,
        20,
        24,
        48,
        64,
    ]
    assert frame_time_ns(13, True) == frame_time_ns(16, True)
    with pytest.raises(FrameLengthError):
        fd_padded_length(65)
    # 16 bytes: CRC-17 with 6 fixed stuff bits; 20 bytes: CRC-21 with 7
    b16, b20 = fd_bits(16, stuffing=False), fd_bits(20, stuffing=False)
    assert b16.data == 5 + 128 + 4 + 17 + 6
    assert b20.data == 5 + 160 + 4 + 21 + 7
    assert b16.nominal == b20.nominal == 17 + 10 + 3


def test_fd_monotone_in_length_and_faster_with_brs() -> None:
    with_brs = [frame_time_ns(n, True, True, 1_000_000, 5_000_000) for n in FD_SIZES]
    without = [frame_time_ns(n, True, False, 1_000_000, 5_000_000) for n in FD_SIZES]
    assert with_brs == sorted(with_brs) and len(set(with_brs)) == len(with_brs)
    assert without == sorted(without)
    assert all(a < b for a, b in zip(with_brs[1:], without[1:], strict=True))
    # with BRS off, an FD frame runs wholly at the nominal rate
    assert without[-1] == frame_bits(64, True).total * 1000


def test_fd_20_bytes_at_1_5_mbit() -> None:
    t = frame_time_ns(20, True, True, 1_000_000, 5_000_000)
    assert 50_000 < t < 90_000
    assert t == 81_600  # 34 nominal bits + 238 data bits (worst case)
    assert frame_time_ns(20, True, stuffing=False) < t


def test_fd_8_bytes_beats_classic() -> None:
    assert frame_time_ns(8, True) < frame_time_ns(8, False)


def test_rounds_up_to_whole_ns() -> None:
    # 135 bits at 3 Mbit/s = 45 µs exactly; at 7 Mbit/s = 19285.71 ns → 19286
    assert frame_time_ns(8, False, nominal_bps=3_000_000) == 45_000
    assert frame_time_ns(8, False, nominal_bps=7_000_000) == 19_286
