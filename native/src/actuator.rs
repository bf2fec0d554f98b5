//! The plant's actuator electrics and rotor mechanics at native speed.
//!
//! `ActuatorArrayCore` is `plant.actuator_array.ActuatorArray` (the Python/numpy reference,
//! the test oracle) operation for operation: the same IEEE-754 double operations in the same
//! order, element by element, so that every state it writes is bit-identical to the
//! reference's. Rust never contracts `a * b + c` into an FMA and has no fast-math, so each
//! line below is one numpy ufunc pass of the reference, in the reference's order.
//!
//! The model (ARCHITECTURE.md §6; the scalar `plant.actuator.ActuatorModel` documents it):
//!
//! * PWM saturation: `v = max(min(v_cmd, V_s), -V_s)`, held over a tick;
//! * armature `L di/dt = v - R i - k_e N θ̇`, exact over a substep with `θ̇` frozen:
//!   `i_ss = v/R - (k_e N / R) θ̇`, `i1 = i_ss + (i0 - i_ss) e^{-a}`,
//!   `ī = i_ss + (i0 - i_ss) (1 - e^{-a})/a` (`a = R dt / L`), both clamped at `±I_lim`;
//! * rotor, backward Euler on `θ̇`: `A w + dt φ(w) = B` with `A = J_m N² + dt τ_v`,
//!   `B = J_m N² θ̇0 + dt (k_t N ī - τ_s)`, `φ(w) = (τ_co + τ_st e^{-(w/v_s)²}) tanh(w/ε)`;
//!   then `θ ← θ + dt w` (semi-implicit Euler);
//! * series spring `τ_s = k_s (θ - q) + d_s (θ̇ - q̇)`.
//!
//! Units: V, A, N·m, rad, rad/s (output side, after the harmonic drive), s.
//!
//! Transcendental functions: numpy's `tanh` for float64 is its own SIMD kernel on AVX2/AVX-512
//! machines (it differs from glibc's `tanh` in the last bit for ~30 % of arguments, measured),
//! and its `arctanh` and `exp` may be SVML kernels on AVX-512 machines. So the core does not
//! call libm: it calls the very float64 inner loops of `numpy.tanh`, `numpy.arctanh` and
//! `numpy.exp` (looked up in the ufuncs' loop tables once, at construction), on whole arrays
//! as the reference does. Those kernels are element-wise (a lane's result does not depend on
//! its neighbours or the array length: tested), so the results are the reference's.
//!
//! `np.minimum`/`np.maximum` propagate NaN (a NaN in either argument gives NaN); `min`/`max`
//! below do the same. They differ from numpy's SIMD kernels only in which zero they return
//! for `min(+0, -0)`, a tie the model never produces (every clamped quantity is `>= +0` or
//! compared against a non-zero bound).
use std::os::raw::{c_char, c_void};

use numpy::npyffi::objects::PyUFuncObject;
use numpy::npyffi::types::{npy_intp, NPY_TYPES};
use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray1, PyReadwriteArray1, PyUntypedArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// Newton iterations at most (the reference's `_MAX_NEWTON`).
const MAX_NEWTON: usize = 60;
/// The largest `|b|/c` below 1 (the reference's `_R_MAX`): `atanh` stays finite.
const R_MAX: f64 = 1.0 - 1.0 / 9_007_199_254_740_992.0; // 1 - 2^-53

type LoopFn = unsafe extern "C" fn(*mut *mut c_char, *mut npy_intp, *mut npy_intp, *mut c_void);

/// One float64 -> float64 inner loop of a numpy ufunc, called directly.
pub(crate) struct NumpyUnaryLoop {
    func: LoopFn,
    data: *mut c_void,
    /// keeps the ufunc (and so its loop table) alive
    _ufunc: Py<PyAny>,
}

// The loop pointer and its data are immutable, process-wide numpy statics; calls hold the GIL.
unsafe impl Send for NumpyUnaryLoop {}
unsafe impl Sync for NumpyUnaryLoop {}

