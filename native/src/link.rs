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

/// The draw stream of one link: `latency_ns + U{0..jitter_ns}` per message, or a loss.
pub struct Draws {
    latency_ns: i64,
    loss_probability: f64,
    draw_block: Py<PyAny>, // () -> (float64[n] uniforms in [0, 1), int64[n] jitter in ns)
    u: Vec<f64>,
    j: Vec<i64>,
    i: usize,
    /// Messages lost / delivered so far.
    pub lost: u64,
    pub delivered: u64,
}

impl Draws {
    pub fn new(latency_ns: i64, loss_probability: f64, draw_block: Py<PyAny>) -> Self {
        Draws {
            latency_ns,
            loss_probability,
            draw_block,
            u: Vec::new(),
            j: Vec::new(),
            i: 0,
            lost: 0,
            delivered: 0,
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

    /// Extra delay of the next message, ns; None if it is lost.
    #[inline]
    pub fn next_delay_ns(&mut self, py: Python<'_>) -> PyResult<Option<i64>> {
        if self.i >= self.u.len() {
            self.refill(py)?;
        }
        let (u, j) = (self.u[self.i], self.j[self.i]);
        self.i += 1;
        if u < self.loss_probability {
            self.lost += 1;
            return Ok(None);
        }
        self.delivered += 1;
        Ok(Some(self.latency_ns + j))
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
    fn new(latency_ns: i64, loss_probability: f64, draw_block: Py<PyAny>) -> Self {
        LinkDraws {
            draws: Draws::new(latency_ns, loss_probability, draw_block),
        }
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
}
