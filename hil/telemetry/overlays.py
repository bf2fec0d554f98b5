"""What the controller works with, drawn in the 3D world per frame.

* ``world/com/{true,estimated,reference}``: the plant's CoM, the CoM of the ghost (the nominal
  model at the estimated base pose and measured angles, the controller's own model) and the
  WBC's CoM reference; ``world/com/true/ground``: the true CoM's projection on the floor.
* ``world/feet/<foot>/cop``, ``/sole``, ``/force``: each foot's true CoP, the outline of its
  sole (the bottom face of the foot's largest box geom, at the true pose) and the floor's
  normal force on it as an arrow from the CoP (the trace has the normal force per foot: the
  floor is flat, so the force's tangential part is what is not drawn).
* ``world/contacts/<contact>/planned``: the WBC's planned wrench of each contact as its force
  at its centre of pressure (foot: from the sole-frame wrench, at the ghost's sole frame, the
  controller's belief; point contacts: the normal force along ``normal_in_world``).
* ``world/pushes``: each scripted push while it acts, an arrow ending at the pushed point.
* ``world/support_polygon``: the convex hull of the soles of the feet in contact, on the
  floor.

Arrows: :data:`FORCE_SCALE_M_PER_N` metres per newton. A frame with nothing to draw (a foot
in the air, no push) logs an empty batch, so the view clears.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
import rerun as rr

from hil.telemetry.batch import ORIGINS, POSITIONS, VECTORS, Columns
from hil.telemetry.geometry import BOX, shapes_of
from hil.telemetry.poses import Frames

FORCE_SCALE_M_PER_N = 1e-3
"""Arrow length per newton: the COMAN's weight (283 N) is 0.28 m."""
COLORS = {
    "true": (30, 30, 30, 255), "estimated": (40, 170, 90, 255), "reference": (220, 50, 50, 255),
    "cop": (240, 150, 20, 255), "sole": (90, 90, 90, 255), "force": (240, 150, 20, 255),
    "planned": (40, 170, 90, 255), "push": (200, 30, 200, 255), "support": (30, 120, 220, 255),
}  # fmt: skip
COM_SIGNALS = {
    "true": tuple(f"plant/com/position_{a}_m" for a in "xyz"),
    "reference": tuple(f"pc/ref/com/{a}_m" for a in "xyz"),
}


@dataclass(frozen=True)
class Foot:
    """A foot body and the corners of its sole in the body frame (4 × 3, m)."""

    name: str
    body: int
    corners: np.ndarray


@dataclass(frozen=True)
class PlannedContact:
    """A WBC contact at a model site (or body): ``kind`` foot (6-D wrench in the site's axes) or
    point (normal force along ``normal``)."""

    name: str
    site: int
    body: int
    kind: str
    normal: np.ndarray


def sole_corners(model: mujoco.MjModel, body: int) -> np.ndarray | None:
    """The bottom face of ``body``'s largest box geom (by footprint), body frame, in order
    around the face; None without a box."""
    boxes = [s for s in shapes_of(model, body) if s.kind == BOX]
    if not boxes:
        return None
    box = max(boxes, key=lambda s: float(s.size[0] * s.size[1]))
    sx, sy, sz = box.size
    q = box.quat_xyzw
    mat = np.empty(9)
    mujoco.mju_quat2Mat(mat, np.array([q[3], q[0], q[1], q[2]]))
    local = np.array([[sx, sy, -sz], [-sx, sy, -sz], [-sx, -sy, -sz], [sx, -sy, -sz]])
    return np.asarray(local @ mat.reshape(3, 3).T + box.pos)


def convex_hull(points: np.ndarray) -> np.ndarray:
    """The 2-D convex hull of ``points`` (n × 2), counter-clockwise (monotone chain)."""
    pts = sorted(set(map(tuple, np.round(points, 9).tolist())))
    if len(pts) <= 2:
        return np.array(pts)

    def cross(o: tuple[float, ...], a: tuple[float, ...], b: tuple[float, ...]) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list[tuple[float, ...]] = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    upper: list[tuple[float, ...]] = []
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1])


def _closed(ring: np.ndarray) -> np.ndarray:
    return np.vstack([ring, ring[:1]])