impl NumpyUnaryLoop {
    /// The `d->d` loop of `numpy.<name>`.
    pub(crate) fn new(py: Python<'_>, name: &str) -> PyResult<Self> {
        let numpy = py.import("numpy")?;
        let ufunc = numpy.getattr(name)?;
        if !ufunc.is_instance(&numpy.getattr("ufunc")?)? {
            return Err(PyTypeError::new_err(format!("numpy.{name} is not a ufunc")));
        }
        let double = NPY_TYPES::NPY_DOUBLE as c_char;
        // SAFETY: `ufunc` is a numpy.ufunc instance, whose C layout is PyUFuncObject; its loop
        // table (`ntypes` entries of `functions`/`data`, `nargs` type codes each) is immutable.
        unsafe {
            let u = &*(ufunc.as_ptr() as *const PyUFuncObject);
            if u.nin != 1 || u.nout != 1 || u.functions.is_null() || u.types.is_null() {
                return Err(PyTypeError::new_err(format!(
                    "numpy.{name}: not a unary ufunc"
                )));
            }
            let nargs = u.nargs as isize;
            for k in 0..u.ntypes as isize {
                let t = u.types.offset(k * nargs);
                if *t == double && *t.offset(1) == double {
                    if let Some(func) = *u.functions.offset(k) {
                        let data = if u.data.is_null() {
                            std::ptr::null_mut()
                        } else {
                            *u.data.offset(k)
                        };
                        return Ok(Self {
                            func,
                            data,
                            _ufunc: ufunc.unbind(),
                        });
                    }
                }
            }
        }
        Err(PyTypeError::new_err(format!(
            "numpy.{name} has no float64 loop"
        )))
    }

    /// `x[k] = f(x[k])` for every element, in place (as `np.<name>(x, out=x)`).
    pub(crate) fn apply_in_place(&self, x: &mut [f64]) {
        let mut dims: [npy_intp; 1] = [x.len() as npy_intp];
        let mut steps: [npy_intp; 2] = [8, 8];
        let p = x.as_mut_ptr() as *mut c_char;
        let mut args: [*mut c_char; 2] = [p, p];
        // SAFETY: a 1-d contiguous float64 loop over `x.len()` elements, in place (numpy
        // calls its loops the same way for `out=` the input).
        unsafe {
            (self.func)(
                args.as_mut_ptr(),
                dims.as_mut_ptr(),
                steps.as_mut_ptr(),
                self.data,
            )
        }
    }
}

/// `np.minimum` of two doubles: NaN propagates (the first argument's NaN wins).
#[inline(always)]
pub(crate) fn np_min(a: f64, b: f64) -> f64 {
    if a <= b || a.is_nan() {
        a
    } else {
        b
    }
}

/// `np.maximum` of two doubles: NaN propagates (the first argument's NaN wins).
#[inline(always)]
pub(crate) fn np_max(a: f64, b: f64) -> f64 {
    if a >= b || a.is_nan() {
        a
    } else {
        b
    }
}

/// The reference's per-joint coefficient arrays, by name (all length `n`).
const COEFFICIENTS: [&str; 27] = [
    "v_supply",
    "neg_v_supply",
    "inv_r",
    "ke_n_over_r",
    "decay",
    "mean",
    "i_limit",
    "neg_i_limit",
    "kt_n",
    "j_out",
    "a_lin",
    "k_s",
    "d_s",
    "t_co",
    "t_st",
    "inv_vs",
    "inv_eps",
    "eps",
    "tol_abs",
    "dt_t_max",
    "c",
    "inv_a",
    "inv_c",
    "thr",
    "c_inv_eps",
    "a_plus_c_inv_eps",
    "t_v",
];

struct Coeffs {
    v_supply: Vec<f64>,
    neg_v_supply: Vec<f64>,
    inv_r: Vec<f64>,
    ke_n_over_r: Vec<f64>,
    decay: Vec<f64>,
    mean: Vec<f64>,
    i_limit: Vec<f64>,
    neg_i_limit: Vec<f64>,
    kt_n: Vec<f64>,
    j_out: Vec<f64>,
    a_lin: Vec<f64>,
    k_s: Vec<f64>,
    d_s: Vec<f64>,
    t_co: Vec<f64>,
    t_st: Vec<f64>,
    inv_vs: Vec<f64>,
    inv_eps: Vec<f64>,
    eps: Vec<f64>,
    tol_abs: Vec<f64>,
    dt_t_max: Vec<f64>,
    c: Vec<f64>,
    inv_a: Vec<f64>,
    inv_c: Vec<f64>,
    thr: Vec<f64>,
    c_inv_eps: Vec<f64>,
    a_plus_c_inv_eps: Vec<f64>,
    t_v: Vec<f64>,
}

