"""Identification of eq. 1 on synthetic data from an exact eq.-1 motor with inductance."""

from __future__ import annotations

import numpy as np
import pytest

from pc_controller.identification import IdentificationData, fit_motor_model


def _simulate(seed: int, noise: bool) -> tuple[IdentificationData, dict[str, float]]:
    true = dict(kt=0.04, ke=0.04, R=2.0, L=5e-4, J=8e-6, tco=0.8, tv=0.5)
    N, dt, sub = 100.0, 1e-3, 20
    rng = np.random.default_rng(seed)
    n = 8000
    h = dt / sub
    th = w = i = 0.0
    out = {k: np.zeros(n) for k in ("v", "i", "th", "tau")}
    for k in range(n):
        t = k * dt
        v = 6.0 * np.sin(2 * np.pi * 0.7 * t) + 3.0 * np.sin(2 * np.pi * 3.1 * t)
        tau_load = 2.0 * np.sin(2 * np.pi * 0.23 * t) + 0.5 * w
        for _ in range(sub):
            di = (v - true["R"] * i - true["ke"] * N * w) / true["L"]
            i += h * di
            tau_m = true["kt"] * N * i
            fric = true["tco"] * np.tanh(w / 1e-3) + true["tv"] * w
            w += h * (tau_m - fric - tau_load) / (true["J"] * N * N)
            th += h * w
        out["v"][k], out["i"][k], out["th"][k], out["tau"][k] = v, i, th, tau_load
    if noise:
        out["i"] += rng.normal(0, 5e-3, n)
        out["tau"] += rng.normal(0, 0.02, n)
        out["th"] = np.floor(out["th"] / 3.8e-6) * 3.8e-6
    data = IdentificationData(dt, N, out["v"], out["i"], out["th"], out["tau"])
    return data, true


@pytest.mark.parametrize("noise", [False, True])
def test_fit_recovers_parameters(noise: bool) -> None:
    data, true = _simulate(3, noise)
    fit = fit_motor_model(data)
    assert fit.lag_ticks == 0
    for got, want in [
        (fit.torque_constant_nm_a, true["kt"]),
        (fit.back_emf_v_s_rad, true["ke"]),
        (fit.resistance_ohm, true["R"]),
        (fit.rotor_inertia_kg_m2, true["J"]),
        (fit.coulomb_friction_nm, true["tco"]),
        (fit.viscous_friction_nm_s_rad, true["tv"]),
    ]:
        assert got == pytest.approx(want, rel=0.05)


def test_fit_finds_voltage_lag() -> None:
    data, _ = _simulate(4, False)
    shifted = IdentificationData(
        data.dt_s, data.gear_ratio, np.roll(data.voltage_v, -2), data.current_a,
        data.motor_position_rad, data.torque_nm,
    )  # fmt: skip
    assert fit_motor_model(shifted).lag_ticks == 2
