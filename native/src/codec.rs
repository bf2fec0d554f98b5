//! The CAN codecs of `bus/can/protocol/humanoid_hil.dbc`, natively.
//!
//! Byte-identical to the generated Python codecs (`bus/can/codec_generated.py`, themselves tested
//! identical to cantools on the DBC); a Python test checks this table against the DBC signal
//! by signal, and hypothesis tests compare packing and unpacking on random values.
//!
//! Every signal is byte-aligned little-endian (the DBC is written that way on purpose).
//! Conventions, exactly those of `bus.can.codec_compile`:
//!
//! * float signals (`Value` of CONFIG): IEEE single precision, rounded to nearest; a finite
//!   value too large for an `f32` is an overflow error (Python's `struct.pack('f')` raises);
//! * unsigned signals of scale 1: truncated toward zero (`int(v)`); NaN, ±inf or a value
//!   outside the field's range is an error (Python's `int()` / `struct.pack` raise);
//! * every other signal: NaN → INVALID (the most negative raw value), else
//!   `round(v / scale)` (half to even) saturated at `[-max, max]` (signed) or `[0, max]`;
//!   ±inf is an overflow error (as Python's `round(inf)`);
//! * decoding: INVALID of a signed signal → NaN, else `raw * scale`; floats as read.
use pyo3::exceptions::{PyOverflowError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyTuple};

/// One signal of a message: its scale (physical = raw × scale), width, sign and kind.
#[derive(Clone, Copy, Debug)]
pub struct Signal {
    pub name: &'static str,
    pub scale: f64,
    pub bits: u32,
    pub signed: bool,
    pub is_float: bool,
}

const fn int(name: &'static str, bits: u32) -> Signal {
    Signal {
        name,
        scale: 1.0,
        bits,
        signed: false,
        is_float: false,
    }
}

const fn scaled(name: &'static str, scale: f64, bits: u32) -> Signal {
    Signal {
        name,
        scale,
        bits,
        signed: true,
        is_float: false,
    }
}

impl Signal {
    /// Unsigned, scale 1, not a float: packed as `int(v)`.
    fn plain_int(&self) -> bool {
        !self.is_float && self.scale == 1.0 && !self.signed
    }

    /// The raw value NaN encodes to (signed signals): the most negative raw value.
    pub fn invalid(&self) -> i64 {
        -(1i64 << (self.bits - 1))
    }

    /// The representable raw range (the signed range excludes INVALID).
    fn raw_bounds(&self) -> (i64, i64) {
        if self.signed {
            let hi = (1i64 << (self.bits - 1)) - 1;
            (-hi, hi)
        } else {
            (0, (1i64 << self.bits) - 1)
        }
    }

    fn bytes(&self) -> usize {
        (self.bits / 8) as usize
    }
}

/// The layout of a message: its signals in byte order (they cover the whole frame).
pub struct Layout {
    pub signals: &'static [Signal],
}

impl Layout {
    pub fn length(&self) -> usize {
        self.signals.iter().map(Signal::bytes).sum()
    }
}

// ----------------------------------------------------------------- the protocol's layouts

