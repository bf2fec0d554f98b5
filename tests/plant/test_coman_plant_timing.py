"""Cost of one plant tick on the COMAN body (2 physics substeps, 23 actuators, sensors, truth).

Run ``pytest tests/plant/test_coman_plant_timing.py -s`` to see the numbers: median µs per
``step`` (and the MuJoCo forward pass and actuator substep inside it, for the breakdown) on
this machine. The bounds only catch a gross regression (timings on a shared 2-core machine vary
by 2x with its load)."""

from __future__ import annotations

import time

import mujoco
import numpy as np
import yaml

from bus.messages import MotorVoltages, PlantInputs, PlantOutputs
from plant import ContactsConfig, FtParams, ImuParams, Plant, PlantConfig
from plant.coman_model import MODEL

MS = 1_000_000
ACTUATORS = yaml.safe_load((MODEL.parents[2] / "configs/robots/coman_actuators.yaml").read_text())


def hold(plant: Plant, out: PlantOutputs, theta0: np.ndarray) -> np.ndarray:
    """Spring torque feed-forward + PD on the motor angle, through ``v = R i + k_e N θ̇``."""
    a = plant.actuator
    tr = out.truth
    th = np.array(tr.motor_position_rad)
    w = np.array(tr.motor_velocity_rad_s)
    tau = np.array(tr.spring_torque_nm) + 200.0 * (theta0 - th) - 5.0 * w
    r = np.array([p.resistance_ohm for p in a.params])
    return np.asarray(r * tau / a.kt_n + a.ke_n * w)


def _median_us(fn, n: int = 1000) -> float:  # type: ignore[no-untyped-def]
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times)) * 1e6


def test_plant_step_cost() -> None:
    plant = Plant(
        PlantConfig.model_validate(
            {
                "actuators": ACTUATORS,
                "mjcf_path": str(MODEL),
                "imu": ImuParams(),
                "ft": FtParams(),
                "contacts": ContactsConfig(),
            }
        )
    )
    out = plant.step(0, PlantInputs())
    theta0 = np.array(out.truth.motor_position_rad)
    k = 0
    steps, signals = [], []
    for k in range(1, 3001):  # standing, held by voltages computed from the truth
        msg = PlantInputs(MotorVoltages(k * MS, k, tuple(hold(plant, out, theta0).tolist())))
        t0 = time.perf_counter()
        out = plant.step(k * MS, msg)
        t1 = time.perf_counter()
        plant.signals()
        t2 = time.perf_counter()
        steps.append(t1 - t0)
        signals.append(t2 - t1)
    step_us = float(np.median(steps[500:])) * 1e6
    sig_us = float(np.median(signals[500:])) * 1e6
    m, d = plant.model, plant.data
    fwd_us = _median_us(lambda: mujoco.mj_forward(m, d))
    act = plant.actuator
    state = (act.theta.copy(), act.theta_dot.copy(), act.current.copy())
    tau = plant.actuator.spring_torque(plant.data.qpos[7:], plant.data.qvel[6:])

    def substep() -> None:
        act.set_state(*state)
        act.substep(plant._v_cmd, tau)

    sub_us = _median_us(substep) - _median_us(lambda: act.set_state(*state))
    print(
        f"\nPlant.step (COMAN): {step_us:.0f} µs median per 1 kHz tick (2 substeps); "
        f"signals(): {sig_us:.0f} µs; inside: mj_forward {fwd_us:.0f} µs x2, "
        f"actuator substep {sub_us:.0f} µs x2"
    )
    assert step_us < 5000.0
