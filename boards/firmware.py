"""The firmware of one motor board (ARCHITECTURE.md §7): the **reference implementation**.

This Python :class:`Board` is the test oracle of the native firmware (``native/src/
firmware.rs``, run by :class:`boards.host.BoardHost` through ``hw_native.BoardHostCore``):
the property tests run both side by side and require bit-identical voltages, STATUS bytes
and trace signals. The reference host :class:`boards.reference.ReferenceBoardHost` drives it.

State machine::

    BOOT ──(one tick)──▶ IDLE ──ENABLE(1)──▶ ENABLED(mode) ──ENABLE(0)──▶ IDLE
                                                 │ watchdog / overcurrent / bad sensor
                                                 ▼
                       any state ──ESTOP──▶ ESTOP (DAMPING)   FAULT (latched, DAMPING)
                       FAULT, ESTOP ──ENABLE(clear_faults=1)──▶ IDLE

* ENABLED starts in mode NONE (0 V); each valid command selects its mode by its frame:
  VOLTAGE (apply the PC's voltage), TORQUE (on-board torque law, τ_ref + θ̈_ref),
  POSITION (stiff PD on the motor-side position), DAMPING (v = −kd θ̇).
* Every command is validated: NaN → CMD_NAN, outside the limits → CMD_RANGE; a rejected
  command is counted, flagged, keeps the previous valid command in force and does not feed
  the watchdog. Wrong lengths (CMD_LENGTH) and unknown ids (UNKNOWN_ID) are detected by the
  host's decoder and reported here with :meth:`Board.reject_length` / :meth:`reject_unknown`.
* Fault bits latch until ENABLE(clear_faults=1). Validation faults only flag (the board stays
  ENABLED); COMM_TIMEOUT (watchdog), OVERCURRENT and SENSOR move the board to FAULT, whose
  mode is DAMPING (0 V if the sensors themselves are bad). ESTOP (from any node, acted on in
  the tick it arrives) latches the ESTOP bit and damps the same way. In every state
  the board keeps running and sending STATUS.
* ENABLE frames are ignored during BOOT; commands are counted as valid in any state but act
  only in ENABLED. ENABLE(1, clear_faults=1) clears first, then enables.

Timing: at tick ``t`` the board computes from the sensor sample of ``t − period`` and its
output is applied over ``[t, t + period]``. The sample was produced under the output of
``t − 2 periods``; the board pairs every sample with that voltage (looked up by the sample's
``t_ns``), feeds it to the torque law as v⁻ and reports it in STATUS.voltage_v, so each
STATUS is a consistent (voltage, current, position, torque) set for eq. 1 and eq. 3.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Final

from boards.config import BoardConfig
from boards.params import apply_param
from boards.torque_laws import JointFilter, TorqueMeasurement, make_torque_law
from bus.clock import TickClock
from bus.errors import ConfigError
from bus.messages import BoardState, Command, ConfigParam, Enable, Fault, Mode, PlantSensors, Status

_NAN: Final = math.nan
_HISTORY: Final = 16  # ticks of output voltages kept to pair each sensor sample with its voltage
# the enum members and classes the tick uses, bound once (an Enum class attribute lookup is
# slow)
_BOOT: Final = BoardState.BOOT
_IDLE: Final = BoardState.IDLE
_ENABLED: Final = BoardState.ENABLED
_FAULT: Final = BoardState.FAULT
_ESTOP: Final = BoardState.ESTOP
_VOLTAGE: Final = Mode.VOLTAGE
_TORQUE: Final = Mode.TORQUE
_POSITION: Final = Mode.POSITION
_DAMPING: Final = Mode.DAMPING
_Status: Final = Status
_TorqueMeasurement: Final = TorqueMeasurement
_isfinite: Final = math.isfinite


@dataclass(slots=True)
class BoardCounters:
    """Event counters of one board, in trace order."""

    commands_ok: int = 0
    rejected_nan: int = 0
    rejected_range: int = 0
    rejected_length: int = 0
    rejected_unknown: int = 0
    watchdog_trips: int = 0
    saturations: int = 0
    config_ok: int = 0
    config_rejected: int = 0
    sync_frames: int = 0
    estops: int = 0
    overcurrent_trips: int = 0
    sensor_faults: int = 0

    def as_floats(self) -> tuple[float, ...]:
        """The counters as floats, in field order (a board's per-tick trace values)."""
        return (
            float(self.commands_ok),
            float(self.rejected_nan),
            float(self.rejected_range),
            float(self.rejected_length),
            float(self.rejected_unknown),
            float(self.watchdog_trips),
            float(self.saturations),
            float(self.config_ok),
            float(self.config_rejected),
            float(self.sync_frames),
            float(self.estops),
            float(self.overcurrent_trips),
            float(self.sensor_faults),
        )

    @property
    def rejected(self) -> int:
        """Everything rejected: the ``Rejected`` field of STATUS (saturates at 255 on the wire)."""
        return (
            self.rejected_nan
            + self.rejected_range
            + self.rejected_length
            + self.rejected_unknown
            + self.config_rejected
        )


COUNTER_NAMES: tuple[str, ...] = tuple(f.name for f in fields(BoardCounters))


class Board:
    """One motor board. The host calls the ``on_*`` handlers for this tick's frames, then
    :meth:`step` once, then :meth:`status`."""

    def __init__(self, config: BoardConfig, tick_hz: float = 1000.0) -> None:
        self.reset(config, tick_hz)

    def reset(self, config: BoardConfig, tick_hz: float = 1000.0) -> None:
        self.config = config
        clock = TickClock(tick_hz)
        self.dt_s = clock.period_s
        self._period_ns = clock.period_ns
        self._hist: list[tuple[int, float, int]] = [(-1, 0.0, -1)] * _HISTORY
        self.cmd_seq = -1  # seq of the last accepted command in force
        self.state = BoardState.BOOT
        self.mode = Mode.NONE
        self.faults = Fault.NONE
        self.counters = BoardCounters()
        self.law = make_torque_law(config.torque_law, self.dt_s, config.voltage_limit_v)
        self.filter = JointFilter(config.torque_law.velocity_filter_hz, self.dt_s)
        self._watchdog_ns = round(config.watchdog_timeout_ms * 1e6)
        self._take_limits(config)
        self.voltage_v = 0.0
        self.value = 0.0  # the reference in force: V, N·m or rad by mode
        self.accel_ref_rad_s2 = 0.0
        self._last_cmd_ns = 0
        self._ticks = 0
        self._law_saturated = False
        self.seq = 0
        self.has_sample = False
        self.motor_position_rad = 0.0
        self.link_position_rad = 0.0
        self.torque_nm = 0.0
        self.current_a = 0.0
        self.sample_voltage_v = 0.0  # the voltage that produced the current sample
        self.sample_cmd_seq = -1  # the command in force when that voltage was output
        self._sample_age = 2  # ticks between that voltage's output and now
        self._status = self._make_status()

    # ------------------------------------------------------------------ frame handlers

    def on_command(self, t_ns: int, cmd: Command) -> None:
        counters = self.counters
        value, accel = cmd.value, cmd.accel_ref_rad_s2
        if value != value or accel != accel:
            self.faults |= Fault.CMD_NAN
            counters.rejected_nan += 1
            return
        mode = cmd.mode
        if mode == _TORQUE:
            ok = abs(value) <= self._tau_lim and abs(accel) <= self._accel_lim
        elif mode == _VOLTAGE:
            ok = abs(value) <= self._v_lim
        elif mode == _POSITION:
            ok = self._pos_min <= value <= self._pos_max
        else:
            ok = mode == _DAMPING
        if not ok:
            self.faults |= Fault.CMD_RANGE
            counters.rejected_range += 1
            return
        counters.commands_ok += 1
        if self.state != _ENABLED:
            return
        self._last_cmd_ns = t_ns
        self.cmd_seq = cmd.seq
        if mode != self.mode and mode == _TORQUE:
            c = self.config
            self.law.reset(c.torque_law, self.dt_s, c.voltage_limit_v)
        self.mode = mode
        self.value = value
        self.accel_ref_rad_s2 = accel if mode == _TORQUE else 0.0

    def on_enable(self, t_ns: int, msg: Enable) -> None:
        if self.state == BoardState.BOOT:
            return
        if msg.clear_faults:
            self.faults = Fault.NONE
            if self.state in (BoardState.FAULT, BoardState.ESTOP):
                self.state, self.mode = BoardState.IDLE, Mode.NONE
        if msg.enable:
            if self.state == BoardState.IDLE:
                self.state, self.mode = BoardState.ENABLED, Mode.NONE
                self._last_cmd_ns = t_ns
        elif self.state == BoardState.ENABLED:
            self.state, self.mode = BoardState.IDLE, Mode.NONE

    def on_config(self, msg: ConfigParam) -> None:
        try:
            new = apply_param(self.config, msg.param_id, msg.value)
        except ConfigError:
            self.faults |= Fault.BAD_CONFIG
            self.counters.config_rejected += 1
            return
        self.apply_config(new)
        self.counters.config_ok += 1

    def apply_config(self, new: BoardConfig) -> None:
        """Switch to ``new`` while running: the law keeps its state unless the law changes."""
        old, self.config = self.config, new
        law = new.torque_law
        if law.law != old.torque_law.law:
            self.law = make_torque_law(law, self.dt_s, new.voltage_limit_v)
        else:
            self.law.reconfigure(law, new.voltage_limit_v)
        if law.velocity_filter_hz != old.torque_law.velocity_filter_hz:
            self.filter.set_cutoff(law.velocity_filter_hz)
        self._watchdog_ns = round(new.watchdog_timeout_ms * 1e6)
        self._take_limits(new)

    def _take_limits(self, c: BoardConfig) -> None:
        """The numbers the tick reads, as plain attributes (a config attribute costs a
        lookup each time)."""
        self._joint = c.joint_index
        self._node_id = c.node_id
        self._v_lim = c.voltage_limit_v
        self._i_lim = c.current_limit_a
        self._tau_lim = c.torque_limit_nm
        self._accel_lim = c.accel_limit_rad_s2
        self._pos_min, self._pos_max = c.position_min_rad, c.position_max_rad
        self._pos_kp, self._pos_kd = c.position_kp_v_per_rad, c.position_kd_v_s_per_rad
        self._damping = c.damping_v_s_per_rad

    def on_estop(self) -> None:
        self.state = BoardState.ESTOP
        self.mode = Mode.NONE if self.faults & Fault.SENSOR else Mode.DAMPING
        self.faults |= Fault.ESTOP
        self.counters.estops += 1

    def on_sync(self) -> None:
        self.counters.sync_frames += 1

    def reject_length(self) -> None:
        self.faults |= Fault.CMD_LENGTH
        self.counters.rejected_length += 1

    def reject_unknown(self) -> None:
        self.faults |= Fault.UNKNOWN_ID
        self.counters.rejected_unknown += 1

    def reject_range(self) -> None:
        self.faults |= Fault.CMD_RANGE
        self.counters.rejected_range += 1

    # ------------------------------------------------------------------ the control tick

    def _trip(self, fault: Fault) -> None:
        self.faults |= fault
        if self.state != BoardState.ESTOP:
            self.state = BoardState.FAULT
        self.mode = Mode.NONE if self.faults & Fault.SENSOR else Mode.DAMPING

    def step(self, t_ns: int, sensors: PlantSensors | None) -> float:
        """Run one tick on this tick's sensor sample; returns the voltage to apply over
        ``[t_ns, t_ns + period]``. No sample (start-up) gives 0 V."""
        self.seq = self._ticks & 0xFF
        fresh = False
        if sensors is not None:
            j = self._joint
            pos = sensors.motor_position_rad[j]
            link = sensors.link_position_rad[j]
            tau = sensors.torque_nm[j]
            cur = sensors.motor_current_a[j]
            if _isfinite(pos + link + tau + cur):
                self.filter.update(pos, sensors.t_ns)
                self.sample_voltage_v = self._voltage_during(sensors.t_ns)
                self._sample_age = (t_ns - sensors.t_ns) // self._period_ns + 1
                self.motor_position_rad, self.link_position_rad = pos, link
                self.torque_nm, self.current_a = tau, cur
                self.has_sample = fresh = True
                if abs(cur) > self._i_lim:
                    if not self.faults & Fault.OVERCURRENT:
                        self.counters.overcurrent_trips += 1
                    self._trip(Fault.OVERCURRENT)
            else:
                if not self.faults & Fault.SENSOR:
                    self.counters.sensor_faults += 1
                self._trip(Fault.SENSOR)
        if self.state == _ENABLED and t_ns - self._last_cmd_ns >= self._watchdog_ns:
            self.counters.watchdog_trips += 1
            self._trip(Fault.COMM_TIMEOUT)

        self._law_saturated = False
        v = self._output() if fresh else 0.0
        lim = self._v_lim
        if v > lim or v < -lim:
            v = lim if v > lim else -lim
            self.counters.saturations += 1
        elif self._law_saturated:
            self.counters.saturations += 1
        self.voltage_v = v
        self._hist[(t_ns // self._period_ns) % _HISTORY] = (t_ns, v, self.cmd_seq)
        self._status = self._make_status()
        if self.state == _BOOT:
            self.state = _IDLE
        self._ticks += 1
        return v

    def _voltage_during(self, sample_t_ns: int) -> float:
        """The voltage applied over the period that ended at ``sample_t_ns``: the output of
        the tick one period earlier (0 V before the first output)."""
        t = sample_t_ns - self._period_ns
        stored_t, v, seq = self._hist[(t // self._period_ns) % _HISTORY]
        if stored_t == t:
            self.sample_cmd_seq = seq
            return v
        return 0.0 if self._ticks == 0 or t < 0 else self.voltage_v

    def _output(self) -> float:
        state = self.state
        if state == _ENABLED:
            mode = self.mode
            if mode == _VOLTAGE:
                return self.value
            if mode == _TORQUE:
                f = self.filter
                meas = _TorqueMeasurement(
                    f.velocity_rad_s,
                    f.accel_rad_s2,
                    self.torque_nm,
                    self.sample_voltage_v,
                    self._sample_age,
                )
                v = self.law.update(self.value, self.accel_ref_rad_s2, meas)
                self._law_saturated = self.law.saturated
                return v
            if mode == _POSITION:
                err = self.value - self.motor_position_rad
                return self._pos_kp * err - self._pos_kd * self.filter.velocity_rad_s
            if mode == _DAMPING:
                return -self._damping * self.filter.velocity_rad_s
            return 0.0
        if self.mode == _DAMPING and state in (_FAULT, _ESTOP):
            return -self._damping * self.filter.velocity_rad_s
        return 0.0

    # ------------------------------------------------------------------ reporting

    @property
    def velocity_rad_s(self) -> float:
        """θ̇ of the joint filter (rad/s)."""
        return self.filter.velocity_rad_s

    @property
    def accel_rad_s2(self) -> float:
        """θ̈ of the joint filter (rad/s²)."""
        return self.filter.accel_rad_s2

    @property
    def law_name(self) -> str:
        """The torque law running (``pi``, ``ff``, ``ffp``, ``le_tien``)."""
        return self.law.name

    @property
    def law_kp(self) -> float:
        """The law's proportional gain in force (V/N·m; 0 for ``ff``)."""
        return self.law.kp

    @property
    def tau_ref_nm(self) -> float:
        """The torque reference in force (NaN unless ENABLED in TORQUE mode)."""
        if self.state == _ENABLED and self.mode == _TORQUE:
            return self.value
        return _NAN

    def status(self) -> Status:
        """STATUS of the last step (state as it was during that step, so tick 0 reports
        BOOT). Sensor fields are NaN (INVALID on the wire) until the first sample;
        ``voltage_v`` is the voltage that produced the sample (see the module docstring),
        the board's present output is :attr:`voltage_v`."""
        return self._status

    def _make_status(self) -> Status:
        if self.has_sample:
            pos, link = self.motor_position_rad, self.link_position_rad
            vel, tau, cur = self.filter.velocity_rad_s, self.torque_nm, self.current_a
        else:
            pos = link = vel = tau = cur = _NAN
        return _Status(  # positional (faster than keywords): Status's field order
            self._node_id,
            self.seq,
            self.state,
            self.mode,
            self.faults,
            pos,
            link,
            vel,
            tau,
            cur,
            self.sample_voltage_v,
            self.counters.rejected,
            self.sample_cmd_seq,
        )
