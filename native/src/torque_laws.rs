//! The four on-board torque laws of `boards/torque_laws.py` (pi, ff, ffp, le_tien), natively,
//! with the same floating-point operations in the same order (bit-identical results).
//!
//! Paper eq. 1 at the output side of the gear: `(v − k_e N θ̇) k_t N / R = τ_fric + J θ̈ + τ`,
//! `J = J_m N²`. Every law maps `(τ_ref, θ̈_ref, measurement) → voltage` once per period;
//! outputs are clamped to ±`voltage_limit_v`; a non-finite result gives 0 V, is counted and
//! clears the law's state. See the Python module for the derivations; the PC-side torque
//! loop keeps running the Python laws, this is the board's copy.

/// The controller's model of the actuator (eq. 1), identified or data-sheet values.
#[derive(Clone, Debug, PartialEq)]
pub struct MotorModel {
    pub gear_ratio: f64,
    pub torque_constant_nm_a: f64,
    pub back_emf_v_s_rad: f64,
    pub resistance_ohm: f64,
    pub rotor_inertia_kg_m2: f64,
    pub coulomb_friction_nm: f64,
    pub viscous_friction_nm_s_rad: f64,
}

/// Which law (the codes of `boards.params.LAW_CODES`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LawKind {
    /// Baseline PI on the torque error.
    Pi = 0,
    /// Eq. 2 with eq. 3's previous-step friction estimate, no P term, no Coulomb scaling.
    Ff = 1,
    /// Eq. 2–4: `ff` with the Coulomb part scaled by `coulomb_factor`, plus `kp e`.
    Ffp = 2,
    /// Eq. 2 with the momentum-based friction observer of Le Tien et al. 2008, plus `kp e`.
    LeTien = 3,
}

impl LawKind {
    pub fn from_code(code: u32) -> Option<LawKind> {
        match code {
            0 => Some(LawKind::Pi),
            1 => Some(LawKind::Ff),
            2 => Some(LawKind::Ffp),
            3 => Some(LawKind::LeTien),
            _ => None,
        }
    }
}

/// A law's configuration (`boards.config.TorqueLawConfig` without the filter cut-off).
#[derive(Clone, Debug, PartialEq)]
pub struct LawConfig {
    pub law: LawKind,
    pub kp_v_per_nm: f64,
    pub ki_v_per_nm_s: f64,
    pub coulomb_factor: f64,
    pub observer_gain_rad_s: f64,
    /// ff/ffp: clamp eq. 3's Coulomb estimate to ±this (None: unclamped).
    pub friction_estimate_limit_nm: Option<f64>,
    pub model: MotorModel,
}

/// What a law sees at one step (output side of the gear); see `bus.messages.TorqueMeasurement`.
/// On the board the new voltage is applied at once, so eq. 2 uses the sample's own θ̇.
#[derive(Clone, Copy, Debug)]
pub struct Measurement {
    pub velocity_rad_s: f64,
    pub accel_rad_s2: f64,
    pub torque_nm: f64,
    /// v⁻ of eq. 3: the voltage applied over the period that produced this sample.
    pub voltage_prev_v: f64,
    /// How many law steps ago that voltage was output (2 on a board).
    pub voltage_age_steps: i64,
}

/// Steps of P terms kept by ff/ffp (v⁻ may be this old).
const P_HISTORY: usize = 64;

/// The internal state of each law (cleared by `reset` and after a non-finite output).
// the feed-forward history is inline on purpose: a board's state is one flat allocation
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Debug)]
enum LawState {
    Pi {
        integral: f64,
    },
    FeedForward {
        /// The P term of each recent step, by step count modulo `P_HISTORY`.
        p_hist: [f64; P_HISTORY],
        steps: i64,
        coulomb_estimate_nm: f64,
        friction_nm: f64,
    },
    LeTien {
        integral: f64,
        /// The momentum J θ̇ at the first step (None until then).
        p0: Option<f64>,
        friction_nm: f64,
    },
}

