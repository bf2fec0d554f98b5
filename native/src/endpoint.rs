//! The per-frame core of `bus.can.endpoint.CanEndpoint` natively: everything after a bus
//! is drained (which stays in Python, on python-can's API or the memory bus's raw path).
//!
//! One `receive` call per tick:
//! 1. checks each drained message (a raw `(timestamp, id, data, fd)` record or a
//!    `can.Message`): not an 11-bit data frame, longer than the bus allows, or a timestamp
//!    out of range → *malformed*, counted once its send time is due (never dropped
//!    silently);
//! 2. moves every frame — own and received — sent before `t` into the wire model in the
//!    canonical order `(t_ns, id, k, data, role rank)` (`k`: the frame's rank among the
//!    same sender's frames of that time and id in this call; the sort only happens when
//!    two frames share a send time and an id, the only case where the order matters);
//! 3. advances the wire model to `t`; each frame of the other role, in wire order, takes
//!    the next draw of the PC link (a loss, a duplicate — two copies — and a hold-back are
//!    counted) and becomes usable at the first
//!    receiver tick ≥ `max(send + receiver period, wire end + link delay)`;
//! 4. returns the frames usable at `t`, sorted by canonical key, as `CanFrame(id, data,
//!    send t_ns, fd)` (the class given at construction, called positionally).
//!
//! One `send` call per tick puts the frames on the bus through the sink given at
//! construction — one call with a list of raw records (`MemoryCanBus.send_frames`), or one
//! call per frame `(id, data, fd, timestamp_s)` — and keeps them as this endpoint's own.
//!
//! `bus/can/endpoint.py`'s reference path (`CanEndpoint(..., native=False)`) is the oracle:
//! `tests/bus/test_native_wire.py` runs both on random traffic, tick by tick.
use std::cmp::Ordering;

use pyo3::intern;
use pyo3::prelude::*;
use pyo3::types::{PyByteArray, PyBytes, PyDict, PyFloat, PyList, PyTuple};

use crate::errors;
use crate::link::{Draws, LinkParams, Outcome};
use crate::wire::{self, Delivery, Wire};

/// Largest |send time| accepted, ns (≈146 years): beyond it a timestamp is malformed.
const T_LIMIT: f64 = 4.611_686_018_427_388e18; // 2^62
const MAX_STD_ID: i64 = 0x7FF;

/// A frame sent or received and not yet in the wire model: send time (ns), id, data, fd.
struct Pend {
    t: i64,
    aid: i64,
    data: Py<PyBytes>,
    fd: bool,
}

/// A frame with its canonical key `(t, aid, k, data, rank)` and its fd flag.
struct Entry {
    t: i64,
    aid: i64,
    k: u32,
    rank: u8,
    fd: bool,
    data: Py<PyBytes>,
}

/// Canonical order: `(t, aid, k, data, rank)`, then fd (Python's tuple order).
fn cmp_entry(py: Python<'_>, a: &Entry, b: &Entry) -> Ordering {
    (a.t, a.aid, a.k)
        .cmp(&(b.t, b.aid, b.k))
        .then_with(|| a.data.as_bytes(py).cmp(b.data.as_bytes(py)))
        .then(a.rank.cmp(&b.rank))
        .then(a.fd.cmp(&b.fd))
}

/// Move the frames sent before `t_ns` from `frames` to `keyed` (in their order), with `k`
/// the rank among the due frames of the same `(t, id)`. Returns how many were moved.
fn take_due(
    frames: &mut Vec<Pend>,
    t_ns: i64,
    rank: u8,
    theirs: bool,
    keyed: &mut Vec<(Entry, bool)>,
    order: &mut Vec<(i64, i64, usize)>,
) -> usize {
    let start = keyed.len();
    keyed.extend(frames.extract_if(.., |f| f.t < t_ns).map(|f| {
        let e = Entry {
            t: f.t,
            aid: f.aid,
            k: 0,
            rank,
            fd: f.fd,
            data: f.data,
        };
        (e, theirs)
    }));
    let n = keyed.len() - start;
    if n > 1 {
        // k > 0 only where a (t, id) repeats: sort (t, id, due index), number each run
        order.clear();
        order.extend(
            keyed[start..]
                .iter()
                .enumerate()
                .map(|(j, (e, _))| (e.t, e.aid, j)),
        );
        order.sort_unstable();
        let mut run = 0u32;
        for w in 1..order.len() {
            let same = (order[w - 1].0, order[w - 1].1) == (order[w].0, order[w].1);
            run = if same { run + 1 } else { 0 };
            if run > 0 {
                keyed[start + order[w].2].0.k = run;
            }
        }
    }
    n
}

