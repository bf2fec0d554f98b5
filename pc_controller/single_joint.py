"""The robot-PC controller of the single-joint bench (paper §V.A) as a component."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Final

from boards.torque_laws import JointFilter, TorqueMeasurement, make_torque_law
from bus.can.codec import encode_command, encode_enable
from bus.clock import TickClock
from bus.component import Component
from bus.messages import BoardState, CanFrame, Command, Enable, Mode, PcInputs, PcOutputs
from pc_controller.config import PcControllerConfig
from pc_controller.injection import Injector
from pc_controller.joint_state import JointStateAssembler
from pc_controller.outer_pid import PositionPid
from pc_controller.trajectory import Reference, Trajectory

ENABLE_RETRY_NS: Final = 100_000_000
# enum members and classes bound once (an Enum class attribute lookup is slow)
_ENABLED: Final = BoardState.ENABLED
_TORQUE: Final = Mode.TORQUE
_VOLTAGE: Final = Mode.VOLTAGE
_Command: Final = Command
_PcOutputs: Final = PcOutputs
_JOINT_SIGNALS = (
    "q_ref_rad",
    "tau_ref_nm",
    "accel_ref_rad_s2",
    "voltage_cmd_v",
    "status_motor_position_rad",
    "status_link_position_rad",
    "status_torque_nm",
    "status_current_a",
    "status_voltage_v",
    "status_faults",
    "status_state",
    "status_seq_gaps",
    "commands_sent",
)
"""Per-joint trace signals, keyed ``pc/<joint>/<signal>`` in this order."""


class _Joint:
    """Per-joint PC state: outer loop, optional PC-side torque loop, last command."""

    def __init__(self, cfg: PcControllerConfig, node_id: int, name: str, dt_s: float) -> None:
        self.node_id, self.name = node_id, name
        self.pid = PositionPid(cfg.outer_pid, dt_s)
        self.law = make_torque_law(cfg.torque_law, dt_s)
        self.filter = JointFilter(cfg.torque_law.velocity_filter_hz, dt_s)
        self.seq = 0
        self.last_enable_ns = -(1 << 62)
        self.ref = Reference()
        self.tau_ref_nm = 0.0
        self.accel_ref_rad_s2 = 0.0  # θ̈_ref handed to the torque law (0 without accel_feedforward)
        self.voltage_cmd_v = 0.0
        self.commands_sent = 0


class SingleJointController(Component[PcControllerConfig, PcInputs, PcOutputs]):
    """Assembles joint state from STATUS, runs the outer PID and, in ``pc_loop`` mode, the
    torque law on the PC; sends ENABLE and one command per joint per tick."""

    name = "pc"

    def reset(self, config: PcControllerConfig) -> None:
        self.cfg = config
        self.clock = TickClock(config.tick_hz)
        dt = self.clock.period_s
        self.assembler = JointStateAssembler(
            [j.node_id for j in config.joints], round(config.stale_after_ms * 1e6)
        )
        self.joints = [_Joint(config, j.node_id, j.joint_name, dt) for j in config.joints]
        self.injector = Injector(config.injections, self.clock.period_ns)
        self.trajectory = Trajectory(config.trajectory)
        self._mode = config.mode
        self._bus = config.bus
        self._accel_ff = config.accel_feedforward
        names: list[str] = []
        for j in self.joints:
            names += (f"pc/{j.name}/{s}" for s in _JOINT_SIGNALS)
        names += ("pc/malformed_frames", "pc/stale_ticks", "pc/unknown_nodes", "pc/injected_frames")
        self._names = tuple(names)
        self._values: tuple[float, ...] = ()  # of the last step, in the order of _names

    def step(self, t_ns: int, inputs: PcInputs) -> PcOutputs:
        self.assembler.update(t_ns, [f for _, fs in inputs.frames for f in fs])
        t_s = t_ns * 1e-9
        frames: list[CanFrame] = []
        for j in self.joints:
            frames.extend(self._joint_frames(j, t_ns, t_s))
        frames.extend(self.injector.extra_frames(t_ns, self.joints[0].seq))
        self._record()
        return _PcOutputs(((self._bus, tuple(frames)),))

    def _joint_frames(self, j: _Joint, t_ns: int, t_s: float) -> list[CanFrame]:
        js = self.assembler.joints[j.node_id]
        st = js.status
        out: list[CanFrame] = []
        enabled = st is not None and st.state == _ENABLED
        if self.injector.reenable_due(j.node_id, t_ns):
            out.append(encode_enable(Enable(j.node_id, True, clear_faults=True), t_ns))
            j.last_enable_ns = t_ns
        elif (
            not enabled
            and (st is None or st.state in (BoardState.BOOT, BoardState.IDLE))
            and t_ns - j.last_enable_ns >= ENABLE_RETRY_NS
        ):
            out.append(encode_enable(Enable(j.node_id, True), t_ns))
            j.last_enable_ns = t_ns
        j.ref = ref = self.trajectory.at(t_s)
        j.accel_ref_rad_s2 = accel_ref = ref.accel_rad_s2 if self._accel_ff else 0.0
        q = st.motor_position_rad if st is not None else math.nan
        if st is not None:
            j.filter.update(st.motor_position_rad, js.t_ns)
        qd = js.velocity_rad_s
        if self.trajectory.kind == "torque_sine":
            j.tau_ref_nm = ref.torque_nm
        else:
            j.tau_ref_nm = j.pid.update(ref, q, qd) if st is not None else 0.0
        # commands stream to a board IDLE or ENABLED: one whose ENABLE is in flight gets its
        # first command one link delay after it, not a round trip (its watchdog runs from it)
        streaming = enabled or (st is not None and st.state == BoardState.IDLE)
        if not streaming or self.injector.silenced(j.node_id, t_ns):
            return out
        if not enabled and out:  # this tick's frame to the IDLE board is its ENABLE
            return out
        mode = self._mode
        if mode == "onboard":
            cmd = _Command(j.node_id, _TORQUE, j.seq, j.tau_ref_nm, accel_ref)
        elif mode == "voltage_pd":
            pd = self.cfg.voltage_pd
            v = pd.kp_v_rad * (ref.position_rad - q) + pd.kd_v_s_rad * (ref.velocity_rad_s - qd)
            j.voltage_cmd_v = self._clamp_v(v)
            cmd = _Command(j.node_id, _VOLTAGE, j.seq, j.voltage_cmd_v)
        else:  # pc_loop: the same torque law as the board, behind the PC link
            assert st is not None
            age = self._voltage_age(j, st.cmd_seq)
            w = j.filter.velocity_rad_s
            # θ̇ when the voltage acts: the filter's own lag plus the round trip, on θ̈_ref
            w_out = w + accel_ref * (age * self.clock.period_s + j.filter.velocity_lag_s)
            meas = TorqueMeasurement(
                velocity_rad_s=w,
                accel_rad_s2=j.filter.accel_rad_s2,
                torque_nm=st.torque_nm,
                voltage_prev_v=st.voltage_v,
                voltage_age_steps=age,
                velocity_at_output_rad_s=w_out if self.cfg.pc_loop_velocity_prediction else None,
            )
            j.voltage_cmd_v = self._clamp_v(j.law.update(j.tau_ref_nm, accel_ref, meas))
            cmd = _Command(j.node_id, _VOLTAGE, j.seq, j.voltage_cmd_v)
        j.seq = (j.seq + 1) & 0xFF
        j.commands_sent += 1
        out.append(encode_command(cmd, t_ns))
        return out

    @staticmethod
    def _voltage_age(j: _Joint, cmd_seq: int) -> int:
        """How many PC law steps ago the command behind STATUS.voltage_v was output (from the
        board's CmdSeq echo); 1 when the bus does not carry the echo (classic CAN)."""
        if cmd_seq < 0:
            return 1
        return max(1, (j.seq - cmd_seq) & 0xFF)

    def _clamp_v(self, v: float) -> float:
        lim = self.cfg.voltage_limit_v
        return min(max(v, -lim), lim)

    def _record(self) -> None:
        values: list[float] = []
        joints = self.assembler.joints
        nan = math.nan
        for j in self.joints:
            js = joints[j.node_id]
            st = js.status
            ref = j.ref
            values += (
                ref.position_rad,
                j.tau_ref_nm,
                j.accel_ref_rad_s2,
                j.voltage_cmd_v,
            )
            if st:
                values += (
                    st.motor_position_rad,
                    st.link_position_rad,
                    st.torque_nm,
                    st.current_a,
                    st.voltage_v,
                    float(int(st.faults)),
                    float(int(st.state)),
                )
            else:
                values += (nan, nan, nan, nan, nan, 0.0, -1.0)
            values += (float(js.seq_gaps), float(j.commands_sent))
        c = self.assembler.counters
        values += (
            float(c.malformed_frames),
            float(c.stale_ticks),
            float(c.unknown_nodes),
            float(sum(self.injector.sent.values())),
        )
        self._values = tuple(values)

    def signals(self) -> Mapping[str, float]:
        """The last step's signals ({} before the first step)."""
        if not self._values:
            return {}
        return dict(zip(self._names, self._values, strict=True))

    @property
    def signal_names(self) -> tuple[str, ...]:
        """The keys of :meth:`signals` (fixed from ``reset``; () before the first step)."""
        return self._names if self._values else ()

    def signal_values(self) -> tuple[float, ...]:
        return self._values
