"""Raw sensors: quantisation, noise statistics, seeding (on the scalar oracle,
:class:`plant.sensors.JointSensors`), and the arrays the plant runs read exactly like it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from plant import SensorParams
from plant.native import NativeJointSensorArray
from plant.sensor_arrays import JointSensorArray
from plant.sensors import JointSensors, floor_quantise, round_quantise

N = 100.0
QUIET = SensorParams(torque_noise_std_nm=0.0, current_noise_std_a=0.0)


def test_motor_encoder_step_is_one_motor_count_seen_at_the_output() -> None:
    s = JointSensors(QUIET, N, seed=0, joint="j")
    step = 2 * math.pi / (16384 * N)
    assert s.motor_step_rad == pytest.approx(step)
    assert s.read(5.5 * step, 0.0, 0.0, 0.0)[0] == pytest.approx(5 * step)
    assert s.read(5.999 * step, 0.0, 0.0, 0.0)[0] == pytest.approx(5 * step)
    # floor, like a counter: just below zero is count -1
    assert s.read(-0.01 * step, 0.0, 0.0, 0.0)[0] == pytest.approx(-step)


def test_link_encoder_is_coarse_counts_per_link_revolution() -> None:
    s = JointSensors(QUIET, N, seed=0, joint="j")
    step = 2 * math.pi / 4096
    assert s.link_step_rad == pytest.approx(step)
    readings = {s.read(0.0, q, 0.0, 0.0)[1] for q in np.linspace(0.0, 0.99 * step, 50)}
    assert readings == {0.0}  # everything inside the first count reads 0
    assert s.read(0.0, 3.2 * step, 0.0, 0.0)[1] == pytest.approx(3 * step)
    assert s.read(0.0, -0.5 * step, 0.0, 0.0)[1] == pytest.approx(-step)
    # never above the truth, by less than one step
    for q in np.linspace(-1.0, 1.0, 201):
        r = s.read(0.0, float(q), 0.0, 0.0)[1]
        assert q - step < r <= q + 1e-15


def test_torque_and_current_are_quantised_to_their_resolution() -> None:
    s = JointSensors(QUIET, N, seed=0, joint="j")
    _, _, tau, cur = s.read(0.0, 0.0, 1.2345, 0.98765)
    assert tau == pytest.approx(1.24)  # nearest 0.02 N·m
    assert cur == pytest.approx(0.988)  # nearest 1 mA
    assert round(tau / 0.02) * 0.02 == pytest.approx(tau, abs=1e-12)
    assert round_quantise(-0.011, 0.02) == pytest.approx(-0.02)
    assert round_quantise(0.0, 0.02) == 0.0
    assert floor_quantise(0.039, 0.02) == pytest.approx(0.02)


def test_noise_statistics_match_the_parameters() -> None:
    params = SensorParams(torque_noise_std_nm=0.05, current_noise_std_a=0.01)
    s = JointSensors(params, N, seed=7, joint="j")
    n = 20000
    samples = np.array([s.read(0.0, 0.0, 2.0, -1.0)[2:] for _ in range(n)])
    tau, cur = samples[:, 0], samples[:, 1]
    # quantisation (uniform, Δ²/12) adds to the Gaussian variance
    tau_std = math.sqrt(0.05**2 + 0.02**2 / 12)
    cur_std = math.sqrt(0.01**2 + 0.001**2 / 12)
    assert abs(tau.mean() - 2.0) < 4 * tau_std / math.sqrt(n)
    assert abs(cur.mean() + 1.0) < 4 * cur_std / math.sqrt(n)
    assert tau.std() == pytest.approx(tau_std, rel=0.03)
    assert cur.std() == pytest.approx(cur_std, rel=0.03)
    assert abs(np.corrcoef(tau, cur)[0, 1]) < 0.03  # independent channels
    # every reading sits on the quantisation grid
    assert np.allclose(np.round(tau / 0.02) * 0.02, tau, atol=1e-12)


def readings(seed: int, joint: str = "j", n: int = 3000) -> list[tuple[float, ...]]:
    s = JointSensors(SensorParams(), N, seed=seed, joint=joint)
    return [s.read(0.1, 0.1, 0.5 + 1e-4 * k, 0.3) for k in range(n)]  # crosses a block refill


def test_same_seed_gives_identical_readings_and_other_seeds_differ() -> None:
    assert readings(3) == readings(3)
    assert readings(3) != readings(4)
    assert readings(3, "a") != readings(3, "b")  # seeded per joint


@pytest.mark.parametrize("array", [JointSensorArray, NativeJointSensorArray])
def test_joint_sensor_arrays_read_like_joint_sensors(array: type[JointSensorArray]) -> None:
    rng = np.random.default_rng(5)
    params = [SensorParams(torque_noise_std_nm=0.05 * (j + 1)) for j in range(3)]
    names = ("a", "b", "c")
    gears = [100.0, 80.0, 120.0]
    vec = array(params, gears, 9, names)
    single = [JointSensors(p, g, 9, n) for p, g, n in zip(params, gears, names, strict=True)]
    for _ in range(2100):  # past two noise blocks
        x = rng.normal(0, 1, (4, 3))
        got = vec.read(*x)
        for j, s in enumerate(single):
            assert s.read(*x[:, j]) == tuple(float(g[j]) for g in got)
