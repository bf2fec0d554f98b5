"""Motor velocity and acceleration from the motor encoder, shared by the board and the PC."""

from __future__ import annotations

import math

_INFINITIES = (math.inf, -math.inf)


class JointFilter:
    """Motor velocity and acceleration from the motor encoder (output side).

    θ̇: backward difference of the position, then a first-order low-pass at
    ``velocity_filter_hz`` (backward Euler, y += α (x − y), α = dt/(dt + 1/(2π f_c)));
    θ̈: backward difference of the filtered velocity through the same low-pass.
    At low frequency the delays are ``velocity_lag_s = dt/2 + 1/(2π f_c)`` and
    ``accel_lag_s = 2 velocity_lag_s``. Stale samples (same ``t_ns``) and non-finite
    positions are ignored; with ``t_ns`` the step is the real sample interval.
    """

    def __init__(self, velocity_filter_hz: float, dt_s: float) -> None:
        if dt_s <= 0:
            raise ValueError("dt_s must be > 0")
        self.dt_s = dt_s
        self.set_cutoff(velocity_filter_hz)
        self.reset()

    def set_cutoff(self, velocity_filter_hz: float) -> None:
        """Change the low-pass cut-off, keeping the filter's state."""
        if velocity_filter_hz <= 0:
            raise ValueError("velocity_filter_hz must be > 0")
        self.velocity_filter_hz = velocity_filter_hz
        self._tc = 1.0 / (2.0 * math.pi * velocity_filter_hz)
        self._alpha = self.dt_s / (self.dt_s + self._tc)

    def reset(self) -> None:
        self.velocity_rad_s = 0.0
        self.accel_rad_s2 = 0.0
        self._pos: float | None = None
        self._t_ns: int | None = None
        self.samples = 0

    @property
    def velocity_lag_s(self) -> float:
        return 0.5 * self.dt_s + self._tc

    @property
    def accel_lag_s(self) -> float:
        return 2.0 * self.velocity_lag_s

    def update(self, position_rad: float, t_ns: int | None = None) -> tuple[float, float]:
        """Feed one encoder sample; returns (θ̇, θ̈). ``t_ns``: the sample's time, if known."""
        if position_rad != position_rad or position_rad in _INFINITIES:
            return self.velocity_rad_s, self.accel_rad_s2
        if t_ns is not None and t_ns == self._t_ns:
            return self.velocity_rad_s, self.accel_rad_s2
        dt, alpha = self.dt_s, self._alpha
        if t_ns is not None and self._t_ns is not None:
            dt_real = (t_ns - self._t_ns) * 1e-9
            if dt_real <= 0:  # time went backwards: restart from this sample
                self.reset()
            elif abs(dt_real - dt) > 1e-12:
                dt, alpha = dt_real, dt_real / (dt_real + self._tc)
        prev = self._pos
        self._pos, self._t_ns = position_rad, t_ns
        self.samples += 1
        if prev is None:
            return self.velocity_rad_s, self.accel_rad_s2
        v_old = self.velocity_rad_s
        self.velocity_rad_s = v_old + alpha * ((position_rad - prev) / dt - v_old)
        a_raw = (self.velocity_rad_s - v_old) / dt
        self.accel_rad_s2 += alpha * (a_raw - self.accel_rad_s2)
        return self.velocity_rad_s, self.accel_rad_s2