pub static ESTOP: Layout = Layout {
    signals: &[int("Magic", 8)],
};
pub static SYNC: Layout = Layout {
    signals: &[int("Counter", 8)],
};
/// CAN-FD STATUS (20 bytes); its signal order is `bus.can.codec.STATUS_SIGNALS`.
pub static STATUS: Layout = Layout {
    signals: &[
        scaled("MotorPosition", 1e-06, 32),
        scaled("LinkPosition", 0.0001, 16),
        scaled("MotorVelocity", 0.001, 16),
        scaled("Torque", 0.002, 16),
        scaled("Current", 0.001, 16),
        scaled("Voltage", 0.001, 16),
        int("Faults", 16),
        int("StateMode", 8),
        int("Seq", 8),
        int("Rejected", 8),
        int("CmdSeq", 8),
    ],
};
pub static CMD_TORQUE: Layout = Layout {
    signals: &[
        int("Seq", 8),
        int("Flags", 8),
        scaled("TorqueRef", 0.002, 16),
        scaled("AccelRef", 0.1, 16),
        int("Reserved", 16),
    ],
};
pub static CMD_VOLTAGE: Layout = Layout {
    signals: &[
        int("Seq", 8),
        int("Flags", 8),
        scaled("VoltageRef", 0.001, 16),
        int("Reserved", 32),
    ],
};
pub static CMD_POSITION: Layout = Layout {
    signals: &[
        int("Seq", 8),
        int("Flags", 8),
        scaled("PositionRef", 1e-06, 32),
        int("Reserved", 16),
    ],
};
pub static CMD_DAMPING: Layout = Layout {
    signals: &[int("Seq", 8), int("Flags", 8)],
};
/// Classic-CAN STATUS, first half (8 bytes).
pub static STATUS_A: Layout = Layout {
    signals: &[
        scaled("MotorPosition", 1e-06, 32),
        scaled("Torque", 0.002, 16),
        int("StateMode", 8),
        int("Seq", 8),
    ],
};
/// Classic-CAN STATUS, second half (8 bytes; no velocity, 8-bit faults).
pub static STATUS_B: Layout = Layout {
    signals: &[
        scaled("LinkPosition", 0.0001, 16),
        scaled("Current", 0.001, 16),
        scaled("Voltage", 0.001, 16),
        int("Faults", 8),
        int("Seq", 8),
    ],
};
pub static ENABLE: Layout = Layout {
    signals: &[int("Enable", 8), int("ClearFaults", 8)],
};
pub static CONFIG: Layout = Layout {
    signals: &[
        int("ParamId", 8),
        int("Seq", 8),
        int("Reserved", 16),
        Signal {
            name: "Value",
            scale: 1.0,
            bits: 32,
            signed: true,
            is_float: true,
        },
    ],
};

// function codes (bits 10..7 of the 11-bit id), as in bus.can.codec
pub const FC_ESTOP: u32 = 0x0;
pub const FC_SYNC: u32 = 0x1;
pub const FC_STATUS: u32 = 0x3;
pub const FC_CMD_TORQUE: u32 = 0x4;
pub const FC_CMD_VOLTAGE: u32 = 0x5;
pub const FC_CMD_POSITION: u32 = 0x6;
pub const FC_CMD_DAMPING: u32 = 0x7;
pub const FC_STATUS_A: u32 = 0x8;
pub const FC_STATUS_B: u32 = 0x9;
pub const FC_ENABLE: u32 = 0xA;
pub const FC_CONFIG: u32 = 0xC;
/// Node ids the protocol defines per-node messages for.
pub const MAX_NODE_ID: u32 = 8;
/// The ESTOP frame's magic byte (any other value is rejected as CMD_RANGE).
pub const ESTOP_MAGIC: u32 = 0xE5;

/// One message family of the protocol: a function code, its DBC name prefix, its layout.
pub struct Message {
    pub name: &'static str,
    pub function_code: u32,
    /// Broadcast messages have one id (node 0); the others one id per node 1..=8.
    pub broadcast: bool,
    pub is_fd: bool,
    pub layout: &'static Layout,
}

pub static MESSAGES: [Message; 11] = [
    Message {
        name: "ESTOP",
        function_code: FC_ESTOP,
        broadcast: true,
        is_fd: false,
        layout: &ESTOP,
    },
    Message {
        name: "SYNC",
        function_code: FC_SYNC,
        broadcast: true,
        is_fd: false,
        layout: &SYNC,
    },
    Message {
        name: "STATUS",
        function_code: FC_STATUS,
        broadcast: false,
        is_fd: true,
        layout: &STATUS,
    },
    Message {
        name: "CMD_TORQUE",
        function_code: FC_CMD_TORQUE,
        broadcast: false,
        is_fd: false,
        layout: &CMD_TORQUE,
    },
    Message {
        name: "CMD_VOLTAGE",
        function_code: FC_CMD_VOLTAGE,
        broadcast: false,
        is_fd: false,
        layout: &CMD_VOLTAGE,
    },
    Message {
        name: "CMD_POSITION",
        function_code: FC_CMD_POSITION,
        broadcast: false,
        is_fd: false,
        layout: &CMD_POSITION,
    },
    Message {
        name: "CMD_DAMPING",
        function_code: FC_CMD_DAMPING,
        broadcast: false,
        is_fd: false,
        layout: &CMD_DAMPING,
    },
    Message {
        name: "STATUS_A",
        function_code: FC_STATUS_A,
        broadcast: false,
        is_fd: false,
        layout: &STATUS_A,
    },
    Message {
        name: "STATUS_B",
        function_code: FC_STATUS_B,
        broadcast: false,
        is_fd: false,
        layout: &STATUS_B,
    },
    Message {
        name: "ENABLE",
        function_code: FC_ENABLE,
        broadcast: false,
        is_fd: false,
        layout: &ENABLE,
    },
    Message {
        name: "CONFIG",
        function_code: FC_CONFIG,
        broadcast: false,
        is_fd: false,
        layout: &CONFIG,
    },
];

