"""Eq. 13 on the real COMAN model: the reformulated QP (x = [q̈_j; λ]) has the same optimum as
the literal eq. 13 in all its variables (q̈, τ, λ, σ, with the dynamics and task rows as
equalities) solved independently by piqp; the solution satisfies the dynamics, friction,
CoP and torque limits; KKT holds with piqp's multipliers."""

from __future__ import annotations

import numpy as np
import piqp
import pytest

from pc_controller.robot import RobotModel
from pc_controller.wbc.bench import standing_configuration
from pc_controller.wbc.config import ContactConfig, JointLimitConfig, QpSolverConfig, WbcConfig
from pc_controller.wbc.qp import (
    QpLayout,
    QpProblem,
    build_qp,
    contact_inequalities,
    joint_limit_bounds,
)
from pc_controller.wbc.solver import QpSolver, is_feasible
from plant.robots.coman import MJCF

G0 = 9.81


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return RobotModel(MJCF)


def _random_state(robot: RobotModel, rng: np.random.Generator):
    q = standing_configuration(robot)
    q[7:] += rng.normal(0.0, 0.15, robot.n_joints)
    v = rng.normal(0.0, 0.3, robot.nv)
    return q, v


def _random_tasks(rng: np.random.Generator) -> dict[str, np.ndarray]:
    return {
        "com": rng.normal(0, 6.0, 3),  # large enough to push CoPs and friction to the edges
        "torso": rng.normal(0, 20.0, 3),
        "l_hand": rng.normal(0, 20.0, 3),
        "r_hand": rng.normal(0, 20.0, 3),
    }


def _contact_jacobian(robot: RobotModel, layout: QpLayout) -> np.ndarray:
    """J_c with each contact's rows in its own frame (λ's axes), from the model directly."""
    rows = []
    for c in layout.contacts:
        J, R = robot.jacobian(c.frame), robot.rotation(c.frame)
        if c.kind == "foot":
            rows += [R.T @ J[:3], R.T @ J[3:]]
        else:
            rows.append(layout.point_rotation[c.name].T @ J[:3])
    return np.vstack(rows) if rows else np.zeros((0, robot.nv))


def _task_rows(robot: RobotModel, layout: QpLayout, tasks: dict[str, np.ndarray]):
    J, target = [], []
    for c in layout.contacts:
        n = 6 if c.kind == "foot" else 3
        J.append(robot.jacobian(c.frame)[:n])
        target.append(-robot.jdot_v(c.frame)[:n])
    for t in layout.tasks:
        if t.kind == "com":
            J.append(robot.com_jacobian)
            target.append(tasks[t.name] - robot.com_jdot_v())
        else:
            s = {"position": slice(0, 3), "orientation": slice(3, 6)}[t.kind]
            J.append(robot.jacobian(t.frame)[s])
            target.append(tasks[t.name] - robot.jdot_v(t.frame)[s])
    return np.vstack(J), np.concatenate(target)


