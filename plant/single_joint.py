"""The single-joint test rig as a component: actuator physics + MuJoCo link + sensors + hand.

Time semantics (fixed, the runtime relies on them): ``step(t_ns, inputs)`` brings the plant TO
``t_ns``. It integrates ``[t_ns - tick_period, t_ns]`` in ``physics_hz / tick_hz`` substeps under
the voltages of ``inputs`` (held: a step without voltages keeps the last ones; zeros before any
arrive), then samples sensors and ground truth at ``t_ns``. The first step after ``reset`` must be
``t_ns == 0``: it integrates nothing and returns the initial readings; every later step must be
exactly one tick period after the previous one.

Per substep (``dt = 1/physics_hz``), in this order:

1. ``τ_s = k_s (θ - q) + d_s (θ̇ - q̇)`` from the state at the start of the substep;
2. ``qfrc_applied = τ_s + τ_hand`` on the link joint, ``mj_step`` (q, q̇ advance);
3. the actuator advances (current exactly, rotor semi-implicitly) with the same ``τ_s``.

Voltages: one per joint, in joint order; a wrong number raises :class:`PlantInputError`; a NaN is
applied as 0 V and counted (``plant/<joint>/nan_voltage_count``); ±inf saturates at ±supply like
any out-of-range command (the PWM cannot do more).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, Final

import mujoco

from bus.clock import TickClock, substeps
from bus.component import Component
from bus.errors import ConfigError
from bus.messages import (
    JointTruth,
    MotorVoltages,
    PlantInputs,
    PlantOutputs,
    PlantSensors,
)
from plant.actuator import ActuatorModel
from plant.config import PlantConfig
from plant.errors import PlantInputError
from plant.hand import Hand
from plant.rig import build_model, link_inertia_about_axis
from plant.sensors import JointSensors
from plant.ticked import TickedPlant

SIGNALS = (
    "motor_position_rad",
    "motor_velocity_rad_s",
    "link_position_rad",
    "link_velocity_rad_s",
    "spring_torque_nm",
    "current_a",
    "voltage_v",
    "voltage_cmd_v",
    "motor_torque_nm",
    "friction_nm",
    "hand_torque_nm",
    "hand_active",
    "nan_voltage_count",
    "measured_motor_position_rad",
    "measured_link_position_rad",
    "measured_torque_nm",
    "measured_current_a",
)
"""Per-joint trace signals, keyed ``plant/<joint>/<signal>`` in this order."""

_mj_step: Final = mujoco.mj_step
_PlantSensors: Final = PlantSensors
_JointTruth: Final = JointTruth
_PlantOutputs: Final = PlantOutputs
_STABILITY_LIMIT = 1.0  # ω dt of the stiffest mode; the symplectic step is unstable at 2


class SingleJointPlant(TickedPlant, Component[PlantConfig, PlantInputs, PlantOutputs]):
    """The single-joint rig of ARCHITECTURE.md §6; ``reset(config)`` before the first step."""

    name = "plant"

    def __init__(self, config: PlantConfig | None = None) -> None:
        self._config: PlantConfig | None = None
        if config is not None:
            self.reset(config)

    # ------------------------------------------------------------------ setup

    def reset(self, config: PlantConfig) -> None:
        if len(config.joint_names) != 1:
            raise ConfigError(
                f"plant.joint_names: the single-joint rig has exactly one joint, got "
                f"{list(config.joint_names)}"
            )
        tick = TickClock(config.tick_hz)
        physics = TickClock(config.physics_hz)
        n_sub = substeps(tick, physics)
        dt = physics.period_s
        _check_stability(config, dt)  # every check before any state changes

        self._config = config
        self._n_sub = n_sub
        self._period_ns = tick.period_ns
        self._dt_ns = physics.period_ns
        self.joint = config.joint_names[0]
        self.joint_names: tuple[str, ...] = (self.joint,)
        self._model = build_model(config.rig, 1.0 / dt)
        self._data = mujoco.MjData(self._model)
        # memoryviews on MjData's own arrays: an index reads a float without a numpy view
        # and scalar per access (the arrays live as long as the MjData)
        self._qpos = _floats(self._data.qpos)
        self._qvel = _floats(self._data.qvel)
        self._qfrc = _floats(self._data.qfrc_applied)
        self._clamped = config.rig.clamped
        q0 = float(config.initial_position_rad)
        self._qpos[0] = q0
        mujoco.mj_forward(self._model, self._data)

        self.actuator = ActuatorModel([config.actuator], dt)
        self.actuator.reset([q0])
        self.sensors = JointSensors(
            config.sensors, config.actuator.gear_ratio, config.seed, self.joint
        )
        self.hand = Hand(config.rig.hand)
        self._has_hand = bool(config.rig.hand)

        self._t_ns: int | None = None
        self._seq = 0
        self._v_cmd = 0.0
        self.nan_voltage_count = 0
        self._keys = tuple(f"plant/{self.joint}/{s}" for s in SIGNALS)
        self._values: tuple[float, ...] = (0.0,) * len(SIGNALS)

    @property
    def config(self) -> PlantConfig:
        """The config of the last ``reset``."""
        if self._config is None:
            raise PlantInputError("SingleJointPlant: call reset(config) before using it")
        return self._config

    # ------------------------------------------------------------------ stepping

    def step(self, t_ns: int, inputs: PlantInputs) -> PlantOutputs:
        if inputs.pushes:
            raise PlantInputError(
                "plant: the single-joint rig takes no pushes (its hand is configured in rig.hand)"
            )
        last = self._next_tick(t_ns)
        if inputs.voltages is not None:
            self._take_voltages(inputs.voltages)
        if last is not None:
            self._integrate(last)
        self._t_ns = t_ns
        return self._sample(t_ns)

    def _take_voltages(self, msg: MotorVoltages) -> None:
        volts = msg.voltage_v
        if len(volts) != 1:
            raise PlantInputError(
                f"plant: MotorVoltages carries {len(volts)} voltages, expected 1 "
                f"(one per joint, in the order {[self.joint]})"
            )
        v = float(volts[0])
        if math.isnan(v):
            self.nan_voltage_count += 1
            v = 0.0
        self._v_cmd = v

    def _integrate(self, t0_ns: int) -> None:
        act = self.actuator
        model, data = self._model, self._data
        qpos, qvel, qfrc = self._qpos, self._qvel, self._qfrc
        hand = self.hand if self._has_hand else None
        clamped = self._clamped
        v = self._v_cmd
        dt_ns = self._dt_ns
        step = _mj_step
        for k in range(self._n_sub):
            q: float = qpos[0]
            qd: float = 0.0 if clamped else qvel[0]
            tau_s = act.spring_torque(0, q, qd)
            tau = tau_s
            if hand is not None:
                tau += hand.torque(t0_ns + k * dt_ns, q, qd)
            if not clamped:
                qfrc[0] = tau
                step(model, data)
            act.substep(0, v, tau_s)

    def _sample(self, t_ns: int) -> PlantOutputs:
        act = self.actuator
        q: float = self._qpos[0]
        qd: float = 0.0 if self._clamped else self._qvel[0]
        if self._has_hand:
            self.hand.torque(t_ns, q, qd)
        theta = act.theta[0]
        w = act.theta_dot[0]
        tau_s = act.spring_torque(0, q, qd)
        i = act.current[0]
        m_pos, l_pos, m_tau, m_cur = self.sensors.read(theta, q, tau_s, i)
        seq = self._seq
        self._seq = seq + 1
        volt = act.voltage[0]
        fric = act.friction[0]
        hand = self.hand
        self._values = (
            theta,
            w,
            q,
            qd,
            tau_s,
            i,
            volt,
            self._v_cmd,
            act.motor_torque[0],
            fric,
            hand.torque_nm,
            1.0 if hand.active else 0.0,
            float(self.nan_voltage_count),
            m_pos,
            l_pos,
            m_tau,
            m_cur,
        )
        return _PlantOutputs(
            _PlantSensors(t_ns, seq, (m_pos,), (l_pos,), (m_tau,), (m_cur,)),
            _JointTruth(
                t_ns,
                (theta,),
                (w,),
                (q,),
                (qd,),
                (tau_s,),
                (i,),
                (volt,),
                (fric,),
                hand.active,
            ),
        )

    def signals(self) -> Mapping[str, float]:
        """The last step's values, ``plant/<joint>/<signal>`` in the order of :data:`SIGNALS`."""
        return dict(zip(self.signal_names, self.signal_values(), strict=True))

    @property
    def signal_names(self) -> tuple[str, ...]:
        self._require_reset()
        return self._keys

    def signal_values(self) -> tuple[float, ...]:
        self._require_reset()
        return self._values


