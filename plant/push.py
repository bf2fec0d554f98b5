"""Pushes: scripted (scenario) or live (``push`` Zenoh key), applied as a world-frame force at
a point of a body through MuJoCo's ``xfrc_applied`` (force + the moment about the body CoM)."""

from __future__ import annotations

from collections.abc import Iterable

import mujoco
import numpy as np

from bus.messages import Push
from plant.errors import PlantInputError


class PushApplier:
    """Keeps the pushes of a run and writes their wrench into ``data.xfrc_applied`` each step."""

    def __init__(self, model: mujoco.MjModel, pushes: Iterable[Push] = ()) -> None:
        self.model = model
        self.pushes: list[Push] = []
        self.rejected = 0
        for p in pushes:
            self.add(p)

    def add(self, push: Push) -> None:
        """Queue a push; a bad one (unknown body, non-finite or zero direction) is counted and
        raises PlantInputError saying what to fix."""
        d = np.asarray(push.direction, dtype=float)
        bid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, push.body)
        if bid < 0 or not np.all(np.isfinite(d)) or np.linalg.norm(d) == 0 or push.duration_s < 0:
            self.rejected += 1
            raise PlantInputError(
                f"push on body {push.body!r} direction {push.direction}: needs a body of the "
                "model, a finite non-zero direction and a duration >= 0"
            )
        self.pushes.append(push)

    def apply(self, t_s: float, data: mujoco.MjData) -> bool:
        """Set ``xfrc_applied`` for time ``t_s``; True while any push is active."""
        data.xfrc_applied[:] = 0.0
        active = False
        for p in self.pushes:
            if not p.at_s <= t_s < p.at_s + p.duration_s:
                continue
            active = True
            bid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, p.body)
            d = np.asarray(p.direction, dtype=float)
            f = p.force_n * d / np.linalg.norm(d)
            point = data.xpos[bid] + data.xmat[bid].reshape(3, 3) @ np.asarray(p.point_m)
            torque = np.cross(point - data.xipos[bid], f)
            data.xfrc_applied[bid, :3] += f
            data.xfrc_applied[bid, 3:] += torque
        return active
