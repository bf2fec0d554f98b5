//! One CAN bus as a single server with arbitration by identifier, in simulated time — the
//! native twin of `bus/can/bus_model.py` (`CanBusModel`, the reference implementation and
//! the test oracle: `tests/bus/test_native_wire.py` drives both with random traffic and
//! compares every delivery, report and counter).
//!
//! Semantics (the Python module's doc has the reasoning):
//! * frames are queued at their send time (integer ns); a frame queued before the current
//!   horizon is a *late arrival*: counted, and queued at the horizon instead;
//! * whenever the bus is free, the pending frame with the lowest id wins; ties go to the
//!   earlier queue time, then to insertion order; a frame on the wire is never preempted;
//! * `advance(h)` decides every frame that starts before `h` and reports the cycles that
//!   ended by `h`; a cycle `c` is `[c·T, (c+1)·T)` with `T` the cycle period;
//! * a frame is *late* when it ends after the end of the cycle it was queued in; a cycle
//!   with late frames (or frames still waiting when it is reported) is a deadline miss;
//! * the load of a cycle is the time the wire was busy in it over `T`.
//!
//! [`Wire`] is generic over the tag a frame carries: `WireModel` (Python) tags frames with
//! any Python object, the CAN endpoint with its own frame records.
use std::cmp::Ordering;
use std::collections::BinaryHeap;

use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyList, PyTuple};

use crate::can_timing::{self, TimingError};
use crate::errors;

/// A queued frame. `wire_ns`: its time on the wire; `seq`: insertion rank (the last
/// tie-break); `n_bytes` as given by the caller (an FD length < 0 pads to 0 bytes).
pub struct Pending<T> {
    pub id: i64,
    pub queued_ns: i64,
    pub seq: u64,
    pub n_bytes: i64,
    pub wire_ns: i64,
    pub tag: T,
}

/// Min-heap order by (queued, seq): the arrivals not yet admitted to arbitration.
struct ByArrival<T>(Pending<T>);
/// Min-heap order by (id, queued, seq): the frames competing for the bus.
struct ByPriority<T>(Pending<T>);

impl<T> ByArrival<T> {
    fn key(&self) -> (i64, u64) {
        (self.0.queued_ns, self.0.seq)
    }
}
impl<T> ByPriority<T> {
    fn key(&self) -> (i64, i64, u64) {
        (self.0.id, self.0.queued_ns, self.0.seq)
    }
}
macro_rules! min_heap_order {
    ($t:ident) => {
        impl<T> PartialEq for $t<T> {
            fn eq(&self, other: &Self) -> bool {
                self.key() == other.key()
            }
        }
        impl<T> Eq for $t<T> {}
        impl<T> PartialOrd for $t<T> {
            fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
                Some(self.cmp(other))
            }
        }
        impl<T> Ord for $t<T> {
            fn cmp(&self, other: &Self) -> Ordering {
                other.key().cmp(&self.key()) // reversed: BinaryHeap is a max-heap
            }
        }
    };
}
min_heap_order!(ByArrival);
min_heap_order!(ByPriority);

/// A frame's schedule: queued, start and end (delivery) of its transmission, ns; `late`:
/// it ended after the end of the cycle it was queued in.
pub struct Delivery<T> {
    pub tag: T,
    pub id: i64,
    pub n_bytes: i64,
    pub queued_ns: i64,
    pub start_ns: i64,
    pub end_ns: i64,
    pub late: bool,
}

/// One finished cycle `[start_ns, start_ns + T)`: busy ns, load (busy / T), frames queued
/// in it and how many of those were late (or still waiting) when it was reported.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CycleReport {
    pub cycle: i64,
    pub start_ns: i64,
    pub busy_ns: i64,
    pub load: f64,
    pub frames: i64,
    pub late_frames: i64,
}

