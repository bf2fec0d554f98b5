//! A one-way link's seeded draws natively — the consumer side of `bus/link.py`
//! (`LinkModel`, the reference).
//!
//! The random numbers stay numpy's: a block is `LinkModel.draw_block()` — `rng.random(1024)`
//! then `rng.integers(0, jitter_ns, 1024, endpoint=True)`, exactly `LinkModel._refill`'s
//! calls — fetched from Python when the previous block is used up, so message `i` through
//! the link gets entry `i` of the very stream the Python model draws, however calls are
//! batched. Two draws per message, whatever the outcome (a loss never shifts the jitter of
//! the messages after it).
use numpy::PyReadonlyArray1;
use pyo3::prelude::*;

/// What happens to one message (`bus/link.py`'s `LOST`, `ONCE`, `TWICE`, `HELD`).
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub enum Outcome {
    Lost = 0,
    Once = 1,
    Twice = 2,
    Held = 3,
}

impl Outcome {
    /// Copies delivered.
    pub fn copies(self) -> usize {
        match self {
            Outcome::Lost => 0,
            Outcome::Once | Outcome::Held => 1,
            Outcome::Twice => 2,
        }
    }
}

/// The parameters of one link, ns and probabilities (`LinkConfig`).
#[derive(Clone, Copy, Debug)]
pub struct LinkParams {
    pub latency_ns: i64,
    pub loss_probability: f64,
    pub duplicate_probability: f64,
    pub reorder_probability: f64,
    pub reorder_delay_ns: i64,
}

/// The draw stream of one link: per message `latency_ns + U{0..jitter_ns}` and an outcome
/// picked by the uniform's range (`bus/link.py`'s module doc).
pub struct Draws {
    latency_ns: i64,
    loss_below: f64,
    dup_below: f64,
    reorder_below: f64,
    reorder_delay_ns: i64,
    draw_block: Py<PyAny>, // () -> (float64[n] uniforms in [0, 1), int64[n] jitter in ns)
    u: Vec<f64>,
    j: Vec<i64>,
    i: usize,
    /// Messages lost / delivered (once or more) / duplicated / held back so far.
    pub lost: u64,
    pub delivered: u64,
    pub duplicated: u64,
    pub reordered: u64,
}

impl Draws {
    pub fn new(p: LinkParams, draw_block: Py<PyAny>) -> Self {
        // the thresholds summed as Python sums them, so the ranges are bit-identical
        let dup_below = p.loss_probability + p.duplicate_probability;
        Draws {
            latency_ns: p.latency_ns,
            loss_below: p.loss_probability,
            dup_below,
            reorder_below: dup_below + p.reorder_probability,
            reorder_delay_ns: p.reorder_delay_ns,
            draw_block,
            u: Vec::new(),
            j: Vec::new(),
            i: 0,
            lost: 0,
            delivered: 0,
            duplicated: 0,
            reordered: 0,
        }
    }

    fn refill(&mut self, py: Python<'_>) -> PyResult<()> {
        let block = self.draw_block.bind(py).call0()?;
        let (u, j): (PyReadonlyArray1<'_, f64>, PyReadonlyArray1<'_, i64>) = block.extract()?;
        let (u, j) = (u.as_array(), j.as_array());
        if u.is_empty() || u.len() != j.len() {
            return Err(pyo3::exceptions::PyValueError::new_err(format!(
                "a link's draw block must be two non-empty arrays of one length, got {} and {}",
                u.len(),
                j.len()
            )));
        }
        self.u.clear();
        self.u.extend(u.iter().copied());
        self.j.clear();
        self.j.extend(j.iter().copied());
        self.i = 0;
        Ok(())
    }

    /// Outcome and extra delay (ns; 0 if lost) of the next message.
    #[inline]
    pub fn next_delivery(&mut self, py: Python<'_>) -> PyResult<(Outcome, i64)> {
        if self.i >= self.u.len() {
            self.refill(py)?;
        }
        let (u, j) = (self.u[self.i], self.j[self.i]);
        self.i += 1;
        if u < self.loss_below {
            self.lost += 1;
            return Ok((Outcome::Lost, 0));
        }
        self.delivered += 1;
        let delay = self.latency_ns + j;
        if u < self.dup_below {
            self.duplicated += 1;
            return Ok((Outcome::Twice, delay));
        }
        if u < self.reorder_below {
            self.reordered += 1;
            return Ok((Outcome::Held, delay + self.reorder_delay_ns));
        }
        Ok((Outcome::Once, delay))
    }

    /// Extra delay of the next message, ns; None if it is lost.
    #[inline]
    pub fn next_delay_ns(&mut self, py: Python<'_>) -> PyResult<Option<i64>> {
        let (outcome, delay) = self.next_delivery(py)?;
        Ok(if outcome == Outcome::Lost {
            None
        } else {
            Some(delay)
        })
    }
}

/// `LinkModel.next_delay_ns` natively over a Python draw source (for tests and tools:
/// the CAN endpoint embeds the same stream).
#[pyclass(module = "hw_native", name = "LinkDraws")]
pub struct LinkDraws {
    draws: Draws,
}

#[pymethods]
impl LinkDraws {
    /// `draw_block`: a callable returning the next `(uniforms, jitter_ns)` block, e.g.
    /// `LinkModel.draw_block`.
    #[new]
    #[pyo3(signature = (latency_ns, loss_probability, draw_block, duplicate_probability=0.0, reorder_probability=0.0, reorder_delay_ns=0))]
    fn new(
        latency_ns: i64,
        loss_probability: f64,
        draw_block: Py<PyAny>,
        duplicate_probability: f64,
        reorder_probability: f64,
        reorder_delay_ns: i64,
    ) -> Self {
        let p = LinkParams {
            latency_ns,
            loss_probability,
            duplicate_probability,
            reorder_probability,
            reorder_delay_ns,
        };
        LinkDraws {
            draws: Draws::new(p, draw_block),
        }
    }

    /// `(outcome, delay_ns)` of the next message: outcome 0 lost, 1 once, 2 twice, 3 held
    /// back (`LinkModel.next_delivery`).
    fn next_delivery(&mut self, py: Python<'_>) -> PyResult<(u8, i64)> {
        let (outcome, delay) = self.draws.next_delivery(py)?;
        Ok((outcome as u8, delay))
    }

    /// Extra delay of the next message, ns; None if lost.
    fn next_delay_ns(&mut self, py: Python<'_>) -> PyResult<Option<i64>> {
        self.draws.next_delay_ns(py)
    }

    /// `next_delay_ns()` for the next `n` messages.
    fn delays_ns(&mut self, py: Python<'_>, n: usize) -> PyResult<Vec<Option<i64>>> {
        (0..n).map(|_| self.draws.next_delay_ns(py)).collect()
    }

    #[getter]
    fn lost(&self) -> u64 {
        self.draws.lost
    }

    #[getter]
    fn delivered(&self) -> u64 {
        self.draws.delivered
    }

    #[getter]
    fn duplicated(&self) -> u64 {
        self.draws.duplicated
    }

    #[getter]
    fn reordered(&self) -> u64 {
        self.draws.reordered
    }
}
