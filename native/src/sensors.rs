//! The whole-body plant's joint sensors and F/T read-out at native speed.
//!
//! `JointSensorCore` is `plant.coman_sensors.JointSensorArray.read` and `FtSensorCore` is
//! `plant.coman_sensors.FtSensors.read` (the Python/numpy references), operation for operation:
//!
//! * motor and link encoders count like real ones, `floor(angle / step) · step` (rad);
//! * the torque sensor and the current sense add Gaussian noise, then round to the nearest
//!   step (halves up): `floor((x + σ n) / step + 0.5) · step` (N·m, A);
//! * an F/T reading is the site's true wrench plus `σ n` per axis (N, N·m).
//!
//! The noise `n` is not drawn here: the Python side draws it with the same numpy `Generator`
//! calls as the references (a block of ticks at a time) and hands each tick's row to `read`,
//! so the random streams are the references' by construction. `floor` is exact in every
//! implementation, and no operation is fused or reordered, so readings are bit-identical.
use numpy::{PyArray1, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyList;

fn contiguous<'a>(what: &str, a: &'a PyReadonlyArray1<'_, f64>, n: usize) -> PyResult<&'a [f64]> {
    let s = a
        .as_slice()
        .map_err(|_| PyValueError::new_err(format!("{what} must be a contiguous float64 array")))?;
    if s.len() != n {
        return Err(PyValueError::new_err(format!(
            "{what} has {} elements, expected {n}",
            s.len()
        )));
    }
    Ok(s)
}

fn owned(what: &str, a: PyReadonlyArray1<'_, f64>, n: Option<usize>) -> PyResult<Vec<f64>> {
    let v = a.as_array().to_vec();
    if let Some(n) = n {
        if v.len() != n {
            return Err(PyValueError::new_err(format!(
                "{what} has {} elements, expected {n}",
                v.len()
            )));
        }
    }
    Ok(v)
}

/// Encoders, torque sensor and current sense of `n` joints (steps and noise σ per joint).
#[pyclass(module = "hw_native", name = "JointSensorCore")]
pub struct JointSensorCore {
    n: usize,
    motor_step: Vec<f64>,
    link_step: Vec<f64>,
    torque_step: Vec<f64>,
    current_step: Vec<f64>,
    torque_std: Vec<f64>,
    current_std: Vec<f64>,
}

#[pymethods]
impl JointSensorCore {
    /// Steps (rad, rad, N·m, A) and noise standard deviations (N·m, A), one per joint.
    #[new]
    fn new(
        motor_step_rad: PyReadonlyArray1<'_, f64>,
        link_step_rad: PyReadonlyArray1<'_, f64>,
        torque_step_nm: PyReadonlyArray1<'_, f64>,
        current_step_a: PyReadonlyArray1<'_, f64>,
        torque_std_nm: PyReadonlyArray1<'_, f64>,
        current_std_a: PyReadonlyArray1<'_, f64>,
    ) -> PyResult<Self> {
        let motor_step = owned("motor_step_rad", motor_step_rad, None)?;
        let n = motor_step.len();
        if n == 0 {
            return Err(PyValueError::new_err(
                "JointSensorCore needs at least one joint",
            ));
        }
        Ok(Self {
            n,
            motor_step,
            link_step: owned("link_step_rad", link_step_rad, Some(n))?,
            torque_step: owned("torque_step_nm", torque_step_nm, Some(n))?,
            current_step: owned("current_step_a", current_step_a, Some(n))?,
            torque_std: owned("torque_std_nm", torque_std_nm, Some(n))?,
            current_std: owned("current_std_a", current_std_a, Some(n))?,
        })
    }

    /// Number of joints.
    #[getter]
    fn n_joints(&self) -> usize {
        self.n
    }

    /// One sample of every joint: (motor position rad, link position rad, torque N·m,
    /// current A) as new arrays; `noise` is this tick's (2, n) block row of standard normals
    /// (torque, current).
    #[allow(clippy::type_complexity)]
    fn read<'py>(
        &self,
        py: Python<'py>,
        theta_rad: PyReadonlyArray1<'py, f64>,
        q_rad: PyReadonlyArray1<'py, f64>,
        spring_torque_nm: PyReadonlyArray1<'py, f64>,
        current_a: PyReadonlyArray1<'py, f64>,
        noise: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<(
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<f64>>,
    )> {
        let n = self.n;
        let theta = contiguous("theta_rad", &theta_rad, n)?;
        let q = contiguous("q_rad", &q_rad, n)?;
        let tau = contiguous("spring_torque_nm", &spring_torque_nm, n)?;
        let cur = contiguous("current_a", &current_a, n)?;
        let nz = noise.as_array();
        if nz.shape() != [2, n] {
            return Err(PyValueError::new_err(format!(
                "noise has shape {:?}, expected [2, {n}]",
                nz.shape()
            )));
        }
        let mut m = Vec::with_capacity(n);
        let mut l = Vec::with_capacity(n);
        let mut t = Vec::with_capacity(n);
        let mut c = Vec::with_capacity(n);
        for j in 0..n {
            let ms = self.motor_step[j];
            let ls = self.link_step[j];
            let ts = self.torque_step[j];
            let cs = self.current_step[j];
            let torque = tau[j] + self.torque_std[j] * nz[[0, j]];
            let current = cur[j] + self.current_std[j] * nz[[1, j]];
            m.push((theta[j] / ms).floor() * ms);
            l.push((q[j] / ls).floor() * ls);
            t.push((torque / ts + 0.5).floor() * ts);
            c.push((current / cs + 0.5).floor() * cs);
        }
        Ok((
            PyArray1::from_vec(py, m),
            PyArray1::from_vec(py, l),
            PyArray1::from_vec(py, t),
            PyArray1::from_vec(py, c),
        ))
    }
}

/// The 6-axis F/T sensors: where each one's force and torque sit in `MjData.sensordata`.
#[pyclass(module = "hw_native", name = "FtSensorCore")]
pub struct FtSensorCore {
    idx: Vec<[usize; 6]>,
    std: [f64; 6],
}

#[pymethods]
impl FtSensorCore {
    /// `indices`: (n_sensors, 6) positions in `sensordata` (force x, y, z, torque x, y, z);
    /// `std`: the 6 noise standard deviations (N, N, N, N·m, N·m, N·m).
    #[new]
    fn new(indices: PyReadonlyArray2<'_, isize>, std: PyReadonlyArray1<'_, f64>) -> PyResult<Self> {
        let a = indices.as_array();
        if a.ncols() != 6 || a.nrows() == 0 {
            return Err(PyValueError::new_err(format!(
                "FtSensorCore: indices must have shape (n_sensors, 6), got {:?}",
                a.shape()
            )));
        }
        let mut idx = Vec::with_capacity(a.nrows());
        for row in a.rows() {
            let mut r = [0usize; 6];
            for (k, &i) in row.iter().enumerate() {
                r[k] = usize::try_from(i)
                    .map_err(|_| PyValueError::new_err("FtSensorCore: negative index"))?;
            }
            idx.push(r);
        }
        let s = owned("std", std, Some(6))?;
        Ok(Self {
            idx,
            std: [s[0], s[1], s[2], s[3], s[4], s[5]],
        })
    }

    /// Number of sensors.
    #[getter]
    fn n_sensors(&self) -> usize {
        self.idx.len()
    }

    /// One noisy sample of every sensor, `[[fx, fy, fz, tx, ty, tz], ...]` (N, N·m, in each
    /// site's frame) from `sensordata` and this tick's (n_sensors, 6) row of standard normals.
    fn read<'py>(
        &self,
        py: Python<'py>,
        sensordata: PyReadonlyArray1<'py, f64>,
        noise: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<Bound<'py, PyList>> {
        let sd = sensordata.as_array();
        let nz = noise.as_array();
        if nz.shape() != [self.idx.len(), 6] {
            return Err(PyValueError::new_err(format!(
                "noise has shape {:?}, expected [{}, 6]",
                nz.shape(),
                self.idx.len()
            )));
        }
        let len = sd.len();
        let out = PyList::empty(py);
        for (s, r) in self.idx.iter().enumerate() {
            let mut w = [0.0f64; 6];
            for k in 0..6 {
                if r[k] >= len {
                    return Err(PyValueError::new_err(format!(
                        "FtSensorCore: sensordata has {len} values, index {} out of range",
                        r[k]
                    )));
                }
                w[k] = sd[r[k]] + self.std[k] * nz[[s, k]];
            }
            out.append(PyList::new(py, w)?)?;
        }
        Ok(out)
    }
}