def _floats(array: Any) -> memoryview[float]:
    """A float64 memoryview on a contiguous 1-D array (shares its memory)."""
    return memoryview(array).cast("B").cast("d")


def _check_stability(config: PlantConfig, dt: float) -> None:
    """Refuse a spring or hand too stiff for the physics rate (explicit coupling, ω dt < 1)."""
    a = config.actuator
    j_out = a.rotor_inertia_kg_m2 * a.gear_ratio**2
    i_link = link_inertia_about_axis(config.rig)
    if config.rig.clamped:
        w2 = a.spring_stiffness_nm_rad / j_out
    else:
        w2 = a.spring_stiffness_nm_rad * (1.0 / j_out + 1.0 / i_link)
        k_hand = max((p.stiffness_nm_rad for p in config.rig.hand), default=0.0)
        w2 = max(w2, (a.spring_stiffness_nm_rad + k_hand) / i_link)
    if math.sqrt(w2) * dt > _STABILITY_LIMIT:
        raise ConfigError(
            f"plant: spring {a.spring_stiffness_nm_rad} N·m/rad (and hand) with rotor "
            f"{j_out:.4g} kg m² and link {i_link:.4g} kg m² oscillate at "
            f"{math.sqrt(w2):.0f} rad/s, too fast for physics_hz={config.physics_hz} "
            f"(need ω·dt <= {_STABILITY_LIMIT}); raise physics_hz or soften the spring/hand"
        )
