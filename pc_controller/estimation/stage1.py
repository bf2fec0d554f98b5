"""Stage 1 (eq. 5–8): base velocity ẏ and the CoP of every contact from one small QP (piqp).

Decision variables z = (ẏ, p_1, …, p_K): ẏ = R_b^{iᵀ} ẋ_b the base linear velocity in the
base frame (m/s), p_k = (x, y) the CoP of contact k in its frame {c} (m). The slack δ_k of
eq. 6 and the moment m_CoP,k of eq. 5 are affine in z and are eliminated into the cost:

    min  Σ_k w_k [δ_kᵀ Q_δ δ_k + m_kᵀ Q_m m_k] + (ẏ − ẏ_ref)ᵀ Q_y (ẏ − ẏ_ref) + ε Σ_k |p_k − p_k⁻|²
    δ_k = ẏ + C_k p_k + D_k                      (eq. 6: −ẏ + δ = C x_CoP + D)
    m_k = A_k p_k + B_k,  tangential rows only  (eq. 5, zero cost on the normal moment)
    |p_k,x| ≤ a_k, |p_k,y| ≤ b_k                 (CoP in the support rectangle)

with w_k ∈ [0, 1] the contact's weight (0 disables it, as the paper does by zero costs) and
the small ε (config ``q_cop_regularisation``) keeping a disabled contact's CoP where it was.
The problem has 3 + 2K variables and box constraints only: piqp's dense solver is set up
once and updated every tick. The Hessian is an arrow: a diagonal ẏ block coupled to one 2×2
block per contact, so the *unconstrained* minimiser has a cheap closed form (Schur
complement on ẏ). When it lies inside the boxes it is the QP's solution (a convex QP whose
constraints are inactive): with ``skip_solver_when_inactive`` (the configuration's default)
the piqp call is then skipped, and piqp only runs when a CoP reaches the edge of its foot (the
paper's rolling case).
"""

from __future__ import annotations

import numpy as np
import piqp

from bus.errors import SolverError
from pc_controller.estimation.config import Stage1Weights
from pc_controller.estimation.vec import Vec, is_finite, solve_sym3


