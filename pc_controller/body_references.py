"""The references of the WBC tasks and the contact schedule of a whole-body scenario.

Initial values (the CoM, each task frame's pose) are latched from the estimated state at the
first tick; every task's reference is that value plus its motion (:mod:`motion`). The task
``<contact>_swing`` (a foot's or hand's pose task) is active only while that contact is not:
lifting a foot swaps its contact rows of eq. 13 for a floating pose task.
"""

from __future__ import annotations

import numpy as np

from pc_controller.body_config import BodyControllerConfig
from pc_controller.motion import rotation_from_vector, vector_reference
from pc_controller.robot import RobotModel
from pc_controller.wbc import OrientationReference, PoseReference, PositionReference, WholeBodyId
from pc_controller.wbc.controller import TaskReference


def _quat_wxyz(R: np.ndarray) -> tuple[float, float, float, float]:
    """Unit quaternion (w, x, y, z) of a rotation matrix (Shepperd's method)."""
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    if tr > 0:
        s = 2.0 * np.sqrt(tr + 1.0)
        return (0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s)
    i = int(np.argmax([R[0, 0], R[1, 1], R[2, 2]]))
    j, k = (i + 1) % 3, (i + 2) % 3
    s = 2.0 * np.sqrt(1.0 + R[i, i] - R[j, j] - R[k, k])
    q = [0.0, 0.0, 0.0, 0.0]
    q[0] = (R[k, j] - R[j, k]) / s
    q[1 + i] = 0.25 * s
    q[1 + j] = (R[j, i] + R[i, j]) / s
    q[1 + k] = (R[k, i] + R[i, k]) / s
    if q[0] < 0:
        q = [-x for x in q]
    return (q[0], q[1], q[2], q[3])


class ReferenceSet:
    def __init__(self, config: BodyControllerConfig, wbc: WholeBodyId) -> None:
        self.cfg, self.wbc = config, wbc
        self.model = RobotModel(config.robot_mjcf)
        self.tasks = {t.name: t for t in config.wbc.tasks}
        self.contacts = tuple(c.name for c in config.wbc.contacts)
        self.motions = {m.task: m.trajectories for m in config.motions}
        self.events = sorted(config.contact_events, key=lambda e: e.at_s)
        self.active: set[str] = set(config.initial_contacts)
        self._applied: tuple[tuple[str, ...], tuple[str, ...]] | None = None
        self.initial: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        self._signals: dict[str, float] = {}
        self.update_contacts(0.0)

    def contact_active(self, name: str) -> bool:
        return name in self.active

    def update_contacts(self, t_s: float) -> None:
        active = set(self.cfg.initial_contacts)
        for e in self.events:
            if e.at_s <= t_s:
                if e.active:
                    active.add(e.contact)
                else:
                    active.discard(e.contact)
        self.active = active
        contacts = tuple(c for c in self.contacts if c in active)
        swing = {f"{c}_swing" for c in active}
        tasks = tuple(n for n in self.tasks if n not in swing)
        if (contacts, tasks) != self._applied:
            self.wbc.set_active_contacts(contacts)
            self.wbc.set_active_tasks(tasks)
            self._applied = (contacts, tasks)

    def _latch(self, q: np.ndarray, v: np.ndarray) -> None:
        m = self.model
        m.update(q, v, dynamics=False)
        for name, t in self.tasks.items():
            if t.kind == "com":
                self.initial[name] = (m.com, np.eye(3))
            else:
                self.initial[name] = (m.position(t.frame or ""), m.rotation(t.frame or ""))

    def references(self, t_s: float, q: np.ndarray, v: np.ndarray) -> dict[str, TaskReference]:
        if not self.initial:
            self._latch(q, v)
        out: dict[str, TaskReference] = {}
        s = self._signals
        for name in self.wbc.active_tasks:
            t = self.tasks[name]
            p0, R0 = self.initial[name]
            ref = vector_reference(self.motions.get(name, ()), t_s)
            if t.kind in ("com", "position"):
                out[name] = PositionReference(p0 + ref.value, ref.rate, ref.accel)
            elif t.kind == "orientation":
                R = rotation_from_vector(ref.value) @ R0
                out[name] = OrientationReference(R, ref.rate, ref.accel)
            else:  # pose: the motion moves the position, the orientation holds
                out[name] = PoseReference(
                    PositionReference(p0 + ref.value, ref.rate, ref.accel),
                    OrientationReference(R0),
                )
        for name, t in self.tasks.items():
            r: TaskReference | None = out.get(name)
            if isinstance(r, PoseReference):
                r = r.position
            if isinstance(r, PositionReference):
                x, y, z = r.position_m
                s[f"pc/ref/{name}/x_m"], s[f"pc/ref/{name}/y_m"], s[f"pc/ref/{name}/z_m"] = x, y, z
            elif isinstance(r, OrientationReference):
                w, qx, qy, qz = _quat_wxyz(r.rotation)
                s[f"pc/ref/{name}/qw"], s[f"pc/ref/{name}/qx"] = w, qx
                s[f"pc/ref/{name}/qy"], s[f"pc/ref/{name}/qz"] = qy, qz
            elif t.kind in ("com", "position", "pose"):  # inactive (a swing task on the floor)
                for a in ("x_m", "y_m", "z_m"):
                    s[f"pc/ref/{name}/{a}"] = float("nan")
        return out

    def signals(self) -> dict[str, float]:
        return self._signals
