"""The board host: every motor board of one CAN bus, as one component, running natively.

The firmware of all the host's boards, the dispatch of a tick's frames and the STATUS
encoding run in one native object, ``hw_native.BoardHostCore`` (``native/src/``): two calls
per tick. The semantics are exactly those of the Python oracle,
:class:`boards.reference.ReferenceBoardHost` with :class:`boards.firmware.Board` (see there
for the dispatch rules and the firmware's state machine); property tests assert the two
bit-identical (voltages, STATUS bytes, trace signals) on random frames and samples.

CONFIG frames are validated here, in Python (the pydantic configuration model,
:func:`boards.params.apply_param`): the native dispatch stops at one, this host applies or
rejects it and resumes, so frame order is preserved exactly.

STATUS.voltage_v is the voltage that produced the STATUS' sensor sample; the signal
``board/<joint>/voltage_v`` and ``MotorVoltages`` carry the present output. ``tau_ref_nm``
is NaN unless the board is ENABLED in TORQUE mode. Nothing raises out of
:meth:`BoardHost.step` for a bad frame or a bad sensor value.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Final

from boards.config import BoardConfig, BoardHostConfig
from boards.firmware import BoardCounters
from boards.params import LAW_CODES, apply_param
from boards.signals import HostCounters, host_signal_names
from bus.clock import TickClock
from bus.component import Component
from bus.errors import ConfigError
from bus.messages import (
    BoardHostInputs,
    BoardHostOutputs,
    BoardState,
    CanFrame,
    Fault,
    Mode,
    MotorVoltages,
)
from bus.native import hw_native

_MotorVoltages: Final = MotorVoltages
_BoardHostOutputs: Final = BoardHostOutputs
_WATCHDOG_MAX_NS: Final = 1 << 62  # a longer timeout never trips within an int64 clock


def board_params(c: BoardConfig) -> hw_native.BoardParams:
    """``c`` as the plain numbers of ``hw_native.BoardParams`` (the law as its code in
    :data:`boards.params.LAW_CODES`, the watchdog rounded to nanoseconds as the oracle does)."""
    law, m = c.torque_law, c.torque_law.model
    return hw_native.BoardParams(
        node_id=c.node_id,
        joint_index=c.joint_index,
        law=LAW_CODES.index(law.law),
        kp_v_per_nm=law.kp_v_per_nm,
        ki_v_per_nm_s=law.ki_v_per_nm_s,
        coulomb_factor=law.coulomb_factor,
        observer_gain_rad_s=law.observer_gain_rad_s,
        velocity_filter_hz=law.velocity_filter_hz,
        friction_estimate_limit_nm=law.friction_estimate_limit_nm,
        gear_ratio=m.gear_ratio,
        torque_constant_nm_a=m.torque_constant_nm_a,
        back_emf_v_s_rad=m.back_emf_v_s_rad,
        resistance_ohm=m.resistance_ohm,
        rotor_inertia_kg_m2=m.rotor_inertia_kg_m2,
        coulomb_friction_nm=m.coulomb_friction_nm,
        viscous_friction_nm_s_rad=m.viscous_friction_nm_s_rad,
        watchdog_ns=min(round(c.watchdog_timeout_ms * 1e6), _WATCHDOG_MAX_NS),
        torque_limit_nm=c.torque_limit_nm,
        voltage_limit_v=c.voltage_limit_v,
        accel_limit_rad_s2=c.accel_limit_rad_s2,
        position_min_rad=c.position_min_rad,
        position_max_rad=c.position_max_rad,
        current_limit_a=c.current_limit_a,
        position_kp_v_per_rad=c.position_kp_v_per_rad,
        position_kd_v_s_per_rad=c.position_kd_v_s_per_rad,
        damping_v_s_per_rad=c.damping_v_s_per_rad,
    )


@dataclass(frozen=True, slots=True)
class BoardView:
    """A snapshot of one native board, taken by :meth:`BoardHost.board` (tests, debugging).

    The same names as the oracle's :class:`boards.firmware.Board` attributes: positions in
    rad, velocity rad/s, acceleration rad/s², torques N·m, current A, voltages V.
    ``voltage_v`` is the present output, ``sample_voltage_v`` the one that produced the
    present sample; ``tau_ref_nm`` is NaN unless ENABLED in TORQUE mode.
    """

    config: BoardConfig
    state: BoardState
    mode: Mode
    faults: Fault
    counters: BoardCounters
    voltage_v: float
    tau_ref_nm: float
    motor_position_rad: float
    link_position_rad: float
    torque_nm: float
    current_a: float
    sample_voltage_v: float
    sample_cmd_seq: int
    velocity_rad_s: float
    accel_rad_s2: float
    friction_estimate_nm: float
    law_name: str
    law_kp: float


class BoardHost(Component[BoardHostConfig, BoardHostInputs, BoardHostOutputs]):
    """Runs the boards of one bus (natively). ``joint_indices`` are the plant joints this
    host drives, in node-id order; its ``MotorVoltages`` hold 0.0 for every other joint."""

    name = "boards"

    def __init__(self, config: BoardHostConfig | None = None) -> None:
        if config is not None:
            self.reset(config)

    def reset(self, config: BoardHostConfig) -> None:
        self.config = config
        self.name = f"boards/{config.bus}"
        ordered = sorted(config.boards, key=lambda b: b.node_id)
        self._configs: list[BoardConfig] = list(ordered)  # in force, CONFIG frames included
        self._index = {b.node_id: i for i, b in enumerate(ordered)}
        self.joint_indices: tuple[int, ...] = tuple(b.joint_index for b in ordered)
        self._core = hw_native.BoardHostCore(
            [board_params(b) for b in ordered],
            TickClock(config.tick_hz).period_ns,
            config.fd,
            config.n_joints,
            list(config.foreign_node_ids),
            CanFrame,
        )
        self._seq = 0
        self._keys = host_signal_names(config)

    # ------------------------------------------------------------------ the tick

    def step(self, t_ns: int, inputs: BoardHostInputs) -> BoardHostOutputs:
        core = self._core
        frames = inputs.frames
        if frames:
            request = core.dispatch(t_ns, frames)
            while request is not None:  # a CONFIG frame: validated here, then resume
                self._config_frame(request[1], request[2], request[3])
                request = core.dispatch(t_ns, frames, request[0] + 1)
        volts, status = core.step(t_ns, inputs.sensors)
        voltages = _MotorVoltages(t_ns, self._seq, volts)
        self._seq += 1
        return _BoardHostOutputs(voltages, status)

    def _config_frame(self, i: int, param_id: int, value: float) -> None:
        """Board ``i``'s CONFIG frame: apply it, or reject it (BAD_CONFIG), as the oracle's
        ``Board.on_config``."""
        try:
            new = apply_param(self._configs[i], param_id, value)
        except ConfigError:
            self._core.reject_config(i)
            return
        self._configs[i] = new
        self._core.apply_config(i, board_params(new))

    # ------------------------------------------------------------------ reporting

    def signals(self) -> Mapping[str, float]:
        return dict(zip(self._keys, self.signal_values(), strict=True))

    @property
    def signal_names(self) -> tuple[str, ...]:
        return self._keys

    def signal_values(self) -> tuple[float, ...]:
        values: tuple[float, ...] = self._core.signal_values()
        return values

    @property
    def counters(self) -> HostCounters:
        """The host counters (a copy)."""
        return HostCounters(*self._core.counters)

    def board(self, node_id: int) -> BoardView:
        """A snapshot of the board with ``node_id`` (KeyError if it is not on this host)."""
        i = self._index[node_id]
        s = self._core.board_snapshot(i)
        c = s["counters"]
        return BoardView(
            config=self._configs[i],
            state=BoardState(s["state"]),
            mode=Mode(s["mode"]),
            faults=Fault(s["faults"]),
            counters=BoardCounters(**c),
            voltage_v=s["voltage_v"],
            tau_ref_nm=s["tau_ref_nm"],
            motor_position_rad=s["motor_position_rad"],
            link_position_rad=s["link_position_rad"],
            torque_nm=s["torque_nm"],
            current_a=s["current_a"],
            sample_voltage_v=s["sample_voltage_v"],
            sample_cmd_seq=s["sample_cmd_seq"],
            velocity_rad_s=s["velocity_rad_s"],
            accel_rad_s2=s["accel_rad_s2"],
            friction_estimate_nm=s["friction_estimate_nm"],
            law_name=LAW_CODES[s["law"]],
            law_kp=s["law_kp"],
        )

    @property
    def boards(self) -> tuple[BoardView, ...]:
        """Snapshots of every board, in node-id order."""
        return tuple(self.board(c.node_id) for c in self._configs)
