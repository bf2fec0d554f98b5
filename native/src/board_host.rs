//! The board host of one CAN bus as one native object: every board's firmware as an array,
//! the dispatch of a tick's frames (`BoardHost._dispatch` of the oracle, `boards/reference.py`)
//! and the STATUS encoding.
//!
//! Dispatch rules, per frame and in order (nothing raises for a bad frame):
//!
//! * an id outside 0..=0x7FF or not in the protocol → UNKNOWN_ID flagged and counted on every
//!   board, and the host counter `unknown_frames`;
//! * STATUS / STATUS_A / STATUS_B (other boards' traffic) → `foreign_frames`;
//! * wrong length → CMD_LENGTH on the addressed board (every board for the broadcast ids);
//!   for a foreign node `foreign_frames`, for a node on no host UNKNOWN_ID everywhere;
//! * a command for a board of this host → its `on_command`; for a foreign node
//!   `foreign_frames`, for any other node UNKNOWN_ID everywhere (ENABLE and CONFIG alike);
//! * ESTOP → every board stops (wrong magic: CMD_RANGE on every board); SYNC → counted;
//! * CONFIG → handed back to the caller (validation needs the Python configuration model):
//!   `dispatch` stops at the frame, the caller applies or rejects it, then resumes.
//!
//! Non-frame objects (an id that is not an integer, data that is not bytes) count as unknown
//! ids. STATUS values of ±inf (only reachable with absurd sensor values) saturate at the
//! field's limit, where the Python codec would raise.
use pyo3::exceptions::{PyIndexError, PyValueError};
use pyo3::intern;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyFloat, PyTuple};

use crate::codec::{self, Layout};
use crate::firmware::{Board, BoardParams, Command, Counters, Sample, Status};
use crate::torque_laws::{LawConfig, LawKind, MotorModel};

/// The configuration of one board as plain numbers (`boards.config.BoardConfig`, with the
/// torque law as its code in `boards.params.LAW_CODES` and the watchdog in nanoseconds).
#[pyclass(name = "BoardParams", module = "hw_native", frozen, from_py_object)]
#[derive(Clone)]
pub struct PyBoardParams {
    pub inner: BoardParams,
}

