"""The controller's rigid-body model of the robot: Pinocchio built from the plant's own MJCF.

Conventions (every user of the model relies on them):

* ``q`` is Pinocchio's configuration (nq = 7 + n_a): base position in world (m), base
  orientation quaternion ``(x, y, z, w)``, then the actuated joints in :attr:`joint_names`
  order (rad). ``v`` (nv = 6 + n_a): base linear and angular velocity **in the base frame**
  (m/s, rad/s), then joint velocities (rad/s). Conversions from MuJoCo live in
  :mod:`bus.floating_base` and nowhere else.
* Jacobians and accelerations of frames are given in ``LOCAL_WORLD_ALIGNED``: at the frame's
  origin, axes of the world, rows ``(linear; angular)``.

The MJCF is read once at construction (the runtime hands the path in from the scenario
config); :meth:`update` must be called before any query at a new ``(q, v)``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin

from bus.errors import ConfigError

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class RobotModel:
    """Pinocchio model + data of a floating-base robot, with cached frame ids."""

    def __init__(self, mjcf_path: str | Path) -> None:
        path = Path(mjcf_path)
        if not path.is_file():
            raise ConfigError(f"robot model: MJCF file {path} not found; check robot.mjcf")
        self.model = pin.buildModelFromMJCF(str(path))
        self.data = self.model.createData()
        self.nq, self.nv = self.model.nq, self.model.nv
        self.n_joints = self.nv - 6
        self.joint_names: tuple[str, ...] = tuple(self.model.names)[2:]
        self.total_mass_kg = float(pin.computeTotalMass(self.model))
        self._frame_ids: dict[str, int] = {}
        self.q = pin.neutral(self.model)
        self.v = np.zeros(self.nv)
        self._strictly_lower = np.tril(np.ones((self.nv, self.nv), dtype=bool), -1)
        self._zero_v = np.zeros(self.nv)

    # ------------------------------------------------------------------ lookups

    def frame_id(self, name: str) -> int:
        fid = self._frame_ids.get(name)
        if fid is None:
            if not self.model.existFrame(name):
                known = sorted(f.name for f in self.model.frames)
                raise ConfigError(f"robot model has no frame {name!r}; known frames: {known}")
            fid = self._frame_ids[name] = self.model.getFrameId(name)
        return fid

    def joint_index(self, name: str) -> int:
        """Index of an actuated joint in :attr:`joint_names` (and in ``v[6:]``)."""
        try:
            return self.joint_names.index(name)
        except ValueError:
            raise ConfigError(
                f"robot model has no actuated joint {name!r}; joints: {list(self.joint_names)}"
            ) from None

    def neutral(self, joint_positions_rad: np.ndarray | None = None) -> np.ndarray:
        """A configuration at the origin, upright, with the given joint angles (or zeros)."""
        q = pin.neutral(self.model)
        if joint_positions_rad is not None:
            q[7:] = joint_positions_rad
        return q

    # ------------------------------------------------------------------ kinematics/dynamics

    def update(self, q: np.ndarray, v: np.ndarray, *, dynamics: bool = True) -> None:
        """Kinematics, Jacobians, CoM (and with ``dynamics`` the mass matrix ``M`` and
        ``h = C v + g``) at ``(q, v)``.

        One forward pass over the tree (placements, velocities, the accelerations at v̇ = 0
        that give the drift terms J̇v), then the algorithms that reuse it: joint Jacobians,
        frame placements, CoM position/velocity/drift and its Jacobian. CRBA and RNEA are
        their own passes."""
        m, d = self.model, self.data
        self.q, self.v = np.asarray(q, dtype=float), np.asarray(v, dtype=float)
        pin.forwardKinematics(m, d, self.q, self.v, self._zero_v)
        pin.computeJointJacobians(m, d)  # from the placements of the pass above
        pin.updateFramePlacements(m, d)
        pin.centerOfMass(m, d, pin.KinematicLevel.ACCELERATION, False)
        pin.jacobianCenterOfMass(m, d, False)
        if dynamics:
            pin.crba(m, d, self.q)
            M = d.M  # a view of data.M: crba fills its upper triangle only
            np.copyto(M, M.T, where=self._strictly_lower)
            pin.nonLinearEffects(m, d, self.q, self.v)

    @property
    def mass_matrix(self) -> np.ndarray:
        """``M(q)``, nv × nv, symmetric (after :meth:`update` with ``dynamics``)."""
        return self.data.M

    @property
    def nonlinear_effects(self) -> np.ndarray:
        """``h(q, v) = C(q, v) v + g(q)``, N·m / N (after :meth:`update` with ``dynamics``)."""
        return self.data.nle

    def placement(self, frame: str) -> pin.SE3:
        """World placement of ``frame``."""
        return self.data.oMf[self.frame_id(frame)]

    def position(self, frame: str) -> np.ndarray:
        return self.placement(frame).translation.copy()

    def rotation(self, frame: str) -> np.ndarray:
        return self.placement(frame).rotation.copy()

    def jacobian(self, frame: str) -> np.ndarray:
        """6 × nv frame Jacobian, LOCAL_WORLD_ALIGNED, rows (linear; angular)."""
        return pin.getFrameJacobian(self.model, self.data, self.frame_id(frame), LWA)

    def velocity(self, frame: str) -> np.ndarray:
        """Frame spatial velocity (linear; angular), world axes, m/s and rad/s."""
        return pin.getFrameVelocity(self.model, self.data, self.frame_id(frame), LWA).vector

    def jdot_v(self, frame: str) -> np.ndarray:
        """``J̇ v``: the frame's classical acceleration at zero ``v̇`` (linear; angular), world
        axes, m/s² and rad/s² (the drift term of eq. 13's task rows)."""
        a = pin.getFrameClassicalAcceleration(self.model, self.data, self.frame_id(frame), LWA)
        return a.vector

    @property
    def com(self) -> np.ndarray:
        """Centre of mass in world, m."""
        return self.data.com[0].copy()

    @property
    def com_velocity(self) -> np.ndarray:
        return self.data.vcom[0].copy()

    @property
    def com_jacobian(self) -> np.ndarray:
        """3 × nv CoM Jacobian (world axes)."""
        return self.data.Jcom

    def com_jdot_v(self) -> np.ndarray:
        """``J̇_com v``, m/s² (CoM acceleration at zero ``v̇``)."""
        return self.data.acom[0].copy()