/// CANopen-style COB-ID: function code in the top 4 bits, node id in the low 7.
pub const fn frame_id(function_code: u32, node_id: u32) -> u32 {
    (function_code << 7) | node_id
}

/// (function code, node id) of an 11-bit id.
pub const fn split_id(arbitration_id: u32) -> (u32, u32) {
    ((arbitration_id >> 7) & 0xF, arbitration_id & 0x7F)
}

/// The protocol's message with this id, if any (ids above 0x7FF are never in it).
pub fn message(arbitration_id: u32) -> Option<&'static Message> {
    if arbitration_id > 0x7FF {
        return None;
    }
    let (fc, node) = split_id(arbitration_id);
    let m = MESSAGES.iter().find(|m| m.function_code == fc)?;
    let ok = if m.broadcast {
        node == 0
    } else {
        (1..=MAX_NODE_ID).contains(&node)
    };
    ok.then_some(m)
}

// ----------------------------------------------------------------- packing

/// Why a value could not be packed (the Python codecs raise in these cases too).
#[derive(Debug, Clone, PartialEq)]
pub enum PackError {
    /// ±inf in a scaled signal, or a float too large for `f32` (Python: OverflowError).
    Overflow(&'static str),
    /// NaN in an integer signal (Python: ValueError).
    NotANumber(&'static str),
    /// An integer signal outside its field (Python: struct.error).
    OutOfRange(&'static str),
    /// Not as many values as signals.
    Count { expected: usize, got: usize },
}

impl From<PackError> for PyErr {
    fn from(e: PackError) -> PyErr {
        match e {
            PackError::Overflow(s) => {
                PyOverflowError::new_err(format!("{s}: value overflows the signal"))
            }
            PackError::NotANumber(s) => {
                PyValueError::new_err(format!("{s}: cannot pack NaN into an integer signal"))
            }
            PackError::OutOfRange(s) => {
                PyValueError::new_err(format!("{s}: value outside the signal's raw range"))
            }
            PackError::Count { expected, got } => {
                PyValueError::new_err(format!("expected {expected} signal values, got {got}"))
            }
        }
    }
}

/// `x.floor()` for a finite `x`, exact, without a libm call: below 2^52 in magnitude through
/// the truncating integer conversion (one instruction), above it every float is an integer.
#[inline]
fn floor_finite(x: f64) -> f64 {
    if x.abs() < 4_503_599_627_370_496.0 {
        let t = (x as i64) as f64; // truncation toward zero, exact here
        if t > x {
            t - 1.0
        } else {
            t
        }
    } else {
        x
    }
}

/// `x.trunc()` for a finite `x`, exact (see [`floor_finite`]).
#[inline]
fn trunc_finite(x: f64) -> f64 {
    if x.abs() < 4_503_599_627_370_496.0 {
        (x as i64) as f64
    } else {
        x
    }
}

/// Python's `round(x)` for a finite float: half to even (the generated `_rne`), as a float
/// holding an integer. `floor`, the difference and the parity test are exact.
#[inline]
pub fn round_half_even(x: f64) -> f64 {
    let f = floor_finite(x);
    let d = x - f;
    // f is an integer: it is odd iff f/2 (exact) has a fraction
    if d > 0.5 || (d == 0.5 && floor_finite(f * 0.5) != f * 0.5) {
        f + 1.0
    } else {
        f
    }
}

/// The raw value of one signal for the physical value `v` (see the module docstring).
/// Float signals return their `f32` bits.
#[inline(always)]
pub fn to_raw(s: &Signal, v: f64) -> Result<i64, PackError> {
    if s.is_float {
        let y = v as f32; // round to nearest, as C's (float) cast in struct.pack('f')
        if y.is_infinite() && !v.is_infinite() {
            return Err(PackError::Overflow(s.name));
        }
        return Ok(i64::from(y.to_bits()));
    }
    let (lo, hi) = s.raw_bounds();
    if s.plain_int() {
        if v.is_nan() {
            return Err(PackError::NotANumber(s.name));
        }
        if v.is_infinite() {
            return Err(PackError::Overflow(s.name));
        }
        let r = trunc_finite(v);
        if r < lo as f64 || r > hi as f64 {
            return Err(PackError::OutOfRange(s.name));
        }
        return Ok(r as i64);
    }
    if v.is_nan() {
        return Ok(s.invalid());
    }
    let x = v / s.scale;
    if x.is_infinite() {
        // ±inf, or a finite value whose quotient overflows (Python: round(inf) raises)
        return Err(PackError::Overflow(s.name));
    }
    let r = round_half_even(x);
    Ok(if r < lo as f64 {
        lo
    } else if r > hi as f64 {
        hi
    } else {
        r as i64
    })
}

/// The physical value of one raw field (`raw` as read, sign-extended for signed fields).
pub fn to_phys(s: &Signal, raw: i64) -> f64 {
    if s.is_float {
        return f64::from(f32::from_bits(raw as u32));
    }
    if s.signed && raw == s.invalid() {
        return f64::NAN;
    }
    raw as f64 * s.scale
}

/// Pack the physical values of every signal of `layout`, in byte order, into `out`
/// (cleared first).
pub fn pack_into(layout: &Layout, values: &[f64], out: &mut Vec<u8>) -> Result<(), PackError> {
    let mut frame = [0u8; 64];
    let n = pack_slice(layout, values, &mut frame)?;
    out.clear();
    out.extend_from_slice(&frame[..n]);
    Ok(())
}

/// Pack like [`pack_into`] into the start of `out` (at least the layout's length, 64 bytes
/// at most); returns the frame's length.
#[inline(always)] // with a constant layout the signal loop unrolls and folds
pub fn pack_slice(layout: &Layout, values: &[f64], out: &mut [u8]) -> Result<usize, PackError> {
    if values.len() != layout.signals.len() {
        return Err(PackError::Count {
            expected: layout.signals.len(),
            got: values.len(),
        });
    }
    let mut at = 0;
    for (s, &v) in layout.signals.iter().zip(values) {
        let raw = to_raw(s, v)?;
        // little-endian, two's complement, truncated to the field (the protocol's fields
        // are 8, 16 or 32 bits wide: `codec_messages` is tested against the DBC)
        match s.bits {
            8 => out[at] = raw as u8,
            16 => out[at..at + 2].copy_from_slice(&(raw as u16).to_le_bytes()),
            _ => out[at..at + 4].copy_from_slice(&(raw as u32).to_le_bytes()),
        }
        at += s.bytes();
    }
    Ok(at)
}

/// Unpack `data` (exactly the layout's length, checked by the caller) into the physical
/// values of its signals, in byte order; returns how many there are.
pub fn unpack_into(layout: &Layout, data: &[u8], out: &mut [f64; 11]) -> usize {
    let mut at = 0;
    for (i, s) in layout.signals.iter().enumerate() {
        let n = s.bytes();
        let mut buf = [0u8; 8];
        buf[..n].copy_from_slice(&data[at..at + n]);
        let mut raw = i64::from_le_bytes(buf);
        if s.signed && !s.is_float {
            let shift = 64 - s.bits; // sign-extend the field
            raw = (raw << shift) >> shift;
        }
        out[i] = to_phys(s, raw);
        at += n;
    }
    layout.signals.len()
}

// ----------------------------------------------------------------- Python API

fn message_or_err(frame_id: u32) -> PyResult<&'static Message> {
    message(frame_id).ok_or_else(|| {
        let (fc, node) = split_id(frame_id);
        PyValueError::new_err(format!(
            "id 0x{frame_id:03X} (function code {fc}, node {node}) is not in the protocol"
        ))
    })
}

fn unpack_checked(frame_id: u32, data: &[u8]) -> PyResult<Vec<f64>> {
    let m = message_or_err(frame_id)?;
    let len = m.layout.length();
    if data.len() != len {
        return Err(PyValueError::new_err(format!(
            "{} (id 0x{frame_id:03X}) must be {len} bytes, got {}",
            m.name,
            data.len()
        )));
    }
    let mut out = [0.0; 11];
    let n = unpack_into(m.layout, data, &mut out);
    Ok(out[..n].to_vec())
}

/// The protocol as this module encodes it: `(name, frame_id, length, is_fd, signals)` per
/// frame id, signals as `(name, scale, bits, signed, is_float)` in byte order (for the test
/// that checks it against the DBC).
/// One signal as `codec_messages` reports it: (name, scale, bits, signed, is_float).
type SignalInfo = (&'static str, f64, u32, bool, bool);

#[pyfunction]
pub fn codec_messages() -> Vec<(String, u32, usize, bool, Vec<SignalInfo>)> {
    let mut out = Vec::new();
    for m in &MESSAGES {
        let nodes: Vec<u32> = if m.broadcast {
            vec![0]
        } else {
            (1..=MAX_NODE_ID).collect()
        };
        for node in nodes {
            let name = if m.broadcast {
                m.name.to_string()
            } else {
                format!("{}_{node}", m.name)
            };
            let sigs = m
                .layout
                .signals
                .iter()
                .map(|s| (s.name, s.scale, s.bits, s.signed, s.is_float))
                .collect();
            out.push((
                name,
                frame_id(m.function_code, node),
                m.layout.length(),
                m.is_fd,
                sigs,
            ));
        }
    }
    out
}

/// Pack one frame: the physical values of its signals in byte order (as the generated
/// `pack_values_<n>`). Raises ValueError/OverflowError where the Python codec raises.
#[pyfunction]
pub fn pack_values<'py>(
    py: Python<'py>,
    frame_id: u32,
    values: Vec<f64>,
) -> PyResult<Bound<'py, PyBytes>> {
    let m = message_or_err(frame_id)?;
    let mut out = Vec::with_capacity(20);
    pack_into(m.layout, &values, &mut out)?;
    Ok(PyBytes::new(py, &out))
}

/// Unpack one frame into the physical values of its signals in byte order (as the generated
/// `unpack_values_<n>`). ValueError for an id outside the protocol or a wrong length.
#[pyfunction]
pub fn unpack_values<'py>(
    py: Python<'py>,
    frame_id: u32,
    data: &[u8],
) -> PyResult<Bound<'py, PyTuple>> {
    PyTuple::new(py, unpack_checked(frame_id, data)?)
}

