"""Leg chains in the base frame: where each contact centre {c} is relative to the base and
how the joints move it (the x_c^b, R_c^b, ẋ_c^b, ω of eq. 6 and 10).

Forward kinematics runs with the base at the origin (identity orientation, zero twist) on a
private copy of the robot model with the contact-centre frames added, so world-aligned
quantities *are* base-frame quantities and the controller's ``RobotModel.data`` is untouched.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import pinocchio as pin

from bus.errors import ConfigError
from pc_controller.estimation.config import ContactConfig, EstimatorConfig
from pc_controller.estimation.vec import IDENTITY, M3, V3
from pc_controller.robot import RobotModel

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@dataclass(frozen=True)
class ContactGeometry:
    """Constant geometry of one contact (the foot is rigid below its sensor), all in {c},
    as float tuples (:mod:`.vec`).

    ``mass_below_sensor_kg`` and ``com_below_sensor_in_contact_m``: eq. 5's M_sh and x_sh;
    ``sensor_in_contact_m``: eq. 5's x_s; ``rotation_sensor_to_contact``: R_s^c.
    ``cop_bounds_m``: (half length, half width) of the CoP rectangle around {c}.
    """

    name: str
    centre_frame_id: int
    mass_below_sensor_kg: float
    com_below_sensor_in_contact_m: V3
    sensor_in_contact_m: V3
    rotation_sensor_to_contact: M3
    cop_bounds_m: tuple[float, float]


def _v3(a: np.ndarray) -> V3:
    return (float(a[0]), float(a[1]), float(a[2]))


def _m3(A: np.ndarray) -> M3:
    return (_v3(A[0]), _v3(A[1]), _v3(A[2]))


def _geometry(model: pin.Model, c: ContactConfig) -> tuple[pin.Frame, ContactGeometry]:
    for frame in (c.sole_frame, c.sensor_frame, c.body_below_sensor):
        if not model.existFrame(frame):
            raise ConfigError(f"estimator contact {c.name!r}: robot model has no frame {frame!r}")
    sole = model.frames[model.getFrameId(c.sole_frame)]
    sensor = model.frames[model.getFrameId(c.sensor_frame)]
    body = model.frames[model.getFrameId(c.body_below_sensor)]
    joint = sole.parentJoint
    if sensor.parentJoint != joint or body.parentJoint != joint:
        raise ConfigError(
            f"estimator contact {c.name!r}: {c.sole_frame}, {c.sensor_frame} and "
            f"{c.body_below_sensor} must be on one rigid body (the foot under the sensor)"
        )
    if list(model.subtrees[joint]) != [joint]:
        raise ConfigError(
            f"estimator contact {c.name!r}: joints below {c.body_below_sensor} are not "
            "supported (eq. 5 assumes one rigid part under the sensor)"
        )
    joint_to_centre = sole.placement * pin.SE3(np.eye(3), np.asarray(c.centre_in_sole_m))
    centre = pin.Frame(
        f"estimation/{c.name}/centre", joint, joint_to_centre, pin.FrameType.OP_FRAME
    )
    R_jc, p_jc = joint_to_centre.rotation, joint_to_centre.translation
    inertia = model.inertias[joint]
    geometry = ContactGeometry(
        name=c.name,
        centre_frame_id=-1,
        mass_below_sensor_kg=float(inertia.mass),
        com_below_sensor_in_contact_m=_v3(R_jc.T @ (inertia.lever - p_jc)),
        sensor_in_contact_m=_v3(R_jc.T @ (sensor.placement.translation - p_jc)),
        rotation_sensor_to_contact=_m3(R_jc.T @ sensor.placement.rotation),
        cop_bounds_m=(c.half_length_m, c.half_width_m),
    )
    return centre, geometry


class BaseFrameKinematics:
    """Per tick: ``update(q_j, θ̇_j)``; then per contact k (lists of float sequences):

    * ``centre_in_base_m[k]``: x_c^b (m), a float 3-tuple (:mod:`.vec`), as all of these;
    * ``rotation_contact_to_base[k]``: R_c^b;
    * ``centre_velocity_in_base_m_s[k]``: ẋ_c^b, the centre's velocity due to the joints (m/s);
    * ``contact_angular_velocity_in_base_rad_s[k]``: the foot's angular velocity relative to
      the base, base axes (rad/s) — R_c^b ω^c of eq. 6;
    * ``com_in_base_m``: the whole robot's CoM in the base frame (m; in world it is
      x_b + R_b com_in_base_m at any base pose).

    One object can serve several estimators at the same joint state (the PC's kinematic and
    staged ones): :meth:`update` with the same joint arrays as the last call does nothing.
    """

    def __init__(
        self, robot: RobotModel, contacts: tuple[ContactConfig, ...], imu_frame: str
    ) -> None:
        self.model = pin.Model(robot.model)
        geometries = []
        for c in contacts:
            frame, geometry = _geometry(self.model, c)
            fid = self.model.addFrame(frame)
            geometries.append(replace(geometry, centre_frame_id=int(fid)))
        self.geometry: tuple[ContactGeometry, ...] = tuple(geometries)
        if not self.model.existFrame(imu_frame):
            raise ConfigError(f"estimator: robot model has no IMU frame {imu_frame!r}")
        imu = self.model.frames[self.model.getFrameId(imu_frame)]
        if imu.parentJoint != 1:
            raise ConfigError(f"estimator: IMU frame {imu_frame!r} must be on the base body")
        self.imu_in_base_m: V3 = _v3(imu.placement.translation)
        self.data = self.model.createData()
        self.n_joints = self.model.nv - 6
        self._q = pin.neutral(self.model)
        self._v = np.zeros(self.model.nv)
        self._ids = [g.centre_frame_id for g in self.geometry]
        k = len(self.geometry)
        zero: V3 = (0.0, 0.0, 0.0)
        self.centre_in_base_m: list[V3] = [zero] * k
        self.rotation_contact_to_base: list[M3] = [IDENTITY] * k
        self.centre_velocity_in_base_m_s: list[V3] = [zero] * k
        self.contact_angular_velocity_in_base_rad_s: list[V3] = [zero] * k
        self.com_in_base_m = np.zeros(3)
        self.contacts = contacts
        self.imu_frame = imu_frame
        self._key = b""  # the joint state of the last update (see update)

    def update(self, joint_positions_rad: np.ndarray, joint_velocities_rad_s: np.ndarray) -> None:
        """Forward kinematics (and joint-induced velocities) with the base at the origin."""
        # the joint state as bytes: equal bytes give equal results (a cheaper test than
        # np.array_equal, which also says "not equal" for NaN, then recomputes)
        key = joint_positions_rad.tobytes() + joint_velocities_rad_s.tobytes()
        if key == self._key:
            return  # already at this joint state
        self._key = key
        m, d = self.model, self.data
        self._q[7:] = joint_positions_rad
        self._v[6:] = joint_velocities_rad_s
        pin.forwardKinematics(m, d, self._q, self._v)
        self.com_in_base_m = pin.centerOfMass(m, d, pin.KinematicLevel.POSITION, False).copy()
        for k, fid in enumerate(self._ids):
            r0, r1, r2, _ = pin.updateFramePlacement(m, d, fid).homogeneous.tolist()
            self.centre_in_base_m[k] = (r0[3], r1[3], r2[3])
            self.rotation_contact_to_base[k] = (
                (r0[0], r0[1], r0[2]),
                (r1[0], r1[1], r1[2]),
                (r2[0], r2[1], r2[2]),
            )
            t0, t1, t2, t3, t4, t5 = pin.getFrameVelocity(m, d, fid, LWA).vector.tolist()
            self.centre_velocity_in_base_m_s[k] = (t0, t1, t2)
            self.contact_angular_velocity_in_base_rad_s[k] = (t3, t4, t5)


def shared_or_new_kinematics(
    shared: BaseFrameKinematics | None, robot: RobotModel, config: EstimatorConfig
) -> BaseFrameKinematics:
    """``shared`` if it serves ``config``'s contacts and IMU frame, else a new one."""
    if shared is None:
        return BaseFrameKinematics(robot, config.contacts, config.imu_frame)
    if shared.contacts != config.contacts or shared.imu_frame != config.imu_frame:
        raise ConfigError("estimator: the shared leg kinematics has other contacts or IMU frame")
    return shared