#[pymethods]
impl PyBoardParams {
    #[new]
    #[pyo3(signature = (
        *, node_id, joint_index, law, kp_v_per_nm, ki_v_per_nm_s, coulomb_factor,
        observer_gain_rad_s, velocity_filter_hz, friction_estimate_limit_nm, gear_ratio,
        torque_constant_nm_a, back_emf_v_s_rad, resistance_ohm, rotor_inertia_kg_m2,
        coulomb_friction_nm, viscous_friction_nm_s_rad, watchdog_ns, torque_limit_nm,
        voltage_limit_v, accel_limit_rad_s2, position_min_rad, position_max_rad,
        current_limit_a, position_kp_v_per_rad, position_kd_v_s_per_rad, damping_v_s_per_rad
    ))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        node_id: u32,
        joint_index: usize,
        law: u32,
        kp_v_per_nm: f64,
        ki_v_per_nm_s: f64,
        coulomb_factor: f64,
        observer_gain_rad_s: f64,
        velocity_filter_hz: f64,
        friction_estimate_limit_nm: Option<f64>,
        gear_ratio: f64,
        torque_constant_nm_a: f64,
        back_emf_v_s_rad: f64,
        resistance_ohm: f64,
        rotor_inertia_kg_m2: f64,
        coulomb_friction_nm: f64,
        viscous_friction_nm_s_rad: f64,
        watchdog_ns: i64,
        torque_limit_nm: f64,
        voltage_limit_v: f64,
        accel_limit_rad_s2: f64,
        position_min_rad: f64,
        position_max_rad: f64,
        current_limit_a: f64,
        position_kp_v_per_rad: f64,
        position_kd_v_s_per_rad: f64,
        damping_v_s_per_rad: f64,
    ) -> PyResult<Self> {
        let kind = LawKind::from_code(law)
            .ok_or_else(|| PyValueError::new_err(format!("law code must be 0..3, got {law}")))?;
        if !(1..=127).contains(&node_id) {
            return Err(PyValueError::new_err(format!(
                "node_id must be 1..127, got {node_id}"
            )));
        }
        // (any watchdog_ns is accepted: 0 or less trips at the first tick, as the oracle's)
        if !(velocity_filter_hz > 0.0 && voltage_limit_v > 0.0) {
            return Err(PyValueError::new_err(
                "velocity_filter_hz and voltage_limit_v must be > 0",
            ));
        }
        let model = MotorModel {
            gear_ratio,
            torque_constant_nm_a,
            back_emf_v_s_rad,
            resistance_ohm,
            rotor_inertia_kg_m2,
            coulomb_friction_nm,
            viscous_friction_nm_s_rad,
        };
        let law = LawConfig {
            law: kind,
            kp_v_per_nm,
            ki_v_per_nm_s,
            coulomb_factor,
            observer_gain_rad_s,
            friction_estimate_limit_nm,
            model,
        };
        Ok(PyBoardParams {
            inner: BoardParams {
                node_id,
                joint_index,
                law,
                velocity_filter_hz,
                watchdog_ns,
                torque_limit_nm,
                voltage_limit_v,
                accel_limit_rad_s2,
                position_min_rad,
                position_max_rad,
                current_limit_a,
                position_kp_v_per_rad,
                position_kd_v_s_per_rad,
                damping_v_s_per_rad,
            },
        })
    }

    #[getter]
    fn node_id(&self) -> u32 {
        self.inner.node_id
    }

    #[getter]
    fn joint_index(&self) -> usize {
        self.inner.joint_index
    }

    fn __eq__(&self, other: &Self) -> bool {
        self.inner == other.inner
    }
}

/// A CONFIG frame for one of this host's boards, handed to the caller to validate.
type ConfigRequest = (usize, usize, u32, f64, u32);

/// The frames of one tick's STATUS for one board: (id, bytes, is_fd), one on CAN FD, two
/// (STATUS_A, STATUS_B) on classic CAN.
struct StatusFrames {
    n: usize,
    ids: [u32; 2],
    fd: [bool; 2],
    data: [[u8; 20]; 2],
    len: [usize; 2],
}

/// ±inf saturates at the field's limit (the Python codec raises; firmware must not).
fn finite_or_max(v: f64) -> f64 {
    if v.is_infinite() {
        f64::MAX.copysign(v)
    } else {
        v
    }
}

#[inline(always)] // each call site has a constant layout: the signal loop folds
fn pack_fixed(layout: &Layout, values: &[f64], data: &mut [u8; 20]) -> usize {
    // every value here is finite or NaN and every integer field in range: packing cannot
    // fail; were it to, the frame goes out as zeros rather than stopping the board
    codec::pack_slice(layout, values, data).unwrap_or_else(|_| {
        data.fill(0);
        layout.length()
    })
}

