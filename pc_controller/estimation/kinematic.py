"""The simple kinematic estimator (the paper's baseline, its reference [5]).

Assumption: the centre frame {c} of every stance foot stays where it was at reset (foot flat,
no slip, no roll); no IMU. Per active contact k the base pose follows by forward kinematics,
T_b^i = T_c,k^i(0) (T_c,k^b)⁻¹; with several contacts the orientations are averaged
(weighted quaternion mean) and the position is the weighted mean of the chains under that
orientation. The base twist (v, ω), base frame, solves J_c v = 0 for the stance feet in the
weighted least-squares sense: for each contact v + ω × x_c,k^b + ẋ_c,k^b = 0 and
ω + ω_c,k^b = 0 (the foot's linear and angular velocity in world vanish).

When a foot tilts or rolls about an edge the assumption is wrong, and so is the estimate:
that is the comparison of the paper's Fig. 3/5. The CoP it reports is eq. 5's, clamped to the
sole, with gravity in {c} from the (assumed) fixed foot orientation.
"""

from __future__ import annotations

import math

import numpy as np

from pc_controller.estimation.chains import BaseFrameKinematics, shared_or_new_kinematics
from pc_controller.estimation.common import Anchors, check_inputs, initial_pose, make_estimate
from pc_controller.estimation.config import EstimatorConfig
from pc_controller.estimation.cop import contact_weight, cop_moment_terms
from pc_controller.estimation.rotations import matrix_to_quat_xyzw, quat_xyzw_to_matrix
from pc_controller.estimation.types import BaseEstimate, EstimatorCounters, EstimatorInputs
from pc_controller.estimation.vec import V3, as_v3, cross, mmt, mtv, mv, solve_sym3, sub
from pc_controller.robot import RobotModel


