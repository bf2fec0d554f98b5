"""The IMU model: own rate, good roll/pitch, drifting and disturbed yaw, seeded noise."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from plant.config import ImuParams, MagneticDisturbance
from plant.imu import ImuModel, quat_of_rpy, rpy_of

MS = 1_000_000


def _rot(roll: float, pitch: float, yaw: float) -> np.ndarray:
    return _rot_of_quat(quat_of_rpy(roll, pitch, yaw))


def _rot_of_quat(q: tuple[float, float, float, float]) -> np.ndarray:
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def _run(params: ImuParams, seconds: float, seed: int = 1):
    imu = ImuModel(params, seed)
    R = _rot(0.1, -0.05, 0.3)
    out = []
    for k in range(round(seconds * 2000)):  # 2 kHz physics
        r = imu.sample(k * MS // 2, R, np.zeros(3), np.array([0.0, 0.0, 9.81]))
        if r is not None:
            out.append(r)
    return out


def test_samples_at_its_own_rate_with_increasing_seq() -> None:
    out = _run(ImuParams(rate_hz=200), 1.0)
    assert len(out) == 200
    assert [r.seq for r in out] == list(range(200))
    assert all(b.t_ns - a.t_ns == 5 * MS for a, b in itertools.pairwise(out))


def test_roll_pitch_good_yaw_drifts_and_is_disturbed() -> None:
    mag = MagneticDisturbance(start_s=4.0, end_s=6.0, yaw_offset_rad=0.2, ramp_s=0.1)
    out = _run(ImuParams(yaw_drift_rad_s=0.01, magnetic=(mag,)), 10.0)
    got = np.array([rpy_of(_rot_of_quat(r.orientation_wxyz)) for r in out])
    t = np.array([r.t_ns for r in out]) * 1e-9
    assert np.max(np.abs(got[:, 0] - 0.1)) < 0.01 and np.max(np.abs(got[:, 1] + 0.05)) < 0.01
    yaw_err = got[:, 2] - 0.3
    assert np.mean(yaw_err[(t > 8.5) & (t < 9.5)]) == pytest.approx(0.09, abs=0.03)  # 0.01 rad/s
    during = np.mean(yaw_err[(t > 4.5) & (t < 5.5)]) - 0.05
    assert during == pytest.approx(0.2, abs=0.03)


def test_gyro_bias_walks_and_noise_is_seeded() -> None:
    a = _run(ImuParams(), 2.0, seed=3)
    b = _run(ImuParams(), 2.0, seed=3)
    c = _run(ImuParams(), 2.0, seed=4)
    assert a == b and a != c
    g = np.array([r.gyro_rad_s for r in a])
    assert 0.003 < float(np.std(g[:, 0])) < 0.008
    acc = np.array([r.accel_m_s2 for r in a])
    assert np.mean(acc[:, 2]) == pytest.approx(9.81, abs=0.02)
    assert math.isfinite(float(np.sum(g)))
