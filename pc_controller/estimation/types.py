"""Inputs and outputs of the estimators (plain numpy in small frozen msgspec Structs).

Frames: world {i} (z up, g = (0, 0, −9.81) m/s²), base {b} (the ``Waist`` body, Pinocchio's
free-flyer), contact {c} (centre of a sole's contact rectangle), F/T sensor {s}.
"""

from __future__ import annotations

from dataclasses import dataclass

import msgspec
import numpy as np

FloatVector = np.ndarray | tuple[float, ...]
"""A vector as a float64 array or a tuple of floats (as the bus messages carry it)."""


class ImuSample(msgspec.Struct, frozen=True):
    """One IMU sample; its sensor frame is the base frame (as ``bus.messages.ImuReading``).
    Vectors as :data:`FloatVector`.

    * ``orientation_wxyz``: the IMU's fused attitude R_b^i as a unit quaternion (w, x, y, z).
      Roll and pitch are trusted; yaw drifts and is never used as such (only the gyro rate).
    * ``gyro_base_rad_s``: ω^b, base angular velocity in the base frame (rad/s).
    * ``specific_force_base_m_s2``: accelerometer, **specific force** in the base frame,
      a = R_b^iᵀ (ẍ_imu − g): (0, 0, +9.81) for an upright robot at rest.
    * ``age_s``: how old the sample is at this tick (s); the estimators propagate the
      orientation over it with the gyro.
    """

    orientation_wxyz: FloatVector
    gyro_base_rad_s: FloatVector
    specific_force_base_m_s2: FloatVector
    age_s: float = 0.0


class SensorWrench(msgspec.Struct, frozen=True):
    """One 6-axis F/T reading in its sensor frame {s}: the wrench the part **above** the sensor
    (the leg) applies to the part **below** it (the foot), about the sensor origin — MuJoCo's
    ``force``/``torque`` sensor convention. Standing, ``force_sensor_n[2]`` ≈ −(weight share −
    foot weight) < 0. Units N and N·m; vectors as :data:`FloatVector`."""

    force_sensor_n: FloatVector
    torque_sensor_nm: FloatVector


class EstimatorInputs(msgspec.Struct, frozen=True):
    """One tick of measurements.

    * ``joint_positions_rad`` (n_j,), ``joint_velocities_rad_s`` (n_j,): in
      ``RobotModel.joint_names`` order.
    * ``wrenches``: one :class:`SensorWrench` per configured contact, in config order.
    * ``dt_s``: time since the previous tick (s).
    * ``imu``: the new IMU sample, or ``None`` when none arrived this tick (the last one is
      held and propagated).
    * ``contact_schedule``: per contact, the caller's permission in [0, 1] (0: swing, the
      contact is disabled whatever the force); ``None``: all 1.
    """

    joint_positions_rad: np.ndarray
    joint_velocities_rad_s: np.ndarray
    wrenches: tuple[SensorWrench, ...]
    dt_s: float
    imu: ImuSample | None = None
    contact_schedule: tuple[float, ...] | None = None


class ContactEstimate(msgspec.Struct, frozen=True):
    """Per contact: weight in [0, 1] (0 = disabled), normal force of the ground on the sole
    (N, along the sole normal), CoP in {c} (m, z = 0 on the sole) and in world (m)."""

    name: str
    weight: float
    normal_force_n: float
    cop_in_contact_m: np.ndarray
    cop_in_world_m: np.ndarray


class BaseEstimate(msgspec.Struct, frozen=True):
    """The base (``Waist``) state as the Pinocchio ``(q, v)`` the controller takes, with named
    views. Arrays are read-only (copy before modifying).

    ``q`` = (position in world m, quaternion xyzw, joints rad); ``v`` = (linear velocity in
    the base frame m/s, angular velocity in the base frame rad/s, joint rates rad/s) —
    :mod:`pc_controller.robot`'s convention. ``rotation_base_to_world``: R_b^i. ``yaw_rad``:
    the estimator's heading (ZYX yaw; the staged one's state, not wrapped). Per contact k,
    in config order: ``contact_names[k]``, ``contact_weights[k]`` in [0, 1] (0 = disabled),
    ``normal_forces_n[k]`` (the ground's push along the sole normal, N),
    ``cops_in_contact_m[k]`` (CoP in {c}, z = 0, m), ``cops_in_world_m[k]`` (m); the same as
    :class:`ContactEstimate` objects in :attr:`contacts`. ``solver_ok``: False when stage 1's
    QP failed this tick and its fallback was used (always True for the kinematic estimator).
    """

    q: np.ndarray
    v: np.ndarray
    rotation_base_to_world: np.ndarray
    yaw_rad: float
    contact_names: tuple[str, ...]
    contact_weights: np.ndarray
    normal_forces_n: np.ndarray
    cops_in_contact_m: np.ndarray
    cops_in_world_m: np.ndarray
    solver_ok: bool = True

    @property
    def contacts(self) -> tuple[ContactEstimate, ...]:
        return tuple(
            ContactEstimate(
                name,
                float(self.contact_weights[k]),
                float(self.normal_forces_n[k]),
                self.cops_in_contact_m[k],
                self.cops_in_world_m[k],
            )
            for k, name in enumerate(self.contact_names)
        )

    @property
    def position_base_in_world_m(self) -> np.ndarray:
        return self.q[:3]

    @property
    def orientation_base_in_world_xyzw(self) -> np.ndarray:
        return self.q[3:7]

    @property
    def linear_velocity_base_in_base_m_s(self) -> np.ndarray:
        """ẏ of eq. 6–8."""
        return self.v[:3]

    @property
    def angular_velocity_base_in_base_rad_s(self) -> np.ndarray:
        return self.v[3:6]

    @property
    def linear_velocity_base_in_world_m_s(self) -> np.ndarray:
        return self.rotation_base_to_world @ self.v[:3]

    @property
    def angular_velocity_base_in_world_rad_s(self) -> np.ndarray:
        return self.rotation_base_to_world @ self.v[3:6]


@dataclass(slots=True)
class EstimatorCounters:
    """What went wrong, counted since ``reset``."""

    ticks: int = 0
    imu_samples: int = 0
    ticks_without_imu: int = 0
    imu_timeouts: int = 0
    solver_failures: int = 0
    stage2_fallbacks: int = 0
    ticks_without_contact: int = 0
    reanchors: int = 0
