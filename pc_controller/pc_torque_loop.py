"""The joint torque loops run on the PC, behind the PC link (``pc.torque_loop: pc``).

The paper's alternative placement (§II, Fig. 4a "PC"): the whole-body controller's τ_ref and
θ̈_ref do not go to the boards; the PC runs each joint's torque law itself on the STATUS it
receives — τ, θ (through the boards' velocity filter), the voltage the board applied and the
command it applied it for — and sends the voltage as a VOLTAGE command. Everything the law
measures is one link delay old and its voltage acts one link delay later: the cost of the
placement, which ``hil experiment delay-placement`` measures.

The law is the boards' own (:func:`boards.torque_laws.make_torque_law`, the same config and
motor model they invert), one per torque joint. Eq. 2's back-EMF term uses θ̇ predicted over
the voltage's measured age and the filter's lag on θ̈_ref (as the single joint's ``pc_loop``,
``pc_loop_velocity_prediction``): the velocity while the voltage will act.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from boards.config import TorqueLawConfig
from boards.torque_laws import JointFilter, TorqueMeasurement, make_torque_law

Array = npt.NDArray[np.float64]


class PcTorqueLoop:
    """Torque laws for the joints ``active`` (model joint order), one step per PC tick."""

    def __init__(
        self,
        laws: Sequence[TorqueLawConfig],
        active: Sequence[bool],
        voltage_limits_v: Sequence[float],
        dt_s: float,
        predict_velocity: bool = True,
    ) -> None:
        self.index = tuple(i for i, a in enumerate(active) if a)
        self._laws = [make_torque_law(laws[i], dt_s, voltage_limits_v[i]) for i in self.index]
        self._filters = [JointFilter(laws[i].velocity_filter_hz, dt_s) for i in self.index]
        self._limit = np.array([voltage_limits_v[i] for i in self.index])
        self.dt_s = dt_s
        self.predict_velocity = predict_velocity
        self.voltage_v = np.zeros(len(active))

    @property
    def saturations(self) -> int:
        """Law steps that hit the voltage limit so far, over every joint."""
        return sum(law.saturation_count for law in self._laws)

    def step(
        self,
        status_t_ns: npt.NDArray[np.int64],
        motor_position_rad: Array,
        torque_nm: Array,
        voltage_v: Array,
        voltage_age_ticks: npt.NDArray[np.int64],
        tau_ref_nm: Array,
        accel_ref_rad_s2: Array,
    ) -> Array:
        """Every active joint's voltage for this tick (V, clamped), in ``voltage_v`` (the
        other joints' entries stay 0). ``status_t_ns``: the send time of each joint's last
        STATUS (-1: none yet, the law outputs 0 V); ``voltage_age_ticks``: how many PC ticks
        ago the command behind ``voltage_v`` was sent (≥ 1)."""
        out = self.voltage_v
        for k, i in enumerate(self.index):
            t = int(status_t_ns[i])
            if t < 0:
                out[i] = 0.0
                continue
            f = self._filters[k]
            f.update(float(motor_position_rad[i]), t)
            accel = float(accel_ref_rad_s2[i])
            w = f.velocity_rad_s
            age = int(voltage_age_ticks[i])
            w_out = w + accel * (age * self.dt_s + f.velocity_lag_s)
            meas = TorqueMeasurement(
                velocity_rad_s=w,
                accel_rad_s2=f.accel_rad_s2,
                torque_nm=float(torque_nm[i]),
                voltage_prev_v=float(voltage_v[i]),
                voltage_age_steps=age,
                velocity_at_output_rad_s=w_out if self.predict_velocity else None,
            )
            out[i] = self._laws[k].update(float(tau_ref_nm[i]), accel, meas)
        return out
