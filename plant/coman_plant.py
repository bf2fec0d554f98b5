"""The whole COMAN body as a component: MuJoCo + 23 series-elastic actuators + raw sensors.

Time semantics (the same as :class:`plant.single_joint.SingleJointPlant`): ``step(t_ns,
inputs)`` brings the plant TO ``t_ns``. It integrates ``[t_ns - tick_period, t_ns]`` in
``physics_hz / tick_hz`` substeps under the voltages of ``inputs`` (held: a step without
voltages keeps the last ones; zeros before any arrive), then samples sensors and ground truth
at ``t_ns``. The first step after ``reset`` must be ``t_ns == 0``: it integrates nothing and
returns the initial readings; every later step must be exactly one tick period after the
previous one.

Per substep (``dt = 1/physics_hz``), in this order (as in ``single_joint.py``):

1. ``τ_s = k_s (θ - q) + d_s (θ̇ - q̇)`` of every joint from the state at the start of the
   substep; pushes active at the substep's start time into ``xfrc_applied``;
2. ``qfrc_applied = τ_s`` on the 23 joint dofs; MuJoCo steps (``mj_forward`` + ``mj_Euler``,
   which is ``mj_step`` for the Euler integrator, split so that the forward pass of the FIRST
   substep of a tick is the one the previous tick's sample already made: the sensors read at
   ``t_ns`` are those of the state and forces at ``t_ns``, at no extra cost);
3. the actuators advance (current exactly, rotor semi-implicitly) with the same ``τ_s``
   (:class:`plant.native.NativeActuatorArray`: :class:`plant.actuator_array.ActuatorArray`'s
   physics in the native module ``hw_native``, bit-identical; one native call per substep does
   step 3 and the spring torque of the next substep's step 1).

The only joint damping is the actuator's (spring damping, rotor friction, back-EMF): the MJCF's
joints have none, and the plant adds none.

Voltages: one per joint in the MJCF's actuated joint order (:attr:`ComanPlant.joint_names`,
Pinocchio's order too); a wrong number raises :class:`PlantInputError`; a NaN is applied as
0 V and counted (``plant/<joint>/nan_voltage_count``); ±inf saturates at ±supply.

Sensors: per joint motor/link encoders, torque sensor and current sense with exactly the
semantics and seeding of :class:`plant.sensors.JointSensors` (vectorised, same noise stream
per ``(seed, joint)``); the waist IMU (:class:`plant.imu.ImuModel`) on its own ticks, in the
base (``Waist``) frame; 6-axis F/T at the ankles and wrists every tick, in the site frame.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Final

import mujoco
import numpy as np
import numpy.typing as npt

from bus.clock import TickClock, substeps
from bus.component import Component
from bus.errors import ConfigError
from bus.messages import (
    BodyTruth,
    MotorVoltages,
    PlantInputs,
    PlantOutputs,
    PlantSensors,
    Push,
)
from plant.body_config import ComanPlantConfig
from plant.coman_setup import (
    actuated_joints,
    check_friction_time_constants,
    check_stability,
    check_supports_clear,
    find_ids,
    load_model,
    sensor_adr,
    set_initial_pose,
    settle_into_floor,
    static_torques,
    support_geoms,
)
from plant.errors import PlantInputError
from plant.imu import ImuModel
from plant.native import NativeActuatorArray, NativeFtSensors, NativeJointSensorArray
from plant.push import PushApplier
from plant.ticked import TickedPlant

Array = npt.NDArray[np.float64]
# ufunc reductions called directly: ndarray.any/.sum add a Python-level wrapper (~1 µs)
_any: Final = np.logical_or.reduce
_sum: Final = np.add.reduce

JOINT_SIGNALS = (
    "motor_position_rad",
    "motor_velocity_rad_s",
    "link_position_rad",
    "link_velocity_rad_s",
    "spring_torque_nm",
    "current_a",
    "voltage_v",
    "voltage_cmd_v",
    "nan_voltage_count",
    "measured_torque_nm",
)
"""Per-joint trace signals, keyed ``plant/<joint>/<signal>``, joint by joint in this order;
then :data:`BODY_SIGNALS`."""

BODY_SIGNALS = (
    "plant/base/position_x_m",
    "plant/base/position_y_m",
    "plant/base/position_z_m",
    "plant/base/orientation_w",
    "plant/base/orientation_x",
    "plant/base/orientation_y",
    "plant/base/orientation_z",
    "plant/com/position_x_m",
    "plant/com/position_y_m",
    "plant/com/position_z_m",
    "plant/contact/other_bodies_count",
    "plant/contact/support_normal_force_n",
    "plant/push_active",
    "plant/nan_voltage_count",
)
"""Whole-body signals after the per-joint ones; foot contact flags
``plant/contact/<foot>`` (1.0 touching) come between ``com`` and ``other_bodies_count``;
``support_normal_force_n`` is the total normal force between the robot and the world's geoms
other than the floor (the scenario's supports), N. Last, per foot, its true CoP on the floor
in world coordinates, ``plant/contact/<foot>/cop_{x,y,z}_m`` (the floor contact points
weighted by their normal forces; NaN while the foot does not touch); then per foot the total
normal force of the floor on it, ``plant/contact/<foot>/normal_force_n`` (N, 0 in the air)."""


class ComanPlant(TickedPlant, Component[ComanPlantConfig, PlantInputs, PlantOutputs]):
    """The COMAN body of ARCHITECTURE.md §6; ``reset(config)`` before the first step."""

    name = "plant"

    def __init__(self, config: ComanPlantConfig | None = None) -> None:
        self._config: ComanPlantConfig | None = None
        if config is not None:
            self.reset(config)

    # ------------------------------------------------------------------ setup

    def reset(self, config: ComanPlantConfig) -> None:
        tick = TickClock(config.tick_hz)
        physics = TickClock(config.physics_hz)
        n_sub = substeps(tick, physics)
        dt = physics.period_s
        model = load_model(config)
        model.opt.timestep = dt
        check_friction_time_constants(model, dt)
        names, qadr, dofadr = actuated_joints(model)
        acts = config.actuators
        missing = [j for j in names if j not in acts.joints]
        extra = sorted(set(acts.joints) - set(names))
        if missing or extra:
            raise ConfigError(
                f"plant.actuators.joints must map every actuated joint of the MJCF to a group: "
                f"missing {missing}, not in the model {extra}"
            )
        params = [acts.actuator(j) for j in names]
        ids = find_ids(model, config)
        imu_period_ns = round(1e9 / config.imu.rate_hz)
        if imu_period_ns % tick.period_ns:
            raise ConfigError(
                f"plant.imu.rate_hz={config.imu.rate_hz}: the IMU period must be a whole number "
                f"of plant ticks ({config.tick_hz} Hz)"
            )
        data = mujoco.MjData(model)
        set_initial_pose(model, data, config, names, qadr)
        q0 = data.qpos[qadr].copy()
        check_stability(model, data, names, dofadr, params, dt)  # before any state changes
        tau_g = (
            static_torques(model, data, ids.feet, ids.sole_sites, dofadr)
            if config.initial.relax_springs and config.initial.sole_height_m <= 0.0
            else np.zeros(len(names))
        )
        if config.initial.sole_height_m <= 0.0:
            settle_into_floor(model, data, dofadr, tau_g)
        check_supports_clear(model, data, ids.floor)
        # every check done: adopt the new state
        self._config = config
        self._model, self._data = model, data
        self._n_sub = n_sub
        self._period_ns = tick.period_ns
        self._dt_ns = physics.period_ns
        self.joint_names: tuple[str, ...] = names
        self.n_joints = n = len(names)
        q_lo, q_hi = int(qadr[0]), int(qadr[-1]) + 1
        d_lo, d_hi = int(dofadr[0]), int(dofadr[-1]) + 1
        self._q = data.qpos[q_lo:q_hi]  # views into MjData (contiguous: checked)
        self._qd = data.qvel[d_lo:d_hi]
        self._qfrc = data.qfrc_applied[d_lo:d_hi]
        self.actuator = NativeActuatorArray(params, dt)
        self.actuator.reset(q0 + tau_g / self.actuator.k_s)
        self.gravity_torque_nm = tau_g
        self.sensors = NativeJointSensorArray(
            [acts.sensors(j) for j in names], [p.gear_ratio for p in params], config.seed, names
        )
        self.ft = NativeFtSensors(model, config.ft, config.seed)
        self.imu = ImuModel(config.imu, config.seed)
        self._imu_period_ns = imu_period_ns
        self.pushes = PushApplier(model, [p.message() for p in config.pushes])
        self._push_active = False
        self._ids = ids
        R_base = data.xmat[ids.base].reshape(3, 3)
        R_site = data.site_xmat[ids.imu_site].reshape(3, 3)
        self._R_site_in_base = R_base.T @ R_site
        self._imu_adr = (
            sensor_adr(model, "imu_gyro"),
            sensor_adr(model, "imu_accel"),
        )
        self._geom_body_list: list[int] = model.geom_bodyid.tolist()
        self._floor = ids.floor
        self._support_geoms = support_geoms(model, ids.floor)
        self._body_names = tuple(
            mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b) or f"body{b}"
            for b in range(model.nbody)
        )
        self._foot_ids = ids.feet
        self._pyramidal = int(model.opt.cone) == int(mujoco.mjtCone.mjCONE_PYRAMIDAL)
        self._foot_slot = {b: k for k, b in enumerate(self._foot_ids)}
        self._no_cops = tuple((math.nan, math.nan, math.nan) for _ in self._foot_ids)
        self._no_normals = tuple(0.0 for _ in self._foot_ids)
        self._foot_names = tuple(config.foot_bodies)
        self._sole_sites = ids.sole_sites

        self._t_ns: int | None = None
        self._seq = 0
        self._v_cmd = np.zeros(n)
        self._v_buf = np.zeros(n)
        self._tau = np.zeros(n)
        self.nan_voltage_counts = np.zeros(n)
        # views into MjData read every tick (no per-tick attribute lookups)
        self._sensordata = data.sensordata
        self._R_base = data.xmat[ids.base].reshape(3, 3)  # a view (no reshape per tick)
        self._qpos7 = data.qpos[0:7]
        self._qvel6 = data.qvel[0:6]
        self._com = data.subtree_com[ids.base]
        self._com_vel = data.subtree_linvel[ids.base]
        self._sole_pos = tuple(data.site_xpos[s] for s in ids.sole_sites)
        self._sole_mats = tuple(data.site_xmat[s] for s in ids.sole_sites)
        self._quat_buf = np.empty(4)
        self._prepare(0)  # the forward pass at t = 0 (sensors of the first sample)

        joint_keys = tuple(f"plant/{j}/{s}" for j in names for s in JOINT_SIGNALS)
        contact_keys = tuple(f"plant/contact/{f}" for f in config.foot_bodies)
        cop_keys = tuple(f"plant/contact/{f}/cop_{a}_m" for f in config.foot_bodies for a in "xyz")
        normal_keys = tuple(f"plant/contact/{f}/normal_force_n" for f in config.foot_bodies)
        self._keys = (
            *joint_keys,
            *BODY_SIGNALS[:10],
            *contact_keys,
            *BODY_SIGNALS[10:],
            *cop_keys,
            *normal_keys,
        )
        self._per_joint = np.zeros((len(JOINT_SIGNALS), n))
        self._per_joint_rows = tuple(self._per_joint)  # its row views, made once
        self._body_values: list[float] = [0.0] * (len(self._keys) - self._per_joint.size)

    @property
    def config(self) -> ComanPlantConfig:
        self._require_reset()
        assert self._config is not None
        return self._config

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
        nan = np.isnan(v)
        if _any(nan):
            self.nan_voltage_counts += nan
            v[nan] = 0.0
        self._v_cmd = v

    def _take_pushes(self, pushes: Sequence[Push], t_last_ns: int) -> None:
        for p in pushes:
            self.pushes.add(p)  # raises PlantInputError for a bad one
        self._prepare(t_last_ns)  # the next substep's (or the t = 0 sample's) forward pass

    def _prepare(self, t_ns: int) -> None:
        """Spring torques and pushes of the state at ``t_ns`` into MuJoCo, then its forward
        pass (accelerations, contacts, sensors at ``t_ns``)."""
        self.actuator.spring_torque(self._q, self._qd, out=self._tau)
        self._qfrc[:] = self._tau
        self._forward(t_ns)

    def _forward(self, t_ns: int) -> None:
        """:meth:`_prepare` after the spring torques: pushes at ``t_ns``, forward pass."""
        if self.pushes.pushes:
            self._push_active = self.pushes.apply(t_ns * 1e-9, self._data)
        mujoco.mj_forward(self._model, self._data)

    def _integrate(self, t0_ns: int) -> None:
        model, data = self._model, self._data
        act = self.actuator
        act.hold_voltages(self._v_cmd)
        substep_spring = act.core.substep_spring
        tau, q, qd, qfrc = self._tau, self._q, self._qd, self._qfrc
        euler = mujoco.mj_Euler
        dt_ns = self._dt_ns
        for k in range(1, self._n_sub + 1):
            euler(model, data)
            # the actuators' substep under τ_s, then τ_s of the new state into MuJoCo (the
            # first half of _prepare for the next substep or the sample at t_ns)
            substep_spring(tau, q, qd, qfrc)
            self._forward(t0_ns + k * dt_ns)

    def _sample(self, t_ns: int) -> PlantOutputs:
        act = self.actuator
        # per-joint state at t_ns, one row per JOINT_SIGNALS entry (also the trace's values)
        pj = self._per_joint
        theta, w, q, qd, tau, cur, volt, vcmd, nans, m_tau = self._per_joint_rows
        theta[:] = act.theta
        w[:] = act.theta_dot
        q[:] = self._q
        qd[:] = self._qd
        tau[:] = self._tau  # spring torques at t_ns (set by the last _prepare)
        cur[:] = act.current
        volt[:] = act.voltage
        vcmd[:] = self._v_cmd
        nans[:] = self.nan_voltage_counts
        m_pos, l_pos, m_tau_read, m_cur = self.sensors.read(theta, q, tau, cur)
        m_tau[:] = m_tau_read
        seq = self._seq
        self._seq = seq + 1
        sensors = PlantSensors(
            t_ns, seq, tuple(m_pos.tolist()), tuple(l_pos.tolist()), tuple(m_tau.tolist()),
            tuple(m_cur.tolist()),
        )  # fmt: skip

        R_base = self._R_base
        imu = None
        if t_ns % self._imu_period_ns == 0:
            g, a = self._imu_adr
            sd = self._sensordata
            Rsb = self._R_site_in_base
            imu = self.imu.sample(t_ns, R_base, Rsb @ sd[g : g + 3], Rsb @ sd[a : a + 3])
        ft = self.ft.read(t_ns, self._sensordata)

        # ground truth
        base = self._qpos7.tolist()
        pos, quat = base[0:3], base[3:7]
        lin = self._qvel6[0:3].tolist()
        ang = (R_base @ self._qvel6[3:6]).tolist()
        com = self._com.tolist()
        mujoco.mj_subtreeVel(self._model, self._data)
        com_vel = self._com_vel.tolist()
        touching, cops, support_n, foot_normals = self._contacts()
        qbuf = self._quat_buf
        sole_quats = []
        for mat in self._sole_mats:
            mujoco.mju_mat2Quat(qbuf, mat)
            sole_quats.append(tuple(qbuf.tolist()))
        touch_set = set(touching)
        foot_flags = [1.0 if f in touch_set else 0.0 for f in self._foot_names]
        rows = pj.tolist()
        truth = BodyTruth(
            t_ns,
            (pos[0], pos[1], pos[2]),
            (quat[0], quat[1], quat[2], quat[3]),
            (lin[0], lin[1], lin[2]),
            (ang[0], ang[1], ang[2]),
            (com[0], com[1], com[2]),
            (com_vel[0], com_vel[1], com_vel[2]),
            tuple(rows[2]),
            tuple(rows[3]),
            tuple(rows[0]),
            tuple(rows[1]),
            tuple(rows[4]),
            tuple(rows[5]),
            tuple(rows[6]),
            tuple(tuple(p.tolist()) for p in self._sole_pos),  # type: ignore[arg-type]
            tuple(sole_quats),  # type: ignore[arg-type]
            touching,
            cops,
            self._push_active,
        )
        # the body's trace values (the joints' are in pj; signals() assembles them)
        others = len(touching) - int(sum(foot_flags))
        self._body_values = [
            *pos,
            *quat,
            *com,
            *foot_flags,
            float(others),
            support_n,
            1.0 if self._push_active else 0.0,
            float(_sum(self.nan_voltage_counts)),
            *(x for cop in cops for x in cop),
            *foot_normals,
        ]
        return PlantOutputs(sensors=sensors, imu=imu, ft=ft, truth=truth)

    def _contacts(
        self,
    ) -> tuple[tuple[str, ...], tuple[tuple[float, float, float], ...], float, tuple[float, ...]]:
        """Bodies touching the floor (body order), each foot's CoP in the world frame (the
        mean of its floor contact points weighted by their normal forces, NaN if none), the
        total normal force on the supports (world geoms other than the floor) and each foot's
        total floor normal force, N."""
        data = self._data
        ncon = data.ncon
        nan3 = (math.nan, math.nan, math.nan)
        if ncon == 0:
            return (), self._no_cops, 0.0, self._no_normals
        contact = data.contact
        floor = self._floor
        supports = self._support_geoms
        geom_body = self._geom_body_list
        foot_slot = self._foot_slot
        bodies: set[int] = set()
        sums = [[0.0, 0.0, 0.0, 0.0] for _ in self._foot_ids]  # Σ f_n, Σ f_n x, y, z
        support_n = 0.0
        pos: list[list[float]] | None = None
        efc: list[float] = []
        adr: list[int] = []
        dims: list[int] = []
        pyramidal = self._pyramidal
        for i, (g1, g2) in enumerate(contact.geom.tolist()):
            on_support = g1 in supports or g2 in supports
            if g1 == floor:
                body = geom_body[g2]
            elif g2 == floor:
                body = geom_body[g1]
            elif not on_support:
                continue
            slot = None if on_support else foot_slot.get(body)
            if not on_support:
                bodies.add(body)
                if slot is None:
                    continue
            if pos is None:
                pos = contact.pos.tolist()
                efc = data.efc_force.tolist()
                adr = contact.efc_address.tolist()
                dims = contact.dim.tolist()
            # normal force: mj_contactForce's decoding (pyramidal: the sum of the cone's
            # 2 (dim - 1) edge forces; elliptic or frictionless: the first row)
            a = adr[i]
            if a < 0:
                continue  # excluded contact (no constraint row)
            fn = sum(efc[a : a + 2 * (dims[i] - 1)]) if pyramidal and dims[i] > 1 else efc[a]
            if slot is None:
                support_n += fn
                continue
            acc = sums[slot]
            x, y, z = pos[i]
            acc[0] += fn
            acc[1] += fn * x
            acc[2] += fn * y
            acc[3] += fn * z
        names = self._body_names
        touching = tuple(names[b] for b in sorted(bodies))
        cops = tuple((a[1] / a[0], a[2] / a[0], a[3] / a[0]) if a[0] > 0.0 else nan3 for a in sums)
        return touching, cops, support_n, tuple(a[0] for a in sums)

    def signals(self) -> Mapping[str, float]:
        """The last step's values: ``plant/<joint>/<signal>`` for every joint (joint order,
        :data:`JOINT_SIGNALS` order), then base pose, CoM, foot contact flags, other bodies'
        contact count, push flag, the total NaN-voltage count and the feet's CoPs
        (:data:`BODY_SIGNALS`)."""
        return dict(zip(self.signal_names, self.signal_values(), strict=True))

    def signal_values(self) -> tuple[float, ...]:
        """The values of :meth:`signals`, in the order of :attr:`signal_names`."""
        self._require_reset()
        values = self._per_joint.T.ravel().tolist()
        values += self._body_values
        return tuple(values)

    @property
    def signal_names(self) -> tuple[str, ...]:
        """The keys of :meth:`signals`, in order (fixed after ``reset``)."""
        self._require_reset()
        return self._keys