/// One cycle's accumulators.
#[derive(Debug, Clone, Copy, Default)]
struct Acc {
    busy: i64,        // ns on the wire
    frames: i64,      // queued in the cycle
    late: i64,        // of those, finished after the cycle's end
    uncommitted: i64, // of those, not yet on the wire
}

/// Floor division (Python's `//`) by a positive divisor.
#[inline]
fn floor_div(a: i64, b: i64) -> i64 {
    a.div_euclid(b)
}

/// The wire model of one bus (see the module doc). All times are integer ns.
pub struct Wire<T> {
    pub fd: bool,
    pub nominal_bps: i64,
    pub data_bps: i64,
    /// Cycle period `T`, ns (> 0).
    pub period_ns: i64,
    pub keep_reports: bool,
    /// Every finished cycle, when `keep_reports`.
    pub reports: Vec<CycleReport>,
    /// The last finished cycle (None before the first).
    pub last: Option<CycleReport>,
    /// Frames queued, cumulative.
    pub frames: i64,
    /// Frames that ended after their cycle (or were still waiting at its end), cumulative.
    pub late_frames: i64,
    /// Cycles with at least one late frame, cumulative.
    pub deadline_misses: i64,
    /// Frames queued before the horizon (queued at the horizon instead), cumulative.
    pub late_arrivals: i64,
    /// Load of the last finished cycle, 0..1.
    pub bus_load: f64,
    /// Highest load of any finished cycle.
    pub bus_load_max: f64,
    /// Time on the wire of every frame decided, ns.
    pub busy_ns_total: i64,
    batch: Vec<Pending<T>>, // queued since the last advance, in queue order
    arrivals: BinaryHeap<ByArrival<T>>,
    ready: BinaryHeap<ByPriority<T>>,
    frame_ns: Vec<i64>, // wire time by data length (0..=8 classic, 0..=64 FD)
    seq: u64,
    free_ns: i64,         // the bus is idle from here on
    horizon: i64,         // everything that starts before this is decided
    next_final: i64,      // first cycle not yet reported
    acc: Vec<(i64, Acc)>, // by cycle; a handful at most (cycles not yet reported)
}

impl<T> Wire<T> {
    /// A bus at the given bit rates (bit/s) and cycle period (ns); errors on a bit rate
    /// ≤ 0 (as the first frame would in Python).
    pub fn new(
        fd: bool,
        nominal_bps: i64,
        data_bps: i64,
        period_ns: i64,
        keep_reports: bool,
    ) -> Result<Self, TimingError> {
        let frame_ns = can_timing::frame_time_table(fd, nominal_bps, data_bps)?;
        Ok(Wire {
            fd,
            nominal_bps,
            data_bps,
            period_ns,
            keep_reports,
            reports: Vec::new(),
            last: None,
            frames: 0,
            late_frames: 0,
            deadline_misses: 0,
            late_arrivals: 0,
            bus_load: 0.0,
            bus_load_max: 0.0,
            busy_ns_total: 0,
            batch: Vec::new(),
            arrivals: BinaryHeap::new(),
            ready: BinaryHeap::new(),
            frame_ns,
            seq: 0,
            free_ns: 0,
            horizon: 0,
            next_final: 0,
            acc: Vec::new(),
        })
    }

    /// Time on the wire of an `n_bytes` frame on this bus, ns.
    pub fn frame_time_ns(&self, n_bytes: i64) -> Result<i64, TimingError> {
        if n_bytes >= 0 && (n_bytes as usize) < self.frame_ns.len() {
            return Ok(self.frame_ns[n_bytes as usize]);
        }
        if self.fd && n_bytes < 0 {
            return Ok(self.frame_ns[0]); // as Python: pads up to the 0-byte FD frame
        }
        let n = u32::try_from(n_bytes).unwrap_or(u32::MAX);
        can_timing::frame_time_ns(n, self.fd, self.fd, self.nominal_bps, self.data_bps, true)
    }

