"""ActuatorArray (vectorised) against ActuatorModel (scalar): the same physics to ~1e-12."""

from __future__ import annotations

import numpy as np
import pytest

from plant.actuator import ActuatorModel
from plant.actuator_array import ActuatorArray
from plant.config import ActuatorParams

DT = 5e-4
N = 23


def _params(rng: np.random.Generator, stribeck: bool) -> list[ActuatorParams]:
    """23 different joints: gear, friction, spring, inductance (one with L = 0), and with
    ``stribeck`` a Stribeck excess on every third joint."""
    return [
        ActuatorParams(
            gear_ratio=float(rng.uniform(50, 160)),
            coulomb_friction_nm=float(rng.uniform(0.0, 1.5)) if j != 4 else 0.0,
            viscous_friction_nm_s_rad=float(rng.uniform(0.0, 1.0)),
            stribeck_extra_nm=float(rng.uniform(0.1, 0.5)) if stribeck and j % 3 == 0 else 0.0,
            inductance_h=0.0 if j == 5 else float(rng.uniform(2e-4, 1e-3)),
            spring_stiffness_nm_rad=float(rng.uniform(100, 800)),
            spring_damping_nm_s_rad=float(rng.uniform(0.0, 1.0)),
            current_limit_a=float(rng.uniform(4, 12)),
        )
        for j in range(N)
    ]


@pytest.mark.parametrize("stribeck", [False, True], ids=["coulomb", "stribeck"])
def test_matches_the_scalar_model(stribeck: bool) -> None:
    rng = np.random.default_rng(7)
    params = _params(rng, stribeck)
    scalar = ActuatorModel(params, DT)
    vec = ActuatorArray(params, DT)
    q0 = rng.uniform(-1, 1, N)
    scalar.reset(q0.tolist())
    vec.reset(q0)
    err = dict.fromkeys(("theta", "theta_dot", "current", "voltage", "motor_torque"), 0.0)
    fric_err = 0.0
    freq = np.arange(1, N + 1) * 1e-3
    moved = np.zeros(N, dtype=bool)
    for k in range(6_000):
        # phases: small voltages (rotors stuck in friction), large ones (moving, saturating
        # the current and the PWM), zero; spring loads from a moving link
        phase = (k // 250) % 3
        std = (0.3, 30.0, 0.0)[phase]
        volts = rng.normal(0.0, std, N)
        q = q0 + 0.05 * np.sin(k * freq)
        qd = 0.05 * freq / DT * 1e-3 * np.cos(k * freq)
        tau_vec = vec.spring_torque(q, qd).copy()
        for j in range(N):
            tau = scalar.spring_torque(j, float(q[j]), float(qd[j]))
            assert tau == pytest.approx(tau_vec[j], abs=1e-12)
            scalar.substep(j, float(volts[j]), tau)
        vec.substep(volts, tau_vec)
        for name in err:
            err[name] = max(
                err[name],
                float(np.max(np.abs(np.asarray(getattr(scalar, name)) - getattr(vec, name)))),
            )
        fric_err = max(fric_err, float(np.max(np.abs(np.asarray(scalar.friction) - vec.friction))))
        moved |= np.abs(vec.theta_dot) > 1e-3
    assert moved.all(), (
        "every rotor moved at some point (the test covers motion, not only stiction)"
    )
    assert err["theta"] < 1e-12 and err["theta_dot"] < 1e-12
    assert err["current"] < 1e-12 and err["voltage"] == 0.0 and err["motor_torque"] < 1e-11
    # friction τ_co tanh(θ̇/ε) has slope τ_co/ε (1.5e6 N·m·s/rad) at rest: a 1e-15 rad/s
    # difference in θ̇ (within both solvers' tolerance) is ~1e-9 N·m of friction
    assert fric_err < 1e-8


def test_bad_shapes_are_refused() -> None:
    vec = ActuatorArray([ActuatorParams()] * 3, DT)
    with pytest.raises(ValueError, match="expected 3 positions"):
        vec.reset(np.zeros(2))
    with pytest.raises(ValueError):
        ActuatorArray([], DT)
