"""Least-squares identification of the actuator model, paper §II.A, eq. 1.

From voltage, velocity, acceleration and torque alone the back-EMF term (k_e N θ̇ / R_m ·
k_t N) and the viscous term (τ_v θ̇) of eq. 1 both multiply θ̇ and cannot be told apart; the
paper anchors them with data-sheet values. The boards here also measure the motor current,
which splits eq. 1 into two linear problems that are each well posed:

* electrical:  v = R_m i + k_e N θ̇ + L di/dt          → unknowns R_m, k_e, L
* mechanical:  k_t N i = τ_co sign(θ̇) + τ_v θ̇ + J_m N² θ̈ + τ → unknowns k_t, τ_co, τ_v, J_m

Both are solved by ordinary least squares on samples away from zero velocity (where the sign of
the Coulomb term is ambiguous). Velocity and acceleration come from the motor encoder by
central differences with a zero-phase moving average (offline, so no lag).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class IdentificationData:
    """Time series as the PC logged them (STATUS of one joint), one sample per tick."""

    dt_s: float
    gear_ratio: float
    voltage_v: np.ndarray
    current_a: np.ndarray
    motor_position_rad: np.ndarray
    torque_nm: np.ndarray


@dataclass(frozen=True)
class FittedModel:
    torque_constant_nm_a: float
    back_emf_v_s_rad: float
    resistance_ohm: float
    inductance_h: float
    rotor_inertia_kg_m2: float
    coulomb_friction_nm: float
    viscous_friction_nm_s_rad: float
    lag_ticks: int
    samples: int
    electrical_rms_v: float
    mechanical_rms_nm: float


def smooth(x: np.ndarray, width: int) -> np.ndarray:
    """Zero-phase moving average of odd ``width`` (edges use the available samples)."""
    if width <= 1:
        return x.astype(float)
    k = np.ones(width) / width
    num = np.convolve(x, k, mode="same")
    den = np.convolve(np.ones_like(x, dtype=float), k, mode="same")
    return num / den


def derivative(x: np.ndarray, dt: float) -> np.ndarray:
    """Central difference (one-sided at the ends)."""
    return np.gradient(x, dt)


def _lstsq(A: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, float]:
    sol, *_ = np.linalg.lstsq(A, b, rcond=None)
    r = b - A @ sol
    return sol, float(np.sqrt(np.mean(r * r)))


def _columns(
    d: IdentificationData, lag: int, smooth_ticks: int, v_min: float, trim: int
) -> tuple[np.ndarray, ...]:
    """Smoothed, differentiated columns of one run, restricted to usable samples."""
    dt = d.dt_s
    pos = smooth(np.asarray(d.motor_position_rad, float), smooth_ticks)
    vel = smooth(derivative(pos, dt), smooth_ticks)
    acc = smooth(derivative(vel, dt), smooth_ticks)
    cur = smooth(np.asarray(d.current_a, float), smooth_ticks)
    dcur = smooth(derivative(cur, dt), smooth_ticks)
    tau = smooth(np.asarray(d.torque_nm, float), smooth_ticks)
    volt = smooth(np.roll(np.asarray(d.voltage_v, float), lag), smooth_ticks)
    n = len(pos)
    sel = np.zeros(n, bool)
    sel[trim + lag : n - trim] = True
    sel &= np.abs(vel) > v_min
    sel &= np.isfinite(volt) & np.isfinite(cur) & np.isfinite(tau) & np.isfinite(acc)
    return volt[sel], cur[sel], dcur[sel], vel[sel], acc[sel], tau[sel]


def fit_motor_model(
    data: IdentificationData | Sequence[IdentificationData],
    *,
    smooth_ticks: int = 9,
    velocity_threshold_rad_s: float = 0.05,
    max_lag_ticks: int = 3,
    trim_ticks: int = 20,
) -> FittedModel:
    """Fit eq. 1 as described in the module docstring, over one run or several (each run is
    smoothed and differentiated on its own, then all samples form one least-squares problem).
    ``lag_ticks``: the voltage column is shifted by the lag (0..max) that leaves the smallest
    electrical residual, in case voltage and sensor samples are not aligned."""
    runs = [data] if isinstance(data, IdentificationData) else list(data)
    N = runs[0].gear_ratio
    best: tuple[float, int, np.ndarray, list[np.ndarray]] | None = None
    for lag in range(max_lag_ticks + 1):
        parts = [_columns(d, lag, smooth_ticks, velocity_threshold_rad_s, trim_ticks) for d in runs]
        cols = [np.concatenate([p[i] for p in parts]) for i in range(6)]
        volt, cur, dcur, vel = cols[:4]
        A = np.column_stack([cur, N * vel, dcur])
        sol, rms = _lstsq(A, volt)
        if best is None or rms < best[0]:
            best = (rms, lag, sol, cols)
    assert best is not None
    e_rms, lag, (R, ke, L), (_, cur, _, vel, acc, tau) = best
    # mechanical: τ = k_t N i − τ_co sign(θ̇) − τ_v θ̇ − J_m N² θ̈
    A = np.column_stack([N * cur, -np.sign(vel), -vel, -(N**2) * acc])
    (kt, tco, tv, jm), m_rms = _lstsq(A, tau)
    return FittedModel(
        torque_constant_nm_a=float(kt),
        back_emf_v_s_rad=float(ke),
        resistance_ohm=float(R),
        inductance_h=float(L),
        rotor_inertia_kg_m2=float(jm),
        coulomb_friction_nm=float(tco),
        viscous_friction_nm_s_rad=float(tv),
        lag_ticks=lag,
        samples=len(vel),
        electrical_rms_v=e_rms,
        mechanical_rms_nm=m_rms,
    )
