"""Single-joint reference trajectories with analytic derivatives."""

from __future__ import annotations

import math

from bus.messages import JointReference as Reference
from pc_controller.config import TrajectoryConfig

__all__ = ["Reference", "reference"]


def _fade(t: float, fade_s: float) -> tuple[float, float, float]:
    """Smooth amplitude envelope 0→1 over ``fade_s`` (quintic smoothstep) and derivatives."""
    if fade_s <= 0 or t >= fade_s:
        return 1.0, 0.0, 0.0
    if t <= 0:
        return 0.0, 0.0, 0.0
    s = t / fade_s
    e = s**3 * (10 - 15 * s + 6 * s * s)
    de = 30 * s * s * (1 - s) ** 2 / fade_s
    dde = 60 * s * (1 - s) * (1 - 2 * s) / fade_s**2
    return e, de, dde


def _smoothstep(s: float) -> tuple[float, float, float]:
    """Quintic 0→1 on s in [0, 1] with first and second derivative in s."""
    s = min(max(s, 0.0), 1.0)
    return (
        s**3 * (10 - 15 * s + 6 * s * s),
        30 * s * s * (1 - s) ** 2,
        60 * s * (1 - s) * (1 - 2 * s),
    )


def reference(cfg: TrajectoryConfig, t_s: float) -> Reference:
    """The reference of ``cfg`` at time ``t_s`` (seconds since the run started)."""
    tt = t_s - cfg.start_s
    if tt < 0:
        return Reference(position_rad=cfg.offset if cfg.kind != "torque_sine" else 0.0)
    if cfg.kind == "hold":
        return Reference(position_rad=cfg.offset)
    e, de, dde = _fade(tt, cfg.fade_in_s)
    if cfg.kind in ("sine", "torque_sine"):
        w = 2 * math.pi * cfg.frequency_hz
        a = cfg.amplitude
        s, c = math.sin(w * tt), math.cos(w * tt)
        x, dx, ddx = a * s, a * w * c, -a * w * w * s
    else:  # trapezoid between -A and +A
        a, ramp, hold = cfg.amplitude, cfg.ramp_s, cfg.hold_s
        period = 2 * (ramp + hold)
        ph = tt % period
        if ph < ramp:
            p, dp, ddp = _smoothstep(ph / ramp)
            x, dx, ddx = -a + 2 * a * p, 2 * a * dp / ramp, 2 * a * ddp / ramp**2
        elif ph < ramp + hold:
            x, dx, ddx = a, 0.0, 0.0
        elif ph < 2 * ramp + hold:
            p, dp, ddp = _smoothstep((ph - ramp - hold) / ramp)
            x, dx, ddx = a - 2 * a * p, -2 * a * dp / ramp, -2 * a * ddp / ramp**2
        else:
            x, dx, ddx = -a, 0.0, 0.0
    # envelope: y = e x, y' = e' x + e x', y'' = e'' x + 2 e' x' + e x''
    y, dy, ddy = e * x, de * x + e * dx, dde * x + 2 * de * dx + e * ddx
    if cfg.kind == "torque_sine":
        tau = cfg.offset + y
        acc = 0.0
        if cfg.torque_accel_model == "held_spring":
            acc = ddy / cfg.model_spring_stiffness_nm_rad
        elif cfg.torque_accel_model == "free_link":
            acc = tau / cfg.model_link_inertia_kg_m2 + ddy / cfg.model_spring_stiffness_nm_rad
        return Reference(accel_rad_s2=acc, torque_nm=tau)
    return Reference(cfg.offset + y, dy, ddy)
