"""The actuator physics of :mod:`plant.actuator`, vectorised with numpy over ``n`` joints.

Same model and same integration as :class:`plant.actuator.ActuatorModel` (read its docstring
for the physics): PWM saturation, exact armature current over the substep with ``θ̇`` frozen
and the driver's current limit, implicit (backward Euler) Coulomb/viscous/Stribeck friction
solved by bracketed Newton, rotor inertia ``J_m N²`` reflected to the output side, series
spring ``τ_s = k_s (θ - q) + d_s (θ̇ - q̇)``, semi-implicit Euler on ``θ``. All angles are
output side (after the harmonic drive). Units: V, A, N·m, rad, rad/s.

Why: the scalar model costs a few µs per joint and substep in plain Python; 23 joints at 2 kHz
need one numpy pass per substep instead (``tests/plant/test_actuator_array.py`` checks that
both agree to ~1e-12 and measures the cost).

The implicit friction equation is solved for every joint at once. Without a Stribeck term
(the COMAN configs) a Newton iteration from a start bracketed by the fixed point of
``w = ε atanh((b - a w)/c)`` converges in 1-2 numpy passes (up to ~6 for a rotor chattering
at the edge of stiction) to the scalar solver's tolerance (``_solve_coulomb``); with one, the
scalar solver's bracketed Newton runs on all joints with converged joints frozen
(``_solve_velocity``, the scalar iterates exactly). Both agree with the scalar model to ~1e-15
in θ, θ̇ and i; the friction torque ``τ_co tanh(θ̇/ε)``, whose slope is ``τ_co/ε`` at rest, to
~1e-10 N·m (the solvers' tolerance on θ̇ times that slope). Voltages are held over a tick:
:meth:`ActuatorArray.hold_voltages` once, then :meth:`ActuatorArray.substep_held` per substep
(:meth:`ActuatorArray.substep` does both).

This numpy class is the reference implementation (the test oracle) of the actuators the
plant runs for every robot, :class:`plant.native.NativeActuatorArray` (``hw_native``, Rust), which
must stay bit-identical to it (``tests/plant/test_native.py``): a change of the physics is
made here first, then in ``native/src/actuator.rs``, operation for operation.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Final

import numpy as np
import numpy.typing as npt

from plant.config import ActuatorParams

_MAX_NEWTON = 60
_R_MAX = 1.0 - 2.0**-53  # largest |b|/c below 1: atanh stays finite (ε·18.7)

Array = npt.NDArray[np.float64]
# ufunc reductions called directly: ndarray.all/.any add a Python-level wrapper (~1 µs)
_all: Final = np.logical_and.reduce
_any: Final = np.logical_or.reduce


class ActuatorArray:
    """Motor + harmonic drive + series spring of ``n`` joints, one numpy pass per substep.

    State (numpy float64 arrays of length ``n``, index = joint): ``theta`` (rad, output side),
    ``theta_dot`` (rad/s), ``current`` (A); values of the last substep: ``voltage`` (applied,
    after saturation, V), ``friction`` (``τ_fric`` at the new velocity, N·m), ``motor_torque``
    (``k_t N i`` at the new current, N·m). Treat them as read-only; use :meth:`set_state`.
    """

    def __init__(self, params: Sequence[ActuatorParams], dt_s: float) -> None:
        if not params:
            raise ValueError("ActuatorArray needs the parameters of at least one joint")
        if not dt_s > 0:
            raise ValueError(f"physics step must be positive, got {dt_s} s")
        self.params = tuple(params)
        self.dt_s = dt = float(dt_s)
        self.n_joints = n = len(self.params)

        def arr(values: Sequence[float]) -> Array:
            return np.array(values, dtype=np.float64)

        ps = self.params
        gear = arr([p.gear_ratio for p in ps])
        r_dt_l = [
            p.resistance_ohm * dt / p.inductance_h if p.inductance_h > 0 else np.inf for p in ps
        ]
        # e^-a and (1 - e^-a)/a per joint, computed like the scalar model (L = 0: both 0)
        self.decay = arr([float(np.exp(-a)) if np.isfinite(a) else 0.0 for a in r_dt_l])
        self.mean = arr([float(-np.expm1(-a) / a) if np.isfinite(a) else 0.0 for a in r_dt_l])
        self.v_supply = arr([p.supply_voltage_v for p in ps])
        self.neg_v_supply = -self.v_supply
        self.ke_n = arr([p.back_emf_v_s_rad * p.gear_ratio for p in ps])
        self.inv_r = arr([1.0 / p.resistance_ohm for p in ps])
        self.i_limit = arr([p.current_limit_a for p in ps])
        self.neg_i_limit = -self.i_limit
        self.kt_n = arr([p.torque_constant_nm_a * p.gear_ratio for p in ps])
        self.j_out = arr([p.rotor_inertia_kg_m2 * p.gear_ratio * p.gear_ratio for p in ps])
        self.a_lin = arr(
            [
                p.rotor_inertia_kg_m2 * p.gear_ratio * p.gear_ratio
                + dt * p.viscous_friction_nm_s_rad
                for p in ps
            ]
        )
        self.t_co = arr([p.coulomb_friction_nm for p in ps])
        self.t_st = arr([p.stribeck_extra_nm for p in ps])
        self.inv_vs = arr([1.0 / p.stribeck_velocity_rad_s for p in ps])
        self.inv_eps = arr([1.0 / p.friction_smoothing_rad_s for p in ps])
        self.t_v = arr([p.viscous_friction_nm_s_rad for p in ps])
        self.k_s = arr([p.spring_stiffness_nm_rad for p in ps])
        self.d_s = arr([p.spring_damping_nm_s_rad for p in ps])
        self.gear_ratio = gear
        self.has_stribeck = bool(np.any(self.t_st > 0.0))
        self._dt_t_max = dt * (self.t_co + self.t_st)
        self._eps = 1.0 / self.inv_eps
        self._tol_abs = 1e-9 / self.inv_eps
        # fast Coulomb-only solver (no Stribeck anywhere): h(w) = a w + c tanh(w/ε) - b with
        # c = dt τ_co; its constants
        dt_t_co = dt * self.t_co
        self._c = dt_t_co
        self._c_inv_eps = dt_t_co * self.inv_eps
        self._a_plus_c_inv_eps = self.a_lin + self._c_inv_eps
        self._inv_a = 1.0 / self.a_lin
        self._inv_c = np.divide(1.0, dt_t_co, out=np.zeros(n), where=dt_t_co > 0.0)
        self._thr = self._tol_abs * self._eps
        self._ke_n_over_r = self.ke_n * self.inv_r
        self._v_over_r = np.zeros(n)  # s² threshold of the fast solver

        self.theta = np.zeros(n)
        self.theta_dot = np.zeros(n)
        self.current = np.zeros(n)
        self.voltage = np.zeros(n)
        # scratch buffers of the hot path (no allocation per substep)
        self._b = [np.empty(n) for _ in range(15)]
        self._m = [np.empty(n, dtype=bool) for _ in range(4)]
        self._fric_tmp = np.empty(n)

    # ------------------------------------------------------------------ state

    def reset(self, positions_rad: Sequence[float] | Array) -> None:
        """At rest at ``positions_rad`` (output side), no current."""
        self.set_state(positions_rad)

    def set_state(
        self,
        positions_rad: Sequence[float] | Array,
        velocities_rad_s: Sequence[float] | Array | None = None,
        currents_a: Sequence[float] | Array | None = None,
    ) -> None:
        """Overwrite every joint's state (initial conditions, tests); velocities and currents
        default to zero."""
        n = self.n_joints
        pos = np.asarray(positions_rad, dtype=np.float64)
        if pos.shape != (n,):
            raise ValueError(f"expected {n} positions, got shape {pos.shape}")
        vel = np.zeros(n) if velocities_rad_s is None else np.asarray(velocities_rad_s, float)
        cur = np.zeros(n) if currents_a is None else np.asarray(currents_a, float)
        if vel.shape != (n,) or cur.shape != (n,):
            raise ValueError(f"expected {n} velocities and currents")
        self.theta[:] = pos
        self.theta_dot[:] = vel
        self.current[:] = cur
        self.voltage[:] = 0.0
        self._v_over_r[:] = 0.0

    @property
    def friction(self) -> Array:
        """``τ_fric`` at the present rotor velocity, N·m per joint (a new array)."""
        return self.friction_torque(self.theta_dot)

    @property
    def motor_torque(self) -> Array:
        """``k_t N i`` at the present current, N·m per joint (a new array)."""
        return self.kt_n * self.current

    # ------------------------------------------------------------------ physics

    def spring_torque(self, q_rad: Array, q_dot_rad_s: Array, out: Array | None = None) -> Array:
        """``τ_s = k_s (θ - q) + d_s (θ̇ - q̇)`` per joint, N·m (positive pulls the link towards
        ``θ``). ``out``: optional array to write into (no allocation)."""
        if out is None:
            out = np.empty(self.n_joints)
        tmp = self._b[9]
        np.subtract(self.theta, q_rad, out=out)
        np.multiply(self.k_s, out, out=out)
        np.subtract(self.theta_dot, q_dot_rad_s, out=tmp)
        np.multiply(self.d_s, tmp, out=tmp)
        np.add(out, tmp, out=out)
        return out

    def friction_torque(self, velocity_rad_s: Array, out: Array | None = None) -> Array:
        """``τ_fric(θ̇)`` per joint, N·m (output side); into ``out`` (not ``velocity_rad_s``)
        if given."""
        w = velocity_rad_s
        if out is None:
            out = np.empty(self.n_joints)
        np.multiply(w, self.inv_eps, out=out)
        np.tanh(out, out=out)
        if self.has_stribeck:
            level = self.t_co + self.t_st * np.exp(-((w * self.inv_vs) ** 2))
            np.multiply(np.where(self.t_st > 0.0, level, self.t_co), out, out=out)
        else:
            np.multiply(self.t_co, out, out=out)
        tmp = self._fric_tmp
        np.multiply(self.t_v, w, out=tmp)
        np.add(out, tmp, out=out)
        return out

    def hold_voltages(self, voltages_v: Array) -> None:
        """Set the PWM voltages (finite, V) that :meth:`substep_held` applies from now on,
        saturated at ±supply (the per-tick part of the work: voltages are held over a tick)."""
        v = self.voltage
        np.minimum(voltages_v, self.v_supply, out=v)
        np.maximum(v, self.neg_v_supply, out=v)
        np.multiply(v, self.inv_r, out=self._v_over_r)

    def substep(self, voltages_v: Array, spring_torque_nm: Array) -> None:
        """Advance every joint by one physics step under PWM ``voltages_v`` (finite, V) while
        the spring pulls each rotor back with ``spring_torque_nm`` (the torque the link received
        over the same step), both arrays of length ``n``."""
        self.hold_voltages(voltages_v)
        self.substep_held(spring_torque_nm)

    def substep_held(self, spring_torque_nm: Array) -> None:
        """:meth:`substep` under the voltages of the last :meth:`hold_voltages`."""
        b0, b1, b2, b3, b4 = self._b[:5]
        dt = self.dt_s
        w0 = self.theta_dot
        i0 = self.current

        # armature current, exact over the step with θ̇ frozen, then the driver's limit
        i_ss = b0  # (v - k_e N θ̇) / R
        np.multiply(self._ke_n_over_r, w0, out=i_ss)
        np.subtract(self._v_over_r, i_ss, out=i_ss)
        di = b1
        np.subtract(i0, i_ss, out=di)
        i_avg = b2
        np.multiply(di, self.mean, out=i_avg)
        np.add(i_ss, i_avg, out=i_avg)
        np.multiply(di, self.decay, out=di)
        i1 = self.current
        np.add(i_ss, di, out=i1)
        np.minimum(i1, self.i_limit, out=i1)
        np.maximum(i1, self.neg_i_limit, out=i1)
        np.minimum(i_avg, self.i_limit, out=i_avg)
        np.maximum(i_avg, self.neg_i_limit, out=i_avg)

        # rotor: J (w1 - w0) = dt (τ_mot - τ_s - τ_v w1 - φ(w1)), solved for w1
        rhs = b3
        np.multiply(self.kt_n, i_avg, out=rhs)
        np.subtract(rhs, spring_torque_nm, out=rhs)
        np.multiply(rhs, dt, out=rhs)
        np.multiply(self.j_out, w0, out=b4)
        np.add(b4, rhs, out=rhs)
        w1 = self._solve_velocity(rhs) if self.has_stribeck else self._solve_coulomb(rhs)

        # θ ← θ + dt θ̇ (semi-implicit), then the outputs of the substep
        np.multiply(w1, dt, out=b4)
        np.add(self.theta, b4, out=self.theta)
        self.theta_dot[:] = w1

    def _solve_coulomb(self, b_signed: Array) -> Array:
        """Root ``w`` of ``a w + c tanh(w/ε) = b`` per joint (``c = dt τ_co``, no Stribeck term),
        to the scalar solver's tolerance, in few numpy passes. Returns a scratch array.

        ``h(w) = a w + c tanh(w/ε) - |b|`` is increasing and concave on ``w >= 0``, its root in
        ``[lo, hi] = [max(0, (|b| - c)/a), |b|/a]`` (the scalar solver's bracket). The root
        without the rotor term, ``w_r = ε atanh(|b|/c)``, lies right of the root and tightens
        ``hi``; ``F(w) = ε atanh((|b| - a w)/c)`` is decreasing with the root as fixed point, so
        ``F(w_r)`` lies left of it and is the start (a few 1e-4 relative off for a stuck
        rotor); a moving rotor (``|b| > c``) starts at ``lo``, its root to rounding. Newton
        steps are clipped to the bracket (from the left of the root they stay left and increase
        monotonically: concavity). Stop once
        every joint's step ``s`` satisfies ``s² / ε <= 1e-9 ε``: ``|h''/2h'| <= 1/ε`` bounds the
        quadratic error after that step by ``1e-9 ε``, the scalar solver's tolerance (which
        adds ``1e-15 hi``).
        """
        (b, lo, hi, w, th, h, dh, s) = self._b[7:15]
        a = self.a_lin
        inv_eps = self.inv_eps
        c = self._c
        np.abs(b_signed, out=b)
        np.subtract(b, c, out=lo)
        np.multiply(lo, self._inv_a, out=lo)
        np.maximum(lo, 0.0, out=lo)
        np.multiply(b, self._inv_a, out=hi)
        # w_r = ε atanh(min(|b|/c, 1 - 2^-53)), right of the root (h(w_r) = a w_r >= 0):
        # a tighter hi; start from w_l = ε atanh((|b| - a w_r)/c), left of it (the map
        # w -> ε atanh((|b| - a w)/c) is decreasing and fixes the root), clipped to [lo, hi]
        np.multiply(b, self._inv_c, out=w)
        np.minimum(w, _R_MAX, out=w)
        np.arctanh(w, out=w)
        np.multiply(w, self._eps, out=w)
        np.maximum(w, lo, out=w)
        np.minimum(hi, w, out=hi)
        np.multiply(a, w, out=th)
        np.subtract(b, th, out=w)
        np.multiply(w, self._inv_c, out=w)
        np.minimum(w, _R_MAX, out=w)
        np.maximum(w, 0.0, out=w)
        np.arctanh(w, out=w)
        np.multiply(w, self._eps, out=w)
        np.minimum(w, hi, out=w)
        np.maximum(w, lo, out=w)
        thr = self._thr
        c_ie = self._c_inv_eps
        a_c_ie = self._a_plus_c_inv_eps
        for _ in range(_MAX_NEWTON):
            np.multiply(w, inv_eps, out=th)
            np.tanh(th, out=th)
            np.multiply(a, w, out=h)
            np.multiply(c, th, out=s)
            np.add(h, s, out=h)
            np.subtract(h, b, out=h)
            np.multiply(th, th, out=dh)
            np.multiply(dh, c_ie, out=dh)
            np.subtract(a_c_ie, dh, out=dh)  # h' = a + (c/ε)(1 - tanh²)
            np.divide(h, dh, out=s)
            np.subtract(w, s, out=s)
            np.minimum(s, hi, out=s)
            np.maximum(s, lo, out=s)
            np.subtract(s, w, out=h)  # h is free now: the step actually taken
            w, s = s, w
            np.multiply(h, h, out=h)
            if _all(h <= thr):
                break
        self._b[10], self._b[14] = w, s  # keep the scratch list consistent after the swap
        np.copysign(w, b_signed, out=w)
        return w

    def _solve_velocity(self, b_signed: Array) -> Array:
        """Root ``w`` of ``a w + dt (t_co + t_st e^{-(w/v_s)²}) tanh(w/ε) = b`` per joint, with
        the iterates of :meth:`plant.actuator.ActuatorModel._solve_velocity`. Returns a new
        array."""
        dt = self.dt_s
        a = self.a_lin
        inv_eps = self.inv_eps
        sign = np.where(b_signed < 0.0, -1.0, 1.0)
        b = np.abs(b_signed)
        lo = (b - self._dt_t_max) / a
        np.maximum(lo, 0.0, out=lo)
        hi = b / a
        w = lo.copy()
        tol = self._tol_abs + 1e-15 * hi
        active = b != 0.0  # b == 0: the root is 0 (w = lo = 0 already)
        th, h, dh, w_new = self._b[5:9]
        neg, bad, tmp = self._m[:3]
        dt_t_co = dt * self.t_co
        dt_t_co_inv_eps = dt_t_co * inv_eps
        stribeck = self.has_stribeck
        for _ in range(_MAX_NEWTON):
            if not _any(active):
                break
            np.multiply(w, inv_eps, out=th)
            np.tanh(th, out=th)
            if stribeck:
                x = w * self.inv_vs
                ex = np.where(self.t_st > 0.0, self.t_st * np.exp(-x * x), 0.0)
                level = self.t_co + ex
                dlevel = -2.0 * x * self.inv_vs * ex
                # h = a w + dt level th - b
                np.multiply(a, w, out=h)
                h += dt * level * th
                h -= b
                dh[:] = a + dt * (level * (1.0 - th * th) * inv_eps + dlevel * th)
            else:
                np.multiply(a, w, out=h)
                np.multiply(dt_t_co, th, out=w_new)
                np.add(h, w_new, out=h)
                np.subtract(h, b, out=h)
                np.multiply(th, th, out=dh)
                np.subtract(1.0, dh, out=dh)
                np.multiply(dh, dt_t_co_inv_eps, out=dh)
                np.add(dh, a, out=dh)
            # joints with h == 0 are at their root: done
            np.not_equal(h, 0.0, out=tmp)
            np.logical_and(active, tmp, out=active)
            # bracket update (only for active joints)
            np.less(h, 0.0, out=neg)
            np.logical_and(neg, active, out=tmp)
            np.copyto(lo, w, where=tmp)
            np.logical_not(neg, out=neg)
            np.logical_and(neg, active, out=tmp)
            np.copyto(hi, w, where=tmp)
            # Newton step, bisection when it leaves the bracket (or dh <= 0)
            np.divide(h, dh, out=w_new)
            np.subtract(w, w_new, out=w_new)
            np.less_equal(dh, 0.0, out=bad)
            np.less(w_new, lo, out=tmp)
            np.logical_or(bad, tmp, out=bad)
            np.greater(w_new, hi, out=tmp)
            np.logical_or(bad, tmp, out=bad)
            if _any(bad):
                np.copyto(w_new, 0.5 * (lo + hi), where=bad)
            # every active joint takes w_new; those whose step was within tol stop
            np.subtract(w_new, w, out=th)  # th is free now: the step w_new - w_old
            np.copyto(w, w_new, where=active)
            np.abs(th, out=th)
            np.greater(th, tol, out=tmp)
            np.logical_and(active, tmp, out=active)
        np.multiply(w, sign, out=w)
        return w