/// One torque law with its model constants, state and counters.
#[derive(Clone, Debug)]
pub struct TorqueLaw {
    pub kind: LawKind,
    pub dt_s: f64,
    pub voltage_limit_v: f64,
    // model constants at the output side (set by `reconfigure`)
    kt_n: f64,
    ke_n: f64,
    r_ohm: f64,
    inertia: f64,
    g_v_per_nm: f64,
    tau_v: f64,
    pub kp: f64,
    pub ki: f64,
    // ff / ffp
    friction_limit: Option<f64>,
    coulomb_factor: f64,
    // le_tien
    gain: f64,
    state: LawState,
    pub saturation_count: u64,
    pub invalid_count: u64,
    /// The last output was clamped.
    pub saturated: bool,
}

impl TorqueLaw {
    /// A law of `config.law`, reset (`make_torque_law`). `dt_s` and `voltage_limit_v` > 0.
    pub fn new(config: &LawConfig, dt_s: f64, voltage_limit_v: f64) -> Self {
        let mut law = TorqueLaw {
            kind: config.law,
            dt_s,
            voltage_limit_v,
            kt_n: 0.0,
            ke_n: 0.0,
            r_ohm: 0.0,
            inertia: 0.0,
            g_v_per_nm: 0.0,
            tau_v: 0.0,
            kp: 0.0,
            ki: 0.0,
            friction_limit: None,
            coulomb_factor: 1.0,
            gain: 0.0,
            state: LawState::Pi { integral: 0.0 },
            saturation_count: 0,
            invalid_count: 0,
            saturated: false,
        };
        law.reset(config, dt_s, voltage_limit_v);
        law
    }

    /// Set gains and model, and clear all internal state and counters (`config.law` must be
    /// this law's kind: a change of law builds a new law).
    pub fn reset(&mut self, config: &LawConfig, dt_s: f64, voltage_limit_v: f64) {
        self.dt_s = dt_s;
        self.reconfigure(config, voltage_limit_v);
        self.saturation_count = 0;
        self.invalid_count = 0;
        self.saturated = false;
        self.reset_state();
    }

    /// Change gains, model or limit without clearing the law's state (a CONFIG frame).
    pub fn reconfigure(&mut self, config: &LawConfig, voltage_limit_v: f64) {
        self.voltage_limit_v = voltage_limit_v;
        let m = &config.model;
        let n = m.gear_ratio;
        self.kt_n = m.torque_constant_nm_a * n; // N·m/A at the output
        self.ke_n = m.back_emf_v_s_rad * n; // V·s/rad at the output
        self.r_ohm = m.resistance_ohm;
        self.inertia = m.rotor_inertia_kg_m2 * n * n; // J = J_m N²
        self.g_v_per_nm = self.r_ohm / self.kt_n; // R/(k_t N) of eq. 2–4
        self.tau_v = m.viscous_friction_nm_s_rad;
        self.kp = config.kp_v_per_nm;
        self.ki = config.ki_v_per_nm_s;
        match self.kind {
            LawKind::Ff => {
                // pure eq. 2–3: exact inversion, no P, no Coulomb scaling
                self.friction_limit = config.friction_estimate_limit_nm;
                self.kp = 0.0;
                self.coulomb_factor = 1.0;
            }
            LawKind::Ffp => {
                self.friction_limit = config.friction_estimate_limit_nm;
                self.coulomb_factor = config.coulomb_factor;
            }
            LawKind::LeTien => self.gain = config.observer_gain_rad_s,
            LawKind::Pi => {}
        }
    }

    fn reset_state(&mut self) {
        self.state = match self.kind {
            LawKind::Pi => LawState::Pi { integral: 0.0 },
            LawKind::Ff | LawKind::Ffp => LawState::FeedForward {
                p_hist: [0.0; P_HISTORY],
                steps: 0,
                coulomb_estimate_nm: 0.0,
                friction_nm: 0.0,
            },
            LawKind::LeTien => LawState::LeTien {
                integral: 0.0,
                p0: None,
                friction_nm: 0.0,
            },
        };
    }

    /// τ̂_fric the law used at its last step (0 for the PI law).
    pub fn friction_estimate_nm(&self) -> f64 {
        match self.state {
            LawState::Pi { .. } => 0.0,
            LawState::FeedForward { friction_nm, .. } | LawState::LeTien { friction_nm, .. } => {
                friction_nm
            }
        }
    }

