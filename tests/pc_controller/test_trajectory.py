"""Trajectories: analytic derivatives agree with finite differences."""

from __future__ import annotations

import numpy as np
import pytest

from pc_controller.config import TrajectoryConfig
from pc_controller.trajectory import reference


@pytest.mark.parametrize("kind", ["sine", "trapezoid"])
def test_derivatives_match_finite_differences(kind: str) -> None:
    cfg = TrajectoryConfig(
        kind=kind, amplitude=0.4, frequency_hz=1.3, ramp_s=0.3, hold_s=0.2, fade_in_s=0.4
    )
    h = 1e-6
    for t in np.linspace(0.0, 3.0, 97):
        r0, rp, rm = reference(cfg, t), reference(cfg, t + h), reference(cfg, t - h)
        assert (rp.position_rad - rm.position_rad) / (2 * h) == pytest.approx(
            r0.velocity_rad_s, abs=1e-4
        )
        assert (rp.velocity_rad_s - rm.velocity_rad_s) / (2 * h) == pytest.approx(
            r0.accel_rad_s2, abs=2e-3
        )


def test_trapezoid_reaches_plateaus_and_torque_sine_is_torque() -> None:
    cfg = TrajectoryConfig(
        kind="trapezoid", amplitude=0.5, ramp_s=0.5, hold_s=0.5, start_s=0.0, fade_in_s=0.0
    )
    assert reference(cfg, 0.75).position_rad == pytest.approx(0.5)
    assert reference(cfg, 1.75).position_rad == pytest.approx(-0.5)
    ts = TrajectoryConfig(
        kind="torque_sine", amplitude=2.0, frequency_hz=1.0, start_s=0.0, fade_in_s=0.0
    )
    r = reference(ts, 0.25)
    assert r.torque_nm == pytest.approx(2.0) and r.position_rad == 0.0


def test_reference_holds_before_start() -> None:
    cfg = TrajectoryConfig(kind="sine", offset=0.1, start_s=1.0)
    assert reference(cfg, 0.5).position_rad == pytest.approx(0.1)
    assert reference(cfg, 0.5).velocity_rad_s == 0.0
