"""The high-level position PID of the paper's §V.A, with an inverse-dynamics feed-forward."""

from __future__ import annotations

import math

from pc_controller.config import OuterPidConfig
from pc_controller.trajectory import Reference


class PositionPid:
    """τ_ref = I q̈_ref + kp (q_ref − q) + ki ∫(q_ref − q) + kd (q̇_ref − q̇), clamped (N·m).

    Also hands θ̈_ref = q̈_ref to the torque tracker (eq. 2 compensates the rotor with it).
    """

    def __init__(self, cfg: OuterPidConfig, dt_s: float) -> None:
        self.cfg, self.dt_s = cfg, dt_s
        self.integral = 0.0

    def update(self, ref: Reference, position_rad: float, velocity_rad_s: float) -> float:
        c = self.cfg
        if not (math.isfinite(position_rad) and math.isfinite(velocity_rad_s)):
            return 0.0
        e = ref.position_rad - position_rad
        self.integral += c.ki_nm_rad_s * e * self.dt_s
        self.integral = min(max(self.integral, -c.integral_limit_nm), c.integral_limit_nm)
        tau = (
            c.feedforward_inertia_kg_m2 * ref.accel_rad_s2
            + c.kp_nm_rad * e
            + self.integral
            + c.kd_nm_s_rad * (ref.velocity_rad_s - velocity_rad_s)
        )
        return min(max(tau, -c.torque_limit_nm), c.torque_limit_nm)
