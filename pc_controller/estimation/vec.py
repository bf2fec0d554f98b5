"""3-vector and 3×3 algebra on plain Python floats (fixed-size tuples).

The estimators run every tick on 3-vectors; on this machine one numpy call on a 3-vector
costs 0.7–2 µs (``np.cross`` ~20 µs) against ~0.05 µs per float operation, so the hot path is
written with floats. ``Vec`` is a 3-tuple of floats, ``Mat`` a 3-tuple of such rows; build
them with :func:`as_v3` from arrays.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

V3 = tuple[float, float, float]
M3 = tuple[V3, V3, V3]
Vec = V3
Mat = M3

IDENTITY: M3 = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))


def as_floats(x: np.ndarray | Sequence[float]) -> list[float]:
    """A float list of a vector (numpy scalars are slow in float arithmetic)."""
    return x.tolist() if isinstance(x, np.ndarray) else [float(v) for v in x]


def as_v3(x: np.ndarray | Sequence[float]) -> V3:
    """A float 3-tuple of a length-3 vector (array or sequence)."""
    a, b, c = x.tolist() if isinstance(x, np.ndarray) else x
    return (float(a), float(b), float(c))


def add(a: Vec, b: Vec) -> V3:
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


def sub(a: Vec, b: Vec) -> V3:
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def scale(s: float, a: Vec) -> V3:
    return (s * a[0], s * a[1], s * a[2])


def dot(a: Vec, b: Vec) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def norm(a: Vec) -> float:
    return math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])


def cross(a: Vec, b: Vec) -> V3:
    """a × b."""
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def mv(R: Mat, v: Vec) -> V3:
    """R v."""
    r0, r1, r2 = R
    x, y, z = v[0], v[1], v[2]
    return (
        r0[0] * x + r0[1] * y + r0[2] * z,
        r1[0] * x + r1[1] * y + r1[2] * z,
        r2[0] * x + r2[1] * y + r2[2] * z,
    )


def mtv(R: Mat, v: Vec) -> V3:
    """Rᵀ v."""
    r0, r1, r2 = R
    x, y, z = v[0], v[1], v[2]
    return (
        r0[0] * x + r1[0] * y + r2[0] * z,
        r0[1] * x + r1[1] * y + r2[1] * z,
        r0[2] * x + r1[2] * y + r2[2] * z,
    )


def mm(A: Mat, B: Mat) -> M3:
    """A B."""
    b0, b1, b2 = B
    out = []
    for a in A:
        x, y, z = a[0], a[1], a[2]
        out.append(
            (
                x * b0[0] + y * b1[0] + z * b2[0],
                x * b0[1] + y * b1[1] + z * b2[1],
                x * b0[2] + y * b1[2] + z * b2[2],
            )
        )
    return (out[0], out[1], out[2])


def mtm(A: Mat, B: Mat) -> M3:
    """Aᵀ B."""
    return mm(transpose(A), B)


def mmt(A: Mat, B: Mat) -> M3:
    """A Bᵀ."""
    return mm(A, transpose(B))


def transpose(A: Mat) -> M3:
    a0, a1, a2 = A
    return ((a0[0], a1[0], a2[0]), (a0[1], a1[1], a2[1]), (a0[2], a1[2], a2[2]))


def column(A: Mat, j: int) -> V3:
    return (A[0][j], A[1][j], A[2][j])


def solve_sym3(H: Mat, b: Vec) -> V3:
    """H⁻¹ b for a symmetric positive-definite 3×3 H (cofactors)."""
    a, bb, c = H[0][0], H[0][1], H[0][2]
    d, e, f = H[1][1], H[1][2], H[2][2]
    A11 = d * f - e * e
    A12 = c * e - bb * f
    A13 = bb * e - c * d
    A22 = a * f - c * c
    A23 = bb * c - a * e
    A33 = a * d - bb * bb
    det = a * A11 + bb * A12 + c * A13
    x, y, z = b[0], b[1], b[2]
    return (
        (A11 * x + A12 * y + A13 * z) / det,
        (A12 * x + A22 * y + A23 * z) / det,
        (A13 * x + A23 * y + A33 * z) / det,
    )


def is_finite(values: Sequence[float]) -> bool:
    """All finite (a NaN or ±inf makes the plain sum non-finite)."""
    return math.isfinite(sum(values))