class KinematicEstimator:
    """``reset(config, q_initial)`` then ``step(inputs)`` every tick."""

    def __init__(self, robot: RobotModel, kinematics: BaseFrameKinematics | None = None) -> None:
        """``kinematics``: leg chains shared with another estimator at the same joint state
        (its contacts and IMU frame must be the configuration's); None: its own."""
        self.robot = robot
        self._shared_kin = kinematics
        self.counters = EstimatorCounters()
        self._ready = False

    def reset(self, config: EstimatorConfig, q_initial: np.ndarray) -> None:
        """Start from the known standing configuration ``q_initial`` (Pinocchio q): the foot
        centre frames are fixed where it puts them."""
        self.config = config
        self.kin = shared_or_new_kinematics(self._shared_kin, self.robot, config)
        self.n_contacts = len(config.contacts)
        x_b, R_b = initial_pose(q_initial, self.robot.nq)
        self.kin.update(np.asarray(q_initial)[7:], np.zeros(self.kin.n_joints))
        self.anchors = Anchors(self.kin, x_b, R_b)
        self.x_b, self.R_b = x_b, R_b
        self.ydot: V3 = (0.0, 0.0, 0.0)
        self.omega: V3 = (0.0, 0.0, 0.0)
        self.g = (0.0, 0.0, -config.gravity_m_s2)
        self.cops = [(0.0, 0.0)] * self.n_contacts
        self.counters = EstimatorCounters()
        self._ready = True

    def step(self, inputs: EstimatorInputs) -> BaseEstimate:
        """One tick: base pose and twist from the stance feet (see the module docstring)."""
        if not self._ready:
            raise RuntimeError("KinematicEstimator.step before reset")
        cfg, kin, anchors = self.config, self.kin, self.anchors
        K = self.n_contacts
        check_inputs(inputs, kin.n_joints, K)
        self.counters.ticks += 1
        kin.update(inputs.joint_positions_rad, inputs.joint_velocities_rad_s)
        weights = [0.0] * K
        normals = [0.0] * K
        sched = inputs.contact_schedule
        for i in range(K):
            wr, geo = inputs.wrenches[i], kin.geometry[i]
            g_c = mtv(anchors.rotation_contact_to_world[i], self.g)
            F, B = cop_moment_terms(geo, as_v3(wr.force_sensor_n), as_v3(wr.torque_sensor_nm), g_c)
            normals[i] = fn = -F[2]
            if fn > 1e-3:
                a, b = geo.cop_bounds_m
                self.cops[i] = (min(a, max(-a, B[1] / fn)), min(b, max(-b, -B[0] / fn)))
            weights[i] = contact_weight(fn, 1.0 if sched is None else sched[i], cfg.detection)
        active = [w > 0.0 for w in weights]
        for i in range(K):
            if active[i] and not anchors.active[i]:
                anchors.set(i, kin, self.x_b, self.R_b)
                self.counters.reanchors += 1
        anchors.active = active
        if not any(active):
            self.counters.ticks_without_contact += 1
            self.ydot = self.omega = (0.0, 0.0, 0.0)
        else:
            idx = [i for i in range(K) if active[i]]
            self._pose(idx, weights)
            self._twist(idx, weights)
        return make_estimate(
            cfg,
            kin,
            inputs.joint_positions_rad,
            inputs.joint_velocities_rad_s,
            self.x_b,
            self.R_b,
            self.ydot,
            self.omega,
            None,
            weights,
            normals,
            self.cops,
            True,
        )

    def _pose(self, idx: list[int], weights: list[float]) -> None:
        kin, anchors = self.kin, self.anchors
        sx = sy = sz = sw = 0.0
        first = None
        for i in idx:
            R_bi = mmt(anchors.rotation_contact_to_world[i], kin.rotation_contact_to_base[i])
            x, y, z, w = matrix_to_quat_xyzw(R_bi)
            if first is None:
                first = (x, y, z, w)
            elif x * first[0] + y * first[1] + z * first[2] + w * first[3] < 0.0:
                x, y, z, w = -x, -y, -z, -w
            wk = weights[i]
            sx, sy, sz, sw = sx + wk * x, sy + wk * y, sz + wk * z, sw + wk * w
        n = math.sqrt(sx * sx + sy * sy + sz * sz + sw * sw)
        R_b = quat_xyzw_to_matrix((sx / n, sy / n, sz / n, sw / n))
        W = px = py = pz = 0.0
        for i in idx:
            wk = weights[i]
            d = sub(anchors.position_in_world_m[i], mv(R_b, kin.centre_in_base_m[i]))
            W += wk
            px, py, pz = px + wk * d[0], py + wk * d[1], pz + wk * d[2]
        self.x_b, self.R_b = (px / W, py / W, pz / W), R_b

    def _twist(self, idx: list[int], weights: list[float]) -> None:
        """Weighted least squares of the stacked contact constraints J_c v = 0 (base frame):
        v = −ā − ω × x̄, then (Σ w S(d)ᵀS(d) + W I) ω = Σ w S(d)ᵀ(a − ā) − Σ w b with
        d = x − x̄, x the centres, a their joint-induced velocities, b the feet's angular
        velocities relative to the base."""
        kin = self.kin
        W = sum(weights[i] for i in idx)
        xm = [0.0, 0.0, 0.0]
        am = [0.0, 0.0, 0.0]
        bs = [0.0, 0.0, 0.0]
        for i in idx:
            wk = weights[i] / W
            x, a = kin.centre_in_base_m[i], kin.centre_velocity_in_base_m_s[i]
            b = kin.contact_angular_velocity_in_base_rad_s[i]
            for j in range(3):
                xm[j] += wk * x[j]
                am[j] += wk * a[j]
                bs[j] -= weights[i] * b[j]
        xm3: V3 = (xm[0], xm[1], xm[2])
        am3: V3 = (am[0], am[1], am[2])
        H = [[W, 0.0, 0.0], [0.0, W, 0.0], [0.0, 0.0, W]]
        for i in idx:
            wk = weights[i]
            dx, dy, dz = sub(kin.centre_in_base_m[i], xm3)
            e = sub(kin.centre_velocity_in_base_m_s[i], am3)
            # S(d)ᵀS(d) = |d|² I − d dᵀ;  S(d)ᵀ e = e × d
            dd = dx * dx + dy * dy + dz * dz
            H[0][0] += wk * (dd - dx * dx)
            H[1][1] += wk * (dd - dy * dy)
            H[2][2] += wk * (dd - dz * dz)
            H[0][1] -= wk * dx * dy
            H[0][2] -= wk * dx * dz
            H[1][2] -= wk * dy * dz
            ed = cross(e, (dx, dy, dz))
            bs[0] += wk * ed[0]
            bs[1] += wk * ed[1]
            bs[2] += wk * ed[2]
        H[1][0], H[2][0], H[2][1] = H[0][1], H[0][2], H[1][2]
        H0, H1, H2 = H
        omega = solve_sym3(
            ((H0[0], H0[1], H0[2]), (H1[0], H1[1], H1[2]), (H2[0], H2[1], H2[2])),
            (bs[0], bs[1], bs[2]),
        )
        wx = cross(omega, (xm[0], xm[1], xm[2]))
        self.omega = omega
        self.ydot = (-am[0] - wx[0], -am[1] - wx[1], -am[2] - wx[2])