/// The STATUS of `st` as `bus.can.codec.encode_status` encodes it.
fn encode_status(st: &Status, fd: bool) -> StatusFrames {
    let (pos, link, vel) = (
        finite_or_max(st.motor_position_rad),
        finite_or_max(st.link_position_rad),
        finite_or_max(st.motor_velocity_rad_s),
    );
    let (tau, cur, volt) = (
        finite_or_max(st.torque_nm),
        finite_or_max(st.current_a),
        finite_or_max(st.voltage_v),
    );
    let state_mode = f64::from((u32::from(st.state) << 4) | u32::from(st.mode));
    let seq = f64::from(st.seq);
    let mut out = StatusFrames {
        n: 0,
        ids: [0; 2],
        fd: [false; 2],
        data: [[0; 20]; 2],
        len: [0; 2],
    };
    if fd {
        let values = [
            pos,
            link,
            vel,
            tau,
            cur,
            volt,
            f64::from(st.faults),
            state_mode,
            seq,
            st.rejected_count.min(255) as f64,
            (st.cmd_seq & 0xFF) as f64,
        ];
        out.ids[0] = codec::frame_id(codec::FC_STATUS, st.node_id);
        out.fd[0] = true;
        out.len[0] = pack_fixed(&codec::STATUS, &values, &mut out.data[0]);
        out.n = 1;
    } else {
        let a = [pos, tau, state_mode, seq];
        let b = [link, cur, volt, f64::from(st.faults & 0xFF), seq];
        out.ids = [
            codec::frame_id(codec::FC_STATUS_A, st.node_id),
            codec::frame_id(codec::FC_STATUS_B, st.node_id),
        ];
        out.len[0] = pack_fixed(&codec::STATUS_A, &a, &mut out.data[0]);
        out.len[1] = pack_fixed(&codec::STATUS_B, &b, &mut out.data[1]);
        out.n = 2;
    }
    out
}

/// Every board of one CAN bus, stepped together; see the module documentation.
#[pyclass(name = "BoardHostCore", module = "hw_native")]
pub struct BoardHostCore {
    /// In node-id order.
    boards: Vec<Board>,
    /// Board index by node id (0..=127).
    by_node: [Option<usize>; 128],
    /// Node ids (0..=127) another host drives on this bus.
    foreign: [bool; 128],
    period_ns: i64,
    fd: bool,
    n_joints: usize,
    frames_in: u64,
    unknown_frames: u64,
    foreign_frames: u64,
    /// `bus.messages.CanFrame` (called once per STATUS frame).
    frame_type: Py<PyAny>,
    /// The trace values of the last `signal_values` call, with their Python floats: a value
    /// whose bits did not change reuses its float object (most counters and states change
    /// rarely, and a float allocation is most of the cost of the tuple).
    signal_cache: Vec<(u64, Py<PyAny>)>,
    signal_buf: Vec<f64>,
}

impl BoardHostCore {
    fn unknown(&mut self) {
        self.unknown_frames += 1;
        for b in &mut self.boards {
            b.reject_unknown();
        }
    }

    fn foreign_or_unknown(&mut self, node: u32) {
        if self.foreign[node as usize] {
            self.foreign_frames += 1;
        } else {
            self.unknown();
        }
    }

    /// Dispatch one frame (`BoardHost._dispatch` of the oracle). `aid`/`data` are None when
    /// the frame's attributes are not an integer / bytes.
    fn dispatch_one(
        &mut self,
        t_ns: i64,
        index: usize,
        aid: Option<i64>,
        data: Option<&[u8]>,
    ) -> Option<ConfigRequest> {
        self.frames_in += 1;
        let aid = match aid {
            Some(a) if (0..=0x7FF).contains(&a) => a as u32,
            _ => {
                self.unknown();
                return None;
            }
        };
        let (fc, node) = codec::split_id(aid);
        if matches!(
            fc,
            codec::FC_STATUS | codec::FC_STATUS_A | codec::FC_STATUS_B
        ) {
            self.foreign_frames += 1;
            return None;
        }
        let board = self.by_node[node as usize];
        let (Some(msg), Some(data)) = (codec::message(aid), data) else {
            self.unknown();
            return None;
        };
        if data.len() != msg.layout.length() {
            if node == 0 {
                for b in &mut self.boards {
                    b.reject_length();
                }
            } else if let Some(i) = board {
                self.boards[i].reject_length();
            } else {
                self.foreign_or_unknown(node);
            }
            return None;
        }
        let mut v = [0.0; 11];
        codec::unpack_into(msg.layout, data, &mut v);
        let command_mode = match fc {
            codec::FC_CMD_TORQUE => Some(crate::firmware::mode::TORQUE),
            codec::FC_CMD_VOLTAGE => Some(crate::firmware::mode::VOLTAGE),
            codec::FC_CMD_POSITION => Some(crate::firmware::mode::POSITION),
            codec::FC_CMD_DAMPING => Some(crate::firmware::mode::DAMPING),
            _ => None,
        };
        if let Some(mode) = command_mode {
            if let Some(i) = board {
                // signals: Seq, Flags, then the value (none for DAMPING), then AccelRef (TORQUE)
                let value = if fc == codec::FC_CMD_DAMPING {
                    0.0
                } else {
                    v[2]
                };
                let accel = if fc == codec::FC_CMD_TORQUE {
                    v[3]
                } else {
                    0.0
                };
                let cmd = Command {
                    mode,
                    seq: v[0] as i64,
                    value,
                    accel_ref_rad_s2: accel,
                };
                self.boards[i].on_command(t_ns, &cmd);
                return None;
            }
        } else if fc == codec::FC_ESTOP {
            let good = v[0] as u32 == codec::ESTOP_MAGIC;
            for b in &mut self.boards {
                if good {
                    b.on_estop();
                } else {
                    b.reject_range();
                }
            }
            return None;
        } else if fc == codec::FC_SYNC {
            for b in &mut self.boards {
                b.on_sync();
            }
            return None;
        }
        let Some(i) = board else {
            self.foreign_or_unknown(node);
            return None;
        };
        match fc {
            codec::FC_ENABLE => self.boards[i].on_enable(t_ns, v[0] != 0.0, v[1] != 0.0),
            codec::FC_CONFIG => return Some((index, i, v[0] as u32, v[3], v[1] as u32)),
            _ => self.unknown(), // every board-bound frame type is handled above
        }
        None
    }