def literal_eq13(robot: RobotModel, layout: QpLayout, tasks: dict[str, np.ndarray]):
    """Eq. 13 exactly as the paper writes it, z = [q̈; τ; λ; σ], solved by piqp with its
    default settings (own solver object). Returns (q̈, τ, λ, σ)."""
    cfg, w = layout.config, layout.config.weights
    nv, nj = robot.nv, robot.n_joints
    Jc = _contact_jacobian(robot, layout)
    Jt, target = _task_rows(robot, layout, tasks)
    nl, ns = Jc.shape[0], Jt.shape[0]
    n = nv + nj + nl + ns
    iq, it, il, isg = (
        slice(0, nv),
        slice(nv, nv + nj),
        slice(nv + nj, nv + nj + nl),
        slice(nv + nj + nl, n),
    )
    stiff = layout.stiff_joints
    diag = np.zeros(n)
    diag[iq] = w.joint_acceleration
    diag[it] = w.torque
    diag[nv + stiff] = 0.0  # stiff joints: τ free (not in the cost)
    diag[il] = w.contact_force
    diag[isg] = layout.sqrt_task_weight**2
    P = np.asfortranarray(2 * np.diag(diag))
    S_t = np.vstack([np.zeros((6, nj)), np.eye(nj)])
    A_dyn = np.hstack([robot.mass_matrix, -S_t, -Jc.T, np.zeros((nv, ns))])
    A_task = np.hstack([Jt, np.zeros((ns, nj + nl)), -np.eye(ns)])
    A_stiff = np.zeros((stiff.size, n))
    A_stiff[np.arange(stiff.size), 6 + stiff] = 1.0
    A = np.asfortranarray(np.vstack([A_dyn, A_task, A_stiff]))
    b = np.concatenate([-robot.nonlinear_effects, target, np.zeros(stiff.size)])
    G_rows, h_u = [], []
    col = nv + nj
    for c in layout.contacts:
        C, u = contact_inequalities(c)
        g = np.zeros((C.shape[0], n))
        g[:, col : col + C.shape[1]] = C
        G_rows.append(g)
        h_u.append(u)
        col += C.shape[1]
    x_l, x_u = np.full(n, -np.inf), np.full(n, np.inf)
    free = layout.free_joints
    x_l[nv + free], x_u[nv + free] = -layout.torque_limit_nm[free], layout.torque_limit_nm[free]
    col = nv + nj
    for c in layout.contacts:
        x_l[col + 2] = c.min_normal_force_n
        col += 6 if c.kind == "foot" else 3
    s = piqp.DenseSolver()
    s.settings.verbose = False
    s.settings.eps_abs, s.settings.eps_rel, s.settings.max_iter = 1e-10, 1e-12, 500
    s.settings.preconditioner_iter = 0
    kw = {}
    if G_rows:
        G = np.asfortranarray(np.vstack(G_rows))
        hu = np.concatenate(h_u)
        kw = {"G": G, "h_l": np.full(hu.size, -np.inf), "h_u": hu}
    s.setup(P=P, c=np.zeros(n), A=A, b=b, x_l=x_l, x_u=x_u, **kw)
    assert s.solve() == piqp.PIQP_SOLVED
    z = np.array(s.result.x)
    del cfg
    return z[iq], z[it], z[il], z[isg]


def _check_physics(robot: RobotModel, layout: QpLayout, sol, *, tol_force: float = 1e-6) -> None:
    Jc = _contact_jacobian(robot, layout)
    S_t = np.vstack([np.zeros((6, robot.n_joints)), np.eye(robot.n_joints)])
    residual = (
        robot.mass_matrix @ sol.joint_acceleration
        + robot.nonlinear_effects
        - S_t @ sol.torque_joint_nm
        - Jc.T @ sol.contact_force
    )
    assert np.abs(residual).max() < 1e-6 * (1 + np.abs(robot.nonlinear_effects).max())
    free = layout.free_joints
    assert np.all(np.abs(sol.torque_joint_nm[free]) <= layout.torque_limit_nm[free] + 1e-6)
    assert np.all(sol.joint_acceleration[6 + layout.stiff_joints] == 0.0)
    for c in layout.contacts:
        lam = sol.contact_force[layout.index.contact_force[c.name]]
        mu = c.friction_coefficient
        fz = lam[2]
        assert fz >= c.min_normal_force_n - tol_force
        assert abs(lam[0]) <= mu * fz + tol_force and abs(lam[1]) <= mu * fz + tol_force
        if c.kind == "foot":
            cop_x, cop_y = -lam[4] / fz, lam[3] / fz
            s = c.sole
            assert s.x_min_m - 1e-7 <= cop_x <= s.x_max_m + 1e-7
            assert s.y_min_m - 1e-7 <= cop_y <= s.y_max_m + 1e-7
            assert abs(lam[5]) <= c.yaw_friction_m * fz + tol_force


