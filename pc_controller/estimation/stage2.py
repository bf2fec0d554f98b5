"""Stage 2 (eq. 9–12): base position x_b^i and yaw increment Δφ_z, in closed form plus Newton.

Every term of eq. 12 is a residual ``x_b + R_z(Δφ) u_k − r_k`` with a diagonal weight w_k:

* each active contact (eq. 10): u_k = R' x_CoP,k^b, r_k = x_c,k^i(0) + R_c,k^i(0) x_CoP,k^c;
* the integration (eq. 11): u_0 = −R'(ẏ Δt + ÿ Δt²/2), r_0 = x_b^i(t − Δt);

plus Q_φ (1 − cos(Δφ_ref − Δφ)). For a fixed Δφ the optimal x_b is the weighted mean
x_b = Σ w_k (r_k − R_z(Δφ) u_k) / Σ w_k — linear in (cos Δφ, sin Δφ), as the paper notes.
Substituted back, with R_z(θ)u = e0 + cos θ e1 + sin θ e2 (e0 = (0, 0, u_z),
e1 = (u_x, u_y, 0), e2 = (−u_y, u_x, 0)) and g, h, m the weighted-centred e0 − r, e1, e2:

    J(θ) = α + 2β cos θ + 2γ sin θ + H cos²θ + M sin²θ + 2K cos θ sin θ + Q_φ (1 − cos(θ_ref − θ))

with β = Σ w g·h, γ = Σ w g·m, H = Σ w h·h, M = Σ w m·m, K = Σ w h·m. The paper sets
dJ/dθ = 0 and takes the root closest to zero; Newton from θ_ref on this scalar function
(exact J′, J″) converges to that root in 2–3 steps for the per-tick Δφ.
"""

from __future__ import annotations

import math

from pc_controller.estimation.vec import V3, Vec


def solve_position_yaw(
    u: list[Vec],
    r: list[Vec],
    w: list[Vec],
    dphi_ref_rad: float,
    q_yaw: float,
    iterations: int,
) -> tuple[V3, float, bool]:
    """Minimise eq. 12. ``u[k]``, ``r[k]`` in m, world axes; ``w[k]`` per-axis weights (m⁻²),
    each axis summing to > 0 over k; ``dphi_ref_rad`` = yaw rate · Δt; ``q_yaw`` (rad⁻²).

    Returns (x_b^i m, Δφ_z rad, converged). Not converged (a non-convex J at the iterate,
    or non-finite data): Δφ = Δφ_ref and x_b from it; the caller counts it.
    """
    # weighted sums: W per axis, Σw(e0 − r), Σw e1, Σw e2 (e1, e2 have no z)
    Wx = Wy = Wz = 0.0
    sgx = sgy = sgz = 0.0
    s1x = s1y = 0.0
    for uk, rk, wk in zip(u, r, w, strict=True):
        wx, wy, wz = wk[0], wk[1], wk[2]
        Wx += wx
        Wy += wy
        Wz += wz
        sgx -= wx * rk[0]
        sgy -= wy * rk[1]
        sgz += wz * (uk[2] - rk[2])
        s1x += wx * uk[0]
        s1y += wy * uk[1]
    s2x = s2y = 0.0
    for uk, wk in zip(u, w, strict=True):
        s2x -= wk[0] * uk[1]
        s2y += wk[1] * uk[0]
    mgx, mgy = sgx / Wx, sgy / Wy
    m1x, m1y, m2x, m2y = s1x / Wx, s1y / Wy, s2x / Wx, s2y / Wy
    beta = gamma = H = M = K = 0.0
    for uk, rk, wk in zip(u, r, w, strict=True):
        wx, wy = wk[0], wk[1]
        gx, gy = -rk[0] - mgx, -rk[1] - mgy
        hx, hy = uk[0] - m1x, uk[1] - m1y
        mx, my = -uk[1] - m2x, uk[0] - m2y
        beta += wx * gx * hx + wy * gy * hy
        gamma += wx * gx * mx + wy * gy * my
        H += wx * hx * hx + wy * hy * hy
        M += wx * mx * mx + wy * my * my
        K += wx * hx * mx + wy * hy * my
    theta = dphi_ref_rad
    ok = math.isfinite(beta + gamma + H + M + K + sgz / Wz)
    if ok:
        for _ in range(iterations):
            c, s = math.cos(theta), math.sin(theta)
            dr = dphi_ref_rad - theta
            d1 = (
                -2.0 * beta * s
                + 2.0 * gamma * c
                + 2.0 * (M - H) * c * s
                + 2.0 * K * (c * c - s * s)
                - q_yaw * math.sin(dr)
            )
            d2 = (
                -2.0 * beta * c
                - 2.0 * gamma * s
                + 2.0 * (M - H) * (c * c - s * s)
                - 8.0 * K * c * s
                + q_yaw * math.cos(dr)
            )
            if not d2 > 0.0:
                ok = False
                theta = dphi_ref_rad
                break
            step = d1 / d2
            theta -= step
            if abs(step) < 1e-13:
                break
    c, s = math.cos(theta), math.sin(theta)
    x_b = (-mgx - c * m1x - s * m2x, -mgy - c * m1y - s * m2y, -sgz / Wz)
    return x_b, theta, ok