/// Scratch arrays of the solvers (no allocation per substep).
struct Scratch {
    rhs: Vec<f64>,
    b: Vec<f64>,
    lo: Vec<f64>,
    hi: Vec<f64>,
    w: Vec<f64>,
    th: Vec<f64>,
    x: Vec<f64>,
    active: Vec<bool>,
}

/// `ActuatorArray`'s hot path (`hold_voltages`, `substep_held`, `spring_torque`,
/// `friction_torque`) for `n` joints, on the reference's own state arrays (shared, updated in
/// place).
#[pyclass(module = "hw_native", name = "ActuatorArrayCore")]
pub struct ActuatorArrayCore {
    n: usize,
    dt: f64,
    has_stribeck: bool,
    k: Coeffs,
    s: Scratch,
    theta: Py<PyArray1<f64>>,
    theta_dot: Py<PyArray1<f64>>,
    current: Py<PyArray1<f64>>,
    voltage: Py<PyArray1<f64>>,
    v_over_r: Py<PyArray1<f64>>,
    tanh: NumpyUnaryLoop,
    arctanh: NumpyUnaryLoop,
    exp: NumpyUnaryLoop,
    last_iterations: usize,
}

fn check_len(what: &str, len: usize, n: usize) -> PyResult<()> {
    if len != n {
        return Err(PyValueError::new_err(format!(
            "ActuatorArrayCore: {what} has {len} elements, expected {n} (one per joint)"
        )));
    }
    Ok(())
}

fn state_array(name: &str, a: &Bound<'_, PyArray1<f64>>, n: usize) -> PyResult<()> {
    check_len(name, a.len(), n)?;
    if !a.is_c_contiguous() || a.try_readwrite().is_err() {
        return Err(PyValueError::new_err(format!(
            "ActuatorArrayCore: state array {name} must be C-contiguous and writeable"
        )));
    }
    Ok(())
}

fn slice<'a>(name: &str, a: &'a PyReadonlyArray1<'_, f64>, n: usize) -> PyResult<&'a [f64]> {
    let s = a.as_slice().map_err(|_| {
        PyValueError::new_err(format!("ActuatorArrayCore: {name} must be contiguous"))
    })?;
    check_len(name, s.len(), n)?;
    Ok(s)
}

fn slice_mut<'a>(
    name: &str,
    a: &'a mut PyReadwriteArray1<'_, f64>,
    n: usize,
) -> PyResult<&'a mut [f64]> {
    let s = a.as_slice_mut().map_err(|_| {
        PyValueError::new_err(format!("ActuatorArrayCore: {name} must be contiguous"))
    })?;
    check_len(name, s.len(), n)?;
    Ok(s)
}

/// A read-write borrow of one of the core's state arrays (an error if Python code holds a
/// conflicting native borrow, e.g. the same array passed as an input).
fn rw<'py>(py: Python<'py>, a: &Py<PyArray1<f64>>) -> PyResult<PyReadwriteArray1<'py, f64>> {
    a.bind(py)
        .try_readwrite()
        .map_err(|e| PyValueError::new_err(e.to_string()))
}

fn ro<'py>(py: Python<'py>, a: &Py<PyArray1<f64>>) -> PyResult<PyReadonlyArray1<'py, f64>> {
    a.bind(py)
        .try_readonly()
        .map_err(|e| PyValueError::new_err(e.to_string()))
}

impl ActuatorArrayCore {
    /// `τ_s = k_s (θ - q) + d_s (θ̇ - q̇)` into `out` (the reference's `spring_torque`).
    fn spring(&self, theta: &[f64], theta_dot: &[f64], q: &[f64], qd: &[f64], out: &mut [f64]) {
        let k = &self.k;
        for j in 0..self.n {
            let a = k.k_s[j] * (theta[j] - q[j]);
            let b = k.d_s[j] * (theta_dot[j] - qd[j]);
            out[j] = a + b;
        }
    }