/// `bytes(obj)`: the object itself for exact bytes, a copy for a bytearray, else the
/// builtin conversion.
fn to_bytes<'py>(obj: Bound<'py, PyAny>) -> PyResult<Bound<'py, PyBytes>> {
    let py = obj.py();
    if obj.is_exact_instance_of::<PyBytes>() {
        return Ok(obj.cast_into::<PyBytes>()?);
    }
    if let Ok(ba) = obj.cast::<PyByteArray>() {
        return Ok(PyBytes::new(py, &ba.to_vec()));
    }
    let b = py.get_type::<PyBytes>().call1((obj,))?;
    Ok(b.cast_into::<PyBytes>()?)
}

/// `f"0x{aid:03X}"` as Python formats it (a negative id keeps its sign).
fn hex03(aid: i64) -> String {
    if aid < 0 {
        format!("0x-{:02X}", aid.unsigned_abs())
    } else {
        format!("0x{aid:03X}")
    }
}

/// The native core of one `CanEndpoint` (see the module doc). Times are integer ns.
///
/// Invariants: `own`/`rx` hold only frames not yet in the wire model; `usable` holds the
/// delivered frames with the tick they become usable at (a multiple of the receiver
/// period), in no particular order (the output is sorted by canonical key);
/// every received message ends up delivered, lost, malformed or pending (`pending`).
#[pyclass(module = "hw_native", name = "EndpointCore")]
pub struct EndpointCore {
    wire: Wire<Option<Entry>>,
    draws: Draws,
    own: Vec<Pend>,
    rx: Vec<Pend>,
    bad: Vec<i64>, // send times of malformed messages, counted once due
    usable: Vec<(i64, Entry)>,
    own_rank: u8,
    rx_rank: u8,
    period: i64,
    sim_timestamps: bool,
    fd: bool,
    max_len: usize,
    bus_name: String,
    frame_cls: Py<PyAny>,
    sink: Py<PyAny>,
    sink_batch: bool,
    frames_sent: i64,
    frames_received: i64,
    frames_delivered: i64,
    frames_lost: i64,
    frames_duplicated: i64,
    frames_reordered: i64,
    malformed: i64,
    // scratch, kept to avoid allocations per tick
    keyed: Vec<(Entry, bool)>,
    out: Vec<Entry>,
    deliveries: Vec<Delivery<Option<Entry>>>,
    order: Vec<(i64, i64, usize)>,
    pairs: Vec<i128>,
}

impl EndpointCore {
    /// The send time of a message stamped `ts` seconds, ns: the stamp itself where stamps
    /// are simulated time, else the previous tick; None if out of range (malformed).
    #[inline]
    fn send_time(&self, ts: f64, t_ns: i64) -> Option<i64> {
        if self.sim_timestamps && ts.is_finite() {
            let v = (ts * 1e9).round_ties_even();
            if v.abs() < T_LIMIT {
                Some(v as i64)
            } else {
                None
            }
        } else {
            Some(t_ns - self.period)
        }
    }

