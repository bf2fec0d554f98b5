"""The robot PC of the whole-body scenarios (paper §III–§V.B) as one component.

Per tick: joint state from the STATUS frames of the five buses (:mod:`body_state`), IMU and
F/T from Zenoh; BOTH estimators step (the one named ``estimator_in_loop`` feeds the control,
the other runs in the shadow for comparison); task references from the scenario's motions
(:mod:`motion`); the WBC (eq. 13–16) at the in-loop estimate; then one command per board:
TORQUE (τ_ref, θ̈_ref = the QP's q̈) for joints in the motion, POSITION (hold the initial
angle) for joints in stiff position control, after ENABLE once the board is IDLE.

Never raises out of :meth:`step` for bad data from the robot: a failed QP holds the last safe
torques (counted, flagged); a missing IMU sample is the estimators' business (held and
propagated); a board in FAULT is reported in ``pc/faults``.

A board heard from and then silent for ``board_lost_after_ms`` (its host died, its bus or
link was cut) is *lost*: the PC latches the fault (``pc/boards_lost``: how many;
``pc/buses_lost``: a bit per bus, in sorted bus order) and from then on commands every other
board to DAMPING, every tick, instead of the WBC's torques: a robot that lost part of its
actuation cannot be balanced by the rest.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Mapping
from typing import Final

import numpy as np

from bus.can.codec import encode_command, encode_enable
from bus.clock import TickClock
from bus.component import Component
from bus.messages import (
    BoardState,
    CanFrame,
    Command,
    Enable,
    FtReading,
    ImuReading,
    Mode,
    PcInputs,
    PcOutputs,
)
from pc_controller.body_config import BodyControllerConfig
from pc_controller.body_references import ReferenceSet
from pc_controller.body_state import COUNTERS, BodyJointState
from pc_controller.can_batch import CommandEncoder
from pc_controller.estimation import (
    BaseEstimate,
    EstimatorInputs,
    ImuSample,
    KinematicEstimator,
    SensorWrench,
    StagedEstimator,
)
from pc_controller.estimation.chains import BaseFrameKinematics
from pc_controller.pc_torque_loop import PcTorqueLoop
from pc_controller.robot import RobotModel
from pc_controller.wbc import WholeBodyId

ENABLE_RETRY_NS: Final = 100_000_000
TIMING_WINDOW_TICKS: Final = 600_000  # 10 min at 1 kHz: 4.8 MB per series of wall times
ESTIMATORS = ("staged", "kinematic")
_all: Final = np.logical_and.reduce  # ndarray.all adds a Python-level wrapper
_EST_SIGNALS = (
    "base_x_m", "base_y_m", "base_z_m", "base_vx_m_s", "base_vy_m_s", "base_vz_m_s",
    "yaw_rad", "com_z_m", "base_qw", "base_qx", "base_qy", "base_qz",
)  # fmt: skip
"""Per estimator ``pc/est/<name>/<signal>``: base position (world, m), velocity (world, m/s),
yaw (rad), CoM height (m) and the base orientation (unit quaternion w, x, y, z, world ← base)."""
_WRENCH_SIGNALS = ("force_x_n", "force_y_n", "moment_x_nm", "moment_y_nm", "moment_z_nm")
"""Per foot contact ``pc/wbc/<contact>/<signal>``: the QP's wrench in the sole frame's axes about
its origin beside ``normal_force_n`` (its z force); 0 while inactive or failed."""


class WholeBodyController(Component[BodyControllerConfig, PcInputs, PcOutputs]):
    name = "pc"

    def reset(self, config: BodyControllerConfig) -> None:
        self.cfg = config
        self.clock = TickClock(config.tick_hz)
        self.dt_s = self.clock.period_s
        self.robot = RobotModel(config.robot_mjcf)
        names = tuple(j.name for j in config.joints)
        if names != self.robot.joint_names:
            raise ValueError(
                f"controller joints {names} are not the model's order {self.robot.joint_names}"
            )
        self.n = len(names)
        q0_j = np.array(config.initial_joint_positions_rad)
        self.state = BodyJointState(
            config.joints,
            q0_j,
            round(config.stale_after_ms * 1e6),
            config.joint_velocity_filter_hz,
            self.dt_s,
            fd_buses=tuple(b for b, fd in config.bus_fd.items() if fd),
        )
        q0 = self._standing_q(q0_j)
        # both estimators see the same joint state: one pass of the leg chains serves both
        est_cfg = config.estimators
        self.leg_kinematics = BaseFrameKinematics(self.robot, est_cfg.contacts, est_cfg.imu_frame)
        self.estimators: dict[str, StagedEstimator | KinematicEstimator] = {
            "staged": StagedEstimator(self.robot, self.leg_kinematics),
            "kinematic": KinematicEstimator(self.robot, self.leg_kinematics),
        }
        for est in self.estimators.values():
            est.reset(est_cfg, q0)
        self.wbc = WholeBodyId(self.robot, config.wbc)
        stiff = tuple(i for i, j in enumerate(config.joints) if j.position_joint)
        self.wbc.set_stiff_joints(stiff)
        self.position_joint = np.array([j.position_joint for j in config.joints])
        self.refs = ReferenceSet(config, self.wbc)
        # the estimators' contacts by the WBC contact on the same sole frame (the schedule)
        by_frame = {c.frame: c.name for c in config.wbc.contacts}
        self._contact_names = tuple(
            by_frame.get(c.sole_frame, c.name) for c in config.estimators.contacts
        )
        self._ft_index: dict[str, int] = {
            c.sensor_frame: i for i, c in enumerate(config.estimators.contacts)
        }
        zero = SensorWrench(np.zeros(3), np.zeros(3))
        self._wrenches = [zero] * len(self._contact_names)
        self.q0_j = q0_j
        # per joint, read once here (a pydantic attribute read per joint and tick is slow):
        # (index of its bus in self._buses, node id, stiff position control?, hold angle)
        self._buses = tuple(sorted({j.bus for j in config.joints}))
        self._joint_plan = tuple((self._buses.index(j.bus), j.node_id) for j in config.joints)
        on_pc = config.torque_loop == "pc"
        self.torque_loop = (
            PcTorqueLoop(
                config.pc_torque_laws,
                [not j.position_joint for j in config.joints],
                config.voltage_limits_v,
                self.dt_s,
            )
            if on_pc
            else None
        )
        self._encoder = CommandEncoder(
            [j.node_id for j in config.joints],
            [j.position_joint for j in config.joints],
            [on_pc and not j.position_joint for j in config.joints],
        )
        # per bus, the command of each of its joints (in joint order): (id, payload slice)
        width = self._encoder.length
        self._command_slots = tuple(
            (
                bus,
                tuple(
                    (self._encoder.ids[i], i * width, (i + 1) * width)
                    for i, j in enumerate(config.joints)
                    if j.bus == bus
                ),
            )
            for bus in self._buses
        )
        self._is_fd = self._encoder.is_fd
        self._command_value = np.zeros(self.n)  # τ_ref, or the hold angle of a stiff joint
        self._start_ns = round(config.start_s * 1e9)
        self._last_step_ns: int | None = None  # the previous step's t_ns (_elapsed_s)
        self._lost_after_ns = round(config.board_lost_after_ms * 1e6)
        self.lost = np.zeros(self.n, dtype=bool)  # latched: boards lost (see the module doc)
        self._lost_figures = (0, 0)  # (boards lost, bit per bus lost): pc/boards_lost, buses_lost
        self._bus_bit = np.array([1 << b for b, _ in self._joint_plan], dtype=np.int64)
        self._seq = np.zeros(self.n, dtype=np.int64)  # the next command seq of each board
        self._last_enable = np.full(self.n, -(1 << 62), dtype=np.int64)
        self.tau_ref = np.zeros(self.n)
        self.qdd_ref = np.zeros(self.n)
        self.accel_clips = 0
        f = config.kinematic_base_velocity_filter_hz
        self._alpha_kin = self.dt_s / (self.dt_s + 1.0 / (2 * np.pi * f)) if f > 0 else 1.0
        self._v_kin = np.zeros(self.robot.nv)
        self._torque_limit = np.array([j.torque_limit_nm for j in config.joints])
        self._neg_torque_limit = -self._torque_limit
        self._accel_limit = float(config.accel_ref_limit_rad_s2)
        self._in_loop = config.estimator_in_loop
        # Fig. 4f's added joint damping, N·m·s/rad, on the torque-controlled joints only
        self._damping = float(config.joint_damping_nm_s_per_rad) * ~self.position_joint
        self._damps = bool(self._damping.any())
        self._posture_kp = float(config.posture.kp)
        self._posture_kd = float(config.posture.kd)
        self.wbc_ok = 0.0
        self.qp_failures = 0
        # the QP's normal force of every configured contact (0 while inactive or failed), N,
        # and the rest of each foot contact's wrench (_WRENCH_SIGNALS), N and N·m
        self.contact_normal_n = {c.name: 0.0 for c in self.wbc.config.contacts}
        feet = tuple(c.name for c in self.wbc.config.contacts if c.kind == "foot")
        self.contact_wrench_rest = {name: (0.0,) * len(_WRENCH_SIGNALS) for name in feet}
        # wall times of the last TIMING_WINDOW_TICKS ticks (bounded: a long real-time run
        # would otherwise keep every tick's)
        self.timings: dict[str, deque[float]] = {
            "estimators_ms": deque(maxlen=TIMING_WINDOW_TICKS),
            "wbc_ms": deque(maxlen=TIMING_WINDOW_TICKS),
        }
        self.estimates: dict[str, BaseEstimate] = {}
        self._init_signals(config)

    def _init_signals(self, config: BodyControllerConfig) -> None:
        """The names of the signals, fixed here, and one float array of their values that
        :meth:`_record` fills in place, by the positions computed here."""
        names: list[str] = []

        def block(keys: tuple[str, ...] | list[str]) -> slice:
            names.extend(keys)
            return slice(len(names) - len(keys), len(names))

        self._est_slots = tuple(
            (n, block([f"pc/est/{n}/{k}" for k in _EST_SIGNALS])) for n in ESTIMATORS
        )
        self._ref_slot = block(self.refs.signal_names)
        self._wbc_slot = block(["pc/wbc/ok", "pc/wbc/qp_failures", "pc/wbc/accel_ref_clips"])
        self._normal_slot = block([f"pc/wbc/{n}/normal_force_n" for n in self.contact_normal_n])
        self._wrench_slot = block(
            [f"pc/wbc/{n}/{k}" for n in self.contact_wrench_rest for k in _WRENCH_SIGNALS]
        )
        joints = block(
            [
                k
                for j in config.joints
                for k in (
                    f"pc/{j.name}/tau_ref_nm",
                    f"pc/{j.name}/qdd_ref_rad_s2",
                    f"pc/{j.name}/position_rad",
                )
            ]
        )
        # per joint (τ_ref, q̈_ref, the measured link angle the controller uses): every third
        # position from the block's first, second, third
        self._tau_slot = slice(joints.start, joints.stop, 3)
        self._qdd_slot = slice(joints.start + 1, joints.stop, 3)
        self._position_slot = slice(joints.start + 2, joints.stop, 3)
        self._counter_slot = block([f"pc/{k}" for k in COUNTERS])
        self._faults_index = block(["pc/faults"]).start
        self._lost_slot = block(["pc/boards_lost", "pc/buses_lost"])
        self._est_counter_slot = block(
            [
                k
                for n in self.estimators
                for k in (f"pc/est/{n}/solver_failures", f"pc/est/{n}/imu_timeouts")
            ]
        )
        self._signal_names = tuple(names)
        self._values = np.full(len(names), np.nan)

    def _standing_q(self, q_j: np.ndarray) -> np.ndarray:
        """The known start: base upright at x = y = 0, the lower sole on the floor (z = 0)."""
        r = self.robot
        q = r.neutral(q_j)
        r.update(q, np.zeros(r.nv), dynamics=False)
        q[2] = -min(r.position("l_sole")[2], r.position("r_sole")[2])
        return q

    # ------------------------------------------------------------------ the tick

    def step(self, t_ns: int, inputs: PcInputs) -> PcOutputs:
        st = self.state
        st.update(t_ns, dict(inputs.frames))
        t0 = time.perf_counter()
        est_inputs = self._estimator_inputs(inputs.imu, inputs.ft, t_ns, self._elapsed_s(t_ns))
        for name, estimator in self.estimators.items():
            self.estimates[name] = estimator.step(est_inputs)
        v_kin = self.estimates["kinematic"].v
        self._v_kin += self._alpha_kin * (v_kin - self._v_kin)
        self._v_kin[6:] = v_kin[6:]
        t1 = time.perf_counter()
        est = self.estimates[self._in_loop]
        v = self._v_kin if self._in_loop == "kinematic" else est.v
        t_s = t_ns * 1e-9
        self.refs.update_contacts(t_s)
        refs = self.refs.references(t_s, est.q, v)
        posture = self._posture()
        out = self.wbc.step(est.q, v, refs, posture)
        t2 = time.perf_counter()
        self.timings["estimators_ms"].append((t1 - t0) * 1e3)
        self.timings["wbc_ms"].append((t2 - t1) * 1e3)
        self.wbc_ok = 1.0 if out.ok else 0.0
        self.qp_failures = out.qp_failures
        for name in self.contact_normal_n:
            w = out.contact_wrench.get(name)
            self.contact_normal_n[name] = float(w[2]) if out.ok and w is not None else 0.0
        for name in self.contact_wrench_rest:
            w = out.contact_wrench.get(name)
            ok = out.ok and w is not None
            self.contact_wrench_rest[name] = (
                (float(w[0]), float(w[1]), float(w[3]), float(w[4]), float(w[5]))
                if ok and w is not None
                else (0.0,) * len(_WRENCH_SIGNALS)
            )
        # (np.minimum(np.maximum(…)) is np.clip without its Python-level wrapper)
        tau = out.torque_joint_nm  # zero for the joints not commanded
        if self._damps:
            tau = tau - self._damping * v[6:]
        self.tau_ref = np.minimum(np.maximum(tau, self._neg_torque_limit), self._torque_limit)
        if out.ok and out.joint_acceleration is not None:
            qdd = out.joint_acceleration[6:]  # zero for the stiff joints (q̈ = 0 in the QP)
            a = self._accel_limit
            self.accel_clips += int(np.count_nonzero(np.abs(qdd) > a))
            self.qdd_ref = np.minimum(np.maximum(qdd, -a), a)
        frames = self._damp_the_rest(t_ns) if self._check_lost(t_ns) else self._frames(t_ns)
        self._record(t_s)
        return PcOutputs(frames)

    def _elapsed_s(self, t_ns: int) -> float:
        """Seconds since the previous step: one tick in lockstep; in real time a PC that fell
        behind skips ticks (:mod:`hil.runtime.node_realtime`), and the estimators must
        integrate over every tick it missed."""
        last, self._last_step_ns = self._last_step_ns, t_ns
        if last is None or t_ns - last <= self.clock.period_ns:
            return self.dt_s
        return round((t_ns - last) / self.clock.period_ns) * self.dt_s

    def _check_lost(self, t_ns: int) -> bool:
        """Latch the boards heard from before and silent for ``board_lost_after_ms``;
        whether any board is lost."""
        sent = self.state.status_t_ns
        silent = (sent >= 0) & (sent < t_ns - self._lost_after_ns)
        if silent.any():
            self.lost |= silent
            lost = self.lost
            self._lost_figures = (
                int(np.count_nonzero(lost)),
                int(np.bitwise_or.reduce(self._bus_bit[lost])),
            )
        return self._lost_figures[0] > 0

    def _damp_the_rest(self, t_ns: int) -> tuple[tuple[str, tuple[CanFrame, ...]], ...]:
        """A DAMPING command to every board not lost, on every bus."""
        outs: list[list[CanFrame]] = [[] for _ in self._buses]
        for i in np.flatnonzero(~self.lost).tolist():
            b, node = self._joint_plan[i]
            seq = int(self._seq[i])
            self._seq[i] = (seq + 1) & 0xFF
            outs[b].append(encode_command(Command(node, Mode.DAMPING, seq), t_ns))
        return tuple((b, tuple(f)) for b, f in zip(self._buses, outs, strict=True))

    def _estimator_inputs(
        self, imu: ImuReading | None, ft: tuple[FtReading, ...], t_ns: int, dt_s: float
    ) -> EstimatorInputs:
        # the readings' float tuples as they are: the estimators compute on floats
        for r in ft:
            i = self._ft_index.get(r.name)
            if i is not None:
                self._wrenches[i] = SensorWrench(r.force_n, r.torque_nm)
        sample = None
        if imu is not None:
            sample = ImuSample(
                imu.orientation_wxyz,
                imu.gyro_rad_s,
                imu.accel_m_s2,
                max(0.0, (t_ns - imu.t_ns) * 1e-9),
            )
        sched = tuple(1.0 if self.refs.contact_active(c) else 0.0 for c in self._contact_names)
        return EstimatorInputs(
            self.state.position_rad.copy(),
            self.state.velocity_rad_s.copy(),
            tuple(self._wrenches),
            dt_s,
            sample,
            sched,
        )

    def _posture(self) -> np.ndarray:
        st = self.state
        return self._posture_kp * (self.q0_j - st.position_rad) - self._posture_kd * (
            st.velocity_rad_s
        )

    def _frames(self, t_ns: int) -> tuple[tuple[str, tuple[CanFrame, ...]], ...]:
        """This tick's frames per bus, in joint order: ENABLE (retried every
        ``ENABLE_RETRY_NS``) to a board in BOOT or IDLE (or not heard from yet); once
        ``start_s`` is reached, on every other tick to every IDLE or ENABLED board a POSITION
        command (hold the initial angle) or a TORQUE command (τ_ref, θ̈_ref): an IDLE board
        ignores it, and the first command after an ENABLE follows it by one tick."""
        st = self.state
        value = self._command_value
        if self.torque_loop is None:
            np.copyto(value, self.tau_ref)
        else:  # the joints' torque laws here: VOLTAGE commands
            cmd = np.nan_to_num(st.cmd_seq, nan=-1.0).astype(np.int64)
            age = np.where(cmd < 0, 1, np.maximum(1, (self._seq - cmd) & 0xFF))
            v = self.torque_loop.step(
                st.status_t_ns, st.motor_position_rad, st.torque_nm, st.voltage_v, age,
                self.tau_ref, self.qdd_ref,
            )  # fmt: skip
            np.copyto(value, v)
        np.copyto(value, self.q0_j, where=self.position_joint)
        if t_ns >= self._start_ns and _all(st.enabled):  # running: a command to every board
            payload = self._encoder.encode(self._seq, value, self.qdd_ref)
            self._seq += 1
            self._seq &= 0xFF
            fd = self._is_fd
            return tuple(
                (bus, tuple([CanFrame(fid, payload[a:b], t_ns, fd) for fid, a, b in slots]))
                for bus, slots in self._command_slots
            )
        booting = (st.state == -1) | (st.state == int(BoardState.BOOT))
        booting |= st.state == int(BoardState.IDLE)
        enable = booting & (t_ns - self._last_enable >= ENABLE_RETRY_NS)
        # commands stream to a board IDLE or ENABLED: one whose ENABLE is in flight gets its
        # first command one link delay after it, not a round trip (its watchdog runs from it)
        idle = st.state == int(BoardState.IDLE)
        command = ~enable & (st.enabled | idle) & (t_ns >= self._start_ns)
        self._last_enable[enable] = t_ns
        payload = self._encoder.encode(self._seq, value, self.qdd_ref)
        self._seq[command] = (self._seq[command] + 1) & 0xFF
        outs: list[list[CanFrame]] = [[] for _ in self._buses]
        enc = self._encoder
        width = enc.length
        for i in np.flatnonzero(enable | command).tolist():
            b, node = self._joint_plan[i]
            if enable[i]:
                outs[b].append(encode_enable(Enable(node, True), t_ns))
            else:
                data = payload[i * width : (i + 1) * width]
                outs[b].append(CanFrame(enc.ids[i], data, t_ns, enc.is_fd))
        return tuple((b, tuple(f)) for b, f in zip(self._buses, outs, strict=True))

    # ------------------------------------------------------------------ signals

    def _record(self, t_s: float) -> None:
        v = self._values
        com_in_base = self.leg_kinematics.com_in_base_m  # this tick's joints
        for name, slot in self._est_slots:
            e = self.estimates[name]
            q = e.q
            vw = (
                e.rotation_base_to_world @ self._v_kin[:3]
                if name == "kinematic"
                else e.linear_velocity_base_in_world_m_s
            )
            com_z = float(q[2] + e.rotation_base_to_world[2] @ com_in_base)
            x, y, z, qx, qy, qz, qw = q[:7].tolist()  # Pinocchio's xyzw
            v[slot] = (x, y, z, *vw.tolist(), float(e.yaw_rad), com_z, qw, qx, qy, qz)
        v[self._ref_slot] = self.refs.signal_values()
        v[self._wbc_slot] = (self.wbc_ok, self.qp_failures, self.accel_clips)
        v[self._normal_slot] = tuple(self.contact_normal_n.values())
        v[self._wrench_slot] = [x for w in self.contact_wrench_rest.values() for x in w]
        v[self._tau_slot] = self.tau_ref
        v[self._qdd_slot] = self.qdd_ref
        v[self._position_slot] = self.state.position_rad
        v[self._counter_slot] = self.state.counter_values()
        v[self._faults_index] = int(self.state.faults)
        v[self._lost_slot] = self._lost_figures
        v[self._est_counter_slot] = [
            x
            for est in self.estimators.values()
            for x in (est.counters.solver_failures, est.counters.imu_timeouts)
        ]

    def signals(self) -> Mapping[str, float]:
        return dict(zip(self._signal_names, self._values.tolist(), strict=True))

    @property
    def signal_names(self) -> tuple[str, ...]:
        """The keys of :meth:`signals` (fixed at reset)."""
        return self._signal_names

    def signal_values(self) -> tuple[float, ...]:
        return tuple(self._values.tolist())
