"""Solve a :class:`~pc_controller.wbc.qp.QpProblem` with piqp's dense interior-point solver.

piqp 0.7 (``piqp.DenseSolver``) takes Fortran-ordered float64 matrices and keyword bounds;
called with inconsistent dimensions it has crashed the interpreter (ARCHITECTURE §10), so
every array is checked here first and a bad one raises :class:`bus.errors.SolverError`
before piqp sees it. The solver object is set up once per problem shape and only updated
(``update``) while the shape stays the same.

Shortcut (``QpSolverConfig.unconstrained_shortcut``, on by default): the minimiser of the cost
without inequalities, ``x = −P⁻¹c`` (one Cholesky solve; eq. 13 after the reformulation of
:mod:`pc_controller.wbc.qp` has no equality rows), is computed first; if it satisfies every
bound and row it is, by convexity, the QP's optimum (the KKT conditions hold with zero
multipliers) and piqp is skipped. Otherwise piqp solves the full problem.
"""

from __future__ import annotations

import math
import time
from typing import Final

import numpy as np
import piqp
from scipy.linalg.lapack import dposv as _dposv

from bus.errors import SolverError
from pc_controller.wbc.config import QpSolverConfig
from pc_controller.wbc.qp import QpProblem
from pc_controller.wbc.results import QpResult

_FEASIBILITY_TOL = 1e-9


# ufunc reductions called directly: ndarray.sum/.all/.max add a Python-level wrapper (~1 µs)
_sum: Final = np.add.reduce
_all: Final = np.logical_and.reduce
_max: Final = np.maximum.reduce
_F64: Final = np.dtype(np.float64)


def check_problem(p: QpProblem) -> None:
    """Raise SolverError unless every array has the dimension, dtype and layout piqp needs."""
    n = p.c.shape[0] if p.c.ndim == 1 else -1
    if n <= 0:
        raise SolverError(f"QP: c must be a non-empty vector, got shape {p.c.shape}")
    m_eq, m_in = p.b.shape[0] if p.b.ndim == 1 else -1, p.h_u.shape[0] if p.h_u.ndim == 1 else -1
    expected = (
        ("P", p.P, (n, n)),
        ("c", p.c, (n,)),
        ("A", p.A, (m_eq, n)),
        ("b", p.b, (m_eq,)),
        ("G", p.G, (m_in, n)),
        ("h_l", p.h_l, (m_in,)),
        ("h_u", p.h_u, (m_in,)),
        ("x_l", p.x_l, (n,)),
        ("x_u", p.x_u, (n,)),
    )
    for name, arr, shape in expected:
        if not isinstance(arr, np.ndarray) or (arr.dtype is not _F64 and arr.dtype != _F64):
            raise SolverError(f"QP: {name} must be a float64 numpy array, got {type(arr)}")
        if arr.shape != shape:
            raise SolverError(f"QP: {name} has shape {arr.shape}, expected {shape} (n = {n})")
        if arr.ndim == 2 and arr.size and not arr.flags.f_contiguous:
            raise SolverError(f"QP: {name} must be Fortran-ordered (np.asfortranarray)")
    # A sum is NaN/inf iff an entry is (or the entries overflow, also worth rejecting).
    total = _sum(p.P, axis=None) + _sum(p.c) + _sum(p.A, axis=None) + _sum(p.b)
    if not math.isfinite(total + _sum(p.G, axis=None)):
        raise SolverError("QP: P, c, A, b or G is not finite (NaN/inf in the model or refs)")
    # `<=` is False for NaN, so these also reject NaN bounds.
    if not _all(p.h_l <= p.h_u):
        raise SolverError("QP: h_l ≤ h_u violated or NaN in h_l/h_u")
    if not _all(p.x_l <= p.x_u):
        raise SolverError("QP: x_l ≤ x_u violated or NaN in x_l/x_u")


def _shortcut_applies(p: QpProblem) -> bool:
    """No equality rows, and the shapes and dtypes that make ``−P⁻¹c`` and the feasibility
    test of :meth:`QpSolver.solve` mean what they say (a C-ordered P would be read as Pᵀ,
    a wrong-sized bound would broadcast)."""
    P, c, G = p.P, p.c, p.G
    if p.A.shape[0] != 0 or c.ndim != 1 or G.ndim != 2:
        return False
    n, m = c.shape[0], G.shape[0]
    return (
        P.dtype == _F64
        and c.dtype == _F64
        and P.shape == (n, n)
        and P.flags.f_contiguous
        and p.x_l.shape == (n,)
        and p.x_u.shape == (n,)
        and G.shape[1] == n
        and p.h_l.shape == (m,)
        and p.h_u.shape == (m,)
    )


