"""§IV.C trajectories: the exponential transition and SLERP, against finite differences."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from pc_controller.wbc.trajectories import (
    QuaternionSlerp,
    SmoothTrajectory,
    quaternion_from_rotation,
    rotation_from_quaternion,
    smooth_step,
)


def _fd(f, t: float, h: float) -> np.ndarray:
    return (np.asarray(f(t + h)) - np.asarray(f(t - h))) / (2 * h)


def test_smooth_step_endpoints_monotone_and_flat() -> None:
    assert smooth_step(0.0) == (0.0, 0.0, 0.0, 0.0)
    assert smooth_step(1.0) == (1.0, 0.0, 0.0, 0.0)
    assert smooth_step(0.5)[0] == pytest.approx(0.5, abs=1e-15)
    taus = np.linspace(0, 1, 2001)
    s = np.array([smooth_step(t)[0] for t in taus])
    assert np.all(np.diff(s) >= 0)
    # every derivative fades out at both ends: C³ joins with the holds
    for tau in (1e-3, 0.02, 0.98, 0.999):
        assert max(abs(x) for x in smooth_step(tau)[1:]) < 1e-3


@pytest.mark.parametrize("tau", [0.05, 0.13, 0.3, 0.5, 0.61, 0.77, 0.9, 0.96])
def test_smooth_step_derivatives_match_finite_differences(tau: float) -> None:
    h = 1e-5
    for k in range(3):
        fd = (smooth_step(tau + h)[k] - smooth_step(tau - h)[k]) / (2 * h)
        assert smooth_step(tau)[k + 1] == pytest.approx(fd, rel=1e-5, abs=1e-6)


def test_trajectory_is_three_times_differentiable() -> None:
    traj = SmoothTrajectory([0.0, 1.0, -0.5], [0.3, 0.8, 0.2], start_time_s=0.5, duration_s=1.5)
    assert traj.sample(0.0).position == pytest.approx(traj.start)
    assert traj.sample(3.0).position == pytest.approx(traj.goal)
    h = 1e-5
    for t in np.linspace(0.55, 1.95, 9):
        smp = traj.sample(t)
        assert smp.velocity == pytest.approx(_fd(lambda x: traj.sample(x).position, t, h), abs=1e-6)
        fd_acc = _fd(lambda x: traj.sample(x).velocity, t, h)
        assert smp.acceleration == pytest.approx(fd_acc, abs=1e-5)
        assert smp.jerk == pytest.approx(_fd(lambda x: traj.sample(x).acceleration, t, h), abs=1e-4)
    # continuity across the joins with the holds
    for t_join in (0.5, 2.0):
        a, b = traj.sample(t_join - 1e-9), traj.sample(t_join + 1e-9)
        for f in ("position", "velocity", "acceleration", "jerk"):
            assert getattr(a, f) == pytest.approx(getattr(b, f), abs=1e-6)


def _omega_fd(rot, t: float, h: float) -> np.ndarray:
    """World-axes angular velocity: log(R(t+h) R(t−h)ᵀ) / 2h."""
    return np.asarray(pin.log3(rot(t + h) @ rot(t - h).T)) / (2 * h)


def test_slerp_endpoints_unit_norm_and_shortest_arc() -> None:
    rng = np.random.default_rng(3)
    q0, q1 = rng.normal(size=4), rng.normal(size=4)
    q0, q1 = q0 / np.linalg.norm(q0), q1 / np.linalg.norm(q1)
    s = QuaternionSlerp(q0, q1, 0.0, 2.0)
    assert rotation_from_quaternion(s.sample(-1).quaternion_xyzw) == pytest.approx(
        rotation_from_quaternion(q0), abs=1e-12
    )
    assert s.sample(5).rotation == pytest.approx(rotation_from_quaternion(q1), abs=1e-12)
    for t in np.linspace(0, 2, 11):
        assert np.linalg.norm(s.sample(t).quaternion_xyzw) == pytest.approx(1.0)
    flipped = QuaternionSlerp(q0, -q1, 0.0, 2.0)  # same rotation, other hemisphere
    assert flipped.sample(0.7).rotation == pytest.approx(s.sample(0.7).rotation, abs=1e-12)
    assert quaternion_from_rotation(s.sample(5).rotation) @ q1 == pytest.approx(
        np.sign(q1[3]) * 1.0, abs=1e-9
    )


def test_slerp_angular_velocity_and_acceleration_match_finite_differences() -> None:
    rng = np.random.default_rng(4)
    q0, q1 = rng.normal(size=4), rng.normal(size=4)
    s = QuaternionSlerp(q0, q1, 0.2, 1.3)
    h = 1e-5
    for t in np.linspace(0.25, 1.45, 7):
        smp = s.sample(t)
        rot = lambda x: s.sample(x).rotation  # noqa: E731
        assert smp.angular_velocity_rad_s == pytest.approx(_omega_fd(rot, t, h), abs=1e-6)
        fd_alpha = _fd(lambda x: s.sample(x).angular_velocity_rad_s, t, h)
        assert smp.angular_acceleration_rad_s2 == pytest.approx(fd_alpha, abs=1e-5)
    # and the rotation is the geodesic: its angle to the start grows as s(t) of the total angle
    total = np.linalg.norm(pin.log3(s.rotation_start.T @ s.sample(9).rotation))
    mid = np.linalg.norm(pin.log3(s.rotation_start.T @ s.sample(0.2 + 0.65).rotation))
    assert mid == pytest.approx(0.5 * total, rel=1e-9)
