"""The robot and its ghost in the 3D view.

``world/robot/<link>``: every moving body of the model, its geoms static below it, its pose a
``Transform3D`` per 3D frame from the plant's true base pose and link angles.
``world/ghost/<link>``: the same links, translucent, at an estimator's base pose with the
link angles the PC measured, so estimation error is seen (the estimator is the scenario's
``telemetry.ghost``). ``world/env/...``: the floor and the bodies welded to the world. A
frame whose pose has a NaN (a signal the trace lacks) is not sent: the last pose holds.
"""

from __future__ import annotations

from collections.abc import Mapping

import mujoco
import numpy as np
import rerun as rr

from hil.telemetry.batch import QUATERNION, TRANSLATION, Columns
from hil.telemetry.geometry import log_environment, log_links, moving_bodies
from hil.telemetry.poses import (
    MEASURED_JOINT,
    TRUE_BASE,
    TRUE_JOINT,
    Frames,
    Kinematics,
    QposSource,
    estimated_base,
    qpos_source,
)

GHOST_RGBA = (60, 200, 110, 90)
"""The ghost: translucent green (alpha 90 of 255)."""


class RobotScene:
    """Static geometry once (:meth:`log_static`), link transforms per chunk of frames
    (:meth:`log_frames`). ``ghost``: the estimator placing the ghost, or None for no ghost
    (a robot without a floating base, or a PC that logs no base estimate)."""

    def __init__(self, model: mujoco.MjModel, ghost: str | None) -> None:
        self.model = model
        self.links = moving_bodies(model)
        self.kin = Kinematics(model, self.links)
        self.true_src, self.unplaced = qpos_source(model, TRUE_BASE, TRUE_JOINT)
        has_base = any(int(t) == int(mujoco.mjtJoint.mjJNT_FREE) for t in model.jnt_type)
        self.ghost_src: QposSource | None = None
        if ghost is not None and has_base:
            self.ghost_src = qpos_source(model, estimated_base(ghost), MEASURED_JOINT)[0]
        self.ghost = ghost
        self.paths: dict[int, str] = {}
        self.ghost_paths: dict[int, str] = {}

    @property
    def signals(self) -> tuple[str, ...]:
        """The trace signals :meth:`log_frames` reads."""
        ghost = self.ghost_src.signals if self.ghost_src is not None else ()
        return tuple(dict.fromkeys((*self.true_src.signals, *ghost)))

    def log_static(self, rec: rr.RecordingStream) -> None:
        log_environment(rec, "world", self.model)
        self.paths = log_links(rec, "world/robot", self.model, self.links)
        if self.ghost_src is not None:
            self.ghost_paths = log_links(rec, "world/ghost", self.model, self.links, GHOST_RGBA)

    def log_frames(
        self, rec: rr.RecordingStream, out: Columns, values: Mapping[str, np.ndarray]
    ) -> tuple[Frames, Frames | None]:
        """Every link's transform at the times of ``out`` (one per frame, from ``values``:
        each of :attr:`signals` per frame), true and ghost; returns both kinematics."""
        qpos0 = self.model.qpos0
        true = self.kin.frames(self._qpos(self.true_src, qpos0, values))
        self._add(rec, out, self.paths, true)
        ghost = None
        if self.ghost_src is not None:
            ghost = self.kin.frames(self._qpos(self.ghost_src, qpos0, values))
            self._add(rec, out, self.ghost_paths, ghost)
        return true, ghost

    @staticmethod
    def _qpos(src: QposSource, qpos0: np.ndarray, values: Mapping[str, np.ndarray]) -> np.ndarray:
        return src.qpos(qpos0, np.stack([values[s] for s in src.signals]))

    @staticmethod
    def _add(rec: rr.RecordingStream, out: Columns, paths: dict[int, str], f: Frames) -> None:
        """The transforms into ``out``; frames with a NaN pose are left out (their own batch,
        sent at once, holds the others)."""
        ok = np.isfinite(f.body_pos).all(axis=(1, 2)) & np.isfinite(f.body_quat_xyzw).all(
            axis=(1, 2)
        )
        if not ok.any():
            return
        into = out if ok.all() else Columns(out.t_s[ok])
        bodies, names = list(paths), list(paths.values())
        into.many_vectors(names, TRANSLATION, f.body_pos[ok][:, bodies])
        into.many_vectors(names, QUATERNION, f.body_quat_xyzw[ok][:, bodies])
        if into is not out:
            into.send(rec)
