"""Build the whole-body inverse-dynamics QP of eq. 13 (paper §IV.A) as dense arrays.

Eq. 13, with S the joint selector (τ acts on the 23 joints, not on the floating base)::

    min  Q_q‖q̈‖² + Q_λ‖λ‖² + Q_τ‖τ‖² + Σ_k Q_σk‖σ_k‖²
    s.t. M q̈ + h = Sᵀτ + J_cᵀλ                      (dynamics, nv rows)
         J_k q̈ + J̇_k v = ẍ_k + σ_k                   (every task k: contacts, CoM, torso, hands)
         A [τ; λ] ≤ B                                 (torque limits, friction, CoP, f_n ≥ f_min)

**Exact reformulation used here** (same minimiser, fewer variables, no equality rows):

1. Joints in stiff position control (set s) have q̈_s = 0; their torques τ_s are free (not in
   the cost, not limited, not sent): the s rows of the dynamics only define
   ``τ_s = M_s,f q̈_f + h_s − J_c,sᵀλ``, recovered after the solve. f = base + other joints.
2. The 6 floating-base rows, ``M_bb q̈_b + M_bj q̈_j + h_b = J_c,bᵀλ``, are solved for the
   base acceleration (M_bb, the composite inertia of the whole robot, is positive definite):
   ``q̈_b = M_bb⁻¹(J_c,bᵀλ − h_b − M_bj q̈_j)``. With the decision ``x = [q̈_j; λ]`` this is
   ``q̈_f = E x + e``.
3. The joint rows define the torques, ``τ = M_j,f q̈_f + h_j − J_c,jᵀλ = T x + t`` (τ is
   eliminated; its limits become rows ``−τ_max − t ≤ T x ≤ τ_max − t``).
4. Each slack is the residual of its task row, ``σ_k = J_k (E x + e) + J̇_k v − ẍ_k``, and is
   substituted into the cost (σ is unconstrained in eq. 13).

Every x then gives (q̈, τ, λ, σ) satisfying the dynamics and the task rows exactly, and every
feasible point of eq. 13 arises this way, so the minimiser is the same. The cost becomes
``‖K x + k‖² + Q_λ‖λ‖²`` with ``K = [√Q_q E; √Q_τ T; √Q_σ J E]``, given to piqp as
``½ xᵀP x + cᵀx`` (``P = 2(KᵀK + Q_λ I_λ)``, ``c = 2Kᵀk``). Constraints left: the torque rows
above, constant rows on λ (friction pyramids, CoP rectangle, yaw moment; each contact's
wrench in its own frame) and the bounds f_n ≥ f_min. (Eliminating q̈ instead, through M⁻¹,
would square M's conditioning — light feet against a heavy body — into P: P's condition went
from ~1e9 to ~4e13 and piqp needed 50+ iterations.) :meth:`QpProblem.recover` maps x back
to (q̈, τ, λ, σ).

Units: q̈ in m/s², rad/s² (base twist in the base frame, Pinocchio's ``v``), τ in N·m, λ in
N and N·m (at the contact frame's origin, in its axes), σ in m/s² or rad/s².
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Final

import msgspec
import numpy as np
import pinocchio as pin
from scipy.linalg.lapack import dposv as _dposv

from bus.errors import ConfigError
from pc_controller.robot import RobotModel
from pc_controller.wbc.config import ContactConfig, TaskConfig, WbcConfig

_any: Final = np.logical_or.reduce  # ndarray.any adds a Python-level wrapper (~1 µs)
_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_LOCAL = pin.ReferenceFrame.LOCAL
_FOOT_ROWS = 6
_POINT_ROWS = 3
_TASK_ROWS = {"com": 3, "position": 3, "orientation": 3, "pose": 6}
_TASK_SLICE = {"position": slice(0, 3), "orientation": slice(3, 6), "pose": slice(0, 6)}


def contact_frame_from_normal(normal_in_world: np.ndarray) -> np.ndarray:
    """Rotation (world ← contact) whose z axis is the unit ``normal_in_world``."""
    n = np.asarray(normal_in_world, dtype=float)
    norm = float(np.linalg.norm(n))
    if not np.isfinite(norm) or norm < 1e-9:
        raise ConfigError(f"contact normal {normal_in_world} must be a non-zero vector")
    n = n / norm
    helper = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    t1 = np.cross(helper, n)
    t1 /= np.linalg.norm(t1)
    return np.column_stack([t1, np.cross(n, t1), n])


def contact_inequalities(contact: ContactConfig) -> tuple[np.ndarray, np.ndarray]:
    """Constant rows ``C λ_k ≤ u`` of one contact, λ_k in the contact frame.

    Foot (λ = f_x, f_y, f_z, m_x, m_y, m_z at the sole origin): |f_x|, |f_y| ≤ μ f_z (friction
    pyramid); CoP p_x = −m_y/f_z ∈ [x_min, x_max], p_y = m_x/f_z ∈ [y_min, y_max] (linear in
    the wrench because f_z > 0); |m_z| ≤ yaw_friction_m · f_z. Point (λ = f_t1, f_t2, f_n):
    |f_t| ≤ μ f_n. The unilateral f_n ≥ f_min is a variable bound, not a row."""
    mu = contact.friction_coefficient
    if contact.kind == "point":
        rows = [[1, 0, -mu], [-1, 0, -mu], [0, 1, -mu], [0, -1, -mu]]
        return np.array(rows, dtype=float), np.zeros(4)
    s = contact.sole
    rows = [
        [1, 0, -mu, 0, 0, 0],
        [-1, 0, -mu, 0, 0, 0],
        [0, 1, -mu, 0, 0, 0],
        [0, -1, -mu, 0, 0, 0],
        [0, 0, -s.x_max_m, 0, -1, 0],  # p_x ≤ x_max
        [0, 0, s.x_min_m, 0, 1, 0],  # p_x ≥ x_min
        [0, 0, -s.y_max_m, 1, 0, 0],  # p_y ≤ y_max
        [0, 0, s.y_min_m, -1, 0, 0],  # p_y ≥ y_min
        [0, 0, -contact.yaw_friction_m, 0, 0, 1],
        [0, 0, -contact.yaw_friction_m, 0, 0, -1],
    ]
    return np.array(rows, dtype=float), np.zeros(10)


class QpIndex(msgspec.Struct, frozen=True):
    """Where each quantity of eq. 13 lives. ``x = [q̈_j (non-stiff joints); λ]``; the base
    acceleration, τ and σ are eliminated (recovered by :meth:`QpProblem.recover`)."""

    n_variables: int
    joint_acceleration: slice  # into x: q̈ of the non-stiff joints
    force: slice  # into x: λ
    free_dofs: np.ndarray  # indices into v (base 0..5, then the non-stiff joints)
    free_joints: np.ndarray  # indices into the joints (v[6:])
    stiff_joints: np.ndarray
    contact_force: Mapping[str, slice]  # into λ
    task_slack: Mapping[str, slice]  # into σ (contacts first, then floating tasks)
    torque_rows: slice  # rows of G holding the torque limits (one per non-stiff joint)
    eliminated: tuple[str, ...] = ("base_acceleration", "torque", "task_slack")


class QpSolution(msgspec.Struct, frozen=True):
    """Eq. 13's variables recovered from x."""

    joint_acceleration: np.ndarray  # q̈, nv (base twist rate in the base frame, joints)
    torque_joint_nm: np.ndarray  # τ, n_joints (stiff joints: what their boards must supply)
    contact_force: np.ndarray  # λ stacked, each in its contact frame, N and N·m
    task_slack: np.ndarray  # σ stacked, m/s² or rad/s²


