"""Identification of the actuator model, paper §II.A (eq. 1), on the emulated rig.

Sinusoid and trapezoid trajectories are tracked by a low-gain PD that produces the motor
voltage (VOLTAGE mode: the board applies what the PC sends); in some runs the hand loads the
link, to explore higher torques and currents ("we apply different external loads"). Sensor
noise and quantisation are on. The PC logs what STATUS carries — voltage applied, motor current,
motor position, torque — and :func:`pc_controller.fit_motor_model` fits eq. 1. How the fit is
posed (and why the current is needed) is in that function's module docstring.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from hil.config import Scenario
from hil.experiments.common import base_scenario, deep_update, parallel_map, write_json
from hil.runtime import run_scenario
from pc_controller.identification import IdentificationData, fit_motor_model

PD = {"kp_v_rad": 30.0, "kd_v_s_rad": 1.0}
# (trajectory, hand phases): sinusoids explore the motor dynamics, trapezoids the friction.
RUNS: tuple[tuple[dict[str, Any], list[dict[str, Any]]], ...] = (
    ({"kind": "sine", "amplitude": 0.6, "frequency_hz": 0.5}, []),
    ({"kind": "sine", "amplitude": 0.3, "frequency_hz": 1.5}, []),
    ({"kind": "sine", "amplitude": 0.1, "frequency_hz": 3.0}, []),
    ({"kind": "trapezoid", "amplitude": 0.5, "ramp_s": 0.4, "hold_s": 0.3}, []),
    ({"kind": "sine", "amplitude": 0.4, "frequency_hz": 1.0},
     [{"start_s": 1.5, "end_s": 4.5, "stiffness_nm_rad": 20.0, "damping_nm_s_rad": 0.5}]),
    ({"kind": "trapezoid", "amplitude": 0.4, "ramp_s": 0.5, "hold_s": 0.2},
     [{"start_s": 1.0, "end_s": 5.0, "stiffness_nm_rad": 10.0, "damping_nm_s_rad": 1.0}]),
)  # fmt: skip
DURATION_S = 6.0
SKIP_S = 0.8  # the fade-in


def _run(scenario_json: str) -> dict[str, list[float]]:
    s = Scenario.model_validate_json(scenario_json)
    tr = run_scenario(s).trace
    keep = tr.time_s() >= SKIP_S
    return {
        k: tr.column(f"pc/joint/status_{k}")[keep].tolist()
        for k in ("voltage_v", "current_a", "motor_position_rad", "torque_nm")
    }


def run_identify(out: Path) -> dict[str, Any]:
    base = base_scenario()
    jobs = []
    for traj, hand in RUNS:
        s = deep_update(
            base,
            {
                "duration_s": DURATION_S,
                "plant.rig.hand": hand,
                "pc.mode": "voltage_pd",
                "pc.voltage_pd": PD,
                "pc.trajectory": {**traj, "start_s": 0.05, "fade_in_s": 0.5},
                "pc.injections": [],
            },
        )
        jobs.append(s.model_dump_json())
    runs = parallel_map(_run, jobs)
    a = base.actuator(base.joint_order[0])
    fits = []
    # each run is differentiated on its own, then all samples enter one least-squares problem
    data = [
        IdentificationData(
            1.0 / base.rates.control_hz, a.gear_ratio,
            np.asarray(r["voltage_v"]), np.asarray(r["current_a"]),
            np.asarray(r["motor_position_rad"]), np.asarray(r["torque_nm"]),
        )
        for r in runs
    ]  # fmt: skip
    fit = fit_motor_model(data)
    fits.append(fit)
    true = {
        "k_t": a.torque_constant_nm_a,
        "R_m": a.resistance_ohm,
        "J_m": a.rotor_inertia_kg_m2,
        "tau_co": a.coulomb_friction_nm,
        "tau_v": a.viscous_friction_nm_s_rad,
        "k_e": a.back_emf_v_s_rad,
    }
    fitted = {
        "k_t": fit.torque_constant_nm_a,
        "R_m": fit.resistance_ohm,
        "J_m": fit.rotor_inertia_kg_m2,
        "tau_co": fit.coulomb_friction_nm,
        "tau_v": fit.viscous_friction_nm_s_rad,
        "k_e": fit.back_emf_v_s_rad,
    }
    result: dict[str, Any] = {
        k: {"true": true[k], "fitted": fitted[k], "rel_error": abs(fitted[k] - true[k]) / true[k]}
        for k in true
    }
    result["fit"] = {
        "samples": fit.samples,
        "voltage_lag_ticks": fit.lag_ticks,
        "inductance_h": fit.inductance_h,
        "electrical_rms_v": fit.electrical_rms_v,
        "mechanical_rms_nm": fit.mechanical_rms_nm,
        "posed_as": "electrical v = R i + k_e N θ̇ + L di/dt and mechanical k_t N i = τ_co sign(θ̇)"
        " + τ_v θ̇ + J_m N² θ̈ + τ, each by least squares over all runs (|θ̇| > threshold)",
        "runs": [{"trajectory": t, "hand": h} for t, h in RUNS],
    }
    result["max_rel_error"] = max(
        result[k]["rel_error"] for k in ("k_t", "R_m", "J_m", "tau_co", "tau_v")
    )
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / "identification.json", result)
    return result
