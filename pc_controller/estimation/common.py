"""What both estimators share: input checks, contact anchors, building :class:`BaseEstimate`."""

from __future__ import annotations

import math
import struct

import numpy as np

from bus.errors import ConfigError, HilError
from pc_controller.estimation.chains import BaseFrameKinematics
from pc_controller.estimation.config import EstimatorConfig
from pc_controller.estimation.rotations import matrix_to_quat_xyzw, quat_xyzw_to_matrix
from pc_controller.estimation.types import BaseEstimate, EstimatorInputs
from pc_controller.estimation.vec import IDENTITY, M3, V3, Mat, Vec, add, mm, mv


def check_inputs(inputs: EstimatorInputs, n_joints: int, n_contacts: int) -> None:
    """Shapes and Δt; :class:`HilError` naming the bad field (a caller bug, not noise)."""
    if inputs.joint_positions_rad.shape != (n_joints,):
        raise HilError(
            f"estimator: joint_positions_rad has shape {inputs.joint_positions_rad.shape}, "
            f"expected ({n_joints},)"
        )
    if inputs.joint_velocities_rad_s.shape != (n_joints,):
        raise HilError(
            f"estimator: joint_velocities_rad_s has shape "
            f"{inputs.joint_velocities_rad_s.shape}, expected ({n_joints},)"
        )
    if len(inputs.wrenches) != n_contacts:
        raise HilError(
            f"estimator: {len(inputs.wrenches)} wrenches for {n_contacts} configured contacts"
        )
    if inputs.contact_schedule is not None and len(inputs.contact_schedule) != n_contacts:
        raise HilError(
            f"estimator: contact_schedule has {len(inputs.contact_schedule)} entries for "
            f"{n_contacts} contacts"
        )
    if not inputs.dt_s > 0.0:
        raise HilError(f"estimator: dt_s must be > 0, got {inputs.dt_s}")


def initial_pose(q_initial: np.ndarray, nq: int) -> tuple[V3, M3]:
    """(x_b^i, R_b^i) of a Pinocchio configuration (quaternion xyzw)."""
    q = np.asarray(q_initial, dtype=float)
    if q.shape != (nq,):
        raise ConfigError(f"estimator reset: q has shape {q.shape}, expected ({nq},)")
    n = float(np.linalg.norm(q[3:7]))
    if not abs(n - 1.0) < 1e-6:
        raise ConfigError(f"estimator reset: base quaternion has norm {n}, expected 1")
    return (float(q[0]), float(q[1]), float(q[2])), quat_xyzw_to_matrix(q[3:7].tolist())


class Anchors:
    """The fixed contact-centre frames x_c^i(0), R_c^i(0) (eq. 10; the kinematic estimator's
    fixed feet). Set at reset from the initial pose and again whenever a contact becomes
    active after being disabled (touch-down: the new foothold is taken where the current
    estimate puts it)."""

    def __init__(self, kin: BaseFrameKinematics, x_b: Vec, R_b: Mat) -> None:
        k = len(kin.geometry)
        self.position_in_world_m: list[V3] = [(0.0, 0.0, 0.0)] * k
        self.rotation_contact_to_world: list[M3] = [IDENTITY] * k
        self.active = [True] * k
        for i in range(k):
            self.set(i, kin, x_b, R_b)

    def set(self, i: int, kin: BaseFrameKinematics, x_b: Vec, R_b: Mat) -> None:
        self.position_in_world_m[i] = add(x_b, mv(R_b, kin.centre_in_base_m[i]))
        self.rotation_contact_to_world[i] = mm(R_b, kin.rotation_contact_to_base[i])


def _read_only_array(values: list[float]) -> np.ndarray:
    """A new read-only float64 array of ``values``: the floats packed into bytes and viewed
    (``np.array`` on a list inspects every element's type; this costs a third of that)."""
    return np.frombuffer(struct.pack(f"{len(values)}d", *values))


def make_estimate(
    config: EstimatorConfig,
    kin: BaseFrameKinematics,
    joint_positions_rad: np.ndarray,
    joint_velocities_rad_s: np.ndarray,
    x_b: Vec,
    R_b: Mat,
    ydot_base: Vec,
    omega_base: Vec,
    yaw_rad: float | None,
    weights: list[float],
    normal_forces_n: list[float],
    cops_in_contact: list[tuple[float, float]],
    solver_ok: bool,
) -> BaseEstimate:
    """A fresh :class:`BaseEstimate` (no array in it aliases the estimator's state);
    ``yaw_rad`` None: the ZYX yaw of ``R_b``.

    Its arrays are views of one new read-only buffer, made from one list of floats
    (:func:`_read_only_array`)."""
    qx, qy, qz, qw = matrix_to_quat_xyzw(R_b)
    n_j = joint_positions_rad.shape[0]
    r0, r1, r2 = R_b
    vals: list[float] = [x_b[0], x_b[1], x_b[2], qx, qy, qz, qw]
    vals += joint_positions_rad.tolist()
    vals += (ydot_base[0], ydot_base[1], ydot_base[2], omega_base[0], omega_base[1])
    vals.append(omega_base[2])
    vals += joint_velocities_rad_s.tolist()
    vals += (*r0, *r1, *r2)
    vals += weights
    vals += normal_forces_n
    k = len(cops_in_contact)
    cop_w: list[float] = []
    for i in range(k):
        px, py = cops_in_contact[i]
        vals += (px, py, 0.0)
        p_b = add(kin.centre_in_base_m[i], mv(kin.rotation_contact_to_base[i], (px, py, 0.0)))
        cop_w += add(x_b, mv(R_b, p_b))
    vals += cop_w
    buf = _read_only_array(vals)  # views of it are read-only too
    o_v = 7 + n_j  # offsets of v, R, then the per-contact arrays
    o_r = o_v + 6 + n_j
    o_k = o_r + 9
    return BaseEstimate(
        buf[:o_v],
        buf[o_v:o_r],
        buf[o_r:o_k].reshape(3, 3),
        math.atan2(R_b[1][0], R_b[0][0]) if yaw_rad is None else float(yaw_rad),
        tuple(contact.name for contact in config.contacts),
        buf[o_k : o_k + k],
        buf[o_k + k : o_k + 2 * k],
        buf[o_k + 2 * k : o_k + 5 * k].reshape(k, 3),
        buf[o_k + 5 * k : o_k + 8 * k].reshape(k, 3),
        solver_ok,
    )
