"""Joint torque laws: pure objects shared by the board and the PC (with :class:`JointFilter`,
re-exported here from :mod:`boards.joint_filter`).

Paper §II (Faraji, Colasanto, Ijspeert; COMAN): the actuator model, written at the output
side of the harmonic drive, is

    eq. 1   (v − k_e N θ̇) k_t N / R = τ_fric + J θ̈ + τ = τ_mot,   τ_fric = τ_co sign(θ̇) + τ_v θ̇

with ``J = J_m N²``. **Consistency note:** the paper prints ``J_m θ̈`` in eq. 2–4 but
``J_m N² θ̈`` in eq. 1; everything here uses ``J = J_m N²`` (θ is the output-side motor
angle, so that is the inertia the torque ``τ_mot`` accelerates). With the COMAN-like values
``J_m = 8e-6 kg m²`` and ``N = 100`` this is 0.08 kg m².

Every law maps ``(τ_ref, θ̈_ref, measurement) → voltage`` once per control period ``dt``.
``measurement.voltage_prev_v`` is v⁻ of eq. 3: the voltage that was applied while the
measured sample was produced (over the period ending at the sample time), after any
clamping — so that eq. 3 pairs a voltage with the motion and torque it caused, and the
velocity-form laws (eq. 4) are wind-up free. On the board, whose sensors are one period old
when it computes, that is the output of two ticks before, not the last output: with the last
output the FF/FFP loop on a COMAN-like joint locks into a limit cycle at the voltage limit.
STATUS reports exactly this voltage beside the sample, so a PC-side law fed from STATUS sees
the same pairing. Output voltages are clamped to ±``voltage_limit_v``; clamped steps are
counted.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import ClassVar

from boards.config import TorqueLawConfig
from boards.joint_filter import JointFilter
from bus.messages import TorqueMeasurement

__all__ = [
    "LAWS",
    "FeedForwardLaw",
    "FeedForwardPLaw",
    "JointFilter",
    "LeTienLaw",
    "PiLaw",
    "TorqueLaw",
    "TorqueMeasurement",
    "make_torque_law",
]

_INFINITIES = (math.inf, -math.inf)


_P_HISTORY = 64  # steps of P terms kept (v⁻ may be this old, e.g. behind a PC link)


class TorqueLaw(ABC):
    """Base of the four laws: model constants, clamping, saturation and invalid counters."""

    name: ClassVar[str] = "law"

    def __init__(
        self,
        config: TorqueLawConfig | None = None,
        dt_s: float = 1e-3,
        voltage_limit_v: float = 24.0,
    ) -> None:
        self.reset(
            config if config is not None else TorqueLawConfig(law=self.name), dt_s, voltage_limit_v
        )  # type: ignore[arg-type]

    def reset(self, config: TorqueLawConfig, dt_s: float, voltage_limit_v: float = 24.0) -> None:
        """Set gains and model, and clear all internal state and counters."""
        if dt_s <= 0 or voltage_limit_v <= 0:
            raise ValueError(f"dt_s and voltage_limit_v must be > 0, got {dt_s}, {voltage_limit_v}")
        self.dt_s = dt_s
        self.reconfigure(config, voltage_limit_v)
        self.saturation_count = 0
        self.invalid_count = 0
        self.saturated = False
        self._reset_state()

    def reconfigure(self, config: TorqueLawConfig, voltage_limit_v: float | None = None) -> None:
        """Change gains, model or limit without clearing the law's state (a CONFIG frame)."""
        self.config = config
        if voltage_limit_v is not None:
            self.voltage_limit_v = voltage_limit_v
        m = config.model
        n = m.gear_ratio
        self.kt_n = m.torque_constant_nm_a * n  # N·m/A at the output
        self.ke_n = m.back_emf_v_s_rad * n  # V·s/rad at the output
        self.r_ohm = m.resistance_ohm
        self.inertia = m.rotor_inertia_kg_m2 * n * n  # J = J_m N² (see module docstring)
        self.g_v_per_nm = self.r_ohm / self.kt_n  # R/(k_t N) of eq. 2–4
        self.tau_v = m.viscous_friction_nm_s_rad
        self.tau_co = m.coulomb_friction_nm
        self.kp = config.kp_v_per_nm
        self.ki = config.ki_v_per_nm_s

    def model_torque_nm(self, voltage_v: float, velocity_rad_s: float) -> float:
        """τ_mot of eq. 1 for a voltage held at ``velocity_rad_s`` (no inductance)."""
        return (voltage_v - self.ke_n * velocity_rad_s) / self.g_v_per_nm

    def update(self, tau_ref_nm: float, accel_ref_rad_s2: float, meas: TorqueMeasurement) -> float:
        """One control step: the voltage to apply over the next period, clamped.

        A non-finite result (NaN in the measurement) gives 0 V, is counted in
        ``invalid_count`` and clears the law's state so that it recovers cleanly.
        """
        v = self._compute(tau_ref_nm, accel_ref_rad_s2, meas)
        lim = self.voltage_limit_v
        if v != v or v in _INFINITIES:
            self.invalid_count += 1
            self._reset_state()
            self.saturated = False
            return 0.0
        if v > lim:
            v, self.saturated = lim, True
        elif v < -lim:
            v, self.saturated = -lim, True
        else:
            self.saturated = False
        if self.saturated:
            self.saturation_count += 1
        return v

    @property
    def friction_estimate_nm(self) -> float:
        """τ̂_fric the law used at its last step (0 for laws without one)."""
        return 0.0

    @abstractmethod
    def _reset_state(self) -> None: ...

    @abstractmethod
    def _compute(self, tau_ref: float, accel_ref: float, meas: TorqueMeasurement) -> float: ...


