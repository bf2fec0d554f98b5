"""JointFilter: velocity and acceleration of a quantised sinusoid, amplitude and lag."""

from __future__ import annotations

import math

import numpy as np
import pytest

from boards.torque_laws import JointFilter

DT = 1e-3
COUNT = 2 * math.pi / (16384 * 100)  # motor encoder, output side


def _phasor(x: np.ndarray, t: np.ndarray, w: float) -> complex:
    """Least-squares a sin(wt) + b cos(wt) → a + jb (amplitude |·|, phase angle)."""
    a = 2 * np.mean(x * np.sin(w * t))
    b = 2 * np.mean(x * np.cos(w * t))
    return complex(a, b)


@pytest.mark.parametrize("fc", [50.0, 200.0])
def test_velocity_and_acceleration_of_a_sinusoid(fc: float) -> None:
    f, amp = 2.0, 0.4
    w = 2 * math.pi * f
    filt = JointFilter(fc, DT)
    n = 4000
    t = np.arange(n) * DT
    vel, acc = np.empty(n), np.empty(n)
    for k in range(n):
        pos = round(amp * math.sin(w * t[k]) / COUNT) * COUNT
        vel[k], acc[k] = filt.update(pos, k * 1_000_000)
    keep = t >= 1.0  # whole periods after the start-up transient
    pv = _phasor(vel[keep], t[keep], w) / (amp * w * 1j)  # vs the true velocity A w cos
    pa = _phasor(acc[keep], t[keep], w) / (-amp * w * w)  # vs the true acceleration −A w² sin
    assert abs(pv) == pytest.approx(1.0, abs=0.01)
    assert abs(pa) == pytest.approx(1.0, abs=0.02)
    lag_v = -np.angle(pv) / w
    lag_a = -np.angle(pa) / w
    assert lag_v == pytest.approx(filt.velocity_lag_s, abs=1e-4)
    assert lag_a == pytest.approx(filt.accel_lag_s, abs=2e-4)
    assert filt.velocity_lag_s == pytest.approx(DT / 2 + 1 / (2 * math.pi * fc))


def test_stale_and_invalid_samples_are_ignored() -> None:
    filt = JointFilter(200.0, DT)
    filt.update(0.0, 0)
    v1, _ = filt.update(0.001, 1_000_000)
    assert v1 > 0
    assert filt.update(0.5, 1_000_000) == (v1, filt.accel_rad_s2)  # same sample time: stale
    assert filt.update(math.nan, 2_000_000)[0] == v1
    assert filt.samples == 2


def test_real_sample_interval_is_used() -> None:
    a, b = JointFilter(1e6, DT), JointFilter(1e6, DT)  # ~no filtering: raw differences
    a.update(0.0, 0)
    b.update(0.0, 0)
    va, _ = a.update(0.002, 2_000_000)  # a sample was missed: 2 ms interval
    vb, _ = b.update(0.002)  # no time given: nominal dt
    assert va == pytest.approx(1.0, rel=1e-3)
    assert vb == pytest.approx(2.0, rel=1e-3)
    v2, acc = a.update(0.004, 3_000_000)  # back to 1 ms: 2 rad/s, +1 rad/s over 1 ms
    assert v2 == pytest.approx(2.0, rel=1e-3) and acc == pytest.approx(1000.0, rel=1e-2)
    c = JointFilter(1e6, DT)
    for t_ms, pos in ((0, 0.0), (1, 0.001), (3, 0.005)):  # 1 rad/s, then 2 rad/s over 2 ms
        v3, acc3 = c.update(pos, t_ms * 1_000_000)
    assert v3 == pytest.approx(2.0, rel=1e-3) and acc3 == pytest.approx(500.0, rel=1e-2)
