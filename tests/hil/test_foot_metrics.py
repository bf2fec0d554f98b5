"""Foot tilt and CoP reach (hil.foot_metrics), and how the paper's claims carry them."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hil.foot_metrics import BORDER_REACH, foot_figures
from hil.paper_claims import feet_condition, paper_claims

RECT = (-0.07, 0.13, -0.05, 0.05)  # COMAN's sole rectangle, centre x = 0.03


def _rot_x(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _rot_z(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def test_flat_foot_with_the_cop_at_the_centre() -> None:
    n = 5
    origin = np.tile([0.2, 0.1, 0.0], (n, 1))
    R = np.tile(_rot_z(0.7), (n, 1, 1))  # a yawed foot is not tilted
    cop = origin + (R[0] @ [0.03, 0.0, 0.0])
    f = foot_figures(origin, R, cop, np.ones(n), RECT)
    assert f["max_tilt_rad"] == pytest.approx(0.0, abs=1e-7)
    assert f["cop_reach_max"] == pytest.approx(0.0, abs=1e-12)
    assert f["cop_at_border_fraction"] == 0.0 and f["contact_ticks"] == n


def test_a_foot_rolled_onto_its_edge() -> None:
    """Rolled 2° about its long axis with the CoP on the outer edge, for half the ticks."""
    n = 10
    origin = np.zeros((n, 3))
    R = np.stack([_rot_x(math.radians(2.0 if k >= 5 else 0.0)) for k in range(n)])
    local = np.array([[0.03, 0.0 if k < 5 else 0.05, 0.0] for k in range(n)])
    cop = np.einsum("nij,nj->ni", R, local)
    f = foot_figures(origin, R, cop, np.ones(n), RECT)
    assert math.degrees(f["max_tilt_rad"]) == pytest.approx(2.0)
    assert f["rms_tilt_rad"] == pytest.approx(math.radians(2.0) / math.sqrt(2.0))
    assert f["cop_reach_max"] == pytest.approx(1.0)
    assert f["cop_at_border_fraction"] == pytest.approx(0.5)
    # toward the heel: x = −0.07 is the border as well, x = −0.05 is 80 % of the way
    local[:, :] = (-0.05, 0.0, 0.0)
    f = foot_figures(origin, np.tile(np.eye(3), (n, 1, 1)), local, np.ones(n), RECT)
    assert f["cop_reach_max"] == pytest.approx(0.8) and f["cop_at_border_fraction"] == 0.0


def test_only_contact_ticks_count() -> None:
    n = 4
    origin = np.zeros((n, 3))
    R = np.tile(np.eye(3), (n, 1, 1))
    cop = np.array([[0.13, 0.0, 0.0], [np.nan] * 3, [0.03, 0.0, 0.0], [0.13, 0.0, 0.0]])
    touching = np.array([1.0, 0.0, 1.0, 0.0])  # the last tick's CoP is not a contact's
    f = foot_figures(origin, R, cop, touching, RECT)
    assert f["contact_ticks"] == 2 and f["cop_at_border_fraction"] == 0.5
    none = foot_figures(origin, R, cop, np.zeros(n), RECT)
    assert none["contact_ticks"] == 0 and none["max_tilt_rad"] is None
    with pytest.raises(ValueError, match="empty support rectangle"):
        foot_figures(origin, R, cop, touching, (0.1, 0.1, -0.05, 0.05))


def test_claims_carry_the_feet_condition() -> None:
    def feet(reach: float, tilt_deg: float, border: float) -> dict:  # type: ignore[type-arg]
        return {
            "max_tilt_rad": math.radians(tilt_deg),
            "rms_tilt_rad": 0.0,
            "cop_reach_max": reach,
            "cop_at_border_fraction": border,
            "contact_ticks": 100,
        }

    est = {
        "staged": {"yaw_rms_rad": 0.003, "com_height_rms_m": 0.001},
        "kinematic": {"yaw_rms_rad": 0.004, "com_height_rms_m": 0.0011},
    }
    m = {"estimators": est, "feet": {"LFoot": feet(0.3, 0.2, 0.0), "RFoot": feet(0.4, 0.1, 0.0)}}
    c = paper_claims({"yaw_1hz": m})
    for key in ("fig4e_yaw", "fig5_com_height"):
        assert c[key]["feet"] == {
            "max_tilt_deg": pytest.approx(0.2),
            "cop_reach_max": 0.4,
            "cop_at_border_fraction": 0.0,
            "feet_at_border": False,
        }
    m["feet"]["RFoot"] = feet(BORDER_REACH, 1.5, 0.1)
    assert feet_condition(m)["feet_at_border"] is True  # type: ignore[index]
    assert feet_condition({"feet": {"LFoot": {"contact_ticks": 0}}}) is None
    assert "feet" not in paper_claims({"yaw_1hz": {"estimators": est}})["fig5_com_height"]
