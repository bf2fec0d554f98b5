"""Eq. 14 (Cartesian PD) and eq. 15–16 (orientation law): kinematics vs finite differences,
and closed-loop decay of the error on a double integrator / a free rigid rotation."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from pc_controller.wbc.tasks import (
    cartesian_pd,
    orientation_error_in_ref_rad,
    orientation_pd,
    relative_angular_acceleration_to_world,
)
from pc_controller.wbc.trajectories import QuaternionSlerp, SmoothTrajectory


def test_cartesian_pd_is_eq14() -> None:
    acc = cartesian_pd([1.0, 0, 0], [0, 2.0, 0], [0, 0, 3.0], [0.5, 0, 0], [0, 1.0, 0], 10.0, 4.0)
    assert acc == pytest.approx([5.0, 4.0, 3.0])


def test_cartesian_pd_float_path_gives_numpy_bits() -> None:
    """Float 3-vectors take the Python-float path; it must give numpy's bits exactly (the
    traces depend on it) and numpy's answer for other shapes."""
    rng = np.random.default_rng(3)
    for _ in range(500):
        vecs = [rng.normal(0.0, 10.0 ** rng.integers(-6, 3), 3) for _ in range(5)]
        kp, kd = float(rng.uniform(0, 500)), float(rng.uniform(0, 50))
        r, s, a, p, v = vecs
        fast = cartesian_pd(r, s, a, p, v, kp, kd)
        slow = a + kp * (r - p) + kd * (s - v)
        assert fast.dtype == np.float64 and fast.tobytes() == slow.tobytes()
    six = [rng.normal(size=6) for _ in range(5)]
    assert cartesian_pd(*six, 2.0, 3.0).shape == (6,)


def test_cartesian_pd_tracks_a_moving_reference_on_a_double_integrator() -> None:
    traj = SmoothTrajectory([0.0, 0.0, 0.5], [0.1, -0.2, 0.4], start_time_s=0.2, duration_s=1.0)
    x, v, dt = np.array([0.05, 0.03, 0.45]), np.zeros(3), 1e-4
    errors = []
    for k in range(int(2.5 / dt)):
        ref = traj.sample(k * dt)
        a = cartesian_pd(ref.position, ref.velocity, ref.acceleration, x, v, 100.0, 20.0)
        v = v + a * dt
        x = x + v * dt
        errors.append(np.linalg.norm(ref.position - x))
    assert errors[0] > 0.05
    assert max(errors[int(1.0 / dt) :]) < 2e-4  # the feed-forward keeps it on the moving ref
    assert errors[-1] < 1e-5


def _rot(w: np.ndarray) -> np.ndarray:
    return np.asarray(pin.exp3(np.asarray(w, dtype=float)))


def test_eq16_matches_finite_difference_kinematics() -> None:
    rng = np.random.default_rng(11)
    a1, a2, b1, b2 = (rng.normal(size=3) for _ in range(4))
    R_ref = lambda t: _rot(a1 * t + a2 * t * t)  # noqa: E731
    R_rel = lambda t: _rot(b1 * t + b2 * t * t)  # noqa: E731  R_e^ref
    R_e = lambda t: R_ref(t) @ R_rel(t)  # noqa: E731
    h = 1e-4

    def spatial_omega(R, t):  # ω with Ṙ = S(ω) R
        return np.asarray(pin.log3(R(t + h) @ R(t - h).T)) / (2 * h)

    for t in (0.1, 0.4, 0.9):
        w_ref = spatial_omega(R_ref, t)
        w_rel = lambda s: spatial_omega(R_rel, s)  # noqa: E731  ω_e^ref (ref axes)
        alpha_ref = (spatial_omega(R_ref, t + h) - spatial_omega(R_ref, t - h)) / (2 * h)
        alpha_rel = (w_rel(t + h) - w_rel(t - h)) / (2 * h)
        alpha_e_fd = (spatial_omega(R_e, t + h) - spatial_omega(R_e, t - h)) / (2 * h)
        # ω_e^ref as eq. 15-16 define it: R_refᵀ(ω_e − ω_ref)
        assert R_ref(t).T @ (spatial_omega(R_e, t) - w_ref) == pytest.approx(w_rel(t), abs=1e-6)
        got = relative_angular_acceleration_to_world(
            R_ref(t), w_ref, alpha_ref, w_rel(t), alpha_rel
        )
        assert got == pytest.approx(alpha_e_fd, abs=2e-4)
        # without the Coriolis term the conversion is wrong by a visible amount
        wrong = R_ref(t) @ alpha_rel + alpha_ref
        assert np.linalg.norm(wrong - alpha_e_fd) > 100 * np.linalg.norm(got - alpha_e_fd)


def _integrate_rotation(R: np.ndarray, w: np.ndarray, dt: float) -> np.ndarray:
    return _rot(w * dt) @ R  # world-axes ω


@pytest.mark.parametrize("moving", [False, True])
def test_orientation_law_converges_on_a_rigid_body(moving: bool) -> None:
    rng = np.random.default_rng(5)
    q_goal = rng.normal(size=4)
    slerp = QuaternionSlerp(
        [0, 0, 0, 1], q_goal, start_time_s=0.1 if moving else -10, duration_s=1.0
    )
    spin = np.array([0.0, 0.0, 1.5]) if moving else np.zeros(3)  # plus a steady yaw rate

    def reference(t):
        s = slerp.sample(t)
        R_spin = _rot(spin * t)
        R = R_spin @ s.rotation
        w = spin + R_spin @ s.angular_velocity_rad_s
        alpha = R_spin @ s.angular_acceleration_rad_s2 + np.cross(
            spin, R_spin @ s.angular_velocity_rad_s
        )
        return R, w, alpha

    R_e = _rot(np.array([0.4, -0.3, 0.2])) @ reference(0.0)[0]
    w_e, dt = np.zeros(3), 2e-4
    errs = []
    for k in range(int(3.0 / dt)):
        t = k * dt
        R_ref, w_ref, a_ref = reference(t)
        errs.append(np.linalg.norm(orientation_error_in_ref_rad(R_ref, R_e)))  # both at t
        alpha = orientation_pd(R_ref, w_ref, a_ref, R_e, w_e, 100.0, 20.0)
        w_e = w_e + alpha * dt
        R_e = _integrate_rotation(R_e, w_e, dt)
    assert errs[0] > 0.4
    assert max(errs[int(1.5 / dt) :]) < 2e-3
    assert errs[-1] < 1e-4