    /// The reference's `substep_held`: current, rotor velocity (implicit friction), angle.
    fn substep_slices(
        &mut self,
        tau: &[f64],
        v_over_r: &[f64],
        theta: &mut [f64],
        theta_dot: &mut [f64],
        current: &mut [f64],
    ) {
        let dt = self.dt;
        {
            let k = &self.k;
            let rhs = &mut self.s.rhs;
            for j in 0..self.n {
                let w0 = theta_dot[j];
                let i_ss = v_over_r[j] - k.ke_n_over_r[j] * w0;
                let di = current[j] - i_ss;
                let i_avg = i_ss + di * k.mean[j];
                let i1 = i_ss + di * k.decay[j];
                current[j] = np_max(np_min(i1, k.i_limit[j]), k.neg_i_limit[j]);
                let i_avg = np_max(np_min(i_avg, k.i_limit[j]), k.neg_i_limit[j]);
                let r = (k.kt_n[j] * i_avg - tau[j]) * dt;
                rhs[j] = k.j_out[j] * w0 + r;
            }
        }
        if self.has_stribeck {
            self.solve_velocity();
        } else {
            self.solve_coulomb();
        }
        let w1 = &self.s.w;
        for j in 0..self.n {
            theta[j] += w1[j] * dt;
        }
        theta_dot.copy_from_slice(w1);
    }

    /// The reference's `_solve_coulomb`: the root `w` of `a w + c tanh(w/ε) = b` of every
    /// joint (`c = dt τ_co`), all joints iterated together until every step satisfies
    /// `s² <= 1e-9 ε²`; the result (signed) in `self.s.w`.
    fn solve_coulomb(&mut self) {
        let n = self.n;
        let k = &self.k;
        let Scratch {
            rhs,
            b,
            lo,
            hi,
            w,
            th,
            ..
        } = &mut self.s;
        for j in 0..n {
            b[j] = rhs[j].abs();
            lo[j] = np_max((b[j] - k.c[j]) * k.inv_a[j], 0.0);
            hi[j] = b[j] * k.inv_a[j];
            w[j] = np_min(b[j] * k.inv_c[j], R_MAX);
        }
        self.arctanh.apply_in_place(w);
        for j in 0..n {
            let wr = np_max(w[j] * k.eps[j], lo[j]);
            hi[j] = np_min(hi[j], wr);
            let r = (b[j] - k.a_lin[j] * wr) * k.inv_c[j];
            w[j] = np_max(np_min(r, R_MAX), 0.0);
        }
        self.arctanh.apply_in_place(w);
        for j in 0..n {
            w[j] = np_max(np_min(w[j] * k.eps[j], hi[j]), lo[j]);
        }
        let mut iterations = 0;
        for _ in 0..MAX_NEWTON {
            iterations += 1;
            for j in 0..n {
                th[j] = w[j] * k.inv_eps[j];
            }
            self.tanh.apply_in_place(th);
            let mut done = true;
            for j in 0..n {
                let t = th[j];
                let h = (k.a_lin[j] * w[j] + k.c[j] * t) - b[j];
                let dh = k.a_plus_c_inv_eps[j] - (t * t) * k.c_inv_eps[j];
                let w_new = np_max(np_min(w[j] - h / dh, hi[j]), lo[j]);
                let step = w_new - w[j];
                w[j] = w_new;
                // `_all(h <= thr)`: a NaN step never counts as converged
                done &= step * step <= k.thr[j];
            }
            if done {
                break;
            }
        }
        self.last_iterations = iterations;
        for j in 0..n {
            w[j] = w[j].copysign(rhs[j]);
        }
    }