def is_feasible(p: QpProblem, x: np.ndarray, tol: float = _FEASIBILITY_TOL) -> bool:
    """x satisfies every bound, row and equality of ``p`` to ``tol`` (relative to |x|)."""
    t = tol * (1.0 + float(_max(np.abs(x), initial=0.0)))
    if not (_all(x >= p.x_l - t) and _all(x <= p.x_u + t)):
        return False
    if p.G.shape[0]:
        gx = p.G @ x
        if not (_all(gx <= p.h_u + t) and _all(gx >= p.h_l - t)):
            return False
    return p.A.shape[0] == 0 or bool(_all(np.abs(p.A @ x - p.b) <= t))


class QpSolver:
    """piqp's dense solver, set up once per shape and updated in place afterwards."""

    def __init__(self, config: QpSolverConfig | None = None) -> None:
        self.config = config or QpSolverConfig()
        self._solver: piqp.DenseSolver | None = None
        self._shape: tuple[int, int, int] | None = None
        self.setups = 0

    def _new_solver(self) -> piqp.DenseSolver:
        s = piqp.DenseSolver()
        s.settings.verbose = False
        s.settings.compute_timings = False
        s.settings.max_iter = self.config.max_iter
        s.settings.eps_abs = self.config.eps_abs
        s.settings.eps_rel = self.config.eps_rel
        s.settings.preconditioner_iter = self.config.preconditioner_iter
        return s

    def solve(self, p: QpProblem) -> QpResult:
        """Solve ``p``; shape errors raise SolverError, solver failures return ``ok=False``.

        :func:`check_problem` guards the piqp call only. The shortcut needs less: a float64
        Fortran-ordered P and consistent shapes (:func:`_shortcut_applies`); non-finite data
        then make the Cholesky solve fail or x infeasible (NaN compares False), and the
        problem goes on to the checks before piqp."""
        t0 = time.perf_counter()
        if self.config.unconstrained_shortcut and _shortcut_applies(p):
            x = self._unconstrained(p)
            if x is not None and is_feasible(p, x):
                ms = (time.perf_counter() - t0) * 1e3
                return QpResult(True, "solved (no inequality active)", x, 0, ms, False)
        check_problem(p)
        return self._solve_piqp(p, t0)

    @staticmethod
    def _unconstrained(p: QpProblem) -> np.ndarray | None:
        """−P⁻¹c by LAPACK's Cholesky solve (dposv); None if P is not positive definite."""
        _, x, info = _dposv(p.P, -p.c)
        return x if info == 0 and math.isfinite(_sum(x)) else None

    def _solve_piqp(self, p: QpProblem, t0: float) -> QpResult:
        shape = (p.c.shape[0], p.b.shape[0], p.h_u.shape[0])
        A = p.A if shape[1] else None
        b = p.b if shape[1] else None
        G = p.G if shape[2] else None
        h_l = p.h_l if shape[2] else None
        h_u = p.h_u if shape[2] else None
        if self._solver is None or shape != self._shape:
            self._solver = self._new_solver()
            self._solver.setup(P=p.P, c=p.c, A=A, b=b, G=G, h_l=h_l, h_u=h_u, x_l=p.x_l, x_u=p.x_u)
            self._shape, self.setups = shape, self.setups + 1
        else:  # same dimensions: piqp copies the new values into its own storage
            self._solver.update(P=p.P, c=p.c, A=A, b=b, G=G, h_l=h_l, h_u=h_u, x_l=p.x_l, x_u=p.x_u)
        status = self._solver.solve()
        result = self._solver.result
        x = np.array(result.x, dtype=float)
        ok = status == piqp.PIQP_SOLVED and bool(_all(np.isfinite(x)))
        ms = (time.perf_counter() - t0) * 1e3
        text = str(status).removeprefix("Status.")
        return QpResult(ok, text, x, int(result.info.iter), ms, True)

    def last_duals(self) -> dict[str, np.ndarray]:
        """piqp's multipliers of the last piqp solve (y: equalities; z_l/z_u: rows of G;
        z_bl/z_bu: bounds), for optimality checks."""
        if self._solver is None:
            raise SolverError("QP: no piqp solve yet")
        r = self._solver.result
        return {k: np.array(getattr(r, k)) for k in ("y", "z_l", "z_u", "z_bl", "z_bu")}