    fn board_index(&self, i: usize) -> PyResult<usize> {
        if i < self.boards.len() {
            Ok(i)
        } else {
            Err(PyIndexError::new_err(format!(
                "board index {i} outside 0..{}",
                self.boards.len()
            )))
        }
    }
}

/// Read one frame's id and data (None where they are not an integer / bytes).
fn frame_fields<'py>(
    frame: &Bound<'py, PyAny>,
) -> (Option<i64>, Option<Vec<u8>>, Option<Bound<'py, PyBytes>>) {
    let py = frame.py();
    let aid = frame
        .getattr(intern!(py, "arbitration_id"))
        .ok()
        .and_then(|a| a.extract::<i64>().ok());
    match frame.getattr(intern!(py, "data")) {
        Ok(d) => match d.cast_into::<PyBytes>() {
            Ok(b) => (aid, None, Some(b)),
            Err(e) => (aid, e.into_inner().extract::<Vec<u8>>().ok(), None),
        },
        Err(_) => (aid, None, None),
    }
}

/// Item `j` of a sensor tuple as a float (NaN when missing or not a number: a SENSOR fault).
fn sensor_item(seq: &Bound<'_, PyAny>, j: usize) -> f64 {
    let item = match seq.cast::<PyTuple>() {
        Ok(t) => t.get_borrowed_item(j).ok().map(|b| b.to_owned()),
        Err(_) => seq.get_item(j).ok(),
    };
    item.and_then(|x| x.extract::<f64>().ok())
        .unwrap_or(f64::NAN)
}