class VelocityQp:
    """The eq. 8 QP for K contacts: :meth:`build`, then :meth:`solve` returns z or raises
    :class:`SolverError`. ``used_solver``: whether the last solve called piqp."""

    def __init__(
        self,
        cop_bounds_m: tuple[tuple[float, float], ...],
        weights: Stage1Weights,
        v_max: float,
        skip_solver_when_inactive: bool = False,
    ) -> None:
        self.n_contacts = len(cop_bounds_m)
        self.n = n = 3 + 2 * self.n_contacts
        self.bounds = cop_bounds_m
        self.v_max = float(v_max)
        self.x_l = np.empty(n)
        self.x_u = np.empty(n)
        self.x_l[:3], self.x_u[:3] = -v_max, v_max
        for k, (a, b) in enumerate(cop_bounds_m):
            self.x_u[3 + 2 * k : 5 + 2 * k] = (a, b)
            self.x_l[3 + 2 * k : 5 + 2 * k] = (-a, -b)
        self.q_slack = tuple(float(x) for x in weights.q_kinematic_slack)
        self.q_moment_y, self.q_moment_x = weights.q_cop_moment[1], weights.q_cop_moment[0]
        self.q_ref = tuple(float(x) for x in weights.q_velocity_ref)
        self.eps = float(weights.q_cop_regularisation)
        self.skip_solver_when_inactive = skip_solver_when_inactive
        self.solver = piqp.DenseSolver()
        self.solver.settings.verbose = False
        self.solver.settings.compute_timings = False
        self._needs_setup = True
        self.used_solver = False
        self._P = np.zeros((n, n), order="F")
        self._P_flat = self._P.reshape(-1, order="F")  # a view: writes land in _P
        self._c = np.zeros(n)
        # blocks of ½zᵀPz + cᵀz: P = [[diag(Y), E_1, …], [E_1ᵀ, G_1, 0], …]
        self.Y: list[float] = [0.0, 0.0, 0.0]
        self.cy: list[float] = [0.0, 0.0, 0.0]
        self.E: list[tuple[tuple[float, float, float], tuple[float, float, float]]] = []
        self.G: list[tuple[float, float, float]] = []
        self.cp: list[tuple[float, float]] = []

    def build(
        self,
        C: list[tuple[Vec, Vec]],
        D: list[Vec],
        Fz: list[float],
        B_tangential: list[tuple[float, float]],
        weights: list[float],
        ydot_ref: Vec,
        cop_prev: list[tuple[float, float]],
    ) -> None:
        """Fill the cost blocks.

        Per contact k: ``C[k]`` the two columns of C (eq. 6, base frame, s⁻¹), ``D[k]`` (m/s);
        ``Fz[k]`` F_z of eq. 5 (N) and ``B_tangential[k]`` = (B_x, B_y) (N·m), so the
        tangential moment is (−F_z p_y + B_x, F_z p_x + B_y); ``weights[k]`` in [0, 1];
        ``ydot_ref`` eq. 7 (m/s); ``cop_prev[k]`` (m).
        """
        eps = self.eps
        qd0, qd1, qd2 = self.q_slack
        qr0, qr1, qr2 = self.q_ref
        q_mx, q_my = self.q_moment_x, self.q_moment_y
        y0, y1, y2 = qr0, qr1, qr2
        g0, g1, g2 = -qr0 * ydot_ref[0], -qr1 * ydot_ref[1], -qr2 * ydot_ref[2]
        E, G, cp = [], [], []
        for k in range(self.n_contacts):
            wk = weights[k]
            a0, a1, a2 = wk * qd0, wk * qd1, wk * qd2
            u, v = C[k]
            d = D[k]
            y0, y1, y2 = y0 + a0, y1 + a1, y2 + a2
            g0, g1, g2 = g0 + a0 * d[0], g1 + a1 * d[1], g2 + a2 * d[2]
            au = (a0 * u[0], a1 * u[1], a2 * u[2])
            av = (a0 * v[0], a1 * v[1], a2 * v[2])
            E.append((au, av))
            wf2 = wk * Fz[k] * Fz[k]
            G.append(
                (
                    au[0] * u[0] + au[1] * u[1] + au[2] * u[2] + wf2 * q_my + eps,
                    au[0] * v[0] + au[1] * v[1] + au[2] * v[2],
                    av[0] * v[0] + av[1] * v[1] + av[2] * v[2] + wf2 * q_mx + eps,
                )
            )
            bx, by = B_tangential[k]
            wf = wk * Fz[k]
            cp.append(
                (
                    au[0] * d[0]
                    + au[1] * d[1]
                    + au[2] * d[2]
                    + wf * q_my * by
                    - eps * cop_prev[k][0],
                    av[0] * d[0]
                    + av[1] * d[1]
                    + av[2] * d[2]
                    - wf * q_mx * bx
                    - eps * cop_prev[k][1],
                )
            )
        self.Y = [y0, y1, y2]
        self.cy = [g0, g1, g2]
        self.E, self.G, self.cp = E, G, cp

    def dense(self) -> tuple[np.ndarray, np.ndarray]:
        """(P, c) as piqp takes them: P (n, n) Fortran-ordered, c (n,) — the estimator's
        preallocated buffers, overwritten by the next call."""
        n = self.n
        flat = [0.0] * (n * n)  # P is symmetric: row-major = column-major order
        c = [0.0] * n
        for j in range(3):
            flat[j * n + j] = self.Y[j]
            c[j] = self.cy[j]
        for k in range(self.n_contacts):
            i = 3 + 2 * k
            au, av = self.E[k]
            for j in range(3):
                flat[j * n + i] = flat[i * n + j] = au[j]
                flat[j * n + i + 1] = flat[(i + 1) * n + j] = av[j]
            g00, g01, g11 = self.G[k]
            flat[i * n + i] = g00
            flat[i * n + i + 1] = flat[(i + 1) * n + i] = g01
            flat[(i + 1) * n + i + 1] = g11
            c[i], c[i + 1] = self.cp[k]
        self._P_flat[:] = flat
        self._c[:] = c
        return self._P, self._c

    def unconstrained(self) -> list[float]:
        """The minimiser without the boxes (Schur complement on ẏ), as z."""
        S = [[self.Y[0], 0.0, 0.0], [0.0, self.Y[1], 0.0], [0.0, 0.0, self.Y[2]]]
        rhs = [-self.cy[0], -self.cy[1], -self.cy[2]]
        inv = []
        for k in range(self.n_contacts):
            au, av = self.E[k]
            g00, g01, g11 = self.G[k]
            det = g00 * g11 - g01 * g01
            i00, i01, i11 = g11 / det, -g01 / det, g00 / det
            inv.append((i00, i01, i11))
            # E G⁻¹ has rows (m0_j, m1_j) = (au_j i00 + av_j i01, au_j i01 + av_j i11)
            c0, c1 = self.cp[k]
            for j in range(3):
                m0 = au[j] * i00 + av[j] * i01
                m1 = au[j] * i01 + av[j] * i11
                Sj = S[j]
                Sj[0] -= m0 * au[0] + m1 * av[0]
                Sj[1] -= m0 * au[1] + m1 * av[1]
                Sj[2] -= m0 * au[2] + m1 * av[2]
                rhs[j] += m0 * c0 + m1 * c1
        S0, S1, S2 = S
        yd = solve_sym3(
            ((S0[0], S0[1], S0[2]), (S1[0], S1[1], S1[2]), (S2[0], S2[1], S2[2])),
            (rhs[0], rhs[1], rhs[2]),
        )
        z = [yd[0], yd[1], yd[2]]
        for k in range(self.n_contacts):
            au, av = self.E[k]
            i00, i01, i11 = inv[k]
            c0, c1 = self.cp[k]
            r0 = c0 + au[0] * yd[0] + au[1] * yd[1] + au[2] * yd[2]
            r1 = c1 + av[0] * yd[0] + av[1] * yd[1] + av[2] * yd[2]
            z.append(-(i00 * r0 + i01 * r1))
            z.append(-(i01 * r0 + i11 * r1))
        return z

    def _inside(self, z: list[float]) -> bool:
        vm = self.v_max
        if not (abs(z[0]) <= vm and abs(z[1]) <= vm and abs(z[2]) <= vm):
            return False
        for k, (a, b) in enumerate(self.bounds):
            if not (abs(z[3 + 2 * k]) <= a and abs(z[4 + 2 * k]) <= b):
                return False
        return True

    def solve(self) -> list[float]:
        """Solve the QP last filled by :meth:`build`; z as floats. Non-finite data or a
        failed piqp solve: :class:`SolverError`."""
        finite = is_finite(self.Y) and is_finite(self.cy)
        for (au, av), G, cp in zip(self.E, self.G, self.cp, strict=True):
            finite = finite and is_finite((*au, *av, *G, *cp))
        if not finite:
            self._needs_setup = True
            raise SolverError("stage-1 QP: non-finite data (NaN/inf in the measurements?)")
        if self.skip_solver_when_inactive:
            z = self.unconstrained()
            if is_finite(z) and self._inside(z):
                self.used_solver = False
                return z
        self.used_solver = True
        P, c = self.dense()
        return self.solve_dense(P, c, checked_finite=True)

    def solve_dense(
        self, P: np.ndarray, c: np.ndarray, checked_finite: bool = False
    ) -> list[float]:
        """piqp on (P, c) with the CoP boxes. Checks shapes, ordering and (unless the caller
        did) finiteness first: piqp crashes the interpreter on wrong dimensions
        (ARCHITECTURE §10)."""
        n = self.n
        if P.shape != (n, n) or c.shape != (n,) or self.x_l.shape != (n,) or self.x_u.shape != (n,):
            raise SolverError(
                f"stage-1 QP: shapes P {P.shape}, c {c.shape}, bounds {self.x_l.shape} "
                f"do not match n = {n}"
            )
        if not P.flags.f_contiguous:
            raise SolverError("stage-1 QP: P must be Fortran-ordered for piqp")
        if not (checked_finite or (np.isfinite(P).all() and np.isfinite(c).all())):
            self._needs_setup = True
            raise SolverError("stage-1 QP: non-finite data (NaN/inf in the measurements?)")
        s = self.solver
        if self._needs_setup:
            s.setup(P=P, c=c, x_l=self.x_l, x_u=self.x_u)
            self._needs_setup = False
        else:
            s.update(P=P, c=c)
        status = s.solve()
        if status != piqp.PIQP_SOLVED:
            self._needs_setup = True
            raise SolverError(f"stage-1 QP: piqp returned {status}")
        z: list[float] = s.result.x.tolist()
        return z
