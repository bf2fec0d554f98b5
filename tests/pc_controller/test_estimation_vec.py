"""The estimators' float-tuple algebra (:mod:`pc_controller.estimation.vec`) against numpy."""

from __future__ import annotations

import numpy as np
import pytest

from pc_controller.estimation.vec import (
    add,
    as_v3,
    column,
    cross,
    mm,
    mmt,
    mtm,
    mtv,
    mv,
    solve_sym3,
    sub,
    transpose,
)


def _m3(A: np.ndarray) -> tuple:
    return tuple(as_v3(row) for row in A)


def test_as_v3_gives_a_tuple_of_python_floats() -> None:
    for x in (np.array([1.0, -2.5, 3.0]), [1, 2, 3], (np.float64(0.5), 1.0, 2)):
        v = as_v3(x)
        assert type(v) is tuple and len(v) == 3
        assert all(type(c) is float for c in v)
    assert as_v3(np.array([1.0, 2.0, 3.0])) == (1.0, 2.0, 3.0)
    with pytest.raises(ValueError):
        as_v3([1.0, 2.0])


def test_algebra_matches_numpy_on_random_inputs() -> None:
    rng = np.random.default_rng(7)
    for _ in range(200):
        A, B = rng.normal(size=(3, 3)), rng.normal(size=(3, 3))
        a, b = rng.normal(size=3), rng.normal(size=3)
        At, Bt, av, bv = _m3(A), _m3(B), as_v3(a), as_v3(b)
        np.testing.assert_allclose(mv(At, av), A @ a, rtol=1e-13, atol=1e-14)
        np.testing.assert_allclose(mtv(At, av), A.T @ a, rtol=1e-13, atol=1e-14)
        np.testing.assert_allclose(mm(At, Bt), A @ B, rtol=1e-13, atol=1e-14)
        np.testing.assert_allclose(mtm(At, Bt), A.T @ B, rtol=1e-13, atol=1e-14)
        np.testing.assert_allclose(mmt(At, Bt), A @ B.T, rtol=1e-13, atol=1e-14)
        np.testing.assert_allclose(cross(av, bv), np.cross(a, b), rtol=1e-13, atol=1e-14)
        assert add(av, bv) == tuple(a + b) and sub(av, bv) == tuple(a - b)
        assert transpose(At) == _m3(A.T) and column(At, 1) == tuple(A[:, 1])
        H = A @ A.T + 3.0 * np.eye(3)
        np.testing.assert_allclose(solve_sym3(_m3(H), bv), np.linalg.solve(H, b), rtol=1e-10)
