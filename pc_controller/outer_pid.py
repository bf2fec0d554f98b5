"""The high-level position PID of the paper's §V.A, with an inverse-dynamics feed-forward."""

from __future__ import annotations

import math
from typing import Final

from pc_controller.config import OuterPidConfig
from pc_controller.trajectory import Reference

_isfinite: Final = math.isfinite


class PositionPid:
    """τ_ref = I q̈_ref + kp (q_ref − q) + ki ∫(q_ref − q) + kd (q̇_ref − q̇), clamped (N·m).

    Also hands θ̈_ref = q̈_ref to the torque tracker (eq. 2 compensates the rotor with it).
    """

    def __init__(self, cfg: OuterPidConfig, dt_s: float) -> None:
        self.cfg, self.dt_s = cfg, dt_s
        self.integral = 0.0
        # the gains as plain floats (read every tick; a config attribute costs a lookup)
        self._kp, self._ki, self._kd = cfg.kp_nm_rad, cfg.ki_nm_rad_s, cfg.kd_nm_s_rad
        self._inertia = cfg.feedforward_inertia_kg_m2
        self._i_lim, self._tau_lim = cfg.integral_limit_nm, cfg.torque_limit_nm

    def update(self, ref: Reference, position_rad: float, velocity_rad_s: float) -> float:
        if not (_isfinite(position_rad) and _isfinite(velocity_rad_s)):
            return 0.0
        e = ref.position_rad - position_rad
        i_lim, tau_lim = self._i_lim, self._tau_lim
        self.integral += self._ki * e * self.dt_s
        self.integral = min(max(self.integral, -i_lim), i_lim)
        tau = (
            self._inertia * ref.accel_rad_s2
            + self._kp * e
            + self.integral
            + self._kd * (ref.velocity_rad_s - velocity_rad_s)
        )
        return min(max(tau, -tau_lim), tau_lim)
