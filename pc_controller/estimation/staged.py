"""The paper's staged estimator (§III): stage 1 (eq. 5–8, :mod:`.stage1`) gives the base
velocity and the CoP of every contact from one small QP; stage 2 (eq. 9–12, :mod:`.stage2`)
the base position and yaw from the CoP chains, the IMU roll/pitch and the gyro's yaw rate.

The feet may tilt or roll: only the CoP point of each contact is assumed not to slide
(eq. 6), and the chain of eq. 10 goes through the CoP, not the foot centre. The IMU's yaw is
never used, only its rate, so its drift and magnetic disturbances do not reach the estimate.

Per tick, fallbacks instead of exceptions: a failed QP → ẏ = ẏ_ref and the wrench CoPs
(clamped), counted in ``counters.solver_failures``; no IMU sample → the last one held and
propagated; IMU lost (older than ``imu_timeout_s``) → ẏ_ref = ẏ(t − Δt), ω and roll/pitch
from the contact chains; no active contact → the position is integrated (eq. 11 alone).
"""

from __future__ import annotations

import math

import numpy as np

from bus.errors import SolverError
from pc_controller.estimation.chains import BaseFrameKinematics, shared_or_new_kinematics
from pc_controller.estimation.common import Anchors, check_inputs, initial_pose, make_estimate
from pc_controller.estimation.config import EstimatorConfig
from pc_controller.estimation.cop import contact_weight, cop_moment_terms
from pc_controller.estimation.imu import ImuTracker
from pc_controller.estimation.rotations import (
    exp_so3,
    roll_pitch_yaw,
    rotation_roll_pitch,
    rotation_z,
    yaw_rate_from_gyro,
)
from pc_controller.estimation.stage1 import VelocityQp
from pc_controller.estimation.stage2 import solve_position_yaw
from pc_controller.estimation.types import BaseEstimate, EstimatorCounters, EstimatorInputs
from pc_controller.estimation.vec import (
    V3,
    Vec,
    add,
    as_v3,
    column,
    cross,
    is_finite,
    mm,
    mtv,
    mv,
)
from pc_controller.robot import RobotModel


