"""Whole-plant physics against analytic results: stall, no-load speed, oscillation, limits."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bus.errors import ConfigError
from plant import Plant, link_inertia_about_axis

KT_N = 0.04 * 100  # N·m/A at the output
KE_N = 0.04 * 100  # V·s/rad at the output
R = 2.0
J_OUT = 8e-6 * 100**2  # 0.08 kg m²
NO_NOISE = {"torque_noise_std_nm": 0.0, "current_noise_std_a": 0.0}
FRICTIONLESS = {"coulomb_friction_nm": 0.0, "viscous_friction_nm_s_rad": 0.0}


def last_truth(outputs):
    return outputs[-1].truth


def test_clamped_frictionless_stall_gives_the_analytic_current_and_torque(run, cfg) -> None:
    out = run(cfg(actuator=FRICTIONLESS, rig={"clamped": True}), 1.0, 2.0)
    t = last_truth(out)
    assert t.motor_current_a[0] == pytest.approx(2.0 / R, rel=1e-6)  # i = v/R at standstill
    assert t.spring_torque_nm[0] == pytest.approx(KT_N * 2.0 / R, rel=1e-6)  # τ = k_t N i
    assert t.link_position_rad[0] == 0.0 and t.link_velocity_rad_s[0] == 0.0
    assert t.motor_position_rad[0] == pytest.approx(KT_N / R * 2.0 / 200.0, rel=1e-6)


def test_clamped_stall_with_friction_stops_inside_the_coulomb_band(run, cfg) -> None:
    out = run(cfg(rig={"clamped": True}), 1.0, 2.0)
    t = last_truth(out)
    tau_mot = KT_N * 2.0 / R
    assert t.motor_current_a[0] == pytest.approx(2.0 / R, rel=1e-5)  # no back-EMF when stuck
    assert abs(t.spring_torque_nm[0] - tau_mot) <= 0.8  # stuck: |τ_mot - τ_s| <= τ_co
    # and the rotor is in equilibrium: motor torque = friction + spring torque
    balance = KT_N * t.motor_current_a[0] - t.friction_torque_nm[0] - t.spring_torque_nm[0]
    assert abs(balance) < 1e-3
    assert abs(t.motor_velocity_rad_s[0]) < 1e-5
    # stuck means stuck: the motor encoder moves at most one count over the last 0.5 s
    # (a tanh friction creeps at a few smoothing widths when it sits at breakaway)
    step = 2 * math.pi / (16384 * 100)
    creep = out[-1].sensors.motor_position_rad[0] - out[-500].sensors.motor_position_rad[0]
    assert abs(creep) <= step * 1.0001


def test_free_link_reaches_the_no_load_speed_of_the_model(run, cfg) -> None:
    v = 12.0
    out = run(cfg(), 3.0, v)  # the spring mode rings down slowly (ζ ≈ 0.1)
    t = last_truth(out)
    d_link = 0.01  # the link joint's damping, carried through the spring at steady state
    w = (KT_N * v / R - 0.8) / (KT_N * KE_N / R + 0.5 + d_link)  # eq. 1 with θ̈ = 0
    assert t.motor_velocity_rad_s[0] == pytest.approx(w, rel=1e-6)
    assert t.link_velocity_rad_s[0] == pytest.approx(w, rel=1e-6)
    assert t.motor_current_a[0] == pytest.approx((v - KE_N * w) / R, rel=1e-5)
    assert t.spring_torque_nm[0] == pytest.approx(d_link * w, rel=1e-4)


def test_gravity_pendulum_settles_where_the_motor_torque_balances_gravity(run, cfg) -> None:
    # R = 20 Ω: less back-EMF damping so that it settles in seconds; τ_mot = 4 · 5/20 = 1 N·m
    # against m g l = 1 · 9.81 · 0.3 N·m
    config = cfg(actuator={**FRICTIONLESS, "resistance_ohm": 20.0}, rig={"gravity": True})
    t = last_truth(run(config, 6.0, 5.0))
    q_eq = math.asin(1.0 / (1.0 * 9.81 * 0.3))
    assert t.link_position_rad[0] == pytest.approx(q_eq, rel=1e-4)
    assert t.spring_torque_nm[0] == pytest.approx(1.0, rel=1e-4)


def test_gravity_off_means_no_gravity_torque(run, cfg) -> None:
    out = run(cfg(actuator=FRICTIONLESS, rig={"gravity": False}, initial_position_rad=0.5), 0.2)
    assert abs(last_truth(out).link_position_rad[0] - 0.5) < 1e-9


def zero_crossing_times(t: np.ndarray, x: np.ndarray) -> np.ndarray:
    i = np.nonzero((x[:-1] < 0) & (x[1:] >= 0))[0]
    return t[i] - x[i] * (t[i + 1] - t[i]) / (x[i + 1] - x[i])


def ring_down(run, cfg, k_s: float, clamped: bool, tick_hz: float = 1000.0, seconds: float = 0.6):
    """Displace the spring by 0.05 rad with no current path (R huge), no friction, 0 V."""
    config = cfg(
        actuator={**FRICTIONLESS, "resistance_ohm": 1e12, "spring_stiffness_nm_rad": k_s},
        rig={"clamped": clamped, "link_damping_nm_s_rad": 0.0},
        tick_hz=tick_hz,
        physics_hz=2000.0,
    )
    plant = Plant(config)
    plant.set_motor_state([0.05])
    out = run(plant, seconds, 0.0)
    t = np.array([o.truth.t_ns * 1e-9 for o in out])
    tau = np.array([o.truth.spring_torque_nm[0] for o in out])
    return config, t, tau, out


@pytest.mark.parametrize("clamped", [True, False])
@pytest.mark.parametrize("k_s", [200.0, 1000.0])
def test_displaced_spring_rings_at_the_two_mass_frequency_and_decays(
    run, cfg, k_s, clamped
) -> None:
    config, t, tau, _ = ring_down(run, cfg, k_s, clamped, tick_hz=2000.0)
    i_link = link_inertia_about_axis(config.rig)
    j_eff = J_OUT if clamped else J_OUT * i_link / (J_OUT + i_link)
    omega_n = math.sqrt(k_s / j_eff)
    zeta = 0.5 / (2.0 * math.sqrt(k_s * j_eff))
    expected_hz = omega_n * math.sqrt(1 - zeta**2) / (2 * math.pi)
    crossings = zero_crossing_times(t, tau)
    assert len(crossings) >= 4
    measured_hz = 1.0 / np.mean(np.diff(crossings))
    assert measured_hz == pytest.approx(expected_hz, rel=5e-3)
    # it decays at the spring damping's rate: log decrement over the run
    first = np.max(np.abs(tau[: len(tau) // 6]))
    last = np.max(np.abs(tau[-len(tau) // 6 :]))
    assert last < first
    span = (len(tau) - len(tau) // 6) / 2000.0
    expected_ratio = math.exp(-zeta * omega_n * span)
    assert last / first == pytest.approx(expected_ratio, rel=0.1)


def test_free_ring_down_conserves_momentum_and_loses_energy(run, cfg) -> None:
    config, _, _, out = ring_down(run, cfg, 1000.0, clamped=False, seconds=1.0)
    i_link = link_inertia_about_axis(config.rig)

    def momentum(tr):
        return J_OUT * tr.motor_velocity_rad_s[0] + i_link * tr.link_velocity_rad_s[0]

    def energy(tr):
        x = tr.motor_position_rad[0] - tr.link_position_rad[0]
        return (
            0.5 * J_OUT * tr.motor_velocity_rad_s[0] ** 2
            + 0.5 * i_link * tr.link_velocity_rad_s[0] ** 2
            + 0.5 * 1000.0 * x**2
        )

    e0 = energy(out[0].truth)
    for o in out:
        assert abs(momentum(o.truth)) < 1e-9
        assert energy(o.truth) <= e0 * 1.01  # symplectic: no energy is created
    assert energy(out[-1].truth) < 0.1 * e0


def test_very_stiff_spring_stays_bounded_under_a_voltage_step(run, cfg) -> None:
    out = run(cfg(actuator={"spring_stiffness_nm_rad": 20000.0}), 0.5, 12.0)
    taus = [abs(o.truth.spring_torque_nm[0]) for o in out]
    assert all(math.isfinite(x) for x in taus)
    assert max(taus) < 40.0  # bounded by the current-limited motor torque and inertia ratio
    assert last_truth(out).motor_velocity_rad_s[0] == pytest.approx(
        (KT_N * 12.0 / R - 0.8) / (KT_N * KE_N / R + 0.5 + 0.01), rel=1e-4
    )


def test_a_spring_too_stiff_for_the_physics_rate_is_refused(cfg) -> None:
    with pytest.raises(ConfigError, match="physics_hz"):
        Plant(cfg(actuator={"spring_stiffness_nm_rad": 5e6}))


def test_current_limit_and_voltage_saturation_hold_in_the_plant(run, cfg) -> None:
    out = run(cfg(rig={"clamped": True}), 0.5, 100.0)
    currents = [o.truth.motor_current_a[0] for o in out]
    volts = [o.truth.applied_voltage_v[0] for o in out[1:]]
    assert max(currents) == 8.0 and min(currents) >= 0.0
    assert set(volts) == {24.0}
    t = last_truth(out)
    assert abs(t.spring_torque_nm[0] - 32.0) <= 0.8  # k_t N I_limit, up to static friction


def test_finer_physics_rate_converges_to_the_same_response(run, cfg) -> None:
    def response(physics_hz: float) -> np.ndarray:
        out = run(cfg(physics_hz=physics_hz, sensors=NO_NOISE), 0.1, lambda s: 6.0)
        return np.array([o.truth.spring_torque_nm[0] for o in out])

    coarse, fine = response(2000.0), response(8000.0)
    assert np.max(np.abs(coarse - fine)) < 0.02 * np.max(np.abs(fine))
    assert not np.array_equal(coarse, fine)  # the substep count really changes the integration