#[pymethods]
impl BoardHostCore {
    /// `boards`: the boards of this host (any order; they run in node-id order);
    /// `period_ns`: the tick period; `fd`: CAN FD (one 20-byte STATUS) or classic CAN
    /// (STATUS_A + STATUS_B); `n_joints`: the length of the plant's joint tuples;
    /// `foreign_node_ids`: nodes another host drives on this bus; `frame_type`: the class
    /// STATUS frames are built with, called as `frame_type(id, data, t_ns, is_fd)`.
    #[new]
    #[pyo3(signature = (boards, period_ns, fd, n_joints, foreign_node_ids, frame_type))]
    fn new(
        boards: Vec<PyBoardParams>,
        period_ns: i64,
        fd: bool,
        n_joints: usize,
        foreign_node_ids: Vec<i64>,
        frame_type: Py<PyAny>,
    ) -> PyResult<Self> {
        if period_ns <= 0 {
            return Err(PyValueError::new_err(format!(
                "period_ns must be > 0, got {period_ns}"
            )));
        }
        if boards.is_empty() {
            return Err(PyValueError::new_err(
                "a board host needs at least one board",
            ));
        }
        let mut params: Vec<BoardParams> = boards.into_iter().map(|p| p.inner).collect();
        params.sort_by_key(|p| p.node_id);
        let mut by_node = [None; 128];
        let mut joints = vec![false; n_joints];
        for (i, p) in params.iter().enumerate() {
            if by_node[p.node_id as usize].is_some() {
                return Err(PyValueError::new_err(format!(
                    "node id {} appears twice",
                    p.node_id
                )));
            }
            by_node[p.node_id as usize] = Some(i);
            match joints.get_mut(p.joint_index) {
                Some(seen) if !*seen => *seen = true,
                Some(_) => {
                    return Err(PyValueError::new_err(format!(
                        "joint {} has two boards",
                        p.joint_index
                    )))
                }
                None => {
                    return Err(PyValueError::new_err(format!(
                        "joint_index {} >= n_joints {n_joints}",
                        p.joint_index
                    )))
                }
            }
        }
        let mut foreign = [false; 128];
        for &n in &foreign_node_ids {
            if (0..128).contains(&n) {
                if by_node[n as usize].is_some() {
                    return Err(PyValueError::new_err(format!(
                        "foreign node id {n} is one of this host's"
                    )));
                }
                foreign[n as usize] = true;
            }
        }
        Ok(BoardHostCore {
            boards: params
                .into_iter()
                .map(|p| Board::new(p, period_ns))
                .collect(),
            by_node,
            foreign,
            period_ns,
            fd,
            n_joints,
            frames_in: 0,
            unknown_frames: 0,
            foreign_frames: 0,
            frame_type,
            signal_cache: Vec::new(),
            signal_buf: Vec::new(),
        })
    }

    /// Dispatch `frames[start:]` (a sequence of `CanFrame`) in order. Returns None when all
    /// are dispatched, or at a CONFIG frame for one of the boards
    /// `(frame_index, board_index, param_id, value, seq)`: the caller validates it, calls
    /// `apply_config` or `reject_config`, then resumes with `start = frame_index + 1`.
    #[pyo3(signature = (t_ns, frames, start = 0))]
    fn dispatch(
        &mut self,
        t_ns: i64,
        frames: &Bound<'_, PyAny>,
        start: usize,
    ) -> PyResult<Option<ConfigRequest>> {
        let n = frames.len()?;
        let tuple = frames.cast::<PyTuple>().ok();
        for index in start..n {
            let frame = match tuple {
                Some(t) => t.get_borrowed_item(index)?.to_owned(),
                None => frames.get_item(index)?,
            };
            let (aid, owned, bytes) = frame_fields(&frame);
            let data = match (&bytes, &owned) {
                (Some(b), _) => Some(b.as_bytes()),
                (None, Some(v)) => Some(v.as_slice()),
                (None, None) => None,
            };
            if let Some(req) = self.dispatch_one(t_ns, index, aid, data) {
                return Ok(Some(req));
            }
        }
        Ok(None)
    }

    /// A CONFIG frame the configuration model rejected: BAD_CONFIG on board `board_index`.
    fn reject_config(&mut self, board_index: usize) -> PyResult<()> {
        let i = self.board_index(board_index)?;
        self.boards[i].reject_config();
        Ok(())
    }

    /// A CONFIG frame accepted: board `board_index` switches to `params` while running
    /// (same node id and joint required).
    fn apply_config(&mut self, board_index: usize, params: PyBoardParams) -> PyResult<()> {
        let i = self.board_index(board_index)?;
        let b = &mut self.boards[i];
        if params.inner.node_id != b.params.node_id
            || params.inner.joint_index != b.params.joint_index
        {
            return Err(PyValueError::new_err(
                "a CONFIG frame cannot change a board's node id or joint",
            ));
        }
        b.apply_config(params.inner);
        Ok(())
    }