class Overlays:
    """The entities of the module doc for one robot. ``feet``: the plant's foot bodies (the
    trace has their CoP, contact flag and normal force); ``contacts``: the WBC's contacts
    (``hil.config`` contact configs: ``name``, ``frame``, ``kind``, ``normal_in_world``);
    ``pushes``: the scripted pushes (``at_s``, ``duration_s``, ``force_n``, ``direction``,
    ``body``, ``point_m``)."""

    def __init__(
        self,
        model: mujoco.MjModel,
        feet: Sequence[str],
        contacts: Sequence[Any],
        pushes: Sequence[Any],
    ) -> None:
        self.model = model
        self.feet: list[Foot] = []
        for f in feet:
            body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f)
            corners = sole_corners(model, body) if body >= 0 else None
            if corners is not None:
                self.feet.append(Foot(f, body, corners))
        self.contacts: list[PlannedContact] = []
        for c in contacts:
            site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, c.frame)
            body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, c.frame)
            if site < 0 and body < 0:
                continue
            normal = np.asarray(c.normal_in_world, dtype=float)
            self.contacts.append(
                PlannedContact(c.name, site, body, c.kind, normal / np.linalg.norm(normal))
            )
        self.pushes = [
            (p, mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, p.body)) for p in pushes
        ]

        self.signals = self._signals()
        """The trace signals :meth:`add` reads."""

    def _signals(self) -> tuple[str, ...]:
        out = [s for v in COM_SIGNALS.values() for s in v]
        for f in self.feet:
            out += [f"plant/contact/{f.name}", f"plant/contact/{f.name}/normal_force_n"]
            out += [f"plant/contact/{f.name}/cop_{a}_m" for a in "xyz"]
        for c in self.contacts:
            pre = f"pc/wbc/{c.name}"
            out.append(f"{pre}/normal_force_n")
            if c.kind == "foot":
                out += [f"{pre}/{k}" for k in ("force_x_n", "force_y_n", "moment_x_nm",
                                                "moment_y_nm")]  # fmt: skip
        if self.pushes:
            out.append("plant/push_active")
        return tuple(dict.fromkeys(out))

    def log_styles(self, rec: rr.RecordingStream) -> None:
        """Static colours and sizes of every overlay entity (one static batch)."""
        out = Columns(None)

        def style(path: str, kind: Any, radius: float, color: str) -> None:
            out.archetype(path, kind.from_fields(radii=[radius], colors=[COLORS[color]]))

        for k in ("true", "estimated", "reference"):
            style(f"world/com/{k}", rr.Points3D, 0.018, k)
        style("world/com/true/ground", rr.Points3D, 0.012, "true")
        for f in self.feet:
            pre = f"world/feet/{f.name}"
            style(f"{pre}/cop", rr.Points3D, 0.012, "cop")
            style(f"{pre}/sole", rr.LineStrips3D, 0.002, "sole")
            style(f"{pre}/force", rr.Arrows3D, 0.006, "force")
        for c in self.contacts:
            style(f"world/contacts/{c.name}/planned", rr.Arrows3D, 0.005, "planned")
        style("world/pushes", rr.Arrows3D, 0.01, "push")
        style("world/support_polygon", rr.LineStrips3D, 0.003, "support")
        out.send(rec)

    def add(
        self,
        out: Columns,
        values: Mapping[str, np.ndarray],
        true: Frames,
        ghost: Frames | None,
    ) -> None:
        """One chunk of frames into ``out`` (its rows are the frames; ``values``: each of
        :attr:`signals` per frame; ``true``/``ghost``: the robot's and the ghost's kinematics,
        or no ghost)."""
        t_s = out.t_s
        n = t_s.size

        def col(names: Sequence[str]) -> np.ndarray:
            return np.stack([values[s] for s in names], axis=1)

        def points(path: str, pos: np.ndarray) -> None:
            out.vectors(path, POSITIONS, pos, np.all(np.isfinite(pos), axis=1))

        for k in ("true", "reference"):
            points(f"world/com/{k}", col(COM_SIGNALS[k]))
        points("world/com/true/ground", col(COM_SIGNALS["true"]) * np.array([1.0, 1.0, 0.0]))
        if ghost is not None:
            points("world/com/estimated", ghost.com)

        hull_pts: list[list[np.ndarray]] = [[] for _ in range(n)]
        for f in self.feet:
            pre = f"world/feet/{f.name}"
            cop = col([f"plant/contact/{f.name}/cop_{a}_m" for a in "xyz"])
            points(f"{pre}/cop", cop)
            fn = values[f"plant/contact/{f.name}/normal_force_n"]
            touching = values[f"plant/contact/{f.name}"] > 0.5
            on = np.isfinite(cop).all(axis=1) & (fn > 0.0)
            vec = np.zeros((n, 3))
            vec[:, 2] = fn * FORCE_SCALE_M_PER_N
            self._arrows(out, f"{pre}/force", cop, vec, on)
            R, p = true.body_mat[:, f.body], true.body_pos[:, f.body]
            soles = np.einsum("fij,cj->fci", R, f.corners) + p[:, None, :]
            out.strip_rows(f"{pre}/sole", np.concatenate([soles, soles[:, :1]], axis=1))
            for i in np.flatnonzero(touching).tolist():
                hull_pts[i].append(soles[i, :, :2])
        support: list[np.ndarray | None] = []
        for pts in hull_pts:
            if not pts:
                support.append(None)
                continue
            hull = convex_hull(np.vstack(pts))
            support.append(_closed(np.column_stack([hull, np.full(len(hull), 0.001)])))
        self._strips(out, "world/support_polygon", support)

        frames = ghost if ghost is not None else true
        for c in self.contacts:
            self._planned(out, c, values, frames)
        if self.pushes:
            self._pushes(out, values["plant/push_active"], true)

    def _planned(
        self, out: Columns, c: PlannedContact, values: Mapping[str, np.ndarray], frames: Frames
    ) -> None:
        pre = f"pc/wbc/{c.name}"
        fz = values[f"{pre}/normal_force_n"]
        if c.site >= 0:
            p, R = frames.site_pos[:, c.site], frames.site_mat[:, c.site]
        else:
            p, R = frames.body_pos[:, c.body], frames.body_mat[:, c.body]
        on = fz > 1e-6
        if c.kind == "foot":
            fx, fy = values[f"{pre}/force_x_n"], values[f"{pre}/force_y_n"]
            mx, my = values[f"{pre}/moment_x_nm"], values[f"{pre}/moment_y_nm"]
            safe = np.where(on, fz, 1.0)
            cop = np.column_stack([-my / safe, mx / safe, np.zeros_like(fz)])
            origin = p + np.einsum("fij,fj->fi", R, cop)
            vec = np.einsum("fij,fj->fi", R, np.column_stack([fx, fy, fz]))
        else:
            origin = p
            vec = fz[:, None] * c.normal[None, :]
        self._arrows(out, f"world/contacts/{c.name}/planned", origin, vec * FORCE_SCALE_M_PER_N,
                     on & np.isfinite(vec).all(axis=1))  # fmt: skip

    def _pushes(self, out: Columns, active: np.ndarray, true: Frames) -> None:
        origins: list[np.ndarray] = []
        vectors: list[np.ndarray] = []
        lengths = []
        for i, t in enumerate(out.t_s.tolist()):
            count = 0
            for push, body in self.pushes:
                if body < 0 or active[i] < 0.5 or not push.at_s <= t < push.at_s + push.duration_s:
                    continue
                d = np.asarray(push.direction, dtype=float)
                vec = push.force_n * d / np.linalg.norm(d) * FORCE_SCALE_M_PER_N
                point = true.body_pos[i, body] + true.body_mat[i, body] @ np.asarray(push.point_m)
                origins.append(point - vec)
                vectors.append(vec)
                count += 1
            lengths.append(count)
        out.add(
            "world/pushes",
            rr.Arrows3D.columns(
                origins=np.array(origins).reshape(-1, 3),
                vectors=np.array(vectors).reshape(-1, 3),
            ).partition(lengths),
        )  # fmt: skip (a push or two: the archetype's own columns)

    @staticmethod
    def _arrows(
        out: Columns, path: str, origins: np.ndarray, vectors: np.ndarray, on: np.ndarray
    ) -> None:
        out.vectors(path, ORIGINS, origins, on)
        out.vectors(path, VECTORS, vectors, on)

    @staticmethod
    def _strips(out: Columns, path: str, strips: Sequence[np.ndarray | None]) -> None:
        out.strips(path, strips)