class QpProblem(msgspec.Struct, frozen=True):
    """``min ½xᵀPx + cᵀx  s.t.  A x = b,  h_l ≤ G x ≤ h_u,  x_l ≤ x ≤ x_u`` (piqp's form),
    dense, P and G Fortran-ordered, plus the affine maps back to eq. 13's variables. (The
    records of this module are msgspec Structs: built in C, where a frozen dataclass's
    ``__init__`` is interpreted, ~1 µs per field.)"""

    P: np.ndarray
    c: np.ndarray
    A: np.ndarray
    b: np.ndarray
    G: np.ndarray
    h_l: np.ndarray
    h_u: np.ndarray
    x_l: np.ndarray
    x_u: np.ndarray
    index: QpIndex
    qdd_map: tuple[np.ndarray, np.ndarray]  # q̈_f = E x + e
    torque_map: tuple[np.ndarray, np.ndarray]  # τ (all joints) = T x + t
    slack_map: tuple[np.ndarray, np.ndarray]  # σ = JE x + r

    def cost(self, x: np.ndarray) -> float:
        """½xᵀPx + cᵀx (eq. 13's cost up to a constant)."""
        return float(0.5 * x @ self.P @ x + self.c @ x)

    def recover(self, x: np.ndarray) -> QpSolution:
        """q̈ (nv), τ (n_joints), λ, σ of eq. 13 from the QP's x."""
        ix = self.index
        E, e = self.qdd_map
        qdd = np.zeros(ix.free_dofs.size + ix.stiff_joints.size)
        qdd[ix.free_dofs] = E @ x + e
        T, t = self.torque_map
        JE, r = self.slack_map
        return QpSolution(qdd, T @ x + t, x[ix.force].copy(), JE @ x + r)