    /// The reference's `_solve_velocity` (Stribeck friction on some joint): bracketed Newton
    /// with bisection, a joint frozen once converged; the result (signed) in `self.s.w`.
    fn solve_velocity(&mut self) {
        let n = self.n;
        let dt = self.dt;
        let k = &self.k;
        let Scratch {
            rhs,
            b,
            lo,
            hi,
            w,
            th,
            x,
            active,
        } = &mut self.s;
        for j in 0..n {
            b[j] = rhs[j].abs();
            lo[j] = np_max((b[j] - k.dt_t_max[j]) / k.a_lin[j], 0.0);
            hi[j] = b[j] / k.a_lin[j];
            w[j] = lo[j];
            active[j] = b[j] != 0.0;
        }
        let mut iterations = 0;
        for _ in 0..MAX_NEWTON {
            if !active.iter().any(|&a| a) {
                break;
            }
            iterations += 1;
            for j in 0..n {
                th[j] = w[j] * k.inv_eps[j];
                let xj = w[j] * k.inv_vs[j];
                x[j] = -xj * xj; // (-x) * x, the exponent
            }
            self.tanh.apply_in_place(th);
            // exp(-x²) of every joint (the reference's np.exp over the whole array); `x`
            // keeps w/v_s for dlevel, recomputed below identically
            self.exp.apply_in_place(x);
            for j in 0..n {
                let t = th[j];
                let xj = w[j] * k.inv_vs[j];
                let ex = if k.t_st[j] > 0.0 {
                    k.t_st[j] * x[j]
                } else {
                    0.0
                };
                let level = k.t_co[j] + ex;
                let dlevel = -2.0 * xj * k.inv_vs[j] * ex;
                let h = (k.a_lin[j] * w[j] + dt * level * t) - b[j];
                let dh = k.a_lin[j] + dt * (level * (1.0 - t * t) * k.inv_eps[j] + dlevel * t);
                let mut act = active[j] && h != 0.0;
                let neg = h < 0.0;
                if neg && act {
                    lo[j] = w[j];
                }
                if !neg && act {
                    hi[j] = w[j];
                }
                let mut w_new = w[j] - h / dh;
                if dh <= 0.0 || w_new < lo[j] || w_new > hi[j] {
                    w_new = 0.5 * (lo[j] + hi[j]);
                }
                let step = w_new - w[j];
                if act {
                    w[j] = w_new;
                }
                let tol = k.tol_abs[j] + 1e-15 * (b[j] / k.a_lin[j]);
                act = act && step.abs() > tol;
                active[j] = act;
            }
        }
        self.last_iterations = iterations;
        for j in 0..n {
            let sign = if rhs[j] < 0.0 { -1.0 } else { 1.0 };
            w[j] *= sign;
        }
    }
}

