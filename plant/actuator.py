"""Actuator physics of a COMAN-like series-elastic joint, integrated at the physics rate.

One joint is a voltage-driven brushless motor (treated as an equivalent DC motor), a harmonic
drive of ratio ``N`` and a series spring to the link (ARCHITECTURE.md §6, paper Fig. 1).
All angles are OUTPUT side (after the harmonic drive): ``θ`` is the motor angle divided by ``N``
(rad), ``q`` the link angle after the spring (rad). Units: V, A, Ω, H, N·m, rad, rad/s, kg m².

Model (richer than the controller's, on purpose):

* PWM voltage, saturated: ``v = clip(v_cmd, -V_supply, +V_supply)``.
* Armature, with inductance and back-EMF (motor side constants ``k_e``, ``k_t``)::

      L di/dt = v - R_m i - k_e N θ̇

  With ``θ̇`` frozen over one substep this is linear with time constant ``L/R_m`` (0.25 ms for
  the defaults, stiff against the 0.5 ms step), so it is integrated EXACTLY::

      i_ss = (v - k_e N θ̇) / R_m,   a = R_m dt / L
      i(t+dt) = i_ss + (i(t) - i_ss) e^{-a}
      ī = i_ss + (i(t) - i_ss) (1 - e^{-a}) / a     (mean over the substep, for the impulse)

  and then clamped at ``±I_limit`` (the driver's current limit).
* Motor torque, output side: ``τ_mot = k_t N i``.
* Rotor (rotor + wave generator inertia ``J_m`` reflected: ``J_m N²``)::

      J_m N² θ̈ = τ_mot - τ_fric(θ̇) - τ_s
      τ_fric(θ̇) = (τ_co + τ_st e^{-(θ̇/v_s)²}) tanh(θ̇/ε) + τ_v θ̇

  ``τ_st`` is the optional Stribeck (static) excess, ``ε`` a numerical smoothing of sign().
* Series spring (into MuJoCo as the link joint's applied torque)::

      τ_s = k_s (θ - q) + d_s (θ̇ - q̇)

At steady state (no inductance, no spring dynamics) this reduces to the paper's eq. 1, the
model the controller identifies and inverts::

      (v - k_e N θ̇) / R_m · k_t N = τ_fric + J_m N² θ̈ + τ = τ_mot,
      τ_fric = τ_co sign(θ̇) + τ_v θ̇.

Integration of one substep (called after MuJoCo has stepped the link with the same ``τ_s``):
current exact as above with ``θ̇`` frozen; the spring torque ``τ_s`` of the start of the
substep acts on the rotor (the very torque the link received: action = reaction, and together
with MuJoCo's semi-implicit Euler a symplectic step of the spring, stable while
``ω dt < 2`` with ``ω² = k_s (1/J_m N² + 1/I_link)``); friction is IMPLICIT (backward Euler on
``θ̇``) because ``tanh(θ̇/ε)`` is a damper of ``τ_co/ε`` = 800 N·m·s/rad near rest, far beyond
the explicit limit. The implicit equation ``A w + dt φ(w) = B`` (``φ`` the Coulomb/Stribeck
part, ``A = J_m N² + dt τ_v``) is solved by bracketed Newton: its root has the sign of ``B``
and lies in ``[(|B| - dt τ_max)/A, |B|/A]``, a bracket only ``dt τ_max / A`` wide, and Newton
from its lower end converges monotonically for the Coulomb model; a bisection guard covers the
Stribeck term. Then ``θ ← θ + dt θ̇`` (semi-implicit Euler).

Plain Python floats per joint: the physics written out once per joint, the way it reads.

This scalar model is the reference implementation (test oracle) of the physics, run by no
plant: :class:`plant.actuator_array.ActuatorArray` vectorises it (agreeing to ~1e-12,
``tests/plant/test_actuator_array.py``) and :class:`plant.native.NativeActuatorArray`, which
the plant runs for every robot, is bit-identical to the latter.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from plant.config import ActuatorParams

_MAX_NEWTON = 60


class ActuatorModel:
    """The motor + harmonic drive + series spring of ``n`` joints, advanced one substep at a time.

    State per joint (public lists, index = joint): ``theta`` (rad, output side), ``theta_dot``
    (rad/s), ``current`` (A), and the values of the last substep: ``voltage`` (applied, after
    saturation, V), ``friction`` (``τ_fric`` at the new velocity, N·m), ``motor_torque``
    (``k_t N i`` at the new current, N·m).
    """

    def __init__(self, params: Sequence[ActuatorParams], dt_s: float) -> None:
        if not params:
            raise ValueError("ActuatorModel needs the parameters of at least one joint")
        if not dt_s > 0:
            raise ValueError(f"physics step must be positive, got {dt_s} s")
        self.params = tuple(params)
        self.dt_s = float(dt_s)
        self.n_joints = len(self.params)
        self._coeffs = [self._precompute(p, self.dt_s) for p in self.params]
        self.theta = [0.0] * self.n_joints
        self.theta_dot = [0.0] * self.n_joints
        self.current = [0.0] * self.n_joints
        self.voltage = [0.0] * self.n_joints
        self.friction = [0.0] * self.n_joints
        self.motor_torque = [0.0] * self.n_joints

    @staticmethod
    def _precompute(p: ActuatorParams, dt: float) -> tuple[float, ...]:
        n = p.gear_ratio
        if p.inductance_h > 0:
            a = p.resistance_ohm * dt / p.inductance_h
            decay = math.exp(-a)
            mean = -math.expm1(-a) / a  # (1 - e^-a) / a without cancellation
        else:
            decay, mean = 0.0, 0.0  # L = 0 (a → ∞): the current is at i_ss at once
        j_out = p.rotor_inertia_kg_m2 * n * n
        return (
            p.supply_voltage_v,
            p.back_emf_v_s_rad * n,  # k_e N, V·s/rad (output side)
            1.0 / p.resistance_ohm,
            decay,
            mean,
            p.current_limit_a,
            p.torque_constant_nm_a * n,  # k_t N, N·m/A (output side)
            j_out,
            j_out + dt * p.viscous_friction_nm_s_rad,  # A of the implicit velocity equation
            p.coulomb_friction_nm,
            p.stribeck_extra_nm,
            1.0 / p.stribeck_velocity_rad_s,
            1.0 / p.friction_smoothing_rad_s,
            p.viscous_friction_nm_s_rad,
            p.spring_stiffness_nm_rad,
            p.spring_damping_nm_s_rad,
        )

    # ------------------------------------------------------------------ state

    def reset(self, positions_rad: Sequence[float]) -> None:
        """At rest at ``positions_rad`` (output side), no current, spring relaxed if q = θ."""
        if len(positions_rad) != self.n_joints:
            raise ValueError(f"expected {self.n_joints} positions, got {len(positions_rad)}")
        for j in range(self.n_joints):
            self.set_state(j, position_rad=positions_rad[j])

    def set_state(
        self,
        joint: int,
        *,
        position_rad: float,
        velocity_rad_s: float = 0.0,
        current_a: float = 0.0,
    ) -> None:
        """Overwrite one joint's state (tests, initial conditions)."""
        self.theta[joint] = float(position_rad)
        self.theta_dot[joint] = float(velocity_rad_s)
        self.current[joint] = float(current_a)
        self.voltage[joint] = 0.0
        self.friction[joint] = self.friction_torque(joint, self.theta_dot[joint])
        self.motor_torque[joint] = self._coeffs[joint][6] * self.current[joint]

    # ------------------------------------------------------------------ physics

    def spring_torque(self, joint: int, q: float, q_dot: float) -> float:
        """``τ_s = k_s (θ - q) + d_s (θ̇ - q̇)``, N·m, positive pulls the link towards ``θ``."""
        c = self._coeffs[joint]
        return c[14] * (self.theta[joint] - q) + c[15] * (self.theta_dot[joint] - q_dot)

    def friction_torque(self, joint: int, velocity_rad_s: float) -> float:
        """``τ_fric(θ̇)`` of the model, N·m (output side)."""
        c = self._coeffs[joint]
        w = velocity_rad_s
        level = c[9]
        if c[10] > 0.0:
            x = w * c[11]
            level += c[10] * math.exp(-x * x)
        return level * math.tanh(w * c[12]) + c[13] * w

    def substep(self, joint: int, voltage_v: float, spring_torque_nm: float) -> None:
        """Advance joint ``joint`` by one physics step under PWM ``voltage_v`` (finite, V)
        while the spring pulls the rotor back with ``spring_torque_nm`` (the torque the link
        received over the same step)."""
        (
            v_sup,
            ke_n,
            inv_r,
            decay,
            mean,
            i_lim,
            kt_n,
            j_out,
            a_lin,
            t_co,
            t_st,
            inv_vs,
            inv_eps,
            t_v,
            _,
            _,
        ) = self._coeffs[joint]
        dt = self.dt_s
        v = voltage_v
        if v > v_sup:
            v = v_sup
        elif v < -v_sup:
            v = -v_sup
        w0 = self.theta_dot[joint]
        i0 = self.current[joint]

        # armature current, exact over the step with θ̇ frozen, then the driver's limit
        i_ss = (v - ke_n * w0) * inv_r
        i1 = i_ss + (i0 - i_ss) * decay
        i_avg = i_ss + (i0 - i_ss) * mean
        if i1 > i_lim:
            i1 = i_lim
        elif i1 < -i_lim:
            i1 = -i_lim
        if i_avg > i_lim:
            i_avg = i_lim
        elif i_avg < -i_lim:
            i_avg = -i_lim

        # rotor: J (w1 - w0) = dt (τ_mot - τ_s - τ_v w1 - φ(w1)), solved for w1
        b = j_out * w0 + dt * (kt_n * i_avg - spring_torque_nm)
        w1 = self._solve_velocity(b, a_lin, dt, t_co, t_st, inv_vs, inv_eps)

        self.theta[joint] += dt * w1
        self.theta_dot[joint] = w1
        self.current[joint] = i1
        self.voltage[joint] = v
        self.motor_torque[joint] = kt_n * i1
        level = t_co
        if t_st > 0.0:
            x = w1 * inv_vs
            level += t_st * math.exp(-x * x)
        self.friction[joint] = level * math.tanh(w1 * inv_eps) + t_v * w1

    @staticmethod
    def _solve_velocity(
        b: float,
        a: float,
        dt: float,
        t_co: float,
        t_st: float,
        inv_vs: float,
        inv_eps: float,
    ) -> float:
        """Root ``w`` of ``a w + dt (t_co + t_st e^{-(w/v_s)²}) tanh(w/ε) = b``."""
        if b == 0.0:
            return 0.0
        sign = 1.0
        if b < 0.0:
            b, sign = -b, -1.0
        lo = (b - dt * (t_co + t_st)) / a
        if lo < 0.0:
            lo = 0.0
        hi = b / a
        w = lo
        tol = 1e-9 / inv_eps + 1e-15 * hi
        for _ in range(_MAX_NEWTON):
            th = math.tanh(w * inv_eps)
            if t_st > 0.0:
                x = w * inv_vs
                ex = t_st * math.exp(-x * x)
                level = t_co + ex
                dlevel = -2.0 * x * inv_vs * ex
            else:
                level = t_co
                dlevel = 0.0
            h = a * w + dt * level * th - b
            if h == 0.0:
                break
            if h < 0.0:
                lo = w
            else:
                hi = w
            dh = a + dt * (level * (1.0 - th * th) * inv_eps + dlevel * th)
            w_new = w - h / dh if dh > 0.0 else 0.5 * (lo + hi)
            if not lo <= w_new <= hi:
                w_new = 0.5 * (lo + hi)
            if abs(w_new - w) <= tol:
                w = w_new
                break
            w = w_new
        return sign * w
