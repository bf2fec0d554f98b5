"""The IMU as the staged estimator uses it: samples arrive slower than the ticks (and late), so
the last one is held and its orientation propagated with its gyro; only roll and pitch of
the orientation are used (eq. 5, 9), the yaw only through the gyro rate (eq. 12).

Base acceleration (world acceleration of the base origin, base axes, gravity removed):
a_b = R_b^{iᵀ} ẍ_b = a_imu + R_{φxφy}ᵀ g − ω̇ × r_imu − ω × (ω × r_imu), a_imu the specific
force and r_imu the accelerometer's offset from the base origin (yaw does not change g, eq. 5's
remark). ω̇ is the difference of the last two gyro samples over their spacing (held, like the
sample). Without the ω̇ term a yawing base reads ~ω̇ r_imu of tangential acceleration that is
not the base's: on COMAN (r_imu ≈ 7 cm behind the base origin) 0.2 m/s² at ±0.3 rad, 0.5 Hz,
which eq. 7 integrates into the velocity and stage 2 (with one contact) turns into yaw drift.
"""

from __future__ import annotations

from pc_controller.estimation.rotations import (
    exp_so3,
    quat_wxyz_to_matrix,
    roll_pitch_yaw,
    rotation_roll_pitch,
)
from pc_controller.estimation.types import ImuSample
from pc_controller.estimation.vec import IDENTITY, M3, V3, Vec, as_floats, as_v3, cross, mm


class ImuTracker:
    """Holds and propagates the last IMU sample. After :meth:`tick`: ``valid`` (a sample not
    older than the timeout), ``roll_rad``, ``pitch_rad``, ``rotation_roll_pitch``,
    ``gyro_base_rad_s`` (ω^b), ``angular_accel_base_rad_s2`` (ω̇^b), ``accel_base_m_s2`` (a_b
    above), ``age_s`` (float tuples)."""

    def __init__(
        self, gravity_m_s2: float, imu_in_base_m: Vec, lever_arm: bool, timeout_s: float
    ) -> None:
        self.g = float(gravity_m_s2)
        self.r_imu: V3 | None = as_v3(imu_in_base_m) if lever_arm else None
        self.timeout_s = timeout_s
        self.has_sample = False
        self.valid = False
        self.age_s = float("inf")
        self.rotation: M3 = IDENTITY
        self.roll_rad = self.pitch_rad = 0.0
        self.rotation_roll_pitch: M3 = IDENTITY
        self.gyro_base_rad_s: Vec = (0.0, 0.0, 0.0)
        self.specific_force_base_m_s2: Vec = (0.0, 0.0, 0.0)
        self.accel_base_m_s2: V3 = (0.0, 0.0, 0.0)
        self.angular_accel_base_rad_s2: V3 = (0.0, 0.0, 0.0)
        self.gyro_now_base_rad_s: V3 = (0.0, 0.0, 0.0)
        self._clock_s = 0.0
        self._sample_time_s = float("-inf")

    def tick(self, sample: ImuSample | None, dt_s: float) -> bool:
        """Take this tick's sample (or ``None``); True if a new sample arrived."""
        self._clock_s += dt_s
        if sample is not None:
            self.rotation = quat_wxyz_to_matrix(as_floats(sample.orientation_wxyz))
            w = as_v3(sample.gyro_base_rad_s)
            # ω̇ from this and the previous sample (none across a lost IMU or a first sample)
            t_sample = self._clock_s - float(sample.age_s)
            spacing = t_sample - self._sample_time_s
            if self.has_sample and 0.0 < spacing <= self.timeout_s:
                w0 = self.gyro_base_rad_s
                self.angular_accel_base_rad_s2 = (
                    (w[0] - w0[0]) / spacing,
                    (w[1] - w0[1]) / spacing,
                    (w[2] - w0[2]) / spacing,
                )
            else:
                self.angular_accel_base_rad_s2 = (0.0, 0.0, 0.0)
            self._sample_time_s = t_sample
            self.gyro_base_rad_s = w
            self.specific_force_base_m_s2 = as_v3(sample.specific_force_base_m_s2)
            self.age_s = float(sample.age_s)
            if self.age_s > 0.0:
                a = self.age_s
                self.rotation = mm(self.rotation, exp_so3((w[0] * a, w[1] * a, w[2] * a)))
            self.has_sample = True
        elif self.has_sample:
            wh = self.gyro_base_rad_s
            self.rotation = mm(self.rotation, exp_so3((wh[0] * dt_s, wh[1] * dt_s, wh[2] * dt_s)))
            self.age_s += dt_s
        self.valid = self.has_sample and self.age_s <= self.timeout_s
        # the rate extrapolated from the sample's time to now (first-order hold): a held rate
        # lags by the sample's age (2.5 ms on average at 200 Hz), which integrated is a yaw
        # error of ω̇-proportional size (at ±0.3 rad, 1 Hz: 5 mrad)
        wg, ag, age = self.gyro_base_rad_s, self.angular_accel_base_rad_s2, self.age_s
        if self.valid:
            self.gyro_now_base_rad_s = (
                wg[0] + ag[0] * age,
                wg[1] + ag[1] * age,
                wg[2] + ag[2] * age,
            )
        if self.valid:
            self.roll_rad, self.pitch_rad, _ = roll_pitch_yaw(self.rotation)
            Rrp = self.rotation_roll_pitch = rotation_roll_pitch(self.roll_rad, self.pitch_rad)
            # R_{φxφy}ᵀ g with g = (0, 0, −|g|): −|g| times the last row of R_{φxφy}
            sf, g = self.specific_force_base_m_s2, self.g
            ax, ay, az = sf[0] - g * Rrp[2][0], sf[1] - g * Rrp[2][1], sf[2] - g * Rrp[2][2]
            if self.r_imu is not None:
                wg, r = self.gyro_base_rad_s, self.r_imu
                cx, cy, cz = cross(wg, cross(wg, r))
                tx, ty, tz = cross(self.angular_accel_base_rad_s2, r)
                ax, ay, az = ax - cx - tx, ay - cy - ty, az - cz - tz
            self.accel_base_m_s2 = (ax, ay, az)
        return sample is not None