    /// Step every board on `sensors` (a `PlantSensors`, or None before the first sample).
    /// Returns `(voltages, frames)`: the voltage of each of the `n_joints` plant joints (V;
    /// 0.0 for joints not on this host) to apply over `[t_ns, t_ns + period]`, and this
    /// tick's STATUS frames in node-id order.
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        t_ns: i64,
        sensors: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<(Bound<'py, PyTuple>, Bound<'py, PyTuple>)> {
        let mut volts = vec![0.0; self.n_joints];
        let columns = match sensors {
            Some(s) if !s.is_none() => {
                let t = s.getattr(intern!(py, "t_ns"))?.extract::<i64>().ok();
                Some((
                    t,
                    s.getattr(intern!(py, "motor_position_rad"))?,
                    s.getattr(intern!(py, "link_position_rad"))?,
                    s.getattr(intern!(py, "torque_nm"))?,
                    s.getattr(intern!(py, "motor_current_a"))?,
                ))
            }
            _ => None,
        };
        let mut frames: Vec<Bound<'py, PyAny>> = Vec::with_capacity(2 * self.boards.len());
        let frame_type = self.frame_type.bind(py);
        for b in &mut self.boards {
            let j = b.params.joint_index;
            let sample = columns.as_ref().map(|(t, pos, link, tau, cur)| match t {
                Some(t_ns) => Sample {
                    t_ns: *t_ns,
                    motor_position_rad: sensor_item(pos, j),
                    link_position_rad: sensor_item(link, j),
                    torque_nm: sensor_item(tau, j),
                    current_a: sensor_item(cur, j),
                },
                // a sample without a usable time: a bad sensor reading
                None => Sample {
                    t_ns: 0,
                    motor_position_rad: f64::NAN,
                    link_position_rad: f64::NAN,
                    torque_nm: f64::NAN,
                    current_a: f64::NAN,
                },
            });
            volts[j] = b.step(t_ns, sample.as_ref());
            let st = encode_status(&b.status, self.fd);
            for k in 0..st.n {
                let data = PyBytes::new(py, &st.data[k][..st.len[k]]);
                frames.push(frame_type.call1((st.ids[k], data, t_ns, st.fd[k]))?);
            }
        }
        Ok((PyTuple::new(py, volts)?, PyTuple::new(py, frames)?))
    }