class PiLaw(TorqueLaw):
    """Baseline PI on the torque error: ``v = kp e + ki ∫e dt``, ``e = τ_ref − τ``.

    Anti-windup by conditional integration: the integral does not grow while the output is
    saturated in the direction of the error. No model, no feed-forward (θ̈_ref is ignored).
    """

    name = "pi"

    def _reset_state(self) -> None:
        self.integral = 0.0

    def _compute(self, tau_ref: float, accel_ref: float, meas: TorqueMeasurement) -> float:
        e = tau_ref - meas.torque_nm
        candidate = self.integral + e * self.dt_s
        v = self.kp * e + self.ki * candidate
        if abs(v) <= self.voltage_limit_v or (v > 0) != (e > 0):
            self.integral = candidate
        return self.kp * e + self.ki * self.integral


class FeedForwardLaw(TorqueLaw):
    """Paper eq. 2 with the previous-step friction estimate of eq. 3, plus an optional P term.

    * eq. 3, from the previous step:  τ̂_co = (k_t N/R)(v⁻_ff − k_e N θ̇) − J θ̈ − τ − τ_v θ̇,
      with τ̂_fric = c τ̂_co + τ_v θ̇ (viscous part from the model, Coulomb part scaled by
      ``c``);
    * eq. 2:  v⁺ = k_e N θ̇ + R/(k_t N) (τ̂_fric + J θ̈_ref + τ_ref)  (+ kp (τ_ref − τ)).

    With ``c = 1``, eq. 2 − eq. 3 is eq. 4:
    ``v⁺ − v⁻ = R/(k_t N)(J(θ̈_ref − θ̈) + (τ_ref − τ)) + kp(e⁺ − e⁻)``: the voltage integrates
    torque and acceleration errors (integral gain R/(k_t N) per step, fixed by the model).
    The P term is added after the inversion (paper Fig. 1), so eq. 3 is applied to the
    feed-forward part ``v⁻_ff = v⁻ − kp e⁻`` of v⁻ (``e⁻`` of the step that output v⁻,
    ``voltage_age_steps`` back); otherwise the estimate would swallow the P term and the
    loop would have no proportional action (it is unstable for kp > R/(k_t N)).
    ``c < 1`` makes the integrator leak by ``(1 − c) R/(k_t N) τ̂_co`` per step (the paper's
    "factor close to one … more stable against un-modeled effects").
    """

    name = "ff"
    uses_p_term: ClassVar[bool] = False

    def reconfigure(self, config: TorqueLawConfig, voltage_limit_v: float | None = None) -> None:
        super().reconfigure(config, voltage_limit_v)
        self.friction_limit = config.friction_estimate_limit_nm
        if not self.uses_p_term:  # pure eq. 2–3: exact inversion, no P, no Coulomb scaling
            self.kp = 0.0
            self.coulomb_factor = 1.0
        else:
            self.coulomb_factor = config.coulomb_factor

    def _reset_state(self) -> None:
        self._p_hist = [0.0] * _P_HISTORY  # the P term of each recent step, by step count
        self._steps = 0
        self.coulomb_estimate_nm = 0.0
        self._friction = 0.0

    def _compute(self, tau_ref: float, accel_ref: float, meas: TorqueMeasurement) -> float:
        w = meas.velocity_rad_s
        tau = meas.torque_nm
        age, n = meas.voltage_age_steps, self._steps
        p_prev = self._p_hist[(n - age) % _P_HISTORY] if 0 < age <= min(n, _P_HISTORY) else 0.0
        v_ff_prev = meas.voltage_prev_v - p_prev
        tau_model = (v_ff_prev - self.ke_n * w) / self.g_v_per_nm
        co = tau_model - self.inertia * meas.accel_rad_s2 - tau - self.tau_v * w  # eq. 3
        lim = self.friction_limit
        if lim is not None:
            co = -lim if co < -lim else lim if co > lim else co
        self.coulomb_estimate_nm = co
        w_out = w if meas.velocity_at_output_rad_s is None else meas.velocity_at_output_rad_s
        fric = self.coulomb_factor * co + self.tau_v * w_out
        self._friction = fric
        v_ff = self.ke_n * w_out + self.g_v_per_nm * (fric + self.inertia * accel_ref + tau_ref)
        p = self.kp * (tau_ref - tau)
        self._p_hist[n % _P_HISTORY] = p
        self._steps = n + 1
        return v_ff + p

    @property
    def friction_estimate_nm(self) -> float:
        return self._friction


