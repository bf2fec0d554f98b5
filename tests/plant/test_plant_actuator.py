"""ActuatorModel, the scalar oracle of the actuator physics, on its own: exact current,
saturation, current limit, implicit friction (the arrays the plant runs agree with it:
``test_actuator_array.py``, ``test_native.py``)."""

from __future__ import annotations

import math

import pytest

from plant import ActuatorParams
from plant.actuator import ActuatorModel

DT = 5e-4


def model(**overrides: float) -> ActuatorModel:
    m = ActuatorModel([ActuatorParams(**overrides)], DT)  # type: ignore[arg-type]
    m.reset([0.0])
    return m


def test_current_follows_the_exact_exponential_of_the_rl_circuit() -> None:
    # a rotor so heavy it cannot move: back-EMF stays ~0 and i(t) = v/R (1 - e^{-tR/L})
    p = ActuatorParams(rotor_inertia_kg_m2=1e3, current_limit_a=100.0)
    m = ActuatorModel([p], DT)
    m.reset([0.0])
    v = 3.0
    for k in range(1, 6):
        m.substep(0, v, 0.0)
        t = k * DT
        expected = v / p.resistance_ohm * -math.expm1(-t * p.resistance_ohm / p.inductance_h)
        assert m.current[0] == pytest.approx(expected, rel=1e-7)
    # after 2.5 ms = 10 L/R the current is at v/R
    assert m.current[0] == pytest.approx(v / p.resistance_ohm, rel=1e-4)


def test_zero_inductance_gives_the_resistive_current_at_once() -> None:
    m = model(inductance_h=0.0, rotor_inertia_kg_m2=1e3)
    m.substep(0, 4.0, 0.0)
    assert m.current[0] == pytest.approx(2.0, rel=1e-9)


@pytest.mark.parametrize(("command", "applied"), [(100.0, 24.0), (-100.0, -24.0), (5.0, 5.0)])
def test_pwm_voltage_saturates_at_the_supply(command: float, applied: float) -> None:
    m = model()
    m.substep(0, command, 0.0)
    assert m.voltage[0] == applied


def test_infinite_command_saturates_too() -> None:
    m = model()
    m.substep(0, math.inf, 0.0)
    assert m.voltage[0] == 24.0
    assert math.isfinite(m.current[0])


def test_current_is_clamped_at_the_driver_limit() -> None:
    m = model(rotor_inertia_kg_m2=1e3)  # 24 V / 2 Ω = 12 A would flow without the limit
    peak = 0.0
    for _ in range(40):
        m.substep(0, 24.0, 0.0)
        peak = max(peak, abs(m.current[0]))
    assert peak == 8.0
    assert m.motor_torque[0] == pytest.approx(0.04 * 100 * 8.0)


@pytest.mark.parametrize("stribeck", [0.0, 0.4])
@pytest.mark.parametrize("w0", [-3.0, -0.01, 0.0, 2e-4, 0.5, 4.0])
@pytest.mark.parametrize("volts", [-24.0, -0.3, 0.0, 0.1, 6.0])
def test_velocity_update_solves_the_implicit_rotor_equation(
    stribeck: float, w0: float, volts: float
) -> None:
    # with L = 0 the substep's torque is k_t N i(t+dt); the new velocity must satisfy
    # J N² (w1 - w0) = dt (τ_mot - τ_s - τ_fric(w1)) to round-off
    m = model(inductance_h=0.0, stribeck_extra_nm=stribeck)
    m.set_state(0, position_rad=0.0, velocity_rad_s=w0)
    tau_s = 0.7
    m.substep(0, volts, tau_s)
    w1 = m.theta_dot[0]
    j_out = 8e-6 * 100**2
    lhs = j_out * (w1 - w0)
    rhs = DT * (m.motor_torque[0] - tau_s - m.friction_torque(0, w1))
    assert lhs == pytest.approx(rhs, abs=1e-12)
    assert m.friction[0] == m.friction_torque(0, w1)
    assert m.theta[0] == pytest.approx(DT * w1, abs=1e-18)


def test_sticking_motor_does_not_chatter() -> None:
    # the tanh friction is an 800 N·m·s/rad damper at rest: explicit integration would flip
    # the velocity's sign every step. Below breakaway the rotor must creep smoothly.
    m = model()
    signs = set()
    for _ in range(400):
        m.substep(0, 0.2, 0.0)  # τ_mot = 0.4 N·m < τ_co = 0.8 N·m
        assert abs(m.theta_dot[0]) < 1e-3
        signs.add(math.copysign(1.0, m.theta_dot[0]))
    assert signs == {1.0}


def test_friction_model_values() -> None:
    m = model(stribeck_extra_nm=0.3, stribeck_velocity_rad_s=0.02, friction_smoothing_rad_s=1e-3)
    assert m.friction_torque(0, 0.0) == 0.0
    # just above the smoothing width: Coulomb + Stribeck excess
    assert m.friction_torque(0, 0.01) == pytest.approx(
        (0.8 + 0.3 * math.exp(-0.25)) * math.tanh(10.0) + 0.5 * 0.01
    )
    # well above the Stribeck velocity: Coulomb + viscous, odd in velocity
    assert m.friction_torque(0, 2.0) == pytest.approx(0.8 + 1.0, rel=1e-12)
    assert m.friction_torque(0, -2.0) == -m.friction_torque(0, 2.0)


def test_spring_torque_is_stiffness_and_damping() -> None:
    m = model()
    m.set_state(0, position_rad=0.1, velocity_rad_s=2.0)
    assert m.spring_torque(0, 0.05, 1.0) == pytest.approx(200.0 * 0.05 + 0.5 * 1.0)


def test_bad_construction_is_refused() -> None:
    with pytest.raises(ValueError, match="at least one joint"):
        ActuatorModel([], DT)
    with pytest.raises(ValueError, match="positive"):
        ActuatorModel([ActuatorParams()], 0.0)
    m = model()
    with pytest.raises(ValueError, match="expected 1 positions"):
        m.reset([0.0, 1.0])


def test_joints_are_independent() -> None:
    m = ActuatorModel([ActuatorParams(), ActuatorParams(gear_ratio=50.0)], DT)
    m.reset([0.0, 0.0])
    for _ in range(10):
        m.substep(0, 5.0, 0.0)
    assert m.theta_dot[0] > 0.0
    assert m.theta_dot[1] == 0.0 and m.current[1] == 0.0


def test_rotor_impulse_uses_the_mean_current_over_the_substep() -> None:
    # from rest, one substep: J N² Δθ̇ = dt k_t N ī with ī the exact mean of the RL transient
    p = ActuatorParams(coulomb_friction_nm=0.0, viscous_friction_nm_s_rad=0.0)
    m = ActuatorModel([p], DT)
    m.reset([0.0])
    v = 6.0
    m.substep(0, v, 0.0)
    a = p.resistance_ohm * DT / p.inductance_h
    i_mean = v / p.resistance_ohm * (1.0 + math.expm1(-a) / a)
    j_out = p.rotor_inertia_kg_m2 * p.gear_ratio**2
    assert j_out * m.theta_dot[0] == pytest.approx(DT * 4.0 * i_mean, rel=1e-12)
    assert m.current[0] > i_mean  # the end-of-step current is higher than the mean