    /// Frames queued and not yet on the wire.
    pub fn backlog(&self) -> usize {
        self.batch.len() + self.arrivals.len() + self.ready.len()
    }

    fn cycle(&mut self, c: i64) -> &mut Acc {
        let i = match self.acc.iter().position(|(k, _)| *k == c) {
            Some(i) => i,
            None => {
                self.acc.push((c, Acc::default()));
                self.acc.len() - 1
            }
        };
        &mut self.acc[i].1
    }

    /// Queue one frame for transmission at `t_ns` (the late-arrival count is taken before
    /// the length is checked, as in Python).
    pub fn queue(&mut self, t_ns: i64, id: i64, n_bytes: i64, tag: T) -> Result<(), TimingError> {
        let mut t = t_ns;
        if t < self.horizon {
            self.late_arrivals += 1;
            t = self.horizon;
        }
        let wire_ns = self.frame_time_ns(n_bytes)?;
        let seq = self.seq;
        self.batch.push(Pending {
            id,
            queued_ns: t,
            seq,
            n_bytes,
            wire_ns,
            tag,
        });
        self.seq = seq + 1;
        self.frames += 1;
        let acc = self.cycle(floor_div(t, self.period_ns));
        acc.frames += 1;
        acc.uncommitted += 1;
        Ok(())
    }

    /// Decide every frame that starts before `horizon_ns` (appended to `out` in
    /// transmission order); report the cycles that ended by then.
    pub fn advance(&mut self, horizon_ns: i64, out: &mut Vec<Delivery<T>>) {
        if horizon_ns <= self.horizon {
            return;
        }
        self.horizon = horizon_ns;
        let mut free = self.free_ns;
        if !self.batch.is_empty() {
            let t0 = self.batch[0].queued_ns;
            if self.arrivals.is_empty()
                && self.ready.is_empty()
                && t0 >= free
                && self.batch.iter().all(|p| p.queued_ns == t0)
            {
                self.advance_batch(horizon_ns, out);
                return;
            }
            self.spill();
        }
        loop {
            while self.arrivals.peek().is_some_and(|a| a.0.queued_ns <= free) {
                let p = self.arrivals.pop().expect("peeked").0;
                self.ready.push(ByPriority(p));
            }
            if self.ready.is_empty() {
                match self.arrivals.peek() {
                    None => break,
                    Some(a) => free = free.max(a.0.queued_ns),
                }
                while self.arrivals.peek().is_some_and(|a| a.0.queued_ns <= free) {
                    let p = self.arrivals.pop().expect("peeked").0;
                    self.ready.push(ByPriority(p));
                }
            }
            if free >= horizon_ns {
                break;
            }
            let p = self.ready.pop().expect("not empty").0;
            let d = self.commit(p, free);
            free = d.end_ns;
            out.push(d);
        }
        self.settle(horizon_ns, free);
    }

    /// `advance` when nothing else is pending and the whole batch was queued at one
    /// instant with the bus idle by then (the lockstep case): back to back by id.
    fn advance_batch(&mut self, horizon_ns: i64, out: &mut Vec<Delivery<T>>) {
        let mut batch = std::mem::take(&mut self.batch);
        if batch.len() > 1 {
            batch.sort_unstable_by_key(|p| (p.id, p.queued_ns, p.seq)); // unique keys
        }
        let mut free = batch[0].queued_ns;
        let mut rest = batch.drain(..);
        for p in rest.by_ref() {
            if free >= horizon_ns {
                // this one and the rest start at the horizon or later: undecided
                self.ready.push(ByPriority(p));
                break;
            }
            let d = self.commit(p, free);
            free = d.end_ns;
            out.push(d);
        }
        for p in rest {
            self.ready.push(ByPriority(p));
        }
        self.batch = batch; // empty: its allocation is reused
        self.settle(horizon_ns, free);
    }

