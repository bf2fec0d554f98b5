//! The firmware of one motor board: `boards/firmware.py` (the oracle), natively, with the same
//! state machine, validation, faults, watchdog and floating-point operations in the same order.
//!
//! State machine (ARCHITECTURE.md §7):
//!
//! ```text
//! BOOT ──(one tick)──▶ IDLE ──ENABLE(1)──▶ ENABLED(mode) ──ENABLE(0)──▶ IDLE
//!                                              │ watchdog / overcurrent / bad sensor
//!                                              ▼
//!                    any state ──ESTOP──▶ ESTOP (DAMPING)   FAULT (latched, DAMPING)
//!                    FAULT, ESTOP ──ENABLE(clear_faults=1)──▶ IDLE
//! ```
//!
//! * ENABLED starts in mode NONE (0 V); each valid command selects its mode by its frame.
//! * Commands are validated: NaN → CMD_NAN, outside the limits → CMD_RANGE; a rejected command
//!   is counted, flagged, keeps the previous valid command in force and does not feed the
//!   watchdog. Commands are counted as valid in any state but act only in ENABLED.
//! * Fault bits latch until ENABLE(clear_faults=1). COMM_TIMEOUT, OVERCURRENT and SENSOR move
//!   the board to FAULT (DAMPING, or 0 V when the sensors themselves are bad). In every state
//!   the board keeps running and reporting STATUS.
//!
//! Timing: at tick `t` the board computes from the sensor sample of `t − period`; the sample
//! was produced under the output of `t − 2 periods`, and the board pairs every sample with
//! that voltage (looked up in a short history by the sample's time).
use crate::joint_filter::JointFilter;
use crate::torque_laws::{LawConfig, Measurement, TorqueLaw};

/// Board states (`bus.messages.BoardState`).
pub mod state {
    pub const BOOT: u8 = 0;
    pub const IDLE: u8 = 1;
    pub const ENABLED: u8 = 2;
    pub const FAULT: u8 = 3;
    pub const ESTOP: u8 = 4;
}

/// Control modes (`bus.messages.Mode`).
pub mod mode {
    pub const NONE: u8 = 0;
    pub const VOLTAGE: u8 = 1;
    pub const TORQUE: u8 = 2;
    pub const POSITION: u8 = 3;
    pub const DAMPING: u8 = 4;
}

/// Fault bits (`bus.messages.Fault`); all latch until ENABLE with ClearFaults.
pub mod fault {
    pub const COMM_TIMEOUT: u16 = 1 << 0;
    pub const CMD_NAN: u16 = 1 << 1;
    pub const CMD_RANGE: u16 = 1 << 2;
    pub const CMD_LENGTH: u16 = 1 << 3;
    pub const UNKNOWN_ID: u16 = 1 << 4;
    pub const OVERCURRENT: u16 = 1 << 5;
    pub const ESTOP: u16 = 1 << 6;
    pub const SENSOR: u16 = 1 << 7;
    pub const BAD_CONFIG: u16 = 1 << 8;
}

/// Ticks of output voltages kept to pair each sensor sample with its voltage.
const HISTORY: usize = 16;

/// Everything a board is configured with (`boards.config.BoardConfig`, as plain numbers).
#[derive(Clone, Debug, PartialEq)]
pub struct BoardParams {
    pub node_id: u32,
    pub joint_index: usize,
    pub law: LawConfig,
    pub velocity_filter_hz: f64,
    /// `round(watchdog_timeout_ms × 1e6)`, computed by the caller (Python's rounding).
    pub watchdog_ns: i64,
    pub torque_limit_nm: f64,
    pub voltage_limit_v: f64,
    pub accel_limit_rad_s2: f64,
    pub position_min_rad: f64,
    pub position_max_rad: f64,
    pub current_limit_a: f64,
    pub position_kp_v_per_rad: f64,
    pub position_kd_v_s_per_rad: f64,
    pub damping_v_s_per_rad: f64,
}

