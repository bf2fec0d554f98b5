"""QpSolver: every malformed problem raises SolverError before piqp is touched (a wrong
dimension has segfaulted piqp here); infeasible and iteration-limited problems are reported,
not raised; the solver object is set up once and then only updated."""

from __future__ import annotations

import msgspec
import numpy as np
import pytest

import pc_controller.wbc.solver as solver_mod
from bus.errors import SolverError
from pc_controller.robot import RobotModel
from pc_controller.wbc.bench import standing_configuration
from pc_controller.wbc.config import QpSolverConfig, WbcConfig
from pc_controller.wbc.qp import QpIndex, QpLayout, QpProblem, build_qp
from pc_controller.wbc.solver import QpSolver
from plant.robots.coman import MJCF


def _tiny_problem(**over) -> QpProblem:
    n = 2
    index = QpIndex(
        n_variables=n,
        joint_acceleration=slice(0, 0),
        force=slice(0, n),
        free_dofs=np.arange(0),
        free_joints=np.arange(0),
        stiff_joints=np.arange(0),
        contact_force={},
        task_slack={},
        torque_rows=slice(0, 0),
    )
    fields = dict(
        P=np.asfortranarray(np.eye(n) * 2.0),
        c=np.array([-2.0, -4.0]),
        A=np.zeros((0, n), order="F"),
        b=np.zeros(0),
        G=np.asfortranarray([[1.0, 1.0]]),
        h_l=np.array([-np.inf]),
        h_u=np.array([1.0]),
        x_l=np.array([0.0, -np.inf]),
        x_u=np.array([np.inf, np.inf]),
        index=index,
        qdd_map=(np.zeros((0, n)), np.zeros(0)),
        torque_map=(np.zeros((0, n)), np.zeros(0)),
        slack_map=(np.zeros((0, n)), np.zeros(0)),
    )
    fields.update(over)
    return QpProblem(**fields)


class _NoPiqp:
    def __init__(self, *a, **k) -> None:
        raise AssertionError("piqp must not be reached with a malformed problem")


@pytest.mark.parametrize(
    "bad",
    [
        {"P": np.asfortranarray(np.eye(3))},
        {"c": np.zeros(3)},
        {"G": np.asfortranarray(np.ones((1, 3)))},
        {"G": np.ascontiguousarray(np.ones((2, 2)))},  # C-ordered and 2 rows for 1 bound
        {"h_u": np.array([1.0, 2.0])},
        {"x_l": np.zeros(3)},
        {"A": np.zeros((1, 2), order="F")},  # 1 row, b has 0
        {"P": np.eye(2, dtype=np.float32, order="F")},
        {"P": np.asfortranarray([[np.nan, 0.0], [0.0, 1.0]])},
        {"c": np.array([np.inf, 0.0])},
        {"h_l": np.array([2.0])},  # h_l > h_u
        {"x_u": np.array([-1.0, np.nan])},
    ],
)
def test_malformed_problem_raises_before_piqp(monkeypatch, bad) -> None:
    monkeypatch.setattr(solver_mod.piqp, "DenseSolver", _NoPiqp)
    s = QpSolver(QpSolverConfig(unconstrained_shortcut=False))
    with pytest.raises(SolverError, match="QP: "):
        s.solve(_tiny_problem(**bad))


def test_c_ordered_p_is_rejected_with_a_clear_message() -> None:
    P = np.ascontiguousarray([[2.0, 0.5], [0.1, 2.0]])  # not symmetric, so P.T is another matrix
    with pytest.raises(SolverError, match="Fortran"):
        QpSolver().solve(_tiny_problem(P=P))


def test_small_qp_solution_and_status() -> None:
    # min (x0−1)² + (x1−2)²  s.t. x0 + x1 ≤ 1, x0 ≥ 0  →  x = (0, 1)
    for shortcut in (True, False):
        res = QpSolver(QpSolverConfig(unconstrained_shortcut=shortcut)).solve(_tiny_problem())
        assert res.ok and res.used_piqp  # the unconstrained optimum (1, 2) is infeasible
        assert res.x == pytest.approx([0.0, 1.0], abs=1e-6)


def test_infeasible_problem_is_reported_not_raised() -> None:
    p = _tiny_problem(x_l=np.array([1.0, 1.0]))  # x ≥ 1 and x0 + x1 ≤ 1: empty
    res = QpSolver().solve(p)
    assert not res.ok
    assert "INFEASIBLE" in res.status


def test_iteration_limit_is_reported() -> None:
    robot = RobotModel(MJCF)
    robot.update(standing_configuration(robot), np.full(robot.nv, 0.1))
    layout = QpLayout(robot, WbcConfig())
    rng = np.random.default_rng(0)
    p = build_qp(layout, {k: rng.normal(0, 30, 3) for k in ("com", "torso", "l_hand", "r_hand")})
    res = QpSolver(QpSolverConfig(max_iter=1, unconstrained_shortcut=False)).solve(p)
    assert not res.ok and res.status == "PIQP_MAX_ITER_REACHED"


def test_setup_once_then_update_and_resetup_on_new_shape() -> None:
    s = QpSolver(QpSolverConfig(unconstrained_shortcut=False))
    p = _tiny_problem()
    for k in range(3):
        res = s.solve(msgspec.structs.replace(p, c=np.array([-2.0 - k, -4.0])))
        assert res.ok
    assert s.setups == 1
    bigger = _tiny_problem(
        G=np.asfortranarray([[1.0, 1.0], [1.0, -1.0]]),
        h_l=np.array([-np.inf, -np.inf]),
        h_u=np.array([1.0, 5.0]),
    )
    assert s.solve(bigger).ok
    assert s.setups == 2
    # an update after a changed bound uses the new bound (not the setup's values)
    res = s.solve(msgspec.structs.replace(bigger, h_u=np.array([0.5, 5.0])))
    assert res.x.sum() == pytest.approx(0.5, abs=1e-6)