    fn settle(&mut self, horizon_ns: i64, free_ns: i64) {
        self.free_ns = free_ns;
        if floor_div(horizon_ns, self.period_ns) > self.next_final {
            self.finalize(horizon_ns);
        }
    }

    fn spill(&mut self) {
        for p in self.batch.drain(..) {
            self.arrivals.push(ByArrival(p));
        }
    }

    /// Send everything queued and report every cycle up to the last frame's end.
    pub fn drain(&mut self, out: &mut Vec<Delivery<T>>) {
        self.spill();
        while self.backlog() > 0 {
            let first = self.arrivals.peek().map_or(0, |a| a.0.queued_ns);
            let nxt = self.free_ns.max(first);
            self.advance(nxt.max(self.horizon) + 1, out);
        }
        let end = self.free_ns.max(self.horizon);
        let t = self.period_ns;
        self.advance(-floor_div(-end, t) * t, out);
    }

    fn commit(&mut self, p: Pending<T>, start: i64) -> Delivery<T> {
        let t = self.period_ns;
        let wire = p.wire_ns;
        let end = start + wire;
        let c = floor_div(p.queued_ns, t);
        let late = end > (c + 1) * t;
        if c >= self.next_final {
            let acc = self.cycle(c);
            acc.uncommitted -= 1;
            acc.late += i64::from(late);
        }
        let k0 = floor_div(start, t);
        let k1 = floor_div(end - 1, t);
        if k0 == k1 {
            self.cycle(k0).busy += wire;
        } else {
            for k in k0..=k1 {
                let part = end.min((k + 1) * t) - start.max(k * t);
                self.cycle(k).busy += part;
            }
        }
        self.busy_ns_total += wire;
        Delivery {
            tag: p.tag,
            id: p.id,
            n_bytes: p.n_bytes,
            queued_ns: p.queued_ns,
            start_ns: start,
            end_ns: end,
            late,
        }
    }

    fn finalize(&mut self, horizon_ns: i64) {
        let t = self.period_ns;
        let last = floor_div(horizon_ns, t); // cycles < last have ended by the horizon
        while self.next_final < last {
            if self.acc.is_empty() && !self.keep_reports {
                // idle: skip to the end
                self.next_final = last;
                self.bus_load = 0.0;
                self.last = Some(CycleReport {
                    cycle: last - 1,
                    start_ns: (last - 1) * t,
                    busy_ns: 0,
                    load: 0.0,
                    frames: 0,
                    late_frames: 0,
                });
                break;
            }
            let c = self.next_final;
            let acc = match self.acc.iter().position(|(k, _)| *k == c) {
                Some(i) => self.acc.swap_remove(i).1,
                None => Acc::default(),
            };
            let late = acc.late + acc.uncommitted;
            self.late_frames += late;
            self.deadline_misses += i64::from(late > 0);
            let load = acc.busy as f64 / t as f64;
            self.bus_load = load;
            if load > self.bus_load_max {
                self.bus_load_max = load;
            }
            let report = CycleReport {
                cycle: c,
                start_ns: c * t,
                busy_ns: acc.busy,
                load,
                frames: acc.frames,
                late_frames: late,
            };
            self.last = Some(report);
            if self.keep_reports {
                self.reports.push(report);
            }
            self.next_final = c + 1;
        }
    }
}

/// The cycle period of `cycle_hz`, ns: Python's `round(1e9 / cycle_hz)` (ties to even).
pub fn period_ns(py: Python<'_>, cycle_hz: f64) -> PyResult<i64> {
    let p = (1e9 / cycle_hz).round_ties_even();
    if !(1.0..9.0e18).contains(&p) {
        return Err(errors::config_error(
            py,
            &format!("CAN cycle rate must give a period of at least 1 ns, got {cycle_hz} Hz"),
        ));
    }
    Ok(p as i64)
}

