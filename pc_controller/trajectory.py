"""Single-joint reference trajectories with analytic derivatives."""

from __future__ import annotations

import math
from typing import Final

from bus.messages import JointReference as Reference
from pc_controller.config import TrajectoryConfig

_Reference: Final = Reference

__all__ = ["Reference", "Trajectory", "reference"]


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


class Trajectory:
    """The reference of one :class:`TrajectoryConfig` over time (its numbers copied once:
    a controller asks every tick, and a config attribute costs a lookup each time)."""

    def __init__(self, cfg: TrajectoryConfig) -> None:
        self.kind = cfg.kind
        self.amplitude = cfg.amplitude
        self.frequency_hz = cfg.frequency_hz
        self.offset = cfg.offset
        self.ramp_s = cfg.ramp_s
        self.hold_s = cfg.hold_s
        self.start_s = cfg.start_s
        self.fade_in_s = cfg.fade_in_s
        self.torque_accel_model = cfg.torque_accel_model
        self.spring_nm_rad = cfg.model_spring_stiffness_nm_rad
        self.link_inertia_kg_m2 = cfg.model_link_inertia_kg_m2

    def at(self, t_s: float) -> Reference:
        """The reference at time ``t_s`` (seconds since the run started)."""
        kind = self.kind
        tt = t_s - self.start_s
        if tt < 0:
            return _Reference(position_rad=self.offset if kind != "torque_sine" else 0.0)
        if kind == "hold":
            return _Reference(position_rad=self.offset)
        e, de, dde = _fade(tt, self.fade_in_s)
        if kind == "sine" or kind == "torque_sine":
            w = 2 * math.pi * self.frequency_hz
            a = self.amplitude
            s, c = math.sin(w * tt), math.cos(w * tt)
            x, dx, ddx = a * s, a * w * c, -a * w * w * s
        else:  # trapezoid between -A and +A
            a, ramp, hold = self.amplitude, self.ramp_s, self.hold_s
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
        if kind == "torque_sine":
            tau = self.offset + y
            acc = 0.0
            if self.torque_accel_model == "held_spring":
                acc = ddy / self.spring_nm_rad
            elif self.torque_accel_model == "free_link":
                acc = tau / self.link_inertia_kg_m2 + ddy / self.spring_nm_rad
            return _Reference(accel_rad_s2=acc, torque_nm=tau)
        return _Reference(self.offset + y, dy, ddy)


def reference(cfg: TrajectoryConfig, t_s: float) -> Reference:
    """The reference of ``cfg`` at time ``t_s`` (seconds since the run started)."""
    return Trajectory(cfg).at(t_s)
