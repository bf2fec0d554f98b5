"""How each foot sat on the floor during a run: its tilt and how far its CoP went.

The paper's Fig. 5 mechanism (§V.B): "when the CoP goes to the borders, there is a slight
tilting or rolling where the geometric center point of the foot is not fixed". Then a chain
from the foot's centre (the kinematic estimator) is wrong, and a chain from the CoP (the staged
one, eq. 10) is not. These figures tell whether a run had that, from the ground truth in the
trace, over the ticks where the foot touches the floor:

* ``max_tilt_rad`` / ``rms_tilt_rad``: the angle between the sole frame's z axis and the
  world's vertical (sole frame by forward kinematics on the true state);
* ``cop_reach_max``: the largest normalised distance of the true CoP
  (``plant/contact/<foot>/cop_*``) from the centre of the foot's support rectangle, in the
  sole frame: ``max(|x − x_c| / half length, |y − y_c| / half width)``, 0 at the centre, 1 on
  the border (the rectangle is the WBC's CoP limit for that sole, the plant's pad outline);
* ``cop_at_border_fraction``: the fraction of those ticks with reach ≥ :data:`BORDER_REACH`;
* ``contact_ticks``: how many ticks that was.

Every figure is a finite float or None (no contact tick), so the output is strict JSON.
"""

from __future__ import annotations

from typing import Any

import numpy as np

BORDER_REACH = 0.9
"""A CoP this close to the border (normalised, 1 = on it) counts as "at the border"."""


def foot_figures(
    sole_position_m: np.ndarray,
    sole_rotation: np.ndarray,
    cop_in_world_m: np.ndarray,
    touching: np.ndarray,
    rectangle_m: tuple[float, float, float, float],
) -> dict[str, Any]:
    """The figures of the module doc for one foot.

    ``sole_position_m`` (n, 3) and ``sole_rotation`` (n, 3, 3): the sole frame in world per
    tick; ``cop_in_world_m`` (n, 3), NaN where the foot does not touch; ``touching`` (n,),
    truthy where it does; ``rectangle_m``: ``(x_min, x_max, y_min, y_max)`` of the support
    rectangle in the sole frame, m."""
    x_min, x_max, y_min, y_max = rectangle_m
    if not (x_min < x_max and y_min < y_max):
        raise ValueError(f"foot figures: empty support rectangle {rectangle_m}")
    on = (np.nan_to_num(np.asarray(touching, dtype=float)) > 0.5) & np.all(
        np.isfinite(cop_in_world_m), axis=1
    )
    on &= np.all(np.isfinite(sole_position_m), axis=1)
    n_on = int(np.count_nonzero(on))
    if n_on == 0:
        return {
            "max_tilt_rad": None,
            "rms_tilt_rad": None,
            "cop_reach_max": None,
            "cop_at_border_fraction": None,
            "contact_ticks": 0,
        }
    R = sole_rotation[on]
    tilt = np.arccos(np.clip(R[:, 2, 2], -1.0, 1.0))  # sole z axis against world z
    # the CoP in the sole frame: Rᵀ (p − o)
    local = np.einsum("nji,nj->ni", R, cop_in_world_m[on] - sole_position_m[on])
    cx, hx = 0.5 * (x_min + x_max), 0.5 * (x_max - x_min)
    cy, hy = 0.5 * (y_min + y_max), 0.5 * (y_max - y_min)
    reach = np.maximum(np.abs(local[:, 0] - cx) / hx, np.abs(local[:, 1] - cy) / hy)
    return {
        "max_tilt_rad": float(tilt.max()),
        "rms_tilt_rad": float(np.sqrt(np.mean(tilt * tilt))),
        "cop_reach_max": float(reach.max()),
        "cop_at_border_fraction": float(np.count_nonzero(reach >= BORDER_REACH) / n_on),
        "contact_ticks": n_on,
    }


__all__ = ["BORDER_REACH", "foot_figures"]