/// A `CycleReport` as the tuple `(cycle, start_ns, busy_ns, load, frames, late_frames)`
/// (equal to `bus.can.bus_model.CycleReport` with the same fields).
pub fn report_tuple<'py>(py: Python<'py>, r: &CycleReport) -> PyResult<Bound<'py, PyTuple>> {
    (
        r.cycle,
        r.start_ns,
        r.busy_ns,
        r.load,
        r.frames,
        r.late_frames,
    )
        .into_pyobject(py)
}

/// The wire-model counters as `CanBusModel.counters` gives them.
pub fn counters_dict<'py, T>(py: Python<'py>, w: &Wire<T>) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("frames", w.frames)?;
    d.set_item("late_frames", w.late_frames)?;
    d.set_item("deadline_misses", w.deadline_misses)?;
    d.set_item("late_arrivals", w.late_arrivals)?;
    d.set_item("bus_load", w.bus_load)?;
    d.set_item("bus_load_max", w.bus_load_max)?;
    d.set_item("backlog_frames", w.backlog())?;
    Ok(d)
}

/// `bus.can.bus_model.CanBusModel` natively: arbitration, wire time, bus load and lateness
/// of one bus, with any Python object as a frame's tag. Deliveries are tuples in the field
/// order of `bus.can.bus_model.Delivery` — `(tag, arbitration_id, n_bytes, queued_ns,
/// start_ns, end_ns, late)` — and cycle reports tuples in that of `CycleReport`.
#[pyclass(module = "hw_native", name = "WireModel")]
pub struct WireModel {
    wire: Wire<Py<PyAny>>,
    #[pyo3(get)]
    name: String,
    #[pyo3(get)]
    cycle_hz: f64,
}

impl WireModel {
    fn deliveries<'py>(
        py: Python<'py>,
        ds: Vec<Delivery<Py<PyAny>>>,
    ) -> PyResult<Bound<'py, PyList>> {
        let items = ds
            .into_iter()
            .map(|d| {
                (
                    d.tag,
                    d.id,
                    d.n_bytes,
                    d.queued_ns,
                    d.start_ns,
                    d.end_ns,
                    d.late,
                )
                    .into_pyobject(py)
            })
            .collect::<PyResult<Vec<_>>>()?;
        PyList::new(py, items)
    }
}

#[pymethods]
impl WireModel {
    #[new]
    #[pyo3(signature = (name, fd=true, nominal_bps=1_000_000, data_bps=5_000_000, cycle_hz=1000.0, keep_reports=false))]
    fn new(
        py: Python<'_>,
        name: String,
        fd: bool,
        nominal_bps: i64,
        data_bps: i64,
        cycle_hz: f64,
        keep_reports: bool,
    ) -> PyResult<Self> {
        let period = period_ns(py, cycle_hz)?;
        let wire =
            Wire::new(fd, nominal_bps, data_bps, period, keep_reports).map_err(|e| e.to_py(py))?;
        Ok(WireModel {
            wire,
            name,
            cycle_hz,
        })
    }

    /// The model of the bus `cfg` (a `bus.config.CanBusConfig`).
    #[classmethod]
    #[pyo3(signature = (cfg, keep_reports=false))]
    fn from_config(
        _cls: &Bound<'_, pyo3::types::PyType>,
        py: Python<'_>,
        cfg: &Bound<'_, PyAny>,
        keep_reports: bool,
    ) -> PyResult<Self> {
        WireModel::new(
            py,
            cfg.getattr("name")?.extract()?,
            cfg.getattr("fd")?.extract()?,
            cfg.getattr("arbitration_bitrate")?.extract()?,
            cfg.getattr("data_bitrate")?.extract()?,
            cfg.getattr("cycle_hz")?.extract()?,
            keep_reports,
        )
    }