    /// Check and keep one raw record `(timestamp, id, data, fd)`.
    fn ingest_raw(&mut self, rec: &Bound<'_, PyTuple>, t_ns: i64) -> PyResult<()> {
        let fallback = t_ns - self.period;
        if rec.len() != 4 {
            self.bad.push(fallback);
            return Ok(());
        }
        let Ok(ts) = rec.get_item(0)?.extract::<f64>() else {
            self.bad.push(fallback);
            return Ok(());
        };
        let Some(t) = self.send_time(ts, t_ns) else {
            self.bad.push(fallback);
            return Ok(());
        };
        let aid = rec.get_item(1)?.extract::<i64>().ok();
        let data = to_bytes(rec.get_item(2)?).ok();
        let fd = rec.get_item(3)?.is_truthy()?;
        match (aid, data) {
            (Some(aid), Some(data))
                if data.as_bytes().len() <= self.max_len && (0..=MAX_STD_ID).contains(&aid) =>
            {
                self.rx.push(Pend {
                    t,
                    aid,
                    data: data.unbind(),
                    fd,
                });
            }
            _ => self.bad.push(t),
        }
        Ok(())
    }

    /// Check and keep one `can.Message`.
    fn ingest_message(&mut self, msg: &Bound<'_, PyAny>, t_ns: i64) -> PyResult<()> {
        let py = msg.py();
        let fallback = t_ns - self.period;
        let Ok(ts) = msg.getattr(intern!(py, "timestamp"))?.extract::<f64>() else {
            self.bad.push(fallback);
            return Ok(());
        };
        let Some(t) = self.send_time(ts, t_ns) else {
            self.bad.push(fallback);
            return Ok(());
        };
        let data = to_bytes(msg.getattr(intern!(py, "data"))?).ok();
        let aid = msg
            .getattr(intern!(py, "arbitration_id"))?
            .extract::<i64>()
            .ok();
        let not_data = msg.getattr(intern!(py, "is_extended_id"))?.is_truthy()?
            || msg.getattr(intern!(py, "is_error_frame"))?.is_truthy()?
            || msg.getattr(intern!(py, "is_remote_frame"))?.is_truthy()?;
        match (aid, data) {
            (Some(aid), Some(data))
                if !not_data
                    && data.as_bytes().len() <= self.max_len
                    && (0..=MAX_STD_ID).contains(&aid) =>
            {
                let fd = msg.getattr(intern!(py, "is_fd"))?.is_truthy()?;
                self.rx.push(Pend {
                    t,
                    aid,
                    data: data.unbind(),
                    fd,
                });
            }
            _ => self.bad.push(t),
        }
        Ok(())
    }

    /// Move the frames sent before `t_ns` into the wire model, in canonical order.
    fn queue_due(&mut self, py: Python<'_>, t_ns: i64) -> PyResult<()> {
        let mut keyed = std::mem::take(&mut self.keyed);
        keyed.clear();
        take_due(
            &mut self.own,
            t_ns,
            self.own_rank,
            false,
            &mut keyed,
            &mut self.order,
        );
        let n = take_due(
            &mut self.rx,
            t_ns,
            self.rx_rank,
            true,
            &mut keyed,
            &mut self.order,
        );
        self.frames_received += n as i64;
        if !self.bad.is_empty() {
            let before = self.bad.len();
            self.bad.retain(|&t| t >= t_ns);
            self.malformed += (before - self.bad.len()) as i64;
        }
        // The schedule depends on the insertion order only where two frames share an id
        // and a send time (the model's tie-break): sort only then. The pair is Python's
        // `(t << 11) | id`, collisions included.
        if keyed.len() > 1 {
            self.pairs.clear();
            self.pairs.extend(
                keyed
                    .iter()
                    .map(|(e, _)| (i128::from(e.t) << 11) | i128::from(e.aid)),
            );
            self.pairs.sort_unstable();
            if self.pairs.windows(2).any(|w| w[0] == w[1]) {
                keyed.sort_by(|a, b| cmp_entry(py, &a.0, &b.0));
            }
        }
        let mut result = Ok(());
        for (e, theirs) in keyed.drain(..) {
            if result.is_err() {
                continue;
            }
            let (t, aid, n) = (e.t, e.aid, e.data.as_bytes(py).len() as i64);
            let tag = if theirs { Some(e) } else { None };
            result = self.wire.queue(t, aid, n, tag).map_err(|err| err.to_py(py));
        }
        self.keyed = keyed;
        result
    }