#[pymethods]
impl ActuatorArrayCore {
    /// `coefficients`: the reference's per-joint arrays by name (see `COEFFICIENTS`);
    /// `theta`, `theta_dot`, `current`, `voltage`, `v_over_r`: the reference's state arrays,
    /// which the core reads and updates in place.
    #[new]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        dt_s: f64,
        coefficients: &Bound<'_, PyDict>,
        theta: Bound<'_, PyArray1<f64>>,
        theta_dot: Bound<'_, PyArray1<f64>>,
        current: Bound<'_, PyArray1<f64>>,
        voltage: Bound<'_, PyArray1<f64>>,
        v_over_r: Bound<'_, PyArray1<f64>>,
    ) -> PyResult<Self> {
        if dt_s.is_nan() || dt_s <= 0.0 || dt_s.is_infinite() {
            return Err(PyValueError::new_err(format!(
                "ActuatorArrayCore: physics step must be positive, got {dt_s} s"
            )));
        }
        let n = theta.len();
        if n == 0 {
            return Err(PyValueError::new_err(
                "ActuatorArrayCore needs at least one joint",
            ));
        }
        for (name, a) in [
            ("theta", &theta),
            ("theta_dot", &theta_dot),
            ("current", &current),
            ("voltage", &voltage),
            ("v_over_r", &v_over_r),
        ] {
            state_array(name, a, n)?;
        }
        for key in coefficients.keys() {
            let key: String = key.extract()?;
            if !COEFFICIENTS.contains(&key.as_str()) {
                return Err(PyValueError::new_err(format!(
                    "ActuatorArrayCore: unknown coefficient '{key}'"
                )));
            }
        }
        let get = |name: &str| -> PyResult<Vec<f64>> {
            let item = coefficients.get_item(name)?.ok_or_else(|| {
                PyValueError::new_err(format!("ActuatorArrayCore: coefficient '{name}' missing"))
            })?;
            let a: PyReadonlyArray1<'_, f64> = item.extract()?;
            let v = a.as_array().to_vec();
            check_len(name, v.len(), n)?;
            Ok(v)
        };
        let k = Coeffs {
            v_supply: get("v_supply")?,
            neg_v_supply: get("neg_v_supply")?,
            inv_r: get("inv_r")?,
            ke_n_over_r: get("ke_n_over_r")?,
            decay: get("decay")?,
            mean: get("mean")?,
            i_limit: get("i_limit")?,
            neg_i_limit: get("neg_i_limit")?,
            kt_n: get("kt_n")?,
            j_out: get("j_out")?,
            a_lin: get("a_lin")?,
            k_s: get("k_s")?,
            d_s: get("d_s")?,
            t_co: get("t_co")?,
            t_st: get("t_st")?,
            inv_vs: get("inv_vs")?,
            inv_eps: get("inv_eps")?,
            eps: get("eps")?,
            tol_abs: get("tol_abs")?,
            dt_t_max: get("dt_t_max")?,
            c: get("c")?,
            inv_a: get("inv_a")?,
            inv_c: get("inv_c")?,
            thr: get("thr")?,
            c_inv_eps: get("c_inv_eps")?,
            a_plus_c_inv_eps: get("a_plus_c_inv_eps")?,
            t_v: get("t_v")?,
        };
        let has_stribeck = k.t_st.iter().any(|&t| t > 0.0);
        let z = || vec![0.0; n];
        Ok(Self {
            n,
            dt: dt_s,
            has_stribeck,
            k,
            s: Scratch {
                rhs: z(),
                b: z(),
                lo: z(),
                hi: z(),
                w: z(),
                th: z(),
                x: z(),
                active: vec![false; n],
            },
            theta: theta.unbind(),
            theta_dot: theta_dot.unbind(),
            current: current.unbind(),
            voltage: voltage.unbind(),
            v_over_r: v_over_r.unbind(),
            tanh: NumpyUnaryLoop::new(py, "tanh")?,
            arctanh: NumpyUnaryLoop::new(py, "arctanh")?,
            exp: NumpyUnaryLoop::new(py, "exp")?,
            last_iterations: 0,
        })
    }

    /// Number of joints.
    #[getter]
    fn n_joints(&self) -> usize {
        self.n
    }

    /// True when some joint has a Stribeck excess (the bracketed-Newton solver runs).
    #[getter]
    fn has_stribeck(&self) -> bool {
        self.has_stribeck
    }

    /// Newton iterations of the last substep's friction solve.
    #[getter]
    fn last_iterations(&self) -> usize {
        self.last_iterations
    }

    /// PWM voltages (V, NaN already replaced) saturated at ±supply into `voltage`, and
    /// `v / R` for the substeps of the tick.
    fn hold_voltages(&self, py: Python<'_>, voltages_v: PyReadonlyArray1<'_, f64>) -> PyResult<()> {
        let n = self.n;
        let v_in = slice("voltages_v", &voltages_v, n)?;
        let mut volt = rw(py, &self.voltage)?;
        let mut vr = rw(py, &self.v_over_r)?;
        let volt = slice_mut("voltage", &mut volt, n)?;
        let vr = slice_mut("v_over_r", &mut vr, n)?;
        let k = &self.k;
        for j in 0..n {
            let v = np_max(np_min(v_in[j], k.v_supply[j]), k.neg_v_supply[j]);
            volt[j] = v;
            vr[j] = v * k.inv_r[j];
        }
        Ok(())
    }

    /// One physics step of every joint under the held voltages while the spring pulls each
    /// rotor back with `spring_torque_nm` (N·m, the torque the link received over the step).
    fn substep_held(
        &mut self,
        py: Python<'_>,
        spring_torque_nm: PyReadonlyArray1<'_, f64>,
    ) -> PyResult<()> {
        let n = self.n;
        let tau = slice("spring_torque_nm", &spring_torque_nm, n)?;
        let vr = ro(py, &self.v_over_r)?;
        let mut th = rw(py, &self.theta)?;
        let mut w = rw(py, &self.theta_dot)?;
        let mut i = rw(py, &self.current)?;
        let vr = slice("v_over_r", &vr, n)?;
        let th = slice_mut("theta", &mut th, n)?;
        let w = slice_mut("theta_dot", &mut w, n)?;
        let i = slice_mut("current", &mut i, n)?;
        self.substep_slices(tau, vr, th, w, i);
        Ok(())
    }

    /// `τ_s = k_s (θ - q) + d_s (θ̇ - q̇)` (N·m) into `out`, and into `copy_to` too if given
    /// (MuJoCo's `qfrc_applied` of the joints).
    #[pyo3(signature = (q_rad, q_dot_rad_s, out, copy_to=None))]
    fn spring_torque(
        &self,
        py: Python<'_>,
        q_rad: PyReadonlyArray1<'_, f64>,
        q_dot_rad_s: PyReadonlyArray1<'_, f64>,
        mut out: PyReadwriteArray1<'_, f64>,
        copy_to: Option<PyReadwriteArray1<'_, f64>>,
    ) -> PyResult<()> {
        let n = self.n;
        let q = slice("q_rad", &q_rad, n)?;
        let qd = slice("q_dot_rad_s", &q_dot_rad_s, n)?;
        let th = ro(py, &self.theta)?;
        let w = ro(py, &self.theta_dot)?;
        let out = slice_mut("out", &mut out, n)?;
        self.spring(
            slice("theta", &th, n)?,
            slice("theta_dot", &w, n)?,
            q,
            qd,
            out,
        );
        if let Some(mut c) = copy_to {
            slice_mut("copy_to", &mut c, n)?.copy_from_slice(out);
        }
        Ok(())
    }

    /// The reference's `friction_torque`: `τ_fric(w) = level(w) tanh(w/ε) + τ_v w` (N·m) of
    /// the velocities `velocity_rad_s` into `out`, with `level = τ_co + τ_st e^{-(w/v_s)²}`
    /// where `τ_st > 0`, else `τ_co`.
    fn friction_torque(
        &mut self,
        velocity_rad_s: PyReadonlyArray1<'_, f64>,
        mut out: PyReadwriteArray1<'_, f64>,
    ) -> PyResult<()> {
        let n = self.n;
        let w = slice("velocity_rad_s", &velocity_rad_s, n)?;
        let out = slice_mut("out", &mut out, n)?;
        let k = &self.k;
        for j in 0..n {
            out[j] = w[j] * k.inv_eps[j];
        }
        self.tanh.apply_in_place(out);
        if self.has_stribeck {
            let x = &mut self.s.x;
            for j in 0..n {
                let xj = w[j] * k.inv_vs[j];
                x[j] = -(xj * xj);
            }
            self.exp.apply_in_place(x);
            for j in 0..n {
                let level = if k.t_st[j] > 0.0 {
                    k.t_co[j] + k.t_st[j] * x[j]
                } else {
                    k.t_co[j]
                };
                out[j] = level * out[j];
            }
        } else {
            for j in 0..n {
                out[j] = k.t_co[j] * out[j];
            }
        }
        for j in 0..n {
            out[j] = out[j] + k.t_v[j] * w[j];
        }
        Ok(())
    }

    /// `substep_held(tau)`, then the new spring torque `τ_s(θ, θ̇, q, q̇)` into `tau` and
    /// `copy_to`: the actuator half of one physics substep and the spring half of the next,
    /// in one call.
    fn substep_spring(
        &mut self,
        py: Python<'_>,
        mut tau: PyReadwriteArray1<'_, f64>,
        q_rad: PyReadonlyArray1<'_, f64>,
        q_dot_rad_s: PyReadonlyArray1<'_, f64>,
        mut copy_to: PyReadwriteArray1<'_, f64>,
    ) -> PyResult<()> {
        let n = self.n;
        let q = slice("q_rad", &q_rad, n)?;
        let qd = slice("q_dot_rad_s", &q_dot_rad_s, n)?;
        let tau = slice_mut("tau", &mut tau, n)?;
        let copy = slice_mut("copy_to", &mut copy_to, n)?;
        let vr = ro(py, &self.v_over_r)?;
        let mut th = rw(py, &self.theta)?;
        let mut w = rw(py, &self.theta_dot)?;
        let mut i = rw(py, &self.current)?;
        let vr = slice("v_over_r", &vr, n)?;
        let th = slice_mut("theta", &mut th, n)?;
        let w = slice_mut("theta_dot", &mut w, n)?;
        let i = slice_mut("current", &mut i, n)?;
        self.substep_slices(tau, vr, th, w, i);
        self.spring(th, w, q, qd, tau);
        copy.copy_from_slice(tau);
        Ok(())
    }
}