class QpLayout:
    """The part of eq. 13 fixed by the configuration: variable layout, task rows and weights,
    the constant contact rows and bounds. Build one per (active contacts, stiff set)."""

    def __init__(
        self,
        robot: RobotModel,
        config: WbcConfig,
        *,
        active_contacts: tuple[str, ...] | None = None,
        stiff_joints: tuple[int, ...] | None = None,
        active_tasks: tuple[str, ...] | None = None,
    ) -> None:
        self.robot, self.config = robot, config
        w = config.weights
        by_name = {c.name: c for c in config.contacts}
        names = tuple(by_name) if active_contacts is None else tuple(active_contacts)
        unknown = [n for n in names if n not in by_name]
        if unknown:
            raise ConfigError(f"wbc: unknown contacts {unknown}; configured: {list(by_name)}")
        self.contacts: tuple[ContactConfig, ...] = tuple(by_name[n] for n in names)
        tasks_by_name = {t.name: t for t in config.tasks}
        task_names = tuple(tasks_by_name) if active_tasks is None else tuple(active_tasks)
        unknown = [n for n in task_names if n not in tasks_by_name]
        if unknown:
            raise ConfigError(f"wbc: unknown tasks {unknown}; configured: {list(tasks_by_name)}")
        self.tasks: tuple[TaskConfig, ...] = tuple(tasks_by_name[n] for n in task_names)
        frames = [c.frame for c in self.contacts] + [t.frame for t in self.tasks if t.frame]
        for frame in frames:
            robot.frame_id(frame)  # ConfigError naming the known frames if absent

        nj = robot.n_joints
        if stiff_joints is None:
            stiff_joints = tuple(robot.joint_index(n) for n in config.stiff_joints)
        stiff = np.array(sorted(set(stiff_joints)), dtype=int)
        if stiff.size and (stiff.min() < 0 or stiff.max() >= nj):
            raise ConfigError(f"wbc: stiff joint indices {stiff.tolist()} outside 0..{nj - 1}")
        free_joints = np.setdiff1d(np.arange(nj), stiff)
        self.free_joints, self.stiff_joints = free_joints, stiff
        self.joint_dofs = 6 + free_joints  # columns of v of the joints in x
        self.free_dofs = np.concatenate([np.arange(6), self.joint_dofs])
        self.has_stiff = bool(stiff.size)

        n_qdd = free_joints.size
        contact_rows = [_FOOT_ROWS if c.kind == "foot" else _POINT_ROWS for c in self.contacts]
        n_lam = int(sum(contact_rows))
        self.n_qdd, self.n_lam, self.n = n_qdd, n_lam, n_qdd + n_lam

        force_slices: dict[str, slice] = {}
        slack_slices: dict[str, slice] = {}
        weights: list[np.ndarray] = []
        row = 0
        for c, rows in zip(self.contacts, contact_rows, strict=True):
            force_slices[c.name] = slack_slices[c.name] = slice(row, row + rows)
            weights.append(np.full(rows, c.weight or w.contact_task))
            row += rows
        for t in self.tasks:
            rows = _TASK_ROWS[t.kind]
            slack_slices[t.name] = slice(row, row + rows)
            weights.append(np.full(rows, t.weight or w.floating_task))
            row += rows
        self.n_sigma = row
        self.sqrt_task_weight = np.sqrt(np.concatenate(weights)) if weights else np.zeros(0)
        self.index = QpIndex(
            n_variables=self.n,
            joint_acceleration=slice(0, n_qdd),
            force=slice(n_qdd, self.n),
            free_dofs=self.free_dofs,
            free_joints=free_joints,
            stiff_joints=stiff,
            contact_force=force_slices,
            task_slack=slack_slices,
            torque_rows=slice(0, n_qdd),
        )
        self.point_rotation = {
            c.name: contact_frame_from_normal(np.array(c.normal_in_world))
            for c in self.contacts
            if c.kind == "point"
        }
        self.sqrt_qq = float(np.sqrt(w.joint_acceleration))
        self.sqrt_qtau = float(np.sqrt(w.torque))
        self.q_lambda = w.contact_force
        self._constant_constraints(robot)
        self._plans_and_buffers(robot)

    def _plans_and_buffers(self, robot: RobotModel) -> None:
        """Frame ids, row counts and preallocated constant parts of the build."""
        self.contact_plan = tuple(
            (
                c,
                robot.frame_id(c.frame),
                _FOOT_ROWS if c.kind == "foot" else _POINT_ROWS,
                None if c.kind == "foot" else np.ascontiguousarray(self.point_rotation[c.name].T),
            )
            for c in self.contacts
        )
        self.task_plan = tuple(
            (t, -1, slice(0, 3))
            if t.kind == "com"
            else (t, robot.frame_id(t.frame or ""), _TASK_SLICE[t.kind])
            for t in self.tasks
        )
        n, nq, nv = self.n, self.n_qdd, robot.nv
        n_all = robot.n_joints
        # Every array build_qp writes, allocated once for this layout; per tick only the
        # blocks that change are written, in place. A QpProblem holds these buffers: the
        # next build_qp of the same layout overwrites it.
        self.J_task = np.zeros((self.n_sigma, nv))  # task rows, contacts first
        self.target = np.zeros(self.n_sigma)  # ẍ − J̇v of each task row
        self.J_contact = np.zeros((self.n_lam, nv))  # λ_k's Jacobian, contact axes
        self.base_rhs = np.zeros((6, n + 1), order="F")  # [−M_bj | J_c,bᵀ | −h_b]
        self.T = np.zeros((n_all, n))  # τ = T x + t
        self.t = np.zeros(n_all)
        self.JE = np.zeros((self.n_sigma, n))  # σ = JE x + r
        self.r = np.zeros(self.n_sigma)
        rows_e, rows_t = slice(0, 6), slice(6 + nq, 6 + 2 * nq)
        rows_s = slice(6 + 2 * nq, 6 + 2 * nq + self.n_sigma)
        self.K_rows = (rows_e, rows_t, rows_s)
        self.K_buffer = np.zeros((6 + 2 * nq + self.n_sigma, n))
        self.K_buffer[6 : 6 + nq, :nq] = np.eye(nq) * self.sqrt_qq  # √Q_q q̈_j: constant
        self.k_buffer = np.zeros(6 + 2 * nq + self.n_sigma)
        self.sqrt_task_weight_col = self.sqrt_task_weight[:, None]
        self.lambda_cost = np.zeros((n, n))
        self.lambda_cost[self.index.force, self.index.force] = np.eye(self.n_lam) * self.q_lambda
        self.P = np.zeros((n, n), order="F")
        self.c = np.zeros(n)
        m_c = self.contact_rows.shape[0]
        limit = self.free_torque_limit_nm
        self.G = np.zeros((self.m, n), order="F")
        self.G[nq:] = self.contact_rows  # constant: friction, CoP, yaw rows
        self.h_l_template = np.concatenate([-limit, np.full(m_c, -np.inf)])
        self.h_u_template = np.concatenate([limit, self.contact_rows_upper])
        self.h_l, self.h_u = self.h_l_template.copy(), self.h_u_template.copy()
        self.E = np.zeros((6 + nq, n))  # q̈_f = E x + e: the joint rows are the identity
        self.E[6:, :nq] = np.eye(nq)
        self.e = np.zeros(6 + nq)

    def _constant_constraints(self, robot: RobotModel) -> None:
        cfg = self.config
        blocks = [contact_inequalities(c) for c in self.contacts]
        m_c = sum(b[0].shape[0] for b in blocks)
        C = np.zeros((m_c, self.n))
        C_u = np.zeros(m_c)
        x_l = np.full(self.n, -np.inf)
        x_u = np.full(self.n, np.inf)
        r, col = 0, self.n_qdd
        for c, (rows, u) in zip(self.contacts, blocks, strict=True):
            C[r : r + rows.shape[0], col : col + rows.shape[1]] = rows
            C_u[r : r + rows.shape[0]] = u
            x_l[col + 2] = c.min_normal_force_n  # f_z (foot) or f_n (point) is entry 2
            r += rows.shape[0]
            col += rows.shape[1]
        limits = np.full(robot.n_joints, cfg.torque_limit_nm)
        for name, limit in cfg.joint_torque_limits_nm.items():
            limits[robot.joint_index(name)] = limit
        self.torque_limit_nm = limits
        self.free_torque_limit_nm = limits[self.free_joints]
        self.contact_rows, self.contact_rows_upper = C, C_u
        self.m = self.n_qdd + m_c
        self.x_l, self.x_u = x_l, x_u
        lo = robot.model.lowerPositionLimit[7:][self.free_joints]
        hi = robot.model.upperPositionLimit[7:][self.free_joints]
        self.joint_limits = cfg.joint_limits
        self.position_limits_rad = (lo.copy(), hi.copy())
        # what joint_limit_bounds reads every tick, computed once
        self.q_free_index = 7 + self.free_joints  # q of the free joints
        jl = cfg.joint_limits
        if jl is not None:
            self.limit_horizon_s = float(jl.horizon_s)
            self.limit_zone_hi_rad = hi - jl.zone_rad
            self.limit_zone_lo_rad = lo + jl.zone_rad
            # per free joint (q index, v index, zone edges) for the per-tick test in floats
            self.limit_plan: tuple[tuple[int, int, float, float], ...] = tuple(
                zip(
                    self.q_free_index.tolist(),
                    self.joint_dofs.tolist(),
                    self.limit_zone_hi_rad.tolist(),
                    self.limit_zone_lo_rad.tolist(),
                    strict=True,
                )
            )
        self.A, self.b = np.zeros((0, self.n), order="F"), np.zeros(0)
        for arr in (C, C_u, x_l, x_u, self.A, self.b):
            arr.flags.writeable = False