    /// Every board's trace signals in the order of `BoardHost.signal_names` (per board:
    /// voltage_v, tau_ref_nm, torque_nm, motor_position_rad, motor_velocity_rad_s, current_a,
    /// friction_estimate_nm, state, mode, faults (as in this tick's STATUS), the 13 counters),
    /// then the host counters frames_in, unknown_frames, foreign_frames.
    fn signal_values<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        let v = &mut self.signal_buf;
        v.clear();
        for b in &self.boards {
            v.extend_from_slice(&[
                b.voltage_v,
                b.tau_ref_nm(),
                b.torque_nm,
                b.motor_position_rad,
                b.filter.velocity_rad_s,
                b.current_a,
                b.law.friction_estimate_nm(),
                f64::from(b.status.state),
                f64::from(b.status.mode),
                f64::from(b.status.faults),
            ]);
            v.extend(b.counters.values().iter().map(|&c| c as f64));
        }
        v.extend_from_slice(&[
            self.frames_in as f64,
            self.unknown_frames as f64,
            self.foreign_frames as f64,
        ]);
        let cache = &mut self.signal_cache;
        if cache.len() != v.len() {
            cache.clear();
            cache.extend(
                v.iter()
                    .map(|&x| (x.to_bits(), PyFloat::new(py, x).into_any().unbind())),
            );
        } else {
            for (slot, &x) in cache.iter_mut().zip(v.iter()) {
                if slot.0 != x.to_bits() {
                    *slot = (x.to_bits(), PyFloat::new(py, x).into_any().unbind());
                }
            }
        }
        PyTuple::new(py, cache.iter().map(|(_, f)| f.bind(py)))
    }

    /// The host counters `(frames_in, unknown_frames, foreign_frames)`.
    #[getter]
    fn counters(&self) -> (u64, u64, u64) {
        (self.frames_in, self.unknown_frames, self.foreign_frames)
    }

    /// Node ids of the boards, in the order they run (ascending).
    #[getter]
    fn node_ids(&self) -> Vec<u32> {
        self.boards.iter().map(|b| b.params.node_id).collect()
    }

    /// The plant joint of each board, in node-id order.
    #[getter]
    fn joint_indices(&self) -> Vec<usize> {
        self.boards.iter().map(|b| b.params.joint_index).collect()
    }

    /// The counter names, in the order of `signal_values`' 13 per-board counters.
    #[staticmethod]
    fn counter_names() -> Vec<&'static str> {
        Counters::NAMES.to_vec()
    }

    /// Everything about board `board_index` (node-id order) as a dict: state machine, sample,
    /// filter, law and counters (tests and debugging; not for the tick).
    fn board_snapshot<'py>(
        &self,
        py: Python<'py>,
        board_index: usize,
    ) -> PyResult<Bound<'py, PyDict>> {
        let b = &self.boards[self.board_index(board_index)?];
        let d = PyDict::new(py);
        d.set_item("node_id", b.params.node_id)?;
        d.set_item("joint_index", b.params.joint_index)?;
        d.set_item("state", b.state)?;
        d.set_item("mode", b.mode)?;
        d.set_item("faults", b.faults)?;
        d.set_item("seq", b.seq)?;
        d.set_item("cmd_seq", b.cmd_seq)?;
        d.set_item("voltage_v", b.voltage_v)?;
        d.set_item("value", b.value)?;
        d.set_item("accel_ref_rad_s2", b.accel_ref_rad_s2)?;
        d.set_item("tau_ref_nm", b.tau_ref_nm())?;
        d.set_item("has_sample", b.has_sample)?;
        d.set_item("motor_position_rad", b.motor_position_rad)?;
        d.set_item("link_position_rad", b.link_position_rad)?;
        d.set_item("torque_nm", b.torque_nm)?;
        d.set_item("current_a", b.current_a)?;
        d.set_item("sample_voltage_v", b.sample_voltage_v)?;
        d.set_item("sample_cmd_seq", b.sample_cmd_seq)?;
        d.set_item("velocity_rad_s", b.filter.velocity_rad_s)?;
        d.set_item("accel_rad_s2", b.filter.accel_rad_s2)?;
        d.set_item("law", b.law.kind as u32)?;
        d.set_item("law_kp", b.law.kp)?;
        d.set_item("law_ki", b.law.ki)?;
        d.set_item("law_saturated", b.law.saturated)?;
        d.set_item("law_saturation_count", b.law.saturation_count)?;
        d.set_item("law_invalid_count", b.law.invalid_count)?;
        d.set_item("friction_estimate_nm", b.law.friction_estimate_nm())?;
        d.set_item("coulomb_estimate_nm", b.law.coulomb_estimate_nm())?;
        d.set_item("watchdog_ns", b.params.watchdog_ns)?;
        let counters = PyDict::new(py);
        for (name, value) in Counters::NAMES.iter().zip(b.counters.values()) {
            counters.set_item(name, value)?;
        }
        d.set_item("counters", counters)?;
        Ok(d)
    }

    fn __len__(&self) -> usize {
        self.boards.len()
    }

    fn __repr__(&self) -> String {
        format!(
            "BoardHostCore(nodes={:?}, period_ns={}, fd={}, n_joints={})",
            self.node_ids(),
            self.period_ns,
            self.fd,
            self.n_joints
        )
    }
}
