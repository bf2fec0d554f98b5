//! Motor velocity and acceleration from the motor encoder: `boards/joint_filter.py`, natively,
//! with the same floating-point operations in the same order (bit-identical results).
//!
//! θ̇: backward difference of the position, then a first-order low-pass at
//! `velocity_filter_hz` (backward Euler, `y += α (x − y)`, `α = dt/(dt + 1/(2π f_c))`);
//! θ̈: backward difference of the filtered velocity through the same low-pass. Stale samples
//! (same `t_ns`) and non-finite positions are ignored; the step is the real sample interval.

/// The filter of one joint. Units: rad, rad/s, rad/s², seconds, nanoseconds.
#[derive(Clone, Debug)]
pub struct JointFilter {
    /// The nominal sample period (s), > 0.
    pub dt_s: f64,
    /// The low-pass cut-off (Hz), > 0.
    pub velocity_filter_hz: f64,
    /// Time constant 1/(2π f_c) (s).
    tc_s: f64,
    /// α at the nominal period.
    alpha: f64,
    pub velocity_rad_s: f64,
    pub accel_rad_s2: f64,
    /// The last accepted position and its time (None before the first sample).
    last_position_rad: Option<f64>,
    last_t_ns: Option<i64>,
    pub samples: u64,
}

impl JointFilter {
    pub fn new(velocity_filter_hz: f64, dt_s: f64) -> Self {
        let mut f = JointFilter {
            dt_s,
            velocity_filter_hz,
            tc_s: 0.0,
            alpha: 0.0,
            velocity_rad_s: 0.0,
            accel_rad_s2: 0.0,
            last_position_rad: None,
            last_t_ns: None,
            samples: 0,
        };
        f.set_cutoff(velocity_filter_hz);
        f
    }

    /// Change the low-pass cut-off (Hz, > 0: the configuration guarantees it), keeping the
    /// filter's state.
    pub fn set_cutoff(&mut self, velocity_filter_hz: f64) {
        self.velocity_filter_hz = velocity_filter_hz;
        self.tc_s = 1.0 / (2.0 * std::f64::consts::PI * velocity_filter_hz);
        self.alpha = self.dt_s / (self.dt_s + self.tc_s);
    }

    pub fn reset(&mut self) {
        self.velocity_rad_s = 0.0;
        self.accel_rad_s2 = 0.0;
        self.last_position_rad = None;
        self.last_t_ns = None;
        self.samples = 0;
    }

    /// Feed one encoder sample taken at `t_ns`.
    pub fn update(&mut self, position_rad: f64, t_ns: i64) {
        if !position_rad.is_finite() {
            return;
        }
        if self.last_t_ns == Some(t_ns) {
            return; // stale: the same sample again
        }
        let (mut dt, mut alpha) = (self.dt_s, self.alpha);
        if let Some(last) = self.last_t_ns {
            // i128: the exact difference, as Python's integers (then rounded once to f64)
            let dt_real = (i128::from(t_ns) - i128::from(last)) as f64 * 1e-9;
            if dt_real <= 0.0 {
                self.reset(); // time went backwards: restart from this sample
            } else if (dt_real - dt).abs() > 1e-12 {
                dt = dt_real;
                alpha = dt_real / (dt_real + self.tc_s);
            }
        }
        let prev = self.last_position_rad;
        self.last_position_rad = Some(position_rad);
        self.last_t_ns = Some(t_ns);
        self.samples += 1;
        let Some(prev) = prev else { return };
        let v_old = self.velocity_rad_s;
        self.velocity_rad_s = v_old + alpha * ((position_rad - prev) / dt - v_old);
        let a_raw = (self.velocity_rad_s - v_old) / dt;
        self.accel_rad_s2 += alpha * (a_raw - self.accel_rad_s2);
    }
}