class StagedEstimator:
    """``reset(config, q_initial)`` then ``step(inputs)`` every tick."""

    def __init__(self, robot: RobotModel, kinematics: BaseFrameKinematics | None = None) -> None:
        """``kinematics``: leg chains shared with another estimator at the same joint state
        (its contacts and IMU frame must be the configuration's); None: its own."""
        self.robot = robot
        self._shared_kin = kinematics
        self.counters = EstimatorCounters()
        self._ready = False

    def reset(self, config: EstimatorConfig, q_initial: np.ndarray) -> None:
        """Start from the known standing configuration ``q_initial`` (Pinocchio q): x_c^i(0)
        and R_c^i(0) of eq. 10 are taken from it, the state (position, yaw, zero velocity)
        too. Builds the QP; piqp is set up on the first tick, then only updated."""
        self.config = config
        kin = self.kin = shared_or_new_kinematics(self._shared_kin, self.robot, config)
        K = self.n_contacts = len(config.contacts)
        x_b, R_b = initial_pose(q_initial, self.robot.nq)
        kin.update(np.asarray(q_initial)[7:], np.zeros(kin.n_joints))
        self.anchors = Anchors(kin, x_b, R_b)
        self.x_b, self.R_b = x_b, R_b
        self.yaw = roll_pitch_yaw(R_b)[2]
        self.ydot: V3 = (0.0, 0.0, 0.0)
        self.omega: Vec = (0.0, 0.0, 0.0)
        self.cops: list[tuple[float, float]] = [(0.0, 0.0)] * K
        self.imu = ImuTracker(
            config.gravity_m_s2, kin.imu_in_base_m, config.imu_lever_arm, config.imu_timeout_s
        )
        bounds = tuple(g.cop_bounds_m for g in kin.geometry)
        self.qp = VelocityQp(
            bounds,
            config.stage1,
            config.velocity_limit_m_s,
            config.stage1.skip_solver_when_inactive,
        )
        self._q_chain = config.stage2.q_cop_chain
        self._q_int = config.stage2.q_integration
        self._Fz = [0.0] * K
        self._Bt = [(0.0, 0.0)] * K
        self.counters = EstimatorCounters()
        self._ready = True

    def step(self, inputs: EstimatorInputs) -> BaseEstimate:
        """One tick: stage 1 then stage 2 (module docstring)."""
        if not self._ready:
            raise RuntimeError("StagedEstimator.step before reset")
        cfg, kin, anchors, imu, cnt = self.config, self.kin, self.anchors, self.imu, self.counters
        K, dt = self.n_contacts, float(inputs.dt_s)
        check_inputs(inputs, kin.n_joints, K)
        cnt.ticks += 1
        kin.update(inputs.joint_positions_rad, inputs.joint_velocities_rad_s)
        if imu.tick(inputs.imu, dt):
            cnt.imu_samples += 1
        else:
            cnt.ticks_without_imu += 1

        # --- orientation up to yaw (eq. 9's R_{φxφy}) and ω^b
        accel: Vec | None
        omega_now: Vec
        if imu.valid:
            Rrp = imu.rotation_roll_pitch
            roll, pitch = imu.roll_rad, imu.pitch_rad
            omega = imu.gyro_base_rad_s
            omega_now = imu.gyro_now_base_rad_s
            accel = imu.accel_base_m_s2
        else:
            cnt.imu_timeouts += 1
            omega = omega_now = self._omega_from_contacts()
            roll, pitch, _ = roll_pitch_yaw(
                mm(self.R_b, exp_so3((omega[0] * dt, omega[1] * dt, omega[2] * dt)))
            )
            Rrp = rotation_roll_pitch(roll, pitch)
            accel = None

        # --- eq. 5 (gravity in {c} needs roll/pitch only) and eq. 6 per contact; weights
        g = cfg.gravity_m_s2
        g_base = (-g * Rrp[2][0], -g * Rrp[2][1], -g * Rrp[2][2])  # R_{φxφy}ᵀ g
        weights = [0.0] * K
        normals = [0.0] * K
        C: list[tuple[Vec, Vec]] = []
        D: list[Vec] = []
        sched = inputs.contact_schedule
        for i in range(K):
            wr, R_cb = inputs.wrenches[i], kin.rotation_contact_to_base[i]
            F, B = cop_moment_terms(
                kin.geometry[i],
                as_v3(wr.force_sensor_n),
                as_v3(wr.torque_sensor_nm),
                mtv(R_cb, g_base),
            )
            normals[i] = -F[2]
            self._Fz[i] = F[2]
            self._Bt[i] = (B[0], B[1])
            weights[i] = contact_weight(
                normals[i], 1.0 if sched is None else sched[i], cfg.detection
            )
            w_foot = add(kin.contact_angular_velocity_in_base_rad_s[i], omega)
            C.append((cross(w_foot, column(R_cb, 0)), cross(w_foot, column(R_cb, 1))))
            D.append(add(kin.centre_velocity_in_base_m_s[i], cross(omega, kin.centre_in_base_m[i])))
        active = [w > 0.0 for w in weights]

        # --- stage 1: eq. 7 then eq. 8
        yd = self.ydot
        if accel is not None:
            wy = cross(omega, yd)
            ydot_ref: Vec = (
                yd[0] + (accel[0] - wy[0]) * dt,
                yd[1] + (accel[1] - wy[1]) * dt,
                yd[2] + (accel[2] - wy[2]) * dt,
            )
        else:
            ydot_ref = yd
        solver_ok = True
        ydot_new: Vec
        try:
            self.qp.build(C, D, self._Fz, self._Bt, weights, ydot_ref, self.cops)
            z = self.qp.solve()
            ydot_new = (z[0], z[1], z[2])
            self.cops = [(z[3 + 2 * k], z[4 + 2 * k]) for k in range(K)]
        except SolverError:
            cnt.solver_failures += 1
            solver_ok = False
            ydot_new = ydot_ref if is_finite(ydot_ref) else yd
            self._fallback_cops()

        # --- stage 2: eq. 9–12
        R_prime = mm(rotation_z(self.yaw), Rrp)
        u: list[Vec] = []
        r: list[Vec] = []
        w: list[Vec] = []
        qc = self._q_chain
        for i in range(K):
            if active[i] and not anchors.active[i]:
                anchors.set(i, kin, self.x_b, self.R_b)
                cnt.reanchors += 1
            if not active[i]:
                continue
            p = (self.cops[i][0], self.cops[i][1], 0.0)
            u.append(
                mv(R_prime, add(kin.centre_in_base_m[i], mv(kin.rotation_contact_to_base[i], p)))
            )
            r.append(
                add(anchors.position_in_world_m[i], mv(anchors.rotation_contact_to_world[i], p))
            )
            wk = weights[i]
            w.append((wk * qc[0], wk * qc[1], wk * qc[2]))
        anchors.active = active
        if not u:
            cnt.ticks_without_contact += 1
        # eq. 11, ẏ taken at the start of the step so the Δt²/2 term is the consistent one
        h = 0.5 * dt * dt
        if accel is not None:
            step_b = (
                yd[0] * dt + accel[0] * h,
                yd[1] * dt + accel[1] * h,
                yd[2] * dt + accel[2] * h,
            )
        else:
            step_b = (yd[0] * dt, yd[1] * dt, yd[2] * dt)
        s = mv(R_prime, step_b)
        u.append((-s[0], -s[1], -s[2]))
        r.append(self.x_b)
        w.append(self._q_int)
        dphi_ref = yaw_rate_from_gyro(roll, pitch, omega_now) * dt
        x_b, dphi, ok = solve_position_yaw(
            u, r, w, dphi_ref, cfg.stage2.q_yaw_rate, cfg.stage2.newton_iterations
        )
        if is_finite(x_b) and math.isfinite(dphi):
            self.x_b = x_b
            self.yaw += dphi
        else:
            ok = False
        if not ok:
            cnt.stage2_fallbacks += 1
        self.R_b = mm(rotation_z(self.yaw), Rrp)
        if is_finite(ydot_new):
            self.ydot = (ydot_new[0], ydot_new[1], ydot_new[2])
        self.omega = omega
        return make_estimate(
            cfg,
            kin,
            inputs.joint_positions_rad,
            inputs.joint_velocities_rad_s,
            self.x_b,
            self.R_b,
            self.ydot,
            self.omega,
            self.yaw,
            weights,
            normals,
            self.cops,
            solver_ok,
        )

    def _omega_from_contacts(self) -> Vec:
        """Without IMU: the base angular velocity that keeps the active feet's orientation
        fixed (the kinematic estimator's assumption), or the previous ω with no contact."""
        idx = [i for i, a in enumerate(self.anchors.active) if a]
        if not idx:
            return self.omega
        b = self.kin.contact_angular_velocity_in_base_rad_s
        n = float(len(idx))
        return tuple(-sum(b[i][j] for i in idx) / n for j in range(3))  # type: ignore[return-value]

    def _fallback_cops(self) -> None:
        """CoP straight from eq. 5 (clamped to the rectangle) where the force allows it."""
        for i, g in enumerate(self.kin.geometry):
            Fz = self._Fz[i]
            bx, by = self._Bt[i]
            if -Fz > 1e-3 and math.isfinite(bx + by):
                a, b = g.cop_bounds_m
                self.cops[i] = (min(a, max(-a, -by / Fz)), min(b, max(-b, bx / Fz)))
