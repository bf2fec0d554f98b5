"""The whole-body PC's torque loops (pc_controller.pc_torque_loop) are the boards' own laws
fed from STATUS: the same voltages as a law and filter stepped by hand on the same samples."""

from __future__ import annotations

import numpy as np

from boards.config import MotorModel, TorqueLawConfig
from boards.torque_laws import JointFilter, TorqueMeasurement, make_torque_law
from pc_controller.pc_torque_loop import PcTorqueLoop

DT = 1e-3


def test_each_joint_steps_the_boards_law_on_its_status() -> None:
    rng = np.random.default_rng(3)
    laws = [
        TorqueLawConfig(law="ffp", kp_v_per_nm=0.05, coulomb_factor=1.0, model=MotorModel()),
        TorqueLawConfig(law="ffp", kp_v_per_nm=0.05, coulomb_factor=1.0, model=MotorModel()),
        TorqueLawConfig(law="le_tien", model=MotorModel(resistance_ohm=2.2)),
    ]
    active = [True, False, True]  # the middle joint is a position joint: 0 V from the loop
    loop = PcTorqueLoop(laws, active, [24.0, 24.0, 12.0], DT)
    ref_laws = {i: make_torque_law(laws[i], DT, v) for i, v in ((0, 24.0), (2, 12.0))}
    ref_filters = {i: JointFilter(laws[i].velocity_filter_hz, DT) for i in ref_laws}
    pos = np.zeros(3)
    for k in range(200):
        t = np.full(3, k * 1_000_000 if k >= 3 else -1, dtype=np.int64)  # no STATUS yet, then
        pos += rng.normal(0.0, 1e-3, 3)
        tau, volt = rng.normal(0.0, 2.0, 3), rng.normal(0.0, 3.0, 3)
        age = rng.integers(1, 20, 3)
        tau_ref, accel = rng.normal(0.0, 5.0, 3), rng.normal(0.0, 50.0, 3)
        out = loop.step(t, pos, tau, volt, age, tau_ref, accel).copy()
        assert out[1] == 0.0
        for i, law in ref_laws.items():
            if t[i] < 0:
                assert out[i] == 0.0
                continue
            f = ref_filters[i]
            f.update(float(pos[i]), int(t[i]))
            w = f.velocity_rad_s
            meas = TorqueMeasurement(
                velocity_rad_s=w, accel_rad_s2=f.accel_rad_s2, torque_nm=float(tau[i]),
                voltage_prev_v=float(volt[i]), voltage_age_steps=int(age[i]),
                velocity_at_output_rad_s=w + accel[i] * (age[i] * DT + f.velocity_lag_s),
            )  # fmt: skip
            assert out[i] == law.update(float(tau_ref[i]), float(accel[i]), meas)
    assert np.abs(out[2]) <= 12.0
    assert loop.saturations == sum(law.saturation_count for law in ref_laws.values())