    /// Advance the wire to `t_ns`; put the other role's deliveries through the link into
    /// their usable-at buckets.
    fn deliver(&mut self, py: Python<'_>, t_ns: i64) -> PyResult<()> {
        let mut ds = std::mem::take(&mut self.deliveries);
        ds.clear();
        self.wire.advance(t_ns, &mut ds);
        let p = self.period;
        let mut result = Ok(());
        for d in ds.drain(..) {
            let Some(e) = d.tag else { continue }; // this endpoint's own frame
            if result.is_err() {
                continue;
            }
            match self.draws.next_delivery(py) {
                Err(err) => result = Err(err),
                Ok((Outcome::Lost, _)) => self.frames_lost += 1,
                Ok((outcome, delay)) => {
                    let mut ready = e.t + p; // max(send + receiver period, end + delay)
                    if d.end_ns + delay > ready {
                        ready = d.end_ns + delay;
                    }
                    let at = -(-ready).div_euclid(p) * p; // the first receiver tick ≥ ready
                    match outcome {
                        Outcome::Twice => {
                            self.frames_duplicated += 1;
                            let copy = Entry {
                                data: e.data.clone_ref(py),
                                ..e
                            };
                            self.usable.push((at, copy));
                        }
                        Outcome::Held => self.frames_reordered += 1,
                        _ => {}
                    }
                    self.usable.push((at, e));
                }
            }
        }
        self.deliveries = ds;
        result
    }
}