def test_contact_rows_are_the_cop_rectangle_and_pyramid() -> None:
    foot = ContactConfig(name="f", frame="l_sole", friction_coefficient=0.5)
    C, u = contact_inequalities(foot)
    fz = 100.0
    for cop_x, cop_y, inside in [(0.0, 0.0, True), (0.12, 0.04, True), (-0.069, -0.049, True),
                                 (0.14, 0.0, False), (-0.08, 0.0, False), (0.0, 0.06, False),
                                 (0.0, -0.051, False)]:  # fmt: skip
        wrench = np.array([0.0, 0.0, fz, cop_y * fz, -cop_x * fz, 0.0])  # m = p × f
        assert bool(np.all(C @ wrench <= u + 1e-12)) is inside, (cop_x, cop_y)
    assert np.all(C @ [49.0, -49.0, fz, 0, 0, 1.9] <= u)
    assert not np.all(C @ [51.0, 0.0, fz, 0, 0, 0] <= u)
    assert not np.all(C @ [0.0, 0.0, fz, 0, 0, 2.1] <= u)  # yaw moment > 0.02 f_z


@pytest.mark.parametrize("seed", [0, 1, 2, 3, 4])
def test_reformulated_qp_equals_literal_eq13(robot: RobotModel, seed: int) -> None:
    rng = np.random.default_rng(seed)
    tight = QpSolverConfig(unconstrained_shortcut=False, eps_abs=1e-10, eps_rel=1e-11)
    cfg = WbcConfig(solver=tight, joint_limits=None)  # eq. 13 as printed: no position limits
    stiff = () if seed % 2 == 0 else (0, 1, 2, 15, 19)  # waist and shoulders stiff
    layout = QpLayout(robot, cfg, stiff_joints=stiff)
    q, v = _random_state(robot, rng)
    robot.update(q, v)
    tasks = _random_tasks(rng)
    problem = build_qp(layout, tasks)
    solver = QpSolver(cfg.solver)
    result = solver.solve(problem)
    assert result.ok and result.used_piqp
    sol = problem.recover(result.x)
    _check_physics(robot, layout, sol)

    qdd, tau, lam, sigma = literal_eq13(robot, layout, tasks)
    w = cfg.weights

    def eq13_cost(qdd, tau, lam, sigma) -> float:
        t = np.delete(tau, layout.stiff_joints)
        return float(
            w.joint_acceleration * qdd @ qdd
            + w.torque * t @ t
            + w.contact_force * lam @ lam
            + np.sum(layout.sqrt_task_weight**2 * sigma**2)
        )

    mine = eq13_cost(sol.joint_acceleration, sol.torque_joint_nm, sol.contact_force, sol.task_slack)
    assert mine == pytest.approx(eq13_cost(qdd, tau, lam, sigma), rel=1e-7)
    scale_f = 1 + np.abs(lam).max()
    assert np.abs(sol.contact_force - lam).max() < 1e-4 * scale_f
    free = layout.free_joints
    assert np.abs(sol.torque_joint_nm[free] - tau[free]).max() < 1e-4 * (1 + np.abs(tau).max())
    assert np.abs(sol.joint_acceleration - qdd).max() < 1e-4 * (1 + np.abs(qdd).max())
    assert np.abs(sol.task_slack - sigma).max() < 1e-4 * (1 + np.abs(sigma).max())
    # the stiff joints' torques are what the literal problem needs from them too
    if stiff:
        stiff_idx = layout.stiff_joints
        assert sol.torque_joint_nm[stiff_idx] == pytest.approx(tau[stiff_idx], abs=1e-3)


def _kkt_residual(p: QpProblem, x: np.ndarray, duals: dict[str, np.ndarray]) -> float:
    grad = p.P @ x + p.c
    if p.G.shape[0]:
        grad += p.G.T @ (duals["z_u"] - duals["z_l"])
    grad += duals["z_bu"] - duals["z_bl"]
    return float(np.abs(grad).max() / (1 + np.abs(p.c).max()))