/// Batch form of [`pack_values`]: one bytes object per (frame id, values) pair.
#[pyfunction]
pub fn pack_batch<'py>(
    py: Python<'py>,
    frame_ids: Vec<u32>,
    values: Vec<Vec<f64>>,
) -> PyResult<Vec<Bound<'py, PyBytes>>> {
    if frame_ids.len() != values.len() {
        return Err(PyValueError::new_err(
            "pack_batch: frame_ids and values differ in length",
        ));
    }
    let mut buf = Vec::with_capacity(20);
    let mut out = Vec::with_capacity(frame_ids.len());
    for (&fid, v) in frame_ids.iter().zip(&values) {
        pack_into(message_or_err(fid)?.layout, v, &mut buf)?;
        out.push(PyBytes::new(py, &buf));
    }
    Ok(out)
}

/// Batch form of [`unpack_values`]: one tuple of physical values per (frame id, data) pair.
#[pyfunction]
pub fn unpack_batch<'py>(
    py: Python<'py>,
    frame_ids: Vec<u32>,
    datas: Vec<Vec<u8>>,
) -> PyResult<Vec<Bound<'py, PyTuple>>> {
    if frame_ids.len() != datas.len() {
        return Err(PyValueError::new_err(
            "unpack_batch: frame_ids and datas differ in length",
        ));
    }
    frame_ids
        .iter()
        .zip(&datas)
        .map(|(&fid, d)| PyTuple::new(py, unpack_checked(fid, d)?))
        .collect()
}
