"""The references of the WBC tasks and the contact schedule of a whole-body scenario.

Initial values (the CoM, each task frame's pose) are latched from the estimated state at the
first tick; every task's reference is that value plus its motion (:mod:`motion`). The task
``<contact>_swing`` (a foot's or hand's pose task) is active only while that contact is not:
lifting a foot swaps its contact rows of eq. 13 for a floating pose task.
"""

from __future__ import annotations

import bisect
import math

import numpy as np

from pc_controller.body_config import BodyControllerConfig
from pc_controller.motion import rotation_from_vector, vector_reference
from pc_controller.robot import RobotModel
from pc_controller.wbc import OrientationReference, PoseReference, PositionReference, WholeBodyId
from pc_controller.wbc.controller import TaskReference

_Signals = tuple[tuple[str, float], ...]  # (key, value) pairs


def _quat_wxyz(R: np.ndarray) -> tuple[float, float, float, float]:
    """Unit quaternion (w, x, y, z) of a rotation matrix (Shepperd's method)."""
    m = R.tolist()  # Python floats: a numpy scalar read costs ~0.1 µs (same IEEE arithmetic)
    tr = m[0][0] + m[1][1] + m[2][2]
    if tr > 0:
        s = 2.0 * math.sqrt(tr + 1.0)
        return (0.25 * s, (m[2][1] - m[1][2]) / s, (m[0][2] - m[2][0]) / s, (m[1][0] - m[0][1]) / s)
    diag = [m[0][0], m[1][1], m[2][2]]
    i = diag.index(max(diag))  # the first largest, as np.argmax
    j, k = (i + 1) % 3, (i + 2) % 3
    s = 2.0 * math.sqrt(1.0 + m[i][i] - m[j][j] - m[k][k])
    q = [0.0, 0.0, 0.0, 0.0]
    q[0] = (m[k][j] - m[j][k]) / s
    q[1 + i] = 0.25 * s
    q[1 + j] = (m[j][i] + m[i][j]) / s
    q[1 + k] = (m[k][i] + m[i][k]) / s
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
        # the reference of each task without motion, and each task's last signals
        self._constant: dict[str, TaskReference] = {}
        self._signal_cache: dict[str, tuple[TaskReference | None, _Signals]] = {}
        # read once (pydantic attribute reads and f-strings per tick are slow)
        self._initial_contacts = tuple(config.initial_contacts)
        self._event_times = [e.at_s for e in self.events]
        self._events_applied = -1  # how many events (in time order) the active set reflects
        self._kinds = {name: t.kind for name, t in self.tasks.items()}
        self._position_keys = {
            n: tuple(f"pc/ref/{n}/{a}" for a in ("x_m", "y_m", "z_m")) for n in self.tasks
        }
        self._orientation_keys = {
            n: tuple(f"pc/ref/{n}/{a}" for a in ("qw", "qx", "qy", "qz")) for n in self.tasks
        }
        # per task, in config order: its position (com, position, pose) or its orientation
        self.signal_names: tuple[str, ...] = tuple(
            k
            for n, kind in self._kinds.items()
            for k in (self._orientation_keys if kind == "orientation" else self._position_keys)[n]
        )
        self._signals.update(dict.fromkeys(self.signal_names, math.nan))
        self.update_contacts(0.0)

    def contact_active(self, name: str) -> bool:
        return name in self.active

    def update_contacts(self, t_s: float) -> None:
        # the active set depends only on how many events (sorted by time) are due
        n_due = bisect.bisect_right(self._event_times, t_s)
        if n_due == self._events_applied:
            return
        self._events_applied = n_due
        active = set(self._initial_contacts)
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
        """The reference of every active task at ``t_s`` (latched from ``(q, v)`` at the first
        call). A task without motion keeps one reference object, computed once."""
        if not self.initial:
            self._latch(q, v)
        out: dict[str, TaskReference] = {}
        constant = self._constant
        for name in self.wbc.active_tasks:
            ref = constant.get(name)
            if ref is None:
                ref = self._reference(name, t_s)
                if not self.motions.get(name):
                    constant[name] = ref
            out[name] = ref
        s = self._signals
        cache = self._signal_cache
        for name, kind in self._kinds.items():
            r = out.get(name)
            entry = cache.get(name)
            if entry is None or entry[0] is not r:  # a new reference (or none): its signals
                entry = cache[name] = (r, self._reference_signals(name, kind, r))
            s.update(entry[1])
        return out

    def _reference(self, name: str, t_s: float) -> TaskReference:
        kind = self._kinds[name]
        p0, R0 = self.initial[name]
        ref = vector_reference(self.motions.get(name, ()), t_s)
        if kind == "com" or kind == "position":
            return PositionReference(p0 + ref.value, ref.rate, ref.accel)
        if kind == "orientation":
            R = rotation_from_vector(ref.value) @ R0
            return OrientationReference(R, ref.rate, ref.accel)
        # pose: the motion moves the position, the orientation holds
        return PoseReference(
            PositionReference(p0 + ref.value, ref.rate, ref.accel), OrientationReference(R0)
        )

    def _reference_signals(self, name: str, kind: str, r: TaskReference | None) -> _Signals:
        """``pc/ref/<task>/…`` of one task's reference: its position (a pose's), or its
        orientation quaternion; NaN positions for an inactive position task (a swing task
        on the floor); nothing for an inactive orientation task."""
        # built by _reference from exactly these classes: type checks (a failed isinstance
        # on a msgspec Struct class costs ~0.2 µs)
        if type(r) is PoseReference:
            r = r.position
        if type(r) is PositionReference:
            return tuple(zip(self._position_keys[name], r.position_m.tolist(), strict=True))
        if type(r) is OrientationReference:
            return tuple(zip(self._orientation_keys[name], _quat_wxyz(r.rotation), strict=True))
        if kind in ("com", "position", "pose"):
            return tuple((k, math.nan) for k in self._position_keys[name])
        return ()

    def signals(self) -> dict[str, float]:
        """The references' signals (:attr:`signal_names`; NaN until a task is active)."""
        return self._signals

    def signal_values(self) -> tuple[float, ...]:
        """:meth:`signals`' values, in :attr:`signal_names` order."""
        return tuple(self._signals.values())
