"""Time on the wire of one CAN frame, with worst-case bit stuffing (ISO 11898-1:2015).

Only 11-bit identifiers are modelled (the protocol uses base frame formats only). Bit counts,
with ``n`` the data field length in bytes (for CAN FD after padding to a valid FD size):

Classic base frame, CBFF (ISO 11898-1:2015 §10.4.2, Fig. 12)
    SOF 1, identifier 11, RTR 1, IDE 1, r0 1, DLC 4, data 8n, CRC 15, CRC delimiter 1,
    ACK slot 1, ACK delimiter 1, EOF 7            → ``44 + 8n`` bits.
    Bit stuffing (§10.5) applies from SOF to the end of the CRC sequence, ``34 + 8n`` bits;
    in the worst case the first stuff bit comes after 5 bits and then one after every 4
    (a stuff bit starts the next run): ``floor((34 + 8n − 1) / 4)`` stuff bits.
    Intermission (the inter-frame space, §10.4.6): 3 bits, counted so that back-to-back
    frames add up to the bus time they occupy.
    8 data bytes: 111 bits unstuffed, 135 worst case (incl. IFS) → 135 µs at 1 Mbit/s.

CAN FD base frame, FBFF (§10.4.2, Fig. 13)
    Arbitration phase, nominal rate: SOF 1, identifier 11, RRS 1, IDE 1, FDF 1, res 1,
    BRS 1 (17 bits; the bit rate switches at the BRS sample point, §10.4.2.3 — counting the
    whole BRS bit at the nominal rate is the conservative side).
    Data phase, data rate when BRS: ESI 1, DLC 4, data 8n, stuff count 4 (3 Gray-coded bits
    + parity, §10.4.2.6), CRC 17 for n ≤ 16 or CRC 21 above (§10.4.2.6), with fixed stuff
    bits in the CRC field: one before the stuff count and one after every 4 bits of stuff
    count + CRC, i.e. 6 for CRC-17 and 7 for CRC-21 (§10.5).
    Back at the nominal rate: CRC delimiter 1 (switching back at its sample point; counted
    nominal, conservative), ACK slot 1, ACK delimiter 1, EOF 7, intermission 3.
    Dynamic stuffing covers SOF to the end of the data field (``22 + 8n`` bits): worst case
    ``floor((22 + 8n − 1) / 4)``, of which at most ``floor((17 − 1) / 4) = 4`` fall in the
    arbitration phase; the worst case puts those 4 there (they are the slow ones).
    FD data lengths are 0–8, 12, 16, 20, 24, 32, 48, 64 bytes (DLC 9–15, Table 5); a
    payload of another length is padded up to the next valid size.

``frame_time_ns`` rounds the exact rational time up to a whole nanosecond.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from functools import lru_cache

from bus.config import CanBusConfig
from bus.errors import BusCapacityError, FrameLengthError

NS_PER_S = 1_000_000_000
FD_SIZES = (0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64)
CLASSIC_MAX = 8
FD_MAX = 64
IFS_BITS = 3

# classic CBFF
_CLASSIC_FIXED = 44  # SOF..EOF without data
_CLASSIC_STUFFED = 34  # SOF..end of CRC sequence without data
# CAN FD FBFF
_FD_ARB = 17  # SOF, ID 11, RRS, IDE, FDF, res, BRS
_FD_ARB_STUFF_MAX = (_FD_ARB - 1) // 4  # = 4
_FD_DATA_HEAD = 5  # ESI + DLC
_FD_STUFF_COUNT = 4  # 3 Gray + parity
_FD_TAIL = 1 + 1 + 1 + 7  # CRC delimiter, ACK slot, ACK delimiter, EOF


@dataclass(frozen=True)
class FrameBits:
    """Bits of one frame at each rate (worst-case stuffing), IFS included in ``nominal``."""

    nominal: int
    data: int
    padded_bytes: int

    @property
    def total(self) -> int:
        return self.nominal + self.data


def fd_padded_length(n_bytes: int) -> int:
    """The smallest valid CAN FD data length ≥ ``n_bytes``."""
    for size in FD_SIZES:
        if size >= n_bytes:
            return size
    raise FrameLengthError(f"a CAN FD frame carries at most {FD_MAX} bytes, got {n_bytes}")


def classic_bits(n_bytes: int, stuffing: bool = True) -> int:
    """Bits of a classic base frame with ``n_bytes`` data, IFS included."""
    if not 0 <= n_bytes <= CLASSIC_MAX:
        raise FrameLengthError(
            f"a classic CAN frame carries 0..{CLASSIC_MAX} bytes, got {n_bytes}; "
            "use CAN FD for longer payloads"
        )
    stuff = (_CLASSIC_STUFFED + 8 * n_bytes - 1) // 4 if stuffing else 0
    return _CLASSIC_FIXED + 8 * n_bytes + stuff + IFS_BITS


def fd_bits(n_bytes: int, stuffing: bool = True) -> FrameBits:
    """Bits of a CAN FD base frame in the arbitration (nominal) and data phases."""
    n = fd_padded_length(n_bytes)
    crc, fixed_stuff = (17, 6) if n <= 16 else (21, 7)
    dyn_region = _FD_ARB + _FD_DATA_HEAD + 8 * n
    dyn_stuff = (dyn_region - 1) // 4 if stuffing else 0
    arb_stuff = min(dyn_stuff, _FD_ARB_STUFF_MAX)
    nominal = _FD_ARB + arb_stuff + _FD_TAIL + IFS_BITS
    data = _FD_DATA_HEAD + 8 * n + (dyn_stuff - arb_stuff) + _FD_STUFF_COUNT + crc + fixed_stuff
    return FrameBits(nominal=nominal, data=data, padded_bytes=n)


def frame_bits(n_bytes: int, fd: bool, stuffing: bool = True) -> FrameBits:
    """Bits of a frame; for classic CAN everything is at the nominal rate."""
    if fd:
        return fd_bits(n_bytes, stuffing)
    return FrameBits(nominal=classic_bits(n_bytes, stuffing), data=0, padded_bytes=n_bytes)


@lru_cache(maxsize=4096)
def frame_time_ns(
    dlc_bytes: int,
    fd: bool,
    brs: bool = True,
    nominal_bps: int = 1_000_000,
    data_bps: int = 5_000_000,
    stuffing: bool = True,
) -> int:
    """Worst-case time on the wire of one frame incl. intermission, ns (rounded up).

    ``dlc_bytes``: data length in bytes (not the DLC code). ``brs`` only matters for FD:
    without it the data phase runs at ``nominal_bps`` too.
    """
    if nominal_bps <= 0 or data_bps <= 0:
        raise ValueError("bit rates must be positive")
    bits = frame_bits(dlc_bytes, fd, stuffing)
    rate = data_bps if (fd and brs) else nominal_bps
    # exact: nominal/nb + data/db seconds, as one fraction, rounded up to ns
    num = NS_PER_S * (bits.nominal * rate + bits.data * nominal_bps)
    den = nominal_bps * rate
    return -(-num // den)


def cycle_time_ns(frames_per_cycle: Iterable[tuple[int, int]], cfg: CanBusConfig) -> int:
    """Worst-case wire time of one cycle given as ``(data bytes, count)`` pairs."""
    return sum(
        count * frame_time_ns(n_bytes, cfg.fd, cfg.fd, cfg.arbitration_bitrate, cfg.data_bitrate)
        for n_bytes, count in frames_per_cycle
    )


def cycle_capacity_check(frames_per_cycle: Iterable[tuple[int, int]], cfg: CanBusConfig) -> int:
    """Raise BusCapacityError if one nominal cycle does not fit on ``cfg``'s bus.

    ``frames_per_cycle``: ``(data bytes, count)`` pairs, e.g. ``[(8, 6), (20, 6)]`` for six
    joints with an 8-byte command and a 20-byte status. Returns the needed time (ns).
    """
    spec = list(frames_per_cycle)
    needed = cycle_time_ns(spec, cfg)
    period = round(NS_PER_S / cfg.cycle_hz)
    if needed > period:
        kind = (
            f"CAN FD {cfg.arbitration_bitrate / 1e6:g}/{cfg.data_bitrate / 1e6:g} Mbit/s"
            if cfg.fd
            else f"classic CAN {cfg.arbitration_bitrate / 1e6:g} Mbit/s"
        )
        hint = (
            "put fewer joints on this bus or raise the data bit rate"
            if cfg.fd
            else "use CAN FD (fd: true, e.g. 1/5 Mbit/s) or put fewer joints on this bus"
        )
        frames = ", ".join(f"{c} x {n} B" for n, c in spec)
        raise BusCapacityError(
            f"CAN bus '{cfg.name}' ({kind}): one {cfg.cycle_hz:g} Hz cycle needs "
            f"{needed / 1e3:.1f} µs on the wire with worst-case stuffing ({frames}) but the "
            f"cycle is {period / 1e3:.1f} µs; {hint}"
        )
    return needed
