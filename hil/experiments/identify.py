"""Identification of the actuator model, paper §II.A (eq. 1), of every joint of a robot.

Each joint's actuator is taken off the robot and mounted on the test rig (the rig's link and
hand, the joint's own data sheet and its as-built draw: the same seed, tolerances and joint
name as on the robot, so the rig runs exactly the actuator the robot runs). There, sinusoid
and trapezoid trajectories are tracked by a low-gain PD that produces the motor voltage
(VOLTAGE mode: the board applies what the PC sends); in some runs the hand loads the link, to
explore higher torques and currents ("we apply different external loads"). Sensor noise and
quantisation are on. The PC logs what STATUS carries — voltage applied, motor current, motor
position, torque — and :func:`pc_controller.fit_motor_model` fits eq. 1. How the fit is posed
(and why the current is needed) is in that function's module docstring.

Written: ``identification.json`` (per joint and parameter: true — what the plant ran —,
fitted, relative error), ``identified.yaml`` (the fitted models, for ``boards.model:`` of a
scenario) and ``identification.md`` (the table).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import yaml

from boards.config import MotorModel
from hil.config import CONFIG_DIR, Scenario, load_scenario
from hil.experiments.common import (
    base_scenario,
    deep_update,
    parallel_map,
    true_actuator,
    write_json,
)
from hil.runtime import run_scenario
from pc_controller.identification import FittedModel, IdentificationData, fit_motor_model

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
# eq. 1's parameters: report key -> MotorModel field (N is the data sheet's, not fitted)
PARAMS = {
    "k_t": "torque_constant_nm_a",
    "k_e": "back_emf_v_s_rad",
    "R_m": "resistance_ohm",
    "J_m": "rotor_inertia_kg_m2",
    "tau_co": "coulomb_friction_nm",
    "tau_v": "viscous_friction_nm_s_rad",
}
ROBOTS = {"rig": "single_joint.yaml", "coman": "scenarios/stance.yaml"}


def robot_scenario(robot: str) -> Scenario:
    """The robot's default scenario (its joints, data sheets and as-built robot)."""
    if robot not in ROBOTS:
        raise ValueError(f"robot {robot!r}: one of {sorted(ROBOTS)}")
    return load_scenario(CONFIG_DIR / ROBOTS[robot])


def on_the_rig(robot: Scenario, joint: str) -> Scenario:
    """The rig carrying ``joint``'s actuator: its data sheet (group and overrides) and, when
    the robot is built (``plant.as_built``), the same draw as on the robot."""
    rig = base_scenario()
    acts = robot.actuators
    group = acts.joints[joint]
    data = rig.model_dump()
    ((bus, (cfg, _)),) = data["buses"].items()
    data["buses"] = {bus: (cfg, (joint,))}
    data["joint_order"] = (joint,)
    data["actuators"] = {
        "groups": {group: acts.groups[group].model_dump()},
        "joints": {joint: group},
        "overrides": {joint: acts.overrides[joint]} if joint in acts.overrides else {},
    }
    built = robot.plant.as_built
    data["plant"]["as_built"] = None if built is None else built.model_dump()
    data["plant"]["initial"]["joint_positions_rad"] = {joint: 0.0}
    return Scenario.model_validate(data)


def _run(scenario_json: str) -> dict[str, list[float]]:
    s = Scenario.model_validate_json(scenario_json)
    tr = run_scenario(s).trace
    keep = tr.time_s() >= SKIP_S
    (j,) = s.joint_order
    return {
        k: tr.column(f"pc/{j}/status_{k}")[keep].tolist()
        for k in ("voltage_v", "current_a", "motor_position_rad", "torque_nm")
    }


def _jobs(rig: Scenario, duration_s: float) -> list[str]:
    jobs = []
    for traj, hand in RUNS:
        s = deep_update(
            rig,
            {
                "duration_s": duration_s,
                "plant.rig.hand": [h for h in hand if h["start_s"] < duration_s],
                "pc.mode": "voltage_pd",
                "pc.voltage_pd": PD,
                "pc.trajectory": {**traj, "start_s": 0.05, "fade_in_s": 0.5},
                "pc.injections": [],
            },
        )
        jobs.append(s.model_dump_json())
    return jobs


def _fit(rig: Scenario, runs: list[dict[str, list[float]]]) -> FittedModel:
    (j,) = rig.joint_order
    gear = rig.actuator(j).gear_ratio
    # each run is differentiated on its own, then all samples enter one least-squares problem
    data = [
        IdentificationData(
            1.0 / rig.rates.control_hz, gear,
            np.asarray(r["voltage_v"]), np.asarray(r["current_a"]),
            np.asarray(r["motor_position_rad"]), np.asarray(r["torque_nm"]),
        )
        for r in runs
    ]  # fmt: skip
    return fit_motor_model(data)


