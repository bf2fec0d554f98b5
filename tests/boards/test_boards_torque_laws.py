"""The four torque laws on tiny test models (no plant): paper eq. 1–4 and Le Tien's observer."""

from __future__ import annotations

import math

import msgspec
import numpy as np
import pytest

from boards.config import MotorModel, TorqueLawConfig
from boards.torque_laws import (
    LAWS,
    FeedForwardLaw,
    FeedForwardPLaw,
    LeTienLaw,
    PiLaw,
    TorqueMeasurement,
    make_torque_law,
)

DT = 1e-3
MODEL = MotorModel()
KT_N = MODEL.torque_constant_nm_a * MODEL.gear_ratio  # 4 N·m/A
KE_N = MODEL.back_emf_v_s_rad * MODEL.gear_ratio  # 4 V·s/rad
R = MODEL.resistance_ohm
J = MODEL.rotor_inertia_kg_m2 * MODEL.gear_ratio**2  # 0.08 kg m²
G = R / KT_N  # V per N·m


def cfg(law: str, **kw: float) -> TorqueLawConfig:
    return TorqueLawConfig(law=law, model=MODEL, **kw)  # type: ignore[arg-type]


def test_factory_and_inertia_is_reflected_to_the_output() -> None:
    for name, cls in LAWS.items():
        law = make_torque_law(cfg(name), DT)
        assert type(law) is cls and law.name == name
        assert law.inertia == pytest.approx(J)  # J_m N², not J_m (module docstring)
        assert law.g_v_per_nm == pytest.approx(0.5)


# ----------------------------------------------------------------- PI


def _first_order(law: PiLaw, ref: np.ndarray, disturbance_nm: float = 0.7) -> np.ndarray:
    """τ' = (K v − τ)/T − d: a crude actuator (K = 2 N·m/V, T = 30 ms) with a load offset."""
    tau, v, out = 0.0, 0.0, np.empty(ref.size)
    for k, r in enumerate(ref):
        v = law.update(float(r), 0.0, TorqueMeasurement(0.0, 0.0, tau, v))
        tau += DT / 0.03 * (2.0 * v - tau) - DT * disturbance_nm / 0.03
        out[k] = tau
    return out


def test_pi_has_zero_steady_state_error_on_a_first_order_model() -> None:
    ref = np.full(3000, 2.0)
    tau = _first_order(PiLaw(cfg("pi", kp_v_per_nm=0.5, ki_v_per_nm_s=50.0), DT), ref)
    assert abs(tau[-1] - 2.0) < 1e-6
    p_only = _first_order(PiLaw(cfg("pi", kp_v_per_nm=0.5, ki_v_per_nm_s=0.0), DT), ref)
    assert abs(p_only[-1] - 2.0) > 0.3  # the model really needs the integrator


def test_pi_anti_windup_bounds_the_integral_and_recovers_fast() -> None:
    law = PiLaw(cfg("pi", kp_v_per_nm=0.5, ki_v_per_nm_s=50.0), DT, voltage_limit_v=5.0)
    ref = np.concatenate([np.full(1000, 30.0), np.full(1000, 2.0)])  # 30 N·m is unreachable
    tau = _first_order(law, ref)
    assert law.saturation_count >= 900
    assert law.ki * abs(law.integral) <= 5.0 + 0.5 * 30.0
    assert np.all(np.abs(tau[1300:] - 2.0) < 0.05)  # back on target 0.3 s after the drop


def test_clamp_counts_saturation_and_nan_gives_zero_volts() -> None:
    law = make_torque_law(cfg("ffp", kp_v_per_nm=1.0), DT, voltage_limit_v=10.0)
    v = law.update(25.0, 0.0, TorqueMeasurement(0.0, 0.0, 0.0, 0.0))
    assert v == 10.0 and law.saturated and law.saturation_count == 1
    v = law.update(-25.0, 0.0, TorqueMeasurement(0.0, 0.0, 0.0, 0.0))
    assert v == -10.0 and law.saturation_count == 2
    v = law.update(1.0, 0.0, TorqueMeasurement(math.nan, 0.0, 0.0, 0.0))
    assert v == 0.0 and law.invalid_count == 1
    assert math.isfinite(law.update(1.0, 0.0, TorqueMeasurement(0.0, 0.0, 0.0, 0.0)))


# ----------------------------------------------------------------- eq. 1 ideal motor