/// Event counters of one board, in trace order (`boards.firmware.BoardCounters`).
#[derive(Clone, Debug, Default)]
pub struct Counters {
    pub commands_ok: u64,
    pub rejected_nan: u64,
    pub rejected_range: u64,
    pub rejected_length: u64,
    pub rejected_unknown: u64,
    pub watchdog_trips: u64,
    pub saturations: u64,
    pub config_ok: u64,
    pub config_rejected: u64,
    pub sync_frames: u64,
    pub estops: u64,
    pub overcurrent_trips: u64,
    pub sensor_faults: u64,
}

impl Counters {
    pub const NAMES: [&'static str; 13] = [
        "commands_ok",
        "rejected_nan",
        "rejected_range",
        "rejected_length",
        "rejected_unknown",
        "watchdog_trips",
        "saturations",
        "config_ok",
        "config_rejected",
        "sync_frames",
        "estops",
        "overcurrent_trips",
        "sensor_faults",
    ];

    /// The counters in field order.
    pub fn values(&self) -> [u64; 13] {
        [
            self.commands_ok,
            self.rejected_nan,
            self.rejected_range,
            self.rejected_length,
            self.rejected_unknown,
            self.watchdog_trips,
            self.saturations,
            self.config_ok,
            self.config_rejected,
            self.sync_frames,
            self.estops,
            self.overcurrent_trips,
            self.sensor_faults,
        ]
    }

    /// Everything rejected: STATUS' `Rejected` field (saturated at 255 on the wire).
    pub fn rejected(&self) -> u64 {
        self.rejected_nan
            + self.rejected_range
            + self.rejected_length
            + self.rejected_unknown
            + self.config_rejected
    }
}

/// One board's STATUS as of its last step (state as it was during that step).
#[derive(Clone, Copy, Debug)]
pub struct Status {
    pub node_id: u32,
    pub seq: u8,
    pub state: u8,
    pub mode: u8,
    pub faults: u16,
    /// NaN until the first sensor sample (INVALID on the wire).
    pub motor_position_rad: f64,
    pub link_position_rad: f64,
    pub motor_velocity_rad_s: f64,
    pub torque_nm: f64,
    pub current_a: f64,
    /// The voltage that produced the sample (eq. 3's v⁻), not the present output.
    pub voltage_v: f64,
    pub rejected_count: u64,
    /// Seq of the command in force when that voltage was output (-1: none).
    pub cmd_seq: i64,
}

/// One sensor sample of this board's joint (rad, rad, N·m, A) taken at `t_ns`.
#[derive(Clone, Copy, Debug)]
pub struct Sample {
    pub t_ns: i64,
    pub motor_position_rad: f64,
    pub link_position_rad: f64,
    pub torque_nm: f64,
    pub current_a: f64,
}

/// A decoded command frame (`bus.messages.Command`): the mode's reference `value` (V, N·m or
/// rad) and θ̈_ref (TORQUE only, else 0).
#[derive(Clone, Copy, Debug)]
pub struct Command {
    pub mode: u8,
    pub seq: i64,
    pub value: f64,
    pub accel_ref_rad_s2: f64,
}

/// One entry of the output history: the tick's time, its output and the command in force.
#[derive(Clone, Copy, Debug)]
struct Output {
    t_ns: i64,
    voltage_v: f64,
    cmd_seq: i64,
}