def joint_limit_bounds(
    layout: QpLayout, q: np.ndarray, v: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``x_l, x_u`` with the joint-limit bounds of :class:`JointLimitConfig` on the q̈ of the
    free joints near a limit; the layout's constant arrays themselves when none is (so piqp
    is only updated with new bounds when they change)."""
    cfg = layout.joint_limits
    if cfg is None:
        return layout.x_l, layout.x_u
    h = layout.limit_horizon_s
    # is any joint near a limit? On floats (~2 µs against ~10 µs of numpy calls), the same
    # operations as below; NaN compares False in both
    ql: list[float] = q.tolist()  # typed: arithmetic on .tolist()'s Any is generic compiled
    vl: list[float] = v.tolist()
    for iq, iv, zone_hi, zone_lo in layout.limit_plan:
        x = ql[iq]
        ahead_x = x + vl[iv] * h
        if (x if x > ahead_x else ahead_x) > zone_hi or (x if x < ahead_x else ahead_x) < zone_lo:
            break
    else:
        return layout.x_l, layout.x_u
    lo, hi = layout.position_limits_rad
    qj = q[layout.q_free_index]
    vj = v[layout.joint_dofs]
    ahead = qj + vj * h
    near_hi = np.maximum(qj, ahead) > layout.limit_zone_hi_rad
    near_lo = np.minimum(qj, ahead) < layout.limit_zone_lo_rad
    a = cfg.max_acceleration_rad_s2
    x_l, x_u = layout.x_l.copy(), layout.x_u.copy()
    k = 2.0 / (h * h)
    nq = layout.n_qdd
    x_u[:nq] = np.where(near_hi, np.clip(k * (hi - ahead), -a, a), x_u[:nq])
    x_l[:nq] = np.where(near_lo, np.clip(k * (lo - ahead), -a, a), x_l[:nq])
    return x_l, x_u


def build_qp(
    layout: QpLayout,
    task_acceleration: Mapping[str, np.ndarray],
    contact_acceleration: Mapping[str, np.ndarray] | None = None,
    posture_acceleration: np.ndarray | None = None,
) -> QpProblem:
    """Eq. 13 at the robot model's current state (call ``robot.update(q, v)`` first).

    ``task_acceleration[name]``: ẍ_e of each floating task (world axes; CoM/position m/s²,
    orientation rad/s², pose both); ``contact_acceleration[name]``: the desired acceleration
    of a contact (default 0: the contact holds); ``posture_acceleration``: q̈_j,des of every
    joint (rad/s²), turning the Q_q term into ``Q_q‖q̈_j − q̈_j,des‖²`` (a joint-space posture
    task in the null space of the weighted tasks; default 0, the paper's ``Q_q‖q̈‖²``). A
    missing floating task raises ConfigError.

    The problem's arrays are the layout's preallocated buffers (see :class:`QpLayout`),
    overwritten by the next call with the same layout: copy what must outlive it."""
    robot = layout.robot
    model, data = robot.model, robot.data
    M, h = robot.mass_matrix, robot.nonlinear_effects
    n, n_qdd = layout.n, layout.n_qdd
    stiff = layout.has_stiff

    # Task rows (σ = J q̈ + J̇v − ẍ) and contact Jacobians in each contact's frame.
    J_task, target, J_contact = layout.J_task, layout.target, layout.J_contact
    row = 0
    for c, fid, rows, R_t in layout.contact_plan:
        J = pin.getFrameJacobian(model, data, fid, _LWA)
        J_task[row : row + rows] = J[:rows]
        if R_t is None:  # foot: the wrench in the sole's own axes
            J_contact[row : row + 6] = pin.getFrameJacobian(model, data, fid, _LOCAL)
        else:
            np.matmul(R_t, J[:3], out=J_contact[row : row + 3])
        drift = pin.getFrameClassicalAcceleration(model, data, fid, _LWA).vector
        np.negative(drift[:rows], out=target[row : row + rows])
        if contact_acceleration and c.name in contact_acceleration:
            target[row : row + rows] += contact_acceleration[c.name]
        row += rows
    for t, fid, sel in layout.task_plan:
        acc = task_acceleration.get(t.name)
        if acc is None:
            raise ConfigError(f"wbc: no desired acceleration for task {t.name!r}")
        if fid < 0:  # CoM
            J_task[row : row + 3] = data.Jcom
            np.subtract(acc, data.acom[0], out=target[row : row + 3])
            row += 3
            continue
        rows = sel.stop - sel.start
        J_task[row : row + rows] = pin.getFrameJacobian(model, data, fid, _LWA)[sel]
        drift = pin.getFrameClassicalAcceleration(model, data, fid, _LWA).vector
        np.subtract(acc, drift[sel], out=target[row : row + rows])
        row += rows

    # Base rows solved for q̈_b: q̈_f = E x + e (step 2 of the module docstring).
    jd = layout.joint_dofs
    # the columns of M of the free joints, gathered once: M_f[:6] = M_bj, M_f[6:] = M_jj
    M_f = M[:, 6:].take(layout.free_joints, 1) if stiff else M[:, 6:]
    # One Cholesky solve M_bb [E_b | e_b] = [−M_bj | J_c,bᵀ | −h_b] (M_bb is SPD).
    rhs = layout.base_rhs
    np.negative(M_f[:6], out=rhs[:, :n_qdd])
    rhs[:, n_qdd:n] = J_contact[:, :6].T
    np.negative(h[:6], out=rhs[:, n])
    _, sol, info = _dposv(M[:6, :6], rhs)
    if info != 0:  # not positive definite (NaN in the model): let the solver's checks say so
        sol = np.full_like(rhs, np.nan)
    E_b, e_b = sol[:, :n], sol[:, n]

    # τ (all joints) = T x + t (step 3).
    M_jb = M[6:, :6]
    T, t_vec = layout.T, layout.t
    np.matmul(M_jb, E_b, out=T)
    T[:, :n_qdd] += M_f[6:]
    T[:, n_qdd:] -= J_contact[:, 6:].T
    np.matmul(M_jb, e_b, out=t_vec)
    t_vec += h[6:]

    # σ = JE x + r (step 4).
    J_b = J_task[:, :6]
    JE, r_vec = layout.JE, layout.r
    np.matmul(J_b, E_b, out=JE)
    JE[:, :n_qdd] += J_task[:, jd] if stiff else J_task[:, 6:]
    np.matmul(J_b, e_b, out=r_vec)
    r_vec -= target

    T_free = T[layout.free_joints] if stiff else T
    t_free = t_vec[layout.free_joints] if stiff else t_vec
    K, k = layout.K_buffer, layout.k_buffer  # rows: √Q_q q̈_b, √Q_q q̈_j, √Q_τ τ, √Q_σ σ
    s_e, s_t, s_s = layout.K_rows
    np.multiply(E_b, layout.sqrt_qq, out=K[s_e])
    np.multiply(T_free, layout.sqrt_qtau, out=K[s_t])
    np.multiply(JE, layout.sqrt_task_weight_col, out=K[s_s])
    np.multiply(e_b, layout.sqrt_qq, out=k[s_e])
    np.multiply(t_free, layout.sqrt_qtau, out=k[s_t])
    rows_j = slice(6, 6 + n_qdd)
    if posture_acceleration is None:
        k[rows_j] = 0.0
    else:
        ref = posture_acceleration[layout.free_joints] if stiff else posture_acceleration
        np.multiply(ref, -layout.sqrt_qq, out=k[rows_j])
    np.multiply(r_vec, layout.sqrt_task_weight, out=k[s_s])
    # P = 2 (KᵀK + Q_λ), c = 2 Kᵀk, in the layout's Fortran-ordered buffers
    P, c_vec = layout.P, layout.c
    np.matmul(K.T, K, out=P)
    P += layout.lambda_cost
    P *= 2.0
    np.matmul(K.T, k, out=c_vec)
    c_vec *= 2.0

    # torque limits as rows of G: −τ_max − t ≤ T x ≤ τ_max − t (the contact rows are constant)
    G, h_l, h_u = layout.G, layout.h_l, layout.h_u
    G[:n_qdd] = T_free
    np.subtract(layout.h_l_template[:n_qdd], t_free, out=h_l[:n_qdd])
    np.subtract(layout.h_u_template[:n_qdd], t_free, out=h_u[:n_qdd])

    x_l, x_u = joint_limit_bounds(layout, robot.q, robot.v)

    E, e = layout.E, layout.e
    E[:6] = E_b
    e[:6] = e_b
    return QpProblem(
        P=P,
        c=c_vec,
        A=layout.A,
        b=layout.b,
        G=G,
        h_l=h_l,
        h_u=h_u,
        x_l=x_l,
        x_u=x_u,
        index=layout.index,
        qdd_map=(E, e),
        torque_map=(T, t_vec),
        slack_map=(JE, r_vec),
    )