class IdealMotor:
    """Paper eq. 1 exactly: no inductance, no spring; the output drives a damper load b_l,
    so the output torque is τ = b_l θ̇. Friction τ_co sign(θ̇) + τ_v θ̇, or a constant.

    Backward Euler over one step (every velocity term at the step's end velocity), which is
    how the laws evaluate eq. 3 from the measurement: with it eq. 1 holds exactly between
    the law's consecutive measurements.
    """

    def __init__(self, load_damping: float, constant_friction: float | None = None) -> None:
        self.b_l, self.const = load_damping, constant_friction
        self.w = self.w_prev = 0.0

    def meas(self, v_prev: float) -> TorqueMeasurement:
        return TorqueMeasurement(self.w, (self.w - self.w_prev) / DT, self.b_l * self.w, v_prev)

    def advance(self, v: float) -> None:
        if self.const is not None:
            fixed, tau_v = self.const, 0.0
        else:  # the Coulomb sign does not change along these tests' trajectories
            fixed = MODEL.coulomb_friction_nm * math.copysign(1.0, self.w)
            tau_v = MODEL.viscous_friction_nm_s_rad
        damping = J / DT + KE_N / G + tau_v + self.b_l
        self.w_prev = self.w
        self.w = (J / DT * self.w + v / G - fixed) / damping


def test_ff_inverts_eq1_exactly_once_the_friction_estimate_converges() -> None:
    b_l = 2.0
    motor = IdealMotor(b_l)
    motor.w = motor.w_prev = 0.5  # moving: sign(θ̇) stays +1 along the reference below
    law = FeedForwardLaw(cfg("ff", kp_v_per_nm=5.0), DT)  # ff ignores kp (eq. 2–3 only)
    assert law.kp == 0.0 and law.coulomb_factor == 1.0

    def ref_at(t: float) -> tuple[float, float]:  # (τ_ref, θ̈_ref of the damper load)
        if t < 1.0:
            return 1.5, 0.0
        w = 2 * math.pi
        return 1.5 + 0.5 * math.sin(w * (t - 1.0)), 0.5 * w * math.cos(w * (t - 1.0)) / b_l

    v, errs, fric = 0.0, [], []
    for k in range(3000):
        m = motor.meas(v)
        errs.append(m.torque_nm - ref_at((k - 1) * DT)[0])  # τ_k answers τ_ref of step k−1
        fric.append(law.coulomb_estimate_nm)
        v = law.update(*ref_at(k * DT), m)
        motor.advance(v)
    errs_a = np.abs(np.array(errs))
    assert errs_a[:5].max() > 0.5  # it did start far off
    assert errs_a[900:1000].max() < 1e-6  # constant τ_ref: exact (converging geometrically)
    # Sinusoid: exact up to eq. 2's one-step prediction (θ̇ of the step's start, a few mN·m).
    assert errs_a[1100:].max() < 0.02, errs_a[1100:].max()
    assert np.allclose(fric[10:], MODEL.coulomb_friction_nm, atol=1e-6)  # τ̂_co → τ_co


@pytest.mark.parametrize("age", [1, 2, 15])
def test_ffp_satisfies_eq4_plus_the_p_term_difference(age: int) -> None:
    """v⁺ − v⁻ = R/(k_t N)(J(θ̈_ref − θ̈) + (τ_ref − τ)) + kp(e⁺ − e⁻), where v⁻ is the voltage
    the law output ``age`` steps before (1 ideal, 2 on a board, more behind a PC link)."""
    rng = np.random.default_rng(4)
    kp = 0.8
    law = FeedForwardPLaw(cfg("ffp", kp_v_per_nm=kp, coulomb_factor=1.0), DT, voltage_limit_v=1e6)
    outs, errs = [], []
    for k in range(200):
        w, a, tau, ref, acc = rng.normal(0, [2.0, 50.0, 5.0, 5.0, 50.0])
        v_prev = outs[k - age] if k >= age else 0.0
        e_prev = errs[k - age] if k >= age else 0.0
        v = law.update(ref, acc, TorqueMeasurement(w, a, tau, v_prev, voltage_age_steps=age))
        e = ref - tau
        eq4 = G * (J * (acc - a) + e) + kp * (e - e_prev)
        assert v - v_prev == pytest.approx(eq4, abs=1e-9)
        outs.append(v)
        errs.append(e)