/// One motor board. The host calls the `on_*` handlers for a tick's frames, then `step`.
#[derive(Clone, Debug)]
pub struct Board {
    pub params: BoardParams,
    pub dt_s: f64,
    period_ns: i64,
    history: [Output; HISTORY],
    /// Seq of the last accepted command in force (-1: none yet).
    pub cmd_seq: i64,
    pub state: u8,
    pub mode: u8,
    pub faults: u16,
    pub counters: Counters,
    pub law: TorqueLaw,
    pub filter: JointFilter,
    /// The present output (V).
    pub voltage_v: f64,
    /// The reference in force: V, N·m or rad by mode.
    pub value: f64,
    pub accel_ref_rad_s2: f64,
    last_cmd_ns: i64,
    ticks: u64,
    law_saturated: bool,
    pub seq: u8,
    pub has_sample: bool,
    pub motor_position_rad: f64,
    pub link_position_rad: f64,
    pub torque_nm: f64,
    pub current_a: f64,
    /// The voltage that produced the current sample.
    pub sample_voltage_v: f64,
    /// The command in force when that voltage was output.
    pub sample_cmd_seq: i64,
    /// Ticks between that voltage's output and now.
    sample_age: i64,
    pub status: Status,
}

impl Board {
    /// A board in BOOT; `period_ns` > 0 is the tick period.
    pub fn new(params: BoardParams, period_ns: i64) -> Self {
        let dt_s = period_ns as f64 / 1e9;
        let law = TorqueLaw::new(&params.law, dt_s, params.voltage_limit_v);
        let filter = JointFilter::new(params.velocity_filter_hz, dt_s);
        let mut b = Board {
            params,
            dt_s,
            period_ns,
            history: [Output {
                t_ns: -1,
                voltage_v: 0.0,
                cmd_seq: -1,
            }; HISTORY],
            cmd_seq: -1,
            state: state::BOOT,
            mode: mode::NONE,
            faults: 0,
            counters: Counters::default(),
            law,
            filter,
            voltage_v: 0.0,
            value: 0.0,
            accel_ref_rad_s2: 0.0,
            last_cmd_ns: 0,
            ticks: 0,
            law_saturated: false,
            seq: 0,
            has_sample: false,
            motor_position_rad: 0.0,
            link_position_rad: 0.0,
            torque_nm: 0.0,
            current_a: 0.0,
            sample_voltage_v: 0.0,
            sample_cmd_seq: -1,
            sample_age: 2,
            status: Status {
                node_id: 0,
                seq: 0,
                state: 0,
                mode: 0,
                faults: 0,
                motor_position_rad: f64::NAN,
                link_position_rad: f64::NAN,
                motor_velocity_rad_s: f64::NAN,
                torque_nm: f64::NAN,
                current_a: f64::NAN,
                voltage_v: 0.0,
                rejected_count: 0,
                cmd_seq: -1,
            },
        };
        b.status = b.make_status();
        b
    }

    // ------------------------------------------------------------------ frame handlers

    pub fn on_command(&mut self, t_ns: i64, cmd: &Command) {
        let (value, accel) = (cmd.value, cmd.accel_ref_rad_s2);
        if value.is_nan() || accel.is_nan() {
            self.faults |= fault::CMD_NAN;
            self.counters.rejected_nan += 1;
            return;
        }
        let p = &self.params;
        let ok = match cmd.mode {
            mode::TORQUE => value.abs() <= p.torque_limit_nm && accel.abs() <= p.accel_limit_rad_s2,
            mode::VOLTAGE => value.abs() <= p.voltage_limit_v,
            mode::POSITION => p.position_min_rad <= value && value <= p.position_max_rad,
            m => m == mode::DAMPING,
        };
        if !ok {
            self.faults |= fault::CMD_RANGE;
            self.counters.rejected_range += 1;
            return;
        }
        self.counters.commands_ok += 1;
        if self.state != state::ENABLED {
            return;
        }
        self.last_cmd_ns = t_ns;
        self.cmd_seq = cmd.seq;
        if cmd.mode != self.mode && cmd.mode == mode::TORQUE {
            self.law
                .reset(&self.params.law, self.dt_s, self.params.voltage_limit_v);
        }
        self.mode = cmd.mode;
        self.value = value;
        self.accel_ref_rad_s2 = if cmd.mode == mode::TORQUE { accel } else { 0.0 };
    }