class FeedForwardPLaw(FeedForwardLaw):
    """The paper's law, eq. 2–4: feed-forward with the friction estimate, Coulomb part
    scaled by ``coulomb_factor``, plus ``kp (τ_ref − τ)``. See :class:`FeedForwardLaw`."""

    name = "ffp"
    uses_p_term = True


class LeTienLaw(TorqueLaw):
    """Momentum-based friction observer (Le Tien, Albu-Schaeffer, De Luca, Hirzinger, IROS
    2008) feeding the eq. 2 inversion, plus ``kp (τ_ref − τ)``.

    With p = J θ̇ and the rotor dynamics of eq. 1, ṗ = τ_m − τ − τ_f, the observer

        τ̂_f = L (∫₀ᵗ (τ_m − τ − τ̂_f) ds − (p(t) − p(0)))

    gives dτ̂_f/dt = L (τ_f − τ̂_f): a first-order estimate of the friction with time
    constant 1/L (``observer_gain_rad_s``), with no acceleration measurement. (The brief's
    ``L(p − ∫…)`` is the same observer with the opposite sign convention for τ_f; here τ_f
    opposes motion as in eq. 1.) τ_m is the model torque of the voltage applied over the
    previous step, (k_t N/R)(v⁻ − k_e N θ̇). Forward Euler: stable for L·dt < 2, and the
    estimate approaches eq. 3's one-step estimate as L·dt → 1.
    """

    name = "le_tien"

    def reconfigure(self, config: TorqueLawConfig, voltage_limit_v: float | None = None) -> None:
        super().reconfigure(config, voltage_limit_v)
        self.gain = config.observer_gain_rad_s

    def _reset_state(self) -> None:
        self.integral = 0.0
        self.p0: float | None = None
        self.friction = 0.0

    def _compute(self, tau_ref: float, accel_ref: float, meas: TorqueMeasurement) -> float:
        w = meas.velocity_rad_s
        tau = meas.torque_nm
        p = self.inertia * w
        if self.p0 is None:
            self.p0 = p
        tau_m = (meas.voltage_prev_v - self.ke_n * w) / self.g_v_per_nm
        self.integral += self.dt_s * (tau_m - tau - self.friction)
        self.friction = self.gain * (self.integral - (p - self.p0))
        v_ff = self.ke_n * w + self.g_v_per_nm * (
            self.friction + self.inertia * accel_ref + tau_ref
        )
        return v_ff + self.kp * (tau_ref - tau)

    @property
    def friction_estimate_nm(self) -> float:
        return self.friction


LAWS: dict[str, type[TorqueLaw]] = {
    cls.name: cls for cls in (PiLaw, FeedForwardLaw, FeedForwardPLaw, LeTienLaw)
}
"""The Python implementation of every law of :data:`boards.config.TorqueLawName`, by name
(``tests/boards/test_boards_torque_laws.py`` checks that every declared law is here)."""


def make_torque_law(
    config: TorqueLawConfig, dt_s: float, voltage_limit_v: float = 24.0
) -> TorqueLaw:
    """The law named by ``config.law``, reset with ``config``."""
    return LAWS[config.law](config, dt_s, voltage_limit_v)