    #[getter]
    fn fd(&self) -> bool {
        self.wire.fd
    }
    #[getter]
    fn nominal_bps(&self) -> i64 {
        self.wire.nominal_bps
    }
    #[getter]
    fn data_bps(&self) -> i64 {
        self.wire.data_bps
    }
    #[getter]
    fn period_ns(&self) -> i64 {
        self.wire.period_ns
    }
    #[getter]
    fn keep_reports(&self) -> bool {
        self.wire.keep_reports
    }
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
    /// Frames queued and not yet on the wire.
    #[getter]
    fn backlog(&self) -> usize {
        self.wire.backlog()
    }
    /// Every finished cycle (only with `keep_reports`), as tuples.
    #[getter]
    fn reports<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let items = self
            .wire
            .reports
            .iter()
            .map(|r| report_tuple(py, r))
            .collect::<PyResult<Vec<_>>>()?;
        PyList::new(py, items)
    }
    /// The last finished cycle as a tuple (None before the first).
    #[getter]
    fn last_report<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyTuple>>> {
        self.wire
            .last
            .as_ref()
            .map(|r| report_tuple(py, r))
            .transpose()
    }
    #[getter]
    fn counters<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        counters_dict(py, &self.wire)
    }

    /// Time on the wire of an `n_bytes` frame on this bus, ns (worst-case stuffing).
    fn frame_time_ns(&self, py: Python<'_>, n_bytes: i64) -> PyResult<i64> {
        self.wire.frame_time_ns(n_bytes).map_err(|e| e.to_py(py))
    }

    /// Queue one frame for transmission at `t_ns`.
    #[pyo3(signature = (t_ns, arbitration_id, n_bytes, tag=None))]
    fn queue(
        &mut self,
        py: Python<'_>,
        t_ns: i64,
        arbitration_id: i64,
        n_bytes: i64,
        tag: Option<Py<PyAny>>,
    ) -> PyResult<()> {
        let tag = tag.unwrap_or_else(|| py.None());
        self.wire
            .queue(t_ns, arbitration_id, n_bytes, tag)
            .map_err(|e| e.to_py(py))
    }

    /// Decide every frame that starts before `horizon_ns`; report finished cycles.
    /// Returns the decided frames in transmission order.
    fn advance<'py>(&mut self, py: Python<'py>, horizon_ns: i64) -> PyResult<Bound<'py, PyList>> {
        let mut out = Vec::new();
        self.wire.advance(horizon_ns, &mut out);
        Self::deliveries(py, out)
    }

    /// Send everything queued and report every cycle up to the last frame's end.
    fn drain<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let mut out = Vec::new();
        self.wire.drain(&mut out);
        Self::deliveries(py, out)
    }

    /// Queue `frames` (`CanFrame`s, any order; inserted in the canonical order
    /// `(t_ns, id, data)`), drain, return each frame's delivery time (ns) in the order given.
    fn schedule(&mut self, py: Python<'_>, frames: &Bound<'_, PyAny>) -> PyResult<Vec<i64>> {
        let mut rows: Vec<(i64, i64, Vec<u8>, usize)> = Vec::new();
        for (i, f) in frames.try_iter()?.enumerate() {
            let f = f?;
            let data = f
                .getattr("data")?
                .cast_into::<PyBytes>()?
                .as_bytes()
                .to_vec();
            rows.push((
                f.getattr("t_ns")?.extract()?,
                f.getattr("arbitration_id")?.extract()?,
                data,
                i,
            ));
        }
        rows.sort_by(|a, b| (a.0, a.1, &a.2).cmp(&(b.0, b.1, &b.2))); // stable, as sorted()
        let n = rows.len();
        for (t, id, data, i) in rows {
            let tag = (i as i64).into_pyobject(py)?.into_any().unbind();
            self.wire
                .queue(t, id, data.len() as i64, tag)
                .map_err(|e| e.to_py(py))?;
        }
        let mut out = Vec::new();
        self.wire.drain(&mut out);
        let mut ends = vec![0_i64; n];
        for d in out {
            let i: usize = d.tag.bind(py).extract()?;
            ends[i] = d.end_ns;
        }
        Ok(ends)
    }
}