def test_kkt_conditions_hold_with_active_constraints(robot: RobotModel) -> None:
    rng = np.random.default_rng(42)
    tight = QpSolverConfig(unconstrained_shortcut=False, eps_abs=1e-10, eps_rel=1e-11)
    cfg = WbcConfig(solver=tight)
    layout = QpLayout(robot, cfg)
    n_active = 0
    for _ in range(4):
        q, v = _random_state(robot, rng)
        robot.update(q, v)
        problem = build_qp(layout, _random_tasks(rng))
        solver = QpSolver(cfg.solver)
        res = solver.solve(problem)
        assert res.ok
        x, duals = res.x, solver.last_duals()
        for z in duals.values():
            assert np.all(z >= -1e-9)
        assert _kkt_residual(problem, x, duals) < 1e-6
        slack_u = problem.h_u - problem.G @ x
        slack_l = problem.G @ x - problem.h_l
        scale = 1 + np.abs(duals["z_u"]).max()
        finite_u, finite_l = np.isfinite(slack_u), np.isfinite(slack_l)
        assert np.abs(duals["z_u"][finite_u] * slack_u[finite_u]).max() < 1e-5 * scale
        assert np.abs(duals["z_l"][finite_l] * slack_l[finite_l]).max(initial=0) < 1e-5 * scale
        n_active += int(np.sum(duals["z_u"] > 1e-3 * scale) + np.sum(duals["z_l"] > 1e-3 * scale))
        # no feasible point nearby is better: random feasible perturbations never lower the cost
        best = problem.cost(x)
        for _ in range(200):
            y = x + rng.normal(0, 1e-3, x.size) * (1 + np.abs(x))
            if is_feasible(problem, y, tol=0.0):
                assert problem.cost(y) >= best - 1e-9 * abs(best)
    assert n_active > 0  # the check above covered active inequalities, not only interior optima


def test_shortcut_equals_piqp_when_no_inequality_is_active(robot: RobotModel) -> None:
    q = standing_configuration(robot)
    robot.update(q, np.zeros(robot.nv))
    layout = QpLayout(robot, WbcConfig())
    problem = build_qp(layout, {k: np.zeros(3) for k in ("com", "torso", "l_hand", "r_hand")})
    fast = QpSolver(QpSolverConfig(unconstrained_shortcut=True)).solve(problem)
    full = QpSolver(QpSolverConfig(unconstrained_shortcut=False)).solve(problem)
    assert fast.ok and not fast.used_piqp and full.ok and full.used_piqp
    # the numpy solution is the stationary point: ∇ = 0 exactly
    assert np.abs(problem.P @ fast.x + problem.c).max() < 1e-8 * np.abs(problem.c).max()
    assert fast.x == pytest.approx(full.x, rel=1e-5, abs=1e-5)


def test_build_rejects_a_missing_task(robot: RobotModel) -> None:
    from bus.errors import ConfigError

    robot.update(standing_configuration(robot), np.zeros(robot.nv))
    layout = QpLayout(robot, WbcConfig())
    with pytest.raises(ConfigError, match="torso"):
        build_qp(layout, {"com": np.zeros(3), "l_hand": np.zeros(3), "r_hand": np.zeros(3)})
    with pytest.raises(ConfigError, match="unknown contacts"):
        QpLayout(robot, WbcConfig(), active_contacts=("l_foot", "nose"))


