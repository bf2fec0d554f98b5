"""The plant of every robot as a component: MuJoCo + the actuator array + raw sensors.

One class for the COMAN body and the single-joint test rig alike (ARCHITECTURE.md §2, §6): the
MuJoCo model is the robot's MJCF or the rig's generated one (:func:`plant.robots.rig.build_model`);
its ``n >= 1`` hinges are the actuated joints, driven by the series-elastic actuators of
:class:`plant.native.NativeActuatorArray` and read by the joint sensors of
:class:`plant.native.NativeJointSensorArray`. What the model and the config have is there: a
floating base (a free joint: base pose, CoM and sole poses in the truth, and the IMU on it),
F/T sensors, the floor contact report (feet, CoPs, supports), pushes, and the hand of the
rig's experiments on a named joint (:mod:`plant.hand`, any robot). The rig has a fixed base
and none of those but the hand; its ``clamped`` option locks the link.

Time semantics (fixed, the runtime relies on them): ``step(t_ns, inputs)`` brings the plant
TO ``t_ns``. It integrates ``[t_ns - tick_period, t_ns]`` in ``physics_hz / tick_hz`` substeps
under the voltages of ``inputs`` (held: a step without voltages keeps the last ones; zeros
before any arrive), then samples sensors and ground truth at ``t_ns``. The first step after
``reset`` must be ``t_ns == 0``: it integrates nothing and returns the initial readings; every
later step must be exactly one tick period after the previous one.

Per substep (``dt = 1/physics_hz``), in this order:

1. ``τ_s = k_s (θ - q) + d_s (θ̇ - q̇)`` of every joint from the state at the start of the
   substep; the hand's torque ``τ_hand`` (:mod:`plant.hand`) on its joint and the pushes
   active at the substep's start time (into ``xfrc_applied``) from the same state and time;
2. ``qfrc_applied = τ_s (+ τ_hand)`` on the joint dofs; MuJoCo steps (``mj_forward`` +
   ``mj_Euler``, which is ``mj_step`` for the Euler integrator, split so that the forward pass
   of the FIRST substep of a tick is the one the previous tick's sample already made: the
   sensors read at ``t_ns`` are those of the state and forces at ``t_ns``, at no extra cost);
   a locked (clamped) rig does not step MuJoCo, its link stays at rest;
3. the actuators advance (current exactly, rotor semi-implicitly) with the same ``τ_s``
   (:class:`plant.native.NativeActuatorArray`: :class:`plant.actuator_array.ActuatorArray`'s
   physics in the native module ``hw_native``, bit-identical; one native call per substep does
   step 3 and the spring torque of the next substep's step 1).

Joint damping is the model's: the COMAN MJCF has none (the actuator's spring damping, rotor
friction and back-EMF are all), the rig's link has its ``link_damping_nm_s_rad``.

Voltages: one per joint in the model's joint order (:attr:`Plant.joint_names`, Pinocchio's
order too); a wrong number raises :class:`PlantInputError`; a NaN is applied as 0 V and
counted (``plant/<joint>/nan_voltage_count``); ±inf saturates at ±supply.

Sensors: per joint motor/link encoders, torque sensor and current sense with exactly the
semantics and seeding of :class:`plant.sensors.JointSensors` (vectorised, same noise stream
per ``(seed, joint)``); the base IMU (:class:`plant.imu.ImuModel`) on its own ticks, in the
base frame; 6-axis F/T every tick, in the site frame. Trace signals: :mod:`plant.signals`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, Final

import mujoco
import numpy as np
import numpy.typing as npt

from bus.component import Component
from bus.messages import (
    FtReading,
    JointTruth,
    MotorVoltages,
    PlantInputs,
    PlantOutputs,
    PlantSensors,
    Push,
)
from plant.assembly import assemble
from plant.config import PlantConfig
from plant.contacts import FloorContacts
from plant.errors import PlantInputError
from plant.floating_base import FloatingBase
from plant.hand import Hand
from plant.imu import ImuModel
from plant.native import NativeActuatorArray, NativeFtSensors, NativeJointSensorArray
from plant.push import PushApplier
from plant.signals import (
    BASIC_JOINT_SIGNALS,
    hand_offset,
    joint_rows,
    signal_names,
)
from plant.ticked import TickedPlant

Array = npt.NDArray[np.float64]
# a ufunc reduction called directly: ndarray.sum adds a Python-level wrapper (~1 µs)
_sum: Final = np.add.reduce
_DETAILED_ROWS = (
    *BASIC_JOINT_SIGNALS[:8],
    "motor_torque_nm",
    "friction_nm",
    "nan_voltage_count",
    "measured_motor_position_rad",
    "measured_link_position_rad",
    "measured_torque_nm",
    "measured_current_a",
)


class Plant(TickedPlant, Component[PlantConfig, PlantInputs, PlantOutputs]):
    """The body of any robot (see the module doc); ``reset(config)`` before the first step."""

    name = "plant"

    def __init__(self, config: PlantConfig | None = None) -> None:
        self._config: PlantConfig | None = None
        if config is not None:
            self.reset(config)

    # ------------------------------------------------------------------ setup

    def reset(self, config: PlantConfig) -> None:
        a = assemble(config)  # every check before any state changes
        model, data, joints, ids = a.model, a.data, a.joints, a.ids
        names = joints.names
        self._config = config
        self._model, self._data = model, data
        self._n_sub = a.n_sub
        self._period_ns = a.tick_period_ns
        self._dt_ns = a.dt_ns
        self._locked = a.locked
        self.joint_names: tuple[str, ...] = names
        self.n_joints = n = len(names)
        q_lo, q_hi = int(joints.qadr[0]), int(joints.qadr[-1]) + 1
        d_lo, d_hi = int(joints.dofadr[0]), int(joints.dofadr[-1]) + 1
        self._q = data.qpos[q_lo:q_hi]  # views into MjData (contiguous: checked)
        self._qd = data.qvel[d_lo:d_hi]
        self._qfrc = data.qfrc_applied[d_lo:d_hi]
        self._sensordata = data.sensordata
        self.actuator = NativeActuatorArray(a.params, a.dt_s)
        self.actuator.reset(a.q0 + a.tau_g / self.actuator.k_s)
        self.gravity_torque_nm = a.tau_g
        self.as_built = a.as_built
        offsets = a.as_built.encoder_offsets_rad
        self._encoder_zero_rad = offsets if offsets.any() else None  # both encoders read q + it
        acts = config.actuators
        self.sensors = NativeJointSensorArray(
            [acts.sensors(j) for j in names], [p.gear_ratio for p in a.params], config.seed, names
        )
        self.ft = NativeFtSensors(model, config.ft, config.seed) if config.ft else None
        self.pushes = PushApplier(model, [p.message() for p in config.pushes])
        self._push_active = False
        self.hand = Hand(config.hand.phases) if config.hand is not None else None
        if a.hand_index is not None:
            # float views (an index reads a Python float) of the hand joint's q, q̇, force
            self._hand_adr = (int(joints.qadr[a.hand_index]), int(joints.dofadr[a.hand_index]))
            self._qpos_f = _floats(data.qpos)
            self._qvel_f = _floats(data.qvel)
            self._qfrc_f = _floats(data.qfrc_applied)
        self._hand_values = (0.0, 0.0)
        self.contacts = FloorContacts(model, ids) if ids.floor is not None else None
        feet = config.contacts.foot_bodies if config.contacts is not None else None
        imu = ImuModel(config.imu, config.seed) if config.imu else None
        self.base = (
            None
            if joints.base is None
            else FloatingBase(
                model, data, joints.base, ids, imu, a.imu_period_ns, self.contacts, feet or ()
            )
        )

        self._t_ns: int | None = None
        self._seq = 0
        self._v_cmd = np.zeros(n)
        self._tau = np.zeros(n)
        self.nan_voltage_counts = np.zeros(n)
        self._nan_total = 0.0  # its sum
        self._prepare(0)  # the forward pass at t = 0 (sensors of the first sample)

        detailed = config.detailed_signals
        rows = joint_rows(detailed)
        self._keys = signal_names(
            names,
            detailed=detailed,
            hand_joint=config.hand.joint if config.hand is not None else None,
            floating=joints.base is not None,
            feet=feet,
        )
        self._per_joint = np.zeros((len(rows), n))
        self._per_joint_flat = self._per_joint.reshape(-1)  # a view: rows one after the other
        assert rows == (_DETAILED_ROWS if detailed else BASIC_JOINT_SIGNALS)  # _sample's order
        self._detail = (np.zeros(n), np.zeros(n)) if detailed else None  # motor torque, friction
        self._hand_index = (
            None if a.hand_index is None else a.hand_index * len(rows) + hand_offset(detailed)
        )
        self._body_values: list[float] = []

    @property
    def config(self) -> PlantConfig:
        self._require_reset()
        assert self._config is not None
        return self._config

    def set_motor_state(
        self,
        positions_rad: Sequence[float] | Array,
        velocities_rad_s: Sequence[float] | Array | None = None,
        currents_a: Sequence[float] | Array | None = None,
    ) -> None:
        """Before the first step: overwrite the actuators' state (tests, initial conditions;
        :meth:`plant.actuator_array.ActuatorArray.set_state`) and redo the t = 0 forward
        pass with the springs' new torques."""
        self._require_reset()
        if self._t_ns is not None:
            raise PlantInputError("plant.set_motor_state: only before the first step")
        self.actuator.set_state(positions_rad, velocities_rad_s, currents_a)
        self._prepare(0)

    # ------------------------------------------------------------------ stepping

    def step(self, t_ns: int, inputs: PlantInputs) -> PlantOutputs:
        last = self._next_tick(t_ns)
        if inputs.voltages is not None:
            self._take_voltages(inputs.voltages)
        if inputs.pushes:
            self._take_pushes(inputs.pushes, 0 if last is None else last)
        if last is not None:
            self._integrate(last)
        self._t_ns = t_ns
        return self._sample(t_ns)

    def _take_voltages(self, msg: MotorVoltages) -> None:
        volts = msg.voltage_v
        if len(volts) != self.n_joints:
            raise PlantInputError(
                f"plant: MotorVoltages carries {len(volts)} voltages, expected {self.n_joints} "
                f"(one per joint, in the order {list(self.joint_names)})"
            )
        v = np.array(volts, dtype=np.float64)
        total = sum(volts)
        if total != total:  # a NaN among them (or +inf and -inf): find the NaNs
            nan = np.isnan(v)
            self.nan_voltage_counts += nan
            self._nan_total += float(_sum(nan))
            v[nan] = 0.0
        self._v_cmd = v

    def _take_pushes(self, pushes: Sequence[Push], t_last_ns: int) -> None:
        for p in pushes:
            self.pushes.add(p)  # raises PlantInputError for a bad one
        self._prepare(t_last_ns)  # the next substep's (or the t = 0 sample's) forward pass

    def _prepare(self, t_ns: int) -> None:
        """Spring torques, hand and pushes of the state at ``t_ns`` into MuJoCo, then its
        forward pass (accelerations, contacts, sensors at ``t_ns``)."""
        self.actuator.spring_torque(self._q, self._qd, out=self._tau)
        self._qfrc[:] = self._tau
        self._forward(t_ns)

    def _forward(self, t_ns: int) -> None:
        """:meth:`_prepare` after the spring torques: hand and pushes at ``t_ns``, forward
        pass (none for a locked rig: nothing moves)."""
        hand = self.hand
        if hand is not None:
            qa, da = self._hand_adr
            tau_h = hand.torque(t_ns, self._qpos_f[qa], self._qvel_f[da])
            self._qfrc_f[da] = self._qfrc_f[da] + tau_h
        if self.pushes.pushes:
            self._push_active = self.pushes.apply(t_ns * 1e-9, self._data)
        if not self._locked:
            mujoco.mj_forward(self._model, self._data)

    def _integrate(self, t0_ns: int) -> None:
        model, data = self._model, self._data
        act = self.actuator
        act.hold_voltages(self._v_cmd)
        substep_spring = act.core.substep_spring
        tau, q, qd, qfrc = self._tau, self._q, self._qd, self._qfrc
        euler = mujoco.mj_Euler
        locked = self._locked
        dt_ns = self._dt_ns
        for k in range(1, self._n_sub + 1):
            if not locked:
                euler(model, data)
            # the actuators' substep under τ_s, then τ_s of the new state into MuJoCo (the
            # first half of _prepare for the next substep or the sample at t_ns)
            substep_spring(tau, q, qd, qfrc)
            self._forward(t0_ns + k * dt_ns)

    def _sample(self, t_ns: int) -> PlantOutputs:
        act = self.actuator
        theta, w, cur, tau = act.theta, act.theta_dot, act.current, self._tau
        # spring torques at t_ns: set by the last _prepare
        zero = self._encoder_zero_rad
        if zero is None:
            m_pos, l_pos, m_tau, m_cur = self.sensors.read(theta, self._q, tau, cur)
        else:
            m_pos, l_pos, m_tau, m_cur = self.sensors.read(theta + zero, self._q + zero, tau, cur)
        # per-joint state at t_ns, one row per joint signal (also the trace's values), in the
        # order of plant.signals.joint_rows, copied in one call
        detail = self._detail
        if detail is None:
            rows_now: tuple[Array, ...] = (
                theta, w, self._q, self._qd, tau, cur, act.voltage, self._v_cmd,
                self.nan_voltage_counts, m_tau,
            )  # fmt: skip
        else:
            mot, fric = detail
            np.multiply(act.kt_n, cur, out=mot)
            act.friction_torque(w, out=fric)
            rows_now = (
                theta, w, self._q, self._qd, tau, cur, act.voltage, self._v_cmd, mot, fric,
                self.nan_voltage_counts, m_pos, l_pos, m_tau, m_cur,
            )  # fmt: skip
        np.concatenate(rows_now, out=self._per_joint_flat)
        seq = self._seq
        self._seq = seq + 1
        sensors = PlantSensors(
            t_ns, seq, tuple(m_pos.tolist()), tuple(l_pos.tolist()), tuple(m_tau.tolist()),
            tuple(m_cur.tolist()),
        )  # fmt: skip
        hand = self.hand
        if hand is not None:
            self._hand_values = (hand.torque_nm, 1.0 if hand.active else 0.0)
        ft: tuple[FtReading, ...] = ()
        if self.ft is not None:
            ft = self.ft.read(t_ns, self._sensordata)
        robot = [1.0 if self._push_active else 0.0, self._nan_total]
        rows = self._per_joint.tolist()
        base = self.base
        if base is not None:
            imu = base.imu_sample(t_ns)
            body, self._body_values = base.truth(t_ns, rows, self._push_active, robot)
            return PlantOutputs(sensors=sensors, imu=imu, ft=ft, truth=body)
        fric = detail[1] if detail is not None else act.friction_torque(w)
        truth = JointTruth(
            t_ns,
            tuple(rows[0]),
            tuple(rows[1]),
            tuple(rows[2]),
            tuple(rows[3]),
            tuple(rows[4]),
            tuple(rows[5]),
            tuple(rows[6]),
            tuple(fric.tolist()),
            hand is not None and hand.active,
        )
        self._body_values = robot
        return PlantOutputs(sensors=sensors, ft=ft, truth=truth)

    # ------------------------------------------------------------------ signals

    def signals(self) -> Mapping[str, float]:
        """The last step's values by name (:mod:`plant.signals`: order and meaning)."""
        return dict(zip(self.signal_names, self.signal_values(), strict=True))

    def signal_values(self) -> tuple[float, ...]:
        """The values of :meth:`signals`, in the order of :attr:`signal_names`."""
        self._require_reset()
        values = self._per_joint.T.ravel().tolist()
        i = self._hand_index
        if i is not None:
            values[i:i] = self._hand_values
        values += self._body_values
        return tuple(values)

    @property
    def signal_names(self) -> tuple[str, ...]:
        """The keys of :meth:`signals`, in order (fixed after ``reset``)."""
        self._require_reset()
        return self._keys


def _floats(array: Any) -> memoryview[float]:
    """A float64 memoryview on a contiguous 1-D array (shares its memory)."""
    return memoryview(array).cast("B").cast("d")
