//! Time on the wire of one CAN frame with worst-case bit stuffing — the native twin of
//! `bus/can/timing.py` (ISO 11898-1:2015 base frame formats; the Python module documents
//! the bit counts and is the reference: `tests/bus/test_native_wire.py` compares the two
//! for every length, kind and a range of bit rates).
//!
//! Times are integer nanoseconds, rounded up from the exact rational time.
use pyo3::prelude::*;

use crate::errors;

/// Valid CAN FD data lengths, bytes (DLC 0..15).
pub const FD_SIZES: [u32; 16] = [0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64];
/// Longest classic payload, bytes.
pub const CLASSIC_MAX: u32 = 8;
/// Longest CAN FD payload, bytes.
pub const FD_MAX: u32 = 64;
const NS_PER_S: u128 = 1_000_000_000;
const IFS_BITS: u64 = 3;
const CLASSIC_FIXED: u64 = 44; // SOF..EOF without data
const CLASSIC_STUFFED: u64 = 34; // SOF..end of the CRC sequence without data
const FD_ARB: u64 = 17; // SOF, ID 11, RRS, IDE, FDF, res, BRS
const FD_ARB_STUFF_MAX: u64 = (FD_ARB - 1) / 4; // = 4
const FD_DATA_HEAD: u64 = 5; // ESI + DLC
const FD_STUFF_COUNT: u64 = 4; // 3 Gray + parity
const FD_TAIL: u64 = 1 + 1 + 1 + 7; // CRC delimiter, ACK slot, ACK delimiter, EOF

/// Why a frame time cannot be computed; the message is the Python module's.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum TimingError {
    /// A payload too long for the frame kind (`FrameLengthError` in Python).
    Length(String),
    /// A bit rate ≤ 0 (`ValueError` in Python).
    Rate,
}

impl TimingError {
    /// The Python exception: `bus.errors.FrameLengthError` or `ValueError`.
    pub fn to_py(&self, py: Python<'_>) -> PyErr {
        match self {
            TimingError::Length(msg) => errors::frame_length_error(py, msg),
            TimingError::Rate => {
                pyo3::exceptions::PyValueError::new_err("bit rates must be positive")
            }
        }
    }
}

/// Bits of one frame at each rate (worst-case stuffing), the intermission in `nominal`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FrameBits {
    pub nominal: u64,
    pub data: u64,
    pub padded_bytes: u32,
}

/// The smallest valid CAN FD data length ≥ `n_bytes`.
pub fn fd_padded_length(n_bytes: u32) -> Result<u32, TimingError> {
    FD_SIZES
        .iter()
        .copied()
        .find(|&s| s >= n_bytes)
        .ok_or_else(|| {
            TimingError::Length(format!(
                "a CAN FD frame carries at most {FD_MAX} bytes, got {n_bytes}"
            ))
        })
}

/// Bits of a classic base frame with `n_bytes` of data, intermission included.
pub fn classic_bits(n_bytes: u32, stuffing: bool) -> Result<u64, TimingError> {
    if n_bytes > CLASSIC_MAX {
        return Err(TimingError::Length(format!(
            "a classic CAN frame carries 0..{CLASSIC_MAX} bytes, got {n_bytes}; \
             use CAN FD for longer payloads"
        )));
    }
    let n = u64::from(n_bytes);
    let stuff = if stuffing {
        (CLASSIC_STUFFED + 8 * n - 1) / 4
    } else {
        0
    };
    Ok(CLASSIC_FIXED + 8 * n + stuff + IFS_BITS)
}

/// Bits of a CAN FD base frame in the arbitration (nominal) and data phases.
pub fn fd_bits(n_bytes: u32, stuffing: bool) -> Result<FrameBits, TimingError> {
    let padded = fd_padded_length(n_bytes)?;
    let n = u64::from(padded);
    let (crc, fixed_stuff) = if n <= 16 { (17, 6) } else { (21, 7) };
    let dyn_region = FD_ARB + FD_DATA_HEAD + 8 * n;
    let dyn_stuff = if stuffing { (dyn_region - 1) / 4 } else { 0 };
    let arb_stuff = dyn_stuff.min(FD_ARB_STUFF_MAX);
    let nominal = FD_ARB + arb_stuff + FD_TAIL + IFS_BITS;
    let data = FD_DATA_HEAD + 8 * n + (dyn_stuff - arb_stuff) + FD_STUFF_COUNT + crc + fixed_stuff;
    Ok(FrameBits {
        nominal,
        data,
        padded_bytes: padded,
    })
}