    pub fn on_enable(&mut self, t_ns: i64, enable: bool, clear_faults: bool) {
        if self.state == state::BOOT {
            return;
        }
        if clear_faults {
            self.faults = 0;
            if self.state == state::FAULT || self.state == state::ESTOP {
                self.state = state::IDLE;
                self.mode = mode::NONE;
            }
        }
        if enable {
            if self.state == state::IDLE {
                self.state = state::ENABLED;
                self.mode = mode::NONE;
                self.last_cmd_ns = t_ns;
            }
        } else if self.state == state::ENABLED {
            self.state = state::IDLE;
            self.mode = mode::NONE;
        }
    }

    /// A CONFIG frame the configuration rejected (validated by the Python side).
    pub fn reject_config(&mut self) {
        self.faults |= fault::BAD_CONFIG;
        self.counters.config_rejected += 1;
    }

    /// A CONFIG frame accepted: switch to `new` while running (the law keeps its state
    /// unless the law changes).
    pub fn apply_config(&mut self, new: BoardParams) {
        if new.law.law != self.params.law.law {
            self.law = TorqueLaw::new(&new.law, self.dt_s, new.voltage_limit_v);
        } else {
            self.law.reconfigure(&new.law, new.voltage_limit_v);
        }
        if new.velocity_filter_hz != self.params.velocity_filter_hz {
            self.filter.set_cutoff(new.velocity_filter_hz);
        }
        self.params = new;
        self.counters.config_ok += 1;
    }

    pub fn on_estop(&mut self) {
        self.state = state::ESTOP;
        self.mode = if self.faults & fault::SENSOR != 0 {
            mode::NONE
        } else {
            mode::DAMPING
        };
        self.faults |= fault::ESTOP;
        self.counters.estops += 1;
    }

    pub fn on_sync(&mut self) {
        self.counters.sync_frames += 1;
    }

    pub fn reject_length(&mut self) {
        self.faults |= fault::CMD_LENGTH;
        self.counters.rejected_length += 1;
    }

    pub fn reject_unknown(&mut self) {
        self.faults |= fault::UNKNOWN_ID;
        self.counters.rejected_unknown += 1;
    }

    pub fn reject_range(&mut self) {
        self.faults |= fault::CMD_RANGE;
        self.counters.rejected_range += 1;
    }

    // ------------------------------------------------------------------ the control tick

    fn trip(&mut self, f: u16) {
        self.faults |= f;
        if self.state != state::ESTOP {
            self.state = state::FAULT;
        }
        self.mode = if self.faults & fault::SENSOR != 0 {
            mode::NONE
        } else {
            mode::DAMPING
        };
    }

    /// Run one tick on this tick's sensor sample (None: none yet); returns the voltage to
    /// apply over `[t_ns, t_ns + period]`. No fresh sample gives 0 V.
    pub fn step(&mut self, t_ns: i64, sample: Option<&Sample>) -> f64 {
        self.seq = (self.ticks & 0xFF) as u8;
        let mut fresh = false;
        if let Some(s) = sample {
            let (pos, link, tau, cur) = (
                s.motor_position_rad,
                s.link_position_rad,
                s.torque_nm,
                s.current_a,
            );
            if (pos + link + tau + cur).is_finite() {
                self.filter.update(pos, s.t_ns);
                self.sample_voltage_v = self.voltage_during(s.t_ns);
                self.sample_age = (t_ns - s.t_ns).div_euclid(self.period_ns) + 1;
                self.motor_position_rad = pos;
                self.link_position_rad = link;
                self.torque_nm = tau;
                self.current_a = cur;
                self.has_sample = true;
                fresh = true;
                if cur.abs() > self.params.current_limit_a {
                    if self.faults & fault::OVERCURRENT == 0 {
                        self.counters.overcurrent_trips += 1;
                    }
                    self.trip(fault::OVERCURRENT);
                }
            } else {
                if self.faults & fault::SENSOR == 0 {
                    self.counters.sensor_faults += 1;
                }
                self.trip(fault::SENSOR);
            }
        }
        if self.state == state::ENABLED && t_ns - self.last_cmd_ns >= self.params.watchdog_ns {
            self.counters.watchdog_trips += 1;
            self.trip(fault::COMM_TIMEOUT);
        }

        self.law_saturated = false;
        let mut v = if fresh { self.output() } else { 0.0 };
        let lim = self.params.voltage_limit_v;
        if v > lim || v < -lim {
            v = if v > lim { lim } else { -lim };
            self.counters.saturations += 1;
        } else if self.law_saturated {
            self.counters.saturations += 1;
        }
        self.voltage_v = v;
        let slot = t_ns.div_euclid(self.period_ns).rem_euclid(HISTORY as i64) as usize;
        self.history[slot] = Output {
            t_ns,
            voltage_v: v,
            cmd_seq: self.cmd_seq,
        };
        self.status = self.make_status();
        if self.state == state::BOOT {
            self.state = state::IDLE;
        }
        self.ticks += 1;
        v
    }