def _joint_result(rig: Scenario, fit: FittedModel) -> dict[str, Any]:
    (j,) = rig.joint_order
    true = true_actuator(rig, j)
    out: dict[str, Any] = {}
    for key, field in PARAMS.items():
        t, f = getattr(true, field), getattr(fit, field)
        out[key] = {"true": t, "fitted": f, "rel_error": abs(f - t) / t}
    out["max_rel_error"] = max(out[k]["rel_error"] for k in PARAMS)
    out["fit"] = {
        "samples": fit.samples,
        "voltage_lag_ticks": fit.lag_ticks,
        "inductance_h": fit.inductance_h,
        "electrical_rms_v": fit.electrical_rms_v,
        "mechanical_rms_nm": fit.mechanical_rms_nm,
    }
    return out


def fitted_model(rig: Scenario, fit: FittedModel) -> MotorModel:
    """The fitted eq. 1 as the boards' model (N from the data sheet)."""
    (j,) = rig.joint_order
    return MotorModel(
        gear_ratio=rig.actuator(j).gear_ratio,
        **{f: getattr(fit, f) for f in PARAMS.values()},
    )


def run_identify(
    out: Path, robot: str = "rig", *, quick: bool = False, joints: tuple[str, ...] = ()
) -> dict[str, Any]:
    """Identify every joint of ``robot`` (or ``joints``); writes the three files above and
    returns ``identification.json``'s content. ``quick``: 4 s runs instead of 6 s."""
    body = robot_scenario(robot)
    names = joints or body.joint_order
    unknown = sorted(set(names) - set(body.joint_order))
    if unknown:
        raise ValueError(f"joints {unknown} are not joints of {robot}: {list(body.joint_order)}")
    rigs = [on_the_rig(body, j) for j in names]
    duration = 4.0 if quick else DURATION_S
    jobs = [job for rig in rigs for job in _jobs(rig, duration)]
    runs = parallel_map(_run, jobs)
    per = len(RUNS)
    result: dict[str, Any] = {"robot": robot, "joints": {}}
    models: dict[str, Any] = {}
    for i, (j, rig) in enumerate(zip(names, rigs, strict=True)):
        fit = _fit(rig, runs[i * per : (i + 1) * per])
        result["joints"][j] = _joint_result(rig, fit)
        models[j] = fitted_model(rig, fit).model_dump()
    result["max_rel_error"] = max(r["max_rel_error"] for r in result["joints"].values())
    built = body.plant.as_built
    result["as_built"] = None if built is None else built.model_dump()
    result["procedure"] = {
        "where": "each joint's actuator on the test rig (configs/single_joint.yaml's link)",
        "posed_as": "electrical v = R i + k_e N θ̇ + L di/dt and mechanical k_t N i = τ_co "
        "sign(θ̇) + τ_v θ̇ + J_m N² θ̈ + τ, each by least squares over all runs (|θ̇| > threshold)",
        "runs": [{"trajectory": t, "hand": h} for t, h in RUNS],
        "duration_s": duration,
    }
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / "identification.json", result)
    _write_models(out / "identified.yaml", robot, built, models)
    (out / "identification.md").write_text(markdown_table(result))
    return result


def _write_models(path: Path, robot: str, built: Any, models: dict[str, Any]) -> None:
    seed = "off" if built is None else f"seed {built.seed}"
    head = (
        f"# Motor models of {robot}'s joints identified by `hil identify` (paper §II.A, eq. 1)\n"
        f"# on the as-built robot ({seed}). Use in a scenario: `boards: {{model: {path.name}}}`\n"
        "# (a path relative to the scenario file). SI units, output side; N is the data sheet's.\n"
    )
    path.write_text(head + yaml.safe_dump({"robot": robot, "joints": models}, sort_keys=False))


def markdown_table(result: dict[str, Any]) -> str:
    """Per joint and parameter: true / fitted / relative error (%)."""
    keys = list(PARAMS)
    lines = [
        f"# Identification of {result['robot']} (paper §II.A, eq. 1)",
        "",
        "Per cell: true (what the plant ran) / fitted / relative error.",
        "",
        "| joint | " + " | ".join(keys) + " | max error |",
        "|---" * (len(keys) + 2) + "|",
    ]
    for j, r in result["joints"].items():
        cells = [
            f"{r[k]['true']:.4g} / {r[k]['fitted']:.4g} / {100 * r[k]['rel_error']:.1f} %"
            for k in keys
        ]
        lines.append(f"| {j} | " + " | ".join(cells) + f" | {100 * r['max_rel_error']:.1f} % |")
    lines += ["", f"Largest relative error: {100 * result['max_rel_error']:.1f} %.", ""]
    return "\n".join(lines)