#[pymethods]
impl EndpointCore {
    /// `role_rank`: this endpoint's rank in the canonical order (0 boards, 1 PC; the other
    /// role gets the other); `sink`: `sink(records)` when `sink_batch` (a list of raw
    /// `(timestamp_s, id, data, fd)` records), else `sink(id, data, fd, timestamp_s)` per
    /// frame; `draw_block`: the link's numpy draws (`LinkModel.draw_block`); `frame_cls`:
    /// the class of the returned frames, called as `frame_cls(id, data, t_ns, fd)`.
    #[new]
    #[pyo3(signature = (*, bus_name, fd, nominal_bps, data_bps, cycle_hz, role_rank, rx_period_ns, sim_timestamps, latency_ns, loss_probability, duplicate_probability, reorder_probability, reorder_delay_ns, draw_block, frame_cls, sink, sink_batch, keep_reports=false))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        bus_name: String,
        fd: bool,
        nominal_bps: i64,
        data_bps: i64,
        cycle_hz: f64,
        role_rank: u8,
        rx_period_ns: i64,
        sim_timestamps: bool,
        latency_ns: i64,
        loss_probability: f64,
        duplicate_probability: f64,
        reorder_probability: f64,
        reorder_delay_ns: i64,
        draw_block: Py<PyAny>,
        frame_cls: Py<PyAny>,
        sink: Py<PyAny>,
        sink_batch: bool,
        keep_reports: bool,
    ) -> PyResult<Self> {
        if role_rank > 1 {
            return Err(errors::config_error(
                py,
                &format!("role rank must be 0 or 1, got {role_rank}"),
            ));
        }
        if rx_period_ns <= 0 {
            return Err(errors::config_error(
                py,
                &format!("receiver tick period must be positive, got {rx_period_ns} ns"),
            ));
        }
        let period_ns = wire::period_ns(py, cycle_hz)?;
        let wire = Wire::new(fd, nominal_bps, data_bps, period_ns, keep_reports)
            .map_err(|e| e.to_py(py))?;
        Ok(EndpointCore {
            wire,
            draws: Draws::new(
                LinkParams {
                    latency_ns,
                    loss_probability,
                    duplicate_probability,
                    reorder_probability,
                    reorder_delay_ns,
                },
                draw_block,
            ),
            own: Vec::new(),
            rx: Vec::new(),
            bad: Vec::new(),
            usable: Vec::new(),
            own_rank: role_rank,
            rx_rank: 1 - role_rank,
            period: rx_period_ns,
            sim_timestamps,
            fd,
            max_len: if fd { 64 } else { 8 },
            bus_name,
            frame_cls,
            sink,
            sink_batch,
            frames_sent: 0,
            frames_received: 0,
            frames_delivered: 0,
            frames_lost: 0,
            frames_duplicated: 0,
            frames_reordered: 0,
            malformed: 0,
            keyed: Vec::new(),
            out: Vec::new(),
            deliveries: Vec::new(),
            order: Vec::new(),
            pairs: Vec::new(),
        })
    }

    /// Put `frames` (objects with `arbitration_id` and `data`) on the bus at `t_ns` and
    /// keep them as own frames. A frame longer than the bus allows raises
    /// `FrameLengthError` after the frames before it were sent.
    fn send(&mut self, py: Python<'_>, frames: &Bound<'_, PyAny>, t_ns: i64) -> PyResult<()> {
        let ts = PyFloat::new(py, t_ns as f64 / 1e9); // one object for every record
        let fd = self.fd;
        let sink = self.sink.bind(py).clone();
        let mut records: Vec<Bound<'_, PyTuple>> = Vec::new();
        let mut staged: Vec<Pend> = Vec::new();
        let mut failure: Option<PyErr> = None;
        for f in frames.try_iter()? {
            let f = f?;
            let data = to_bytes(f.getattr(intern!(py, "data"))?)?;
            let aid_obj = f.getattr(intern!(py, "arbitration_id"))?;
            let n = data.as_bytes().len();
            if n > self.max_len {
                let aid: i64 = aid_obj.extract()?;
                let kind = if fd { "CAN FD" } else { "classic CAN" };
                failure = Some(errors::frame_length_error(
                    py,
                    &format!(
                        "bus {}: {n}-byte frame {} exceeds the {} bytes of {kind}",
                        self.bus_name,
                        hex03(aid),
                        self.max_len
                    ),
                ));
                break;
            }
            let aid: i64 = aid_obj.extract()?;
            if self.sink_batch {
                records.push((&ts, aid, &data, fd).into_pyobject(py)?);
                staged.push(Pend {
                    t: t_ns,
                    aid,
                    data: data.unbind(),
                    fd,
                });
            } else {
                sink.call1((aid, &data, fd, &ts))?;
                self.own.push(Pend {
                    t: t_ns,
                    aid,
                    data: data.unbind(),
                    fd,
                });
                self.frames_sent += 1;
            }
        }
        if !records.is_empty() {
            sink.call1((PyList::new(py, records)?,))?;
            self.frames_sent += staged.len() as i64;
            self.own.append(&mut staged);
        }
        match failure {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }

    /// The frames of the other role usable at tick `t_ns`, given the messages drained from
    /// the bus since the last call (raw records or `can.Message`s, in arrival order).
    fn receive<'py>(
        &mut self,
        py: Python<'py>,
        t_ns: i64,
        msgs: &Bound<'py, PyList>,
    ) -> PyResult<Bound<'py, PyTuple>> {
        for m in msgs.iter() {
            match m.cast::<PyTuple>() {
                Ok(rec) => self.ingest_raw(rec, t_ns)?,
                Err(_) => self.ingest_message(&m, t_ns)?,
            }
        }
        if !self.own.is_empty() || !self.rx.is_empty() || !self.bad.is_empty() {
            self.queue_due(py, t_ns)?;
        }
        self.deliver(py, t_ns)?;
        if !self.usable.iter().any(|(at, _)| *at <= t_ns) {
            return Ok(PyTuple::empty(py));
        }
        let mut out = std::mem::take(&mut self.out);
        out.clear();
        out.extend(
            self.usable
                .extract_if(.., |(at, _)| *at <= t_ns)
                .map(|(_, e)| e),
        );
        if out.len() > 1 {
            out.sort_by(|a, b| cmp_entry(py, a, b)); // stable: equal keys are equal frames
        }
        self.frames_delivered += out.len() as i64;
        let cls = self.frame_cls.bind(py);
        let items = out
            .drain(..)
            .map(|e| cls.call1((e.aid, e.data, e.t, e.fd)))
            .collect::<PyResult<Vec<_>>>();
        self.out = out;
        PyTuple::new(py, items?)
    }

    /// Frames of the other role received or on the wire and not yet usable.
    #[getter]
    fn pending(&self) -> usize {
        self.rx.len() + self.usable.len()
    }

    /// `(frames_sent, frames_received, frames_delivered, frames_lost, frames_duplicated,
    /// frames_reordered, late_frames,
    /// deadline_misses, bus_load, bus_load_max, malformed, late_arrivals, backlog_frames)`:
    /// `CanEndpoint.COUNTERS`' values.
    fn counter_values<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        let w = &self.wire;
        let ints = [
            self.frames_sent,
            self.frames_received,
            self.frames_delivered,
            self.frames_lost,
            self.frames_duplicated,
            self.frames_reordered,
            w.late_frames,
            w.deadline_misses,
        ];
        let mut items: Vec<Bound<'py, PyAny>> = Vec::with_capacity(13);
        for v in ints {
            items.push(v.into_pyobject(py)?.into_any());
        }
        items.push(PyFloat::new(py, w.bus_load).into_any());
        items.push(PyFloat::new(py, w.bus_load_max).into_any());
        items.push(self.malformed.into_pyobject(py)?.into_any());
        items.push(w.late_arrivals.into_pyobject(py)?.into_any());
        items.push(w.backlog().into_pyobject(py)?.into_any());
        PyTuple::new(py, items)
    }

    #[getter]
    fn frames_sent(&self) -> i64 {
        self.frames_sent
    }
    #[getter]
    fn frames_received(&self) -> i64 {
        self.frames_received
    }
    #[getter]
    fn frames_delivered(&self) -> i64 {
        self.frames_delivered
    }
    #[getter]
    fn frames_lost(&self) -> i64 {
        self.frames_lost
    }
    #[getter]
    fn frames_duplicated(&self) -> i64 {
        self.frames_duplicated
    }
    #[getter]
    fn frames_reordered(&self) -> i64 {
        self.frames_reordered
    }
    #[getter]
    fn malformed(&self) -> i64 {
        self.malformed
    }

    // ---- the wire model's view (read-only: the endpoint feeds it)

    /// Frames queued on the wire model, cumulative.
    #[getter]
    fn frames(&self) -> i64 {
        self.wire.frames
    }
    #[getter]
    fn late_frames(&self) -> i64 {
        self.wire.late_frames
    }
    #[getter]
    fn deadline_misses(&self) -> i64 {
        self.wire.deadline_misses
    }
    #[getter]
    fn late_arrivals(&self) -> i64 {
        self.wire.late_arrivals
    }
    #[getter]
    fn bus_load(&self) -> f64 {
        self.wire.bus_load
    }
    #[getter]
    fn bus_load_max(&self) -> f64 {
        self.wire.bus_load_max
    }
    #[getter]
    fn busy_ns_total(&self) -> i64 {
        self.wire.busy_ns_total
    }
    #[getter]
    fn backlog(&self) -> usize {
        self.wire.backlog()
    }
    #[getter]
    fn period_ns(&self) -> i64 {
        self.wire.period_ns
    }
    #[getter]
    fn reports<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let items = self
            .wire
            .reports
            .iter()
            .map(|r| wire::report_tuple(py, r))
            .collect::<PyResult<Vec<_>>>()?;
        PyList::new(py, items)
    }
    #[getter]
    fn last_report<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyTuple>>> {
        self.wire
            .last
            .as_ref()
            .map(|r| wire::report_tuple(py, r))
            .transpose()
    }
    /// The wire model's counters, as `CanBusModel.counters`.
    #[getter]
    fn counters<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        wire::counters_dict(py, &self.wire)
    }
    fn frame_time_ns(&self, py: Python<'_>, n_bytes: i64) -> PyResult<i64> {
        self.wire.frame_time_ns(n_bytes).map_err(|e| e.to_py(py))
    }
}
