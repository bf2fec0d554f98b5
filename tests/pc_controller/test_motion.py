"""Task references of the whole-body scenarios: derivatives against finite differences,
composition, and the fade-in."""

from __future__ import annotations

import numpy as np
import pytest

from pc_controller.body_config import TaskTrajectory
from pc_controller.motion import rotation_from_vector, vector_reference

TRAJ = {
    "move": TaskTrajectory(kind="move", start_s=0.2, duration_s=1.0, offset=(0.02, -0.07, 0.01)),
    "sine": TaskTrajectory(
        kind="sine", start_s=0.1, axis=(0, 0, 1), amplitude=0.3, frequency_hz=1.0, fade_s=0.5
    ),
    "circle": TaskTrajectory(
        kind="circle", start_s=0.0, axis=(1, 0, 0), amplitude=0.05, frequency_hz=0.5, fade_s=0.8
    ),
}


@pytest.mark.parametrize("kind", sorted(TRAJ))
def test_rate_and_acceleration_match_finite_differences(kind: str) -> None:
    tr = (TRAJ[kind],)
    h = 1e-6
    for t in np.linspace(0.05, 2.5, 23):
        r = vector_reference(tr, t)
        up, dn = vector_reference(tr, t + h), vector_reference(tr, t - h)
        assert r.rate == pytest.approx((up.value - dn.value) / (2 * h), abs=1e-6)
        assert r.accel == pytest.approx((up.rate - dn.rate) / (2 * h), abs=1e-4)


def test_components_add_and_start_at_zero() -> None:
    both = (TRAJ["move"], TRAJ["sine"])
    for t in (0.0, 0.05):
        r = vector_reference(both, t)
        assert np.allclose(r.value, 0) and np.allclose(r.rate, 0) and np.allclose(r.accel, 0)
    t = 0.7
    total = vector_reference(both, t).value
    parts = vector_reference(both[:1], t).value + vector_reference(both[1:], t).value
    assert total == pytest.approx(parts)
    assert vector_reference((TRAJ["move"],), 5.0).value == pytest.approx([0.02, -0.07, 0.01])


def test_circle_stays_in_its_plane_at_its_radius() -> None:
    tr = TaskTrajectory(kind="circle", axis=(1, 0, 0), amplitude=0.05, fade_s=0.0)
    pts = np.array([vector_reference((tr,), t).value for t in np.linspace(0, 2, 50)])
    assert np.allclose(pts[:, 0], 0.0)  # normal to the plane: x
    centre = pts.mean(axis=0)
    assert np.linalg.norm(pts - centre, axis=1) == pytest.approx(0.05, abs=2e-3)


def test_rotation_from_vector_is_a_rotation_about_the_axis() -> None:
    R = rotation_from_vector(np.array([0.0, 0.0, 0.4]))
    assert pytest.approx(np.eye(3)) == R @ R.T
    c, s = np.cos(0.4), np.sin(0.4)
    assert R[:2, :2] == pytest.approx(np.array([[c, -s], [s, c]]))
    assert rotation_from_vector(np.zeros(3)) == pytest.approx(np.eye(3))


def test_a_zero_axis_is_rejected() -> None:
    with pytest.raises(ValueError, match="axis"):
        TaskTrajectory(kind="sine", axis=(0, 0, 0))