    /// One control step: the voltage to apply over the next period, clamped to the limit.
    pub fn update(&mut self, tau_ref_nm: f64, accel_ref_rad_s2: f64, meas: &Measurement) -> f64 {
        let mut v = self.compute(tau_ref_nm, accel_ref_rad_s2, meas);
        let lim = self.voltage_limit_v;
        if !v.is_finite() {
            self.invalid_count += 1;
            self.reset_state();
            self.saturated = false;
            return 0.0;
        }
        if v > lim {
            v = lim;
            self.saturated = true;
        } else if v < -lim {
            v = -lim;
            self.saturated = true;
        } else {
            self.saturated = false;
        }
        if self.saturated {
            self.saturation_count += 1;
        }
        v
    }

    fn compute(&mut self, tau_ref: f64, accel_ref: f64, meas: &Measurement) -> f64 {
        let dt = self.dt_s;
        let (kp, ki, lim) = (self.kp, self.ki, self.voltage_limit_v);
        let (ke_n, g, inertia, tau_v) = (self.ke_n, self.g_v_per_nm, self.inertia, self.tau_v);
        let (friction_limit, coulomb_factor, gain) =
            (self.friction_limit, self.coulomb_factor, self.gain);
        match &mut self.state {
            LawState::Pi { integral } => {
                // v = kp e + ki ∫e dt, conditional integration (no growth while saturated in
                // the direction of the error)
                let e = tau_ref - meas.torque_nm;
                let candidate = *integral + e * dt;
                let v = kp * e + ki * candidate;
                if v.abs() <= lim || (v > 0.0) != (e > 0.0) {
                    *integral = candidate;
                }
                kp * e + ki * *integral
            }
            LawState::FeedForward {
                p_hist,
                steps,
                coulomb_estimate_nm,
                friction_nm,
            } => {
                let w = meas.velocity_rad_s;
                let tau = meas.torque_nm;
                let (age, n) = (meas.voltage_age_steps, *steps);
                // the P term that was inside v⁻ (output `age` steps ago), if still kept
                let p_prev = if 0 < age && age <= n.min(P_HISTORY as i64) {
                    p_hist[(n - age).rem_euclid(P_HISTORY as i64) as usize]
                } else {
                    0.0
                };
                let v_ff_prev = meas.voltage_prev_v - p_prev;
                let tau_model = (v_ff_prev - ke_n * w) / g;
                let mut co = tau_model - inertia * meas.accel_rad_s2 - tau - tau_v * w; // eq. 3
                if let Some(l) = friction_limit {
                    co = if co < -l {
                        -l
                    } else if co > l {
                        l
                    } else {
                        co
                    };
                }
                *coulomb_estimate_nm = co;
                let w_out = w; // the board applies its output at once
                let fric = coulomb_factor * co + tau_v * w_out;
                *friction_nm = fric;
                let v_ff = ke_n * w_out + g * (fric + inertia * accel_ref + tau_ref); // eq. 2
                let p = kp * (tau_ref - tau);
                p_hist[n.rem_euclid(P_HISTORY as i64) as usize] = p;
                *steps = n + 1;
                v_ff + p
            }
            LawState::LeTien {
                integral,
                p0,
                friction_nm,
            } => {
                let w = meas.velocity_rad_s;
                let tau = meas.torque_nm;
                let p = inertia * w; // momentum J θ̇
                let p0 = *p0.get_or_insert(p);
                let tau_m = (meas.voltage_prev_v - ke_n * w) / g;
                *integral += dt * (tau_m - tau - *friction_nm);
                *friction_nm = gain * (*integral - (p - p0));
                let v_ff = ke_n * w + g * (*friction_nm + inertia * accel_ref + tau_ref);
                v_ff + kp * (tau_ref - tau)
            }
        }
    }

    /// ff/ffp: eq. 3's Coulomb estimate of the last step (0 for the other laws).
    pub fn coulomb_estimate_nm(&self) -> f64 {
        match self.state {
            LawState::FeedForward {
                coulomb_estimate_nm,
                ..
            } => coulomb_estimate_nm,
            _ => 0.0,
        }
    }
}