    /// The voltage applied over the period that ended at `sample_t_ns`: the output of the
    /// tick one period earlier (0 V before the first output).
    fn voltage_during(&mut self, sample_t_ns: i64) -> f64 {
        let t = sample_t_ns - self.period_ns;
        let slot = t.div_euclid(self.period_ns).rem_euclid(HISTORY as i64) as usize;
        let out = self.history[slot];
        if out.t_ns == t {
            self.sample_cmd_seq = out.cmd_seq;
            return out.voltage_v;
        }
        if self.ticks == 0 || t < 0 {
            0.0
        } else {
            self.voltage_v
        }
    }

    fn output(&mut self) -> f64 {
        let p = &self.params;
        let velocity = self.filter.velocity_rad_s;
        match (self.state, self.mode) {
            (state::ENABLED, mode::VOLTAGE) => self.value,
            (state::ENABLED, mode::TORQUE) => {
                let meas = Measurement {
                    velocity_rad_s: velocity,
                    accel_rad_s2: self.filter.accel_rad_s2,
                    torque_nm: self.torque_nm,
                    voltage_prev_v: self.sample_voltage_v,
                    voltage_age_steps: self.sample_age,
                };
                let v = self.law.update(self.value, self.accel_ref_rad_s2, &meas);
                self.law_saturated = self.law.saturated;
                v
            }
            (state::ENABLED, mode::POSITION) => {
                let err = self.value - self.motor_position_rad;
                p.position_kp_v_per_rad * err - p.position_kd_v_s_per_rad * velocity
            }
            (state::ENABLED, mode::DAMPING)
            | (state::FAULT, mode::DAMPING)
            | (state::ESTOP, mode::DAMPING) => -p.damping_v_s_per_rad * velocity,
            _ => 0.0,
        }
    }

    // ------------------------------------------------------------------ reporting

    /// The torque reference in force (NaN unless ENABLED in TORQUE mode).
    pub fn tau_ref_nm(&self) -> f64 {
        if self.state == state::ENABLED && self.mode == mode::TORQUE {
            self.value
        } else {
            f64::NAN
        }
    }

    fn make_status(&self) -> Status {
        let (pos, link, vel, tau, cur) = if self.has_sample {
            (
                self.motor_position_rad,
                self.link_position_rad,
                self.filter.velocity_rad_s,
                self.torque_nm,
                self.current_a,
            )
        } else {
            (f64::NAN, f64::NAN, f64::NAN, f64::NAN, f64::NAN)
        };
        Status {
            node_id: self.params.node_id,
            seq: self.seq,
            state: self.state,
            mode: self.mode,
            faults: self.faults,
            motor_position_rad: pos,
            link_position_rad: link,
            motor_velocity_rad_s: vel,
            torque_nm: tau,
            current_a: cur,
            voltage_v: self.sample_voltage_v,
            rejected_count: self.counters.rejected(),
            cmd_seq: self.sample_cmd_seq,
        }
    }
}