@pytest.mark.parametrize("law_name", ["ff", "ffp"])
def test_velocity_at_output_moves_only_eq2s_back_emf_and_viscous_terms(law_name: str) -> None:
    """A loop behind a delayed link gives θ̇ expected while its voltage acts: eq. 2 uses it for
    k_e N θ̇ and τ_v θ̇; eq. 3 (the friction estimate) keeps the sample's own θ̇."""
    w, w_out = 1.0, 1.3
    laws = [make_torque_law(cfg(law_name, kp_v_per_nm=0.5), DT, 1e6) for _ in range(2)]
    m = TorqueMeasurement(w, 3.0, 2.0, 6.0, voltage_age_steps=2)
    v_now = laws[0].update(2.5, 1.0, m)
    v_out = laws[1].update(2.5, 1.0, msgspec.structs.replace(m, velocity_at_output_rad_s=w_out))
    assert laws[0].coulomb_estimate_nm == laws[1].coulomb_estimate_nm  # eq. 3 unchanged
    tau_v = MODEL.viscous_friction_nm_s_rad
    assert v_out - v_now == pytest.approx((KE_N + G * tau_v) * (w_out - w), abs=1e-12)


def test_ffp_coulomb_factor_leaks_the_coulomb_estimate() -> None:
    c = 0.9
    law = FeedForwardPLaw(cfg("ffp", kp_v_per_nm=0.0, coulomb_factor=c), DT, voltage_limit_v=1e6)
    m = TorqueMeasurement(1.0, 3.0, 2.0, 6.0)
    v = law.update(2.5, 1.0, m)
    eq4 = G * (J * (1.0 - 3.0) + 0.5)
    assert v - 6.0 == pytest.approx(eq4 - (1 - c) * G * law.coulomb_estimate_nm, abs=1e-12)
    assert law.coulomb_estimate_nm == pytest.approx((6.0 - KE_N) / G - J * 3.0 - 2.0 - 0.5)


def test_le_tien_observer_tracks_constant_friction_with_time_constant_1_over_l() -> None:
    gain = 40.0  # rad/s → τ = 25 ms
    f = 0.6
    motor = IdealMotor(0.0, constant_friction=f)
    motor.w = motor.w_prev = 1.5  # p(0) ≠ 0: the observer must use p − p(0)
    law = LeTienLaw(cfg("le_tien", observer_gain_rad_s=gain, kp_v_per_nm=0.3), DT)
    v, est = KE_N * motor.w + G * f, []  # the voltage that held that speed before t = 0
    for _ in range(400):
        v = law.update(0.0, 0.0, motor.meas(v))
        est.append(law.friction_estimate_nm)
        motor.advance(v)
    tau_steps = round(1 / gain / DT)
    assert est[tau_steps - 1] == pytest.approx(f * (1 - math.exp(-1)), rel=0.03)
    assert est[5 * tau_steps] == pytest.approx(f, rel=0.01)
    assert abs(motor.w - 1.5) < 0.3  # friction compensated: the free motor keeps its speed


def test_ffp_friction_estimate_limit_clamps_eq3() -> None:
    # a measurement eq. 1 cannot explain (e.g. the driver limited the current): eq. 3 alone
    # attributes ~+60 N·m to friction; with a limit the estimate stops at it
    m = TorqueMeasurement(0.5, 0.0, 2.0, 24.0)
    free = FeedForwardPLaw(cfg("ffp", kp_v_per_nm=0.0), DT, voltage_limit_v=1e6)
    free.update(2.0, 0.0, m)
    assert free.coulomb_estimate_nm > 20.0
    lim = FeedForwardPLaw(
        cfg("ffp", kp_v_per_nm=0.0, friction_estimate_limit_nm=3.0), DT, voltage_limit_v=1e6
    )
    lim.update(2.0, 0.0, m)
    assert lim.coulomb_estimate_nm == 3.0
    m_neg = TorqueMeasurement(-0.5, 0.0, 2.0, -24.0)
    lim.update(2.0, 0.0, m_neg)
    assert lim.coulomb_estimate_nm == -3.0


def test_every_declared_law_has_an_implementation_and_a_code() -> None:
    from typing import get_args

    from boards.config import TorqueLawName
    from boards.params import LAW_CODES
    from boards.torque_laws import LAWS

    assert get_args(TorqueLawName) == LAW_CODES
    assert sorted(LAWS) == sorted(LAW_CODES)
    for name, cls in LAWS.items():
        assert cls.name == name