/// Bits of a frame; on classic CAN everything is at the nominal rate.
pub fn frame_bits(n_bytes: u32, fd: bool, stuffing: bool) -> Result<FrameBits, TimingError> {
    if fd {
        fd_bits(n_bytes, stuffing)
    } else {
        Ok(FrameBits {
            nominal: classic_bits(n_bytes, stuffing)?,
            data: 0,
            padded_bytes: n_bytes,
        })
    }
}

/// Worst-case time on the wire of one frame incl. intermission, ns (rounded up).
///
/// `n_bytes`: data length in bytes (not the DLC code); `brs` only matters for FD: without
/// it the data phase runs at `nominal_bps` too.
pub fn frame_time_ns(
    n_bytes: u32,
    fd: bool,
    brs: bool,
    nominal_bps: i64,
    data_bps: i64,
    stuffing: bool,
) -> Result<i64, TimingError> {
    if nominal_bps <= 0 || data_bps <= 0 {
        return Err(TimingError::Rate);
    }
    let bits = frame_bits(n_bytes, fd, stuffing)?;
    let nb = nominal_bps as u128;
    let rate = if fd && brs { data_bps as u128 } else { nb };
    // exact: nominal/nb + data/rate seconds as one fraction, rounded up to ns
    let num = NS_PER_S * (u128::from(bits.nominal) * rate + u128::from(bits.data) * nb);
    let den = nb * rate;
    Ok(num.div_ceil(den) as i64)
}

/// The wire time of every payload length a bus accepts, by length: index `n` is the time
/// of an `n`-byte frame, for `n` up to 8 (classic) or 64 (FD).
pub fn frame_time_table(
    fd: bool,
    nominal_bps: i64,
    data_bps: i64,
) -> Result<Vec<i64>, TimingError> {
    let max = if fd { FD_MAX } else { CLASSIC_MAX };
    (0..=max)
        .map(|n| frame_time_ns(n, fd, fd, nominal_bps, data_bps, true))
        .collect()
}

/// `bus.can.timing.frame_time_ns` natively (the same arguments and errors).
#[pyfunction]
#[pyo3(name = "can_frame_time_ns", signature = (dlc_bytes, fd, brs=true, nominal_bps=1_000_000, data_bps=5_000_000, stuffing=true))]
pub fn py_frame_time_ns(
    py: Python<'_>,
    dlc_bytes: i64,
    fd: bool,
    brs: bool,
    nominal_bps: i64,
    data_bps: i64,
    stuffing: bool,
) -> PyResult<i64> {
    if nominal_bps <= 0 || data_bps <= 0 {
        return Err(TimingError::Rate.to_py(py));
    }
    let n = match u32::try_from(dlc_bytes) {
        Ok(n) => n,
        // as in Python: an FD length below 0 pads up to 0 bytes, a classic one is refused
        Err(_) if fd && dlc_bytes < 0 => 0,
        Err(_) if fd => FD_MAX + 1,
        Err(_) => {
            return Err(errors::frame_length_error(
                py,
                &format!(
                    "a classic CAN frame carries 0..{CLASSIC_MAX} bytes, got {dlc_bytes}; \
                     use CAN FD for longer payloads"
                ),
            ))
        }
    };
    frame_time_ns(n, fd, brs, nominal_bps, data_bps, stuffing).map_err(|e| e.to_py(py))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn classic_8_bytes_is_135_bits() {
        assert_eq!(classic_bits(8, true).unwrap(), 135);
        assert_eq!(classic_bits(8, false).unwrap(), 111);
        assert_eq!(
            frame_time_ns(8, false, false, 1_000_000, 5_000_000, true).unwrap(),
            135_000
        );
        assert_eq!(
            frame_time_ns(8, false, false, 7_000_000, 5_000_000, true).unwrap(),
            19_286
        );
    }

    #[test]
    fn fd_20_bytes_at_1_5() {
        assert_eq!(
            frame_time_ns(20, true, true, 1_000_000, 5_000_000, true).unwrap(),
            81_600
        );
        assert_eq!(fd_padded_length(13).unwrap(), 16);
        assert!(fd_padded_length(65).is_err());
    }
}