def test_joint_limits_bound_the_acceleration_near_a_limit_only(robot: RobotModel) -> None:
    """Far from every limit the layout's own bound arrays are passed (piqp keeps its bounds);
    the elbow 0.05 rad from its stop (0) and moving toward it at 0.5 rad/s gets
    q̈ ≤ 2 (q_max − q − q̇ h) / h², and the solved q̈ respects it although the hand task asks
    for the opposite (a posture acceleration straightening it); without limits it does not."""
    cfg = WbcConfig(joint_limits=JointLimitConfig(horizon_s=0.1, zone_rad=0.15))
    layout = QpLayout(robot, cfg)
    q = standing_configuration(robot)
    v = np.zeros(robot.nv)
    robot.update(q, v)
    x_l, x_u = joint_limit_bounds(layout, robot.q, robot.v)
    assert x_l is layout.x_l and x_u is layout.x_u

    elbow = robot.joint_index("RElbj")
    col = int(np.flatnonzero(layout.free_joints == elbow)[0])
    q[7 + elbow], v[6 + elbow] = -0.05, 0.5
    robot.update(q, v)
    x_l, x_u = joint_limit_bounds(layout, robot.q, robot.v)
    bound = 2.0 * (0.0 - (-0.05) - 0.5 * 0.1) / 0.1**2  # = 0: stop at the limit in h
    assert x_u[col] == pytest.approx(bound, abs=1e-12)
    assert np.isneginf(x_l[col])
    others = np.delete(np.arange(layout.n_qdd), col)
    assert np.array_equal(x_u[others], layout.x_u[others])  # only the elbow is near

    free_arm = ("com", "torso", "l_hand")  # no r_hand task: the right arm follows the posture
    hold = {name: np.zeros(3) for name in free_arm}
    straighten = np.zeros(robot.n_joints)
    straighten[elbow] = 200.0  # rad/s², in the Q_q term
    results = {}
    for name, c in (("limits", cfg), ("none", WbcConfig(joint_limits=None))):
        lay = QpLayout(robot, c, active_tasks=free_arm)
        robot.update(q, v)
        problem = build_qp(lay, hold, posture_acceleration=straighten)
        result = QpSolver(c.solver).solve(problem)
        assert result.ok
        results[name] = problem.recover(result.x).joint_acceleration[6 + elbow]
    assert results["limits"] <= bound + 1e-6
    assert results["none"] > bound + 1.0


def test_joint_limit_test_on_floats_agrees_with_numpy(robot: RobotModel) -> None:
    """The per-tick "any joint near a limit?" runs on floats; it decides exactly as the numpy
    expression does, NaN included (NaN is never near)."""
    cfg = WbcConfig(joint_limits=JointLimitConfig(horizon_s=0.1, zone_rad=0.15))
    layout = QpLayout(robot, cfg)
    lo, hi = layout.position_limits_rad
    rng = np.random.default_rng(11)
    q0 = standing_configuration(robot)
    decided = set()
    for k in range(400):
        q, v = q0.copy(), np.zeros(robot.nv)
        j = rng.integers(layout.n_qdd, size=3)
        q[layout.q_free_index[j]] = rng.uniform(lo[j] - 0.1, hi[j] + 0.1)
        v[layout.joint_dofs[j]] = rng.normal(0.0, 2.0, 3)
        if k % 7 == 0:
            q[layout.q_free_index[j[0]]] = np.nan
        if k % 11 == 0:
            v[layout.joint_dofs[j[1]]] = np.nan
        qj, vj = q[layout.q_free_index], v[layout.joint_dofs]
        ahead = qj + vj * 0.1
        near = bool(
            np.any(np.maximum(qj, ahead) > layout.limit_zone_hi_rad)
            or np.any(np.minimum(qj, ahead) < layout.limit_zone_lo_rad)
        )
        x_l, x_u = joint_limit_bounds(layout, q, v)
        assert (x_l is not layout.x_l) == near and (x_u is not layout.x_u) == near
        decided.add(near)
    assert decided == {True, False}


def test_joint_limit_bounds_stay_ordered_past_a_limit(robot: RobotModel) -> None:
    """A joint beyond its limit (the estimate can be) gets a clipped, still ordered box."""
    cfg = WbcConfig(joint_limits=JointLimitConfig(max_acceleration_rad_s2=200.0))
    layout = QpLayout(robot, cfg)
    q, v = standing_configuration(robot), np.zeros(robot.nv)
    knee = robot.joint_index("LKneeSag")
    q[7 + knee], v[6 + knee] = -0.3, -10.0  # 0.13 rad past the −0.1745 stop, still going
    x_l, x_u = joint_limit_bounds(layout, q, v)
    col = int(np.flatnonzero(layout.free_joints == knee)[0])
    assert x_l[col] == pytest.approx(200.0) and x_u[col] == np.inf
    assert np.all(x_l <= x_u)
