"""``WholeBodyId``: the whole-body inverse dynamics layer of paper §IV as one object.

Each :meth:`WholeBodyId.step` updates the model at the estimated state (q, v), turns the task
references into desired accelerations (eq. 14 for the CoM and positions, eq. 15–16 for
orientations), builds eq. 13 (:mod:`pc_controller.wbc.qp`), solves it with piqp
(:mod:`pc_controller.wbc.solver`) and returns joint torques. A failed, non-optimal or
non-finite solve never raises: the step returns the last safe torques (zeros before the first
success), flags the fault and counts it in ``qp_failures``.

Joints in stiff position control on the boards (not in the motion, e.g. the arms while only
balancing) are held at q̈ = 0 in the QP; their torques are free and are not commanded
(``torque_commanded`` is False for them).
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Mapping
from typing import Final

import numpy as np
import pinocchio as pin

from bus.errors import ConfigError, HilError
from pc_controller.robot import RobotModel
from pc_controller.wbc.config import WbcConfig
from pc_controller.wbc.qp import QpLayout, QpProblem, QpSolution, build_qp
from pc_controller.wbc.results import (
    _ZERO3,
    OrientationReference,
    PoseReference,
    PositionReference,
    TaskReference,
    WbcOutput,
)
from pc_controller.wbc.solver import QpResult, QpSolver
from pc_controller.wbc.tasks import cartesian_pd, orientation_pd

# ufunc reductions called directly: ndarray.all/.any add a Python-level wrapper (~1 µs)
_all: Final = np.logical_and.reduce
_any: Final = np.logical_or.reduce
_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def _parts(ref: TaskReference) -> tuple[TaskReference, TaskReference]:
    """(position part, orientation part) of a task reference: a pose's two parts, any other
    reference itself twice. Exact types first: a failed isinstance on a msgspec Struct class
    costs ~0.2 µs, and most tasks are not poses."""
    t = type(ref)
    if t is PositionReference or t is OrientationReference or not isinstance(ref, PoseReference):
        return ref, ref
    return ref.position, ref.orientation


class WholeBodyId:
    """Eq. 13–16 on a :class:`RobotModel`: references in, torques out, never raising on a
    bad solve."""

    def __init__(
        self,
        robot: RobotModel,
        config: WbcConfig | None = None,
        *,
        stiff_joints: Iterable[int] | None = None,
    ) -> None:
        self.robot = robot
        self.config = config or WbcConfig()
        self.solver = QpSolver(self.config.solver)
        self._stiff = (
            tuple(robot.joint_index(n) for n in self.config.stiff_joints)
            if stiff_joints is None
            else tuple(int(j) for j in stiff_joints)
        )
        self._active = tuple(c.name for c in self.config.contacts)
        self._tasks = tuple(t.name for t in self.config.tasks)
        self._anchors: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        self.layout = self._layout()
        self.last_safe_torque_nm = np.zeros(robot.n_joints)
        self.qp_failures = 0
        self.fault = False
        self.last_problem: QpProblem | None = None
        self.last_result: QpResult | None = None

    # ---------------------------------------------------------------- configuration

    @property
    def stiff_joints(self) -> tuple[int, ...]:
        return self._stiff

    @property
    def active_contacts(self) -> tuple[str, ...]:
        return self._active

    def set_stiff_joints(self, joints: Iterable[int | str]) -> None:
        """Joints in stiff position control from now on (indices into the joints or names)."""
        idx = tuple(self.robot.joint_index(j) if isinstance(j, str) else int(j) for j in joints)
        self._stiff = idx
        self.layout = self._layout()

    def _layout(self) -> QpLayout:
        layout = QpLayout(
            self.robot,
            self.config,
            active_contacts=self._active,
            stiff_joints=self._stiff,
            active_tasks=self._tasks,
        )
        # the joints whose torques are sent, and the bound their |τ| is checked against (∞
        # for the others: their torques are what their boards supply, not sent)
        commanded = np.ones(self.robot.n_joints, dtype=bool)
        commanded[list(self._stiff)] = False
        self._commanded_mask = commanded
        limit = layout.torque_limit_nm
        self._torque_check_nm = np.where(commanded, limit * (1 + 1e-6) + 1e-6, np.inf)
        # per floating task, what task_accelerations reads every tick (config read once):
        # (name, frame id (-1: the CoM), kp, kd, has position, has orientation)
        self._task_plan = tuple(
            (
                t.name,
                -1 if t.kind == "com" else self.robot.frame_id(t.frame or ""),
                t.kp_per_s2,
                t.kd_per_s,
                t.kind in ("com", "position", "pose"),
                t.kind in ("orientation", "pose"),
            )
            for t in layout.tasks
        )
        return layout

    @property
    def active_tasks(self) -> tuple[str, ...]:
        return self._tasks

    def set_active_tasks(self, names: Iterable[str]) -> None:
        """Floating tasks of eq. 13 from now on (a subset of ``config.tasks``, by name): e.g.
        a lifted foot's pose task while it is not a contact."""
        self._tasks = tuple(names)
        self.layout = self._layout()

    def set_active_contacts(self, names: Iterable[str]) -> None:
        """Contacts of eq. 13 from now on (a subset of ``config.contacts``, by name). A new
        contact is anchored where its frame is at the next step."""
        active = tuple(names)
        self._active = active
        self.layout = self._layout()
        self._anchors = {k: v for k, v in self._anchors.items() if k in active}

    # ---------------------------------------------------------------- control

    def task_accelerations(self, references: Mapping[str, TaskReference]) -> dict[str, np.ndarray]:
        """ẍ_e of every floating task at the model's current state: eq. 14 (CoM, positions),
        eq. 15–16 (orientations); world axes."""
        model, data = self.robot.model, self.robot.data
        out: dict[str, np.ndarray] = {}
        for name, fid, kp, kd, has_position, has_orientation in self._task_plan:
            ref = references.get(name)
            if ref is None:
                raise ConfigError(f"wbc: no reference for task {name!r}")
            # the model's own arrays (read here, not kept): world placement and velocity
            if fid < 0:
                p, v = data.com[0], data.vcom[0]
            else:
                placement = data.oMf[fid]
                vel = pin.getFrameVelocity(model, data, fid, _LWA).vector
                p, v = placement.translation, vel[:3]
                R, w = placement.rotation, vel[3:]
            pos_ref, ori_ref = _parts(ref)
            acc = []
            if has_position:
                if not isinstance(pos_ref, PositionReference):
                    raise ConfigError(f"wbc: task {name!r} needs a PositionReference")
                acc.append(
                    cartesian_pd(
                        pos_ref.position_m,
                        pos_ref.velocity_m_s,
                        pos_ref.acceleration_m_s2,
                        p,
                        v,
                        kp,
                        kd,
                    )
                )
            if has_orientation:
                if not isinstance(ori_ref, OrientationReference):
                    raise ConfigError(f"wbc: task {name!r} needs an OrientationReference")
                acc.append(
                    orientation_pd(
                        ori_ref.rotation,
                        ori_ref.angular_velocity_rad_s,
                        ori_ref.angular_acceleration_rad_s2,
                        R,
                        w,
                        kp,
                        kd,
                    )
                )
            out[name] = acc[0] if len(acc) == 1 else np.concatenate(acc)
        return out

    def _contact_accelerations(self) -> dict[str, np.ndarray] | None:
        cfg, r = self.config, self.robot
        if cfg.contact_kp_per_s2 == 0.0 and cfg.contact_kd_per_s == 0.0:
            return None
        out = {}
        for c in self.layout.contacts:
            p, R = r.position(c.frame), r.rotation(c.frame)
            p0, R0 = self._anchors.setdefault(c.name, (p, R))
            vel = r.velocity(c.frame)
            lin = cartesian_pd(
                p0, _ZERO3, _ZERO3, p, vel[:3], cfg.contact_kp_per_s2, cfg.contact_kd_per_s
            )
            if c.kind == "point":
                out[c.name] = lin
                continue
            ang = orientation_pd(
                R0, _ZERO3, _ZERO3, R, vel[3:], cfg.contact_kp_per_s2, cfg.contact_kd_per_s
            )
            out[c.name] = np.concatenate([lin, ang])
        return out

    def _fail(self, status: str, t0: float, build_ms: float = 0.0) -> WbcOutput:
        self.qp_failures += 1
        self.fault = True
        commanded = self._commanded()
        return WbcOutput(
            ok=False,
            status=status,
            torque_joint_nm=np.where(commanded, self.last_safe_torque_nm, 0.0),
            torque_commanded=commanded,
            qp_failures=self.qp_failures,
            build_ms=build_ms,
            solve_ms=(time.perf_counter() - t0) * 1e3 - build_ms,
        )

    def _commanded(self) -> np.ndarray:
        """True for every joint whose torque is commanded (not stiff): a new array."""
        return self._commanded_mask.copy()

    def step(
        self,
        q: np.ndarray,
        v: np.ndarray,
        references: Mapping[str, TaskReference],
        posture_acceleration: np.ndarray | None = None,
    ) -> WbcOutput:
        """One control cycle at the estimated state ``(q, v)`` (Pinocchio convention);
        ``posture_acceleration``: q̈_j,des of the joints for the Q_q term (see ``build_qp``)."""
        t0 = time.perf_counter()
        r = self.robot
        q, v = np.asarray(q, dtype=float), np.asarray(v, dtype=float)
        if q.shape != (r.nq,) or v.shape != (r.nv,):
            return self._fail(
                f"state has shape q{q.shape} v{v.shape}, expected q({r.nq},) v({r.nv},)", t0
            )
        if not (_all(np.isfinite(q)) and _all(np.isfinite(v))):
            return self._fail("state is not finite (NaN/inf in q or v)", t0)
        try:
            r.update(q, v)
            task_acc = self.task_accelerations(references)
            problem = build_qp(
                self.layout, task_acc, self._contact_accelerations(), posture_acceleration
            )
            build_ms = (time.perf_counter() - t0) * 1e3
            result = self.solver.solve(problem)
        except (HilError, np.linalg.LinAlgError, ValueError, FloatingPointError) as e:
            return self._fail(f"{type(e).__name__}: {e}", t0)
        self.last_problem, self.last_result = problem, result
        if not result.ok:
            return self._fail(f"QP not solved: {result.status}", t0, build_ms)
        sol = problem.recover(result.x)
        commanded = self._commanded()
        tau = sol.torque_joint_nm
        if not _all(np.isfinite(tau)) or _any(np.abs(tau) > self._torque_check_nm):
            return self._fail(
                "QP solution violates the torque limits or is not finite", t0, build_ms
            )
        self.last_safe_torque_nm = np.where(commanded, tau, 0.0)
        self.fault = False
        return self._output(sol, result, task_acc, commanded, build_ms, t0)

    def _output(
        self,
        sol: QpSolution,
        result: QpResult,
        task_acc: dict[str, np.ndarray],
        commanded: np.ndarray,
        build_ms: float,
        t0: float,
    ) -> WbcOutput:
        ix = self.layout.index
        return WbcOutput(
            ok=True,
            status=result.status,
            torque_joint_nm=self.last_safe_torque_nm.copy(),
            torque_commanded=commanded,
            qp_failures=self.qp_failures,
            joint_acceleration=sol.joint_acceleration,
            torque_solution_nm=sol.torque_joint_nm,
            contact_wrench={k: sol.contact_force[s] for k, s in ix.contact_force.items()},
            task_acceleration=task_acc,
            task_slack={k: sol.task_slack[s] for k, s in ix.task_slack.items()},
            iterations=result.iterations,
            build_ms=build_ms,
            solve_ms=(time.perf_counter() - t0) * 1e3 - build_ms,
        )
