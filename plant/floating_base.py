"""A floating base's truth and IMU: the plant's views into MuJoCo's data of the free-joint
body, its CoM, the soles, and the IMU site (telemetry, scoring and the IMU's inputs)."""

from __future__ import annotations

import mujoco
import numpy as np

from bus.messages import BodyTruth, ImuReading
from plant.contacts import FloorContacts
from plant.imu import ImuModel
from plant.model_setup import PlantIds, sensor_adr


class FloatingBase:
    """The base body ``base`` (its free joint is the model's first joint, at qpos 0..7)."""

    def __init__(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        base: int,
        ids: PlantIds,
        imu: ImuModel | None,
        imu_period_ns: int,
        contacts: FloorContacts | None,
        foot_names: tuple[str, ...],
    ) -> None:
        self._model, self._data = model, data
        self.imu = imu
        self._imu_period_ns = imu_period_ns
        self.contacts = contacts
        self._foot_names = foot_names
        self._sensordata = data.sensordata
        self._R_base = data.xmat[base].reshape(3, 3)  # a view (no reshape per tick)
        if ids.imu_site is not None:
            R_site = data.site_xmat[ids.imu_site].reshape(3, 3)
            self._R_site_in_base = self._R_base.T @ R_site
            self._imu_adr = (sensor_adr(model, "imu_gyro"), sensor_adr(model, "imu_accel"))
        self._qpos7 = data.qpos[0:7]
        self._qvel6 = data.qvel[0:6]
        self._com = data.subtree_com[base]
        self._com_vel = data.subtree_linvel[base]
        self._sole_pos = tuple(data.site_xpos[s] for s in ids.sole_sites)
        self._sole_mats = tuple(data.site_xmat[s] for s in ids.sole_sites)
        self._quat_buf = np.empty(4)

    def imu_sample(self, t_ns: int) -> ImuReading | None:
        """The IMU's reading at ``t_ns`` when it ticks then (None otherwise, or no IMU)."""
        if self.imu is None or t_ns % self._imu_period_ns:
            return None
        g, a = self._imu_adr
        sd = self._sensordata
        Rsb = self._R_site_in_base
        return self.imu.sample(t_ns, self._R_base, Rsb @ sd[g : g + 3], Rsb @ sd[a : a + 3])

    def truth(
        self, t_ns: int, joint_rows: list[list[float]], push_active: bool, robot: list[float]
    ) -> tuple[BodyTruth, list[float]]:
        """The whole-body truth at ``t_ns`` and the body's trace values (base pose, CoM, the
        contact report, then ``robot``'s values and the CoPs; see :mod:`plant.signals`).
        ``joint_rows``: the per-joint rows of :data:`plant.signals.BASIC_JOINT_SIGNALS`'s
        first seven signals (motor position, velocity, link position, velocity, spring
        torque, current, voltage)."""
        base = self._qpos7.tolist()
        pos, quat = base[0:3], base[3:7]
        lin = self._qvel6[0:3].tolist()
        ang = (self._R_base @ self._qvel6[3:6]).tolist()
        com = self._com.tolist()
        mujoco.mj_subtreeVel(self._model, self._data)
        com_vel = self._com_vel.tolist()
        contacts = self.contacts
        touching, cops, support_n, normals = (
            contacts.read(self._data) if contacts else ((), (), 0.0, ())
        )
        qbuf = self._quat_buf
        sole_quats = []
        for mat in self._sole_mats:
            mujoco.mju_mat2Quat(qbuf, mat)
            sole_quats.append(tuple(qbuf.tolist()))
        rows = joint_rows
        truth = BodyTruth(
            t_ns,
            (pos[0], pos[1], pos[2]),
            (quat[0], quat[1], quat[2], quat[3]),
            (lin[0], lin[1], lin[2]),
            (ang[0], ang[1], ang[2]),
            (com[0], com[1], com[2]),
            (com_vel[0], com_vel[1], com_vel[2]),
            tuple(rows[2]),
            tuple(rows[3]),
            tuple(rows[0]),
            tuple(rows[1]),
            tuple(rows[4]),
            tuple(rows[5]),
            tuple(rows[6]),
            tuple(tuple(p.tolist()) for p in self._sole_pos),  # type: ignore[arg-type]
            tuple(sole_quats),  # type: ignore[arg-type]
            touching,
            cops,
            push_active,
        )
        values = [*pos, *quat, *com]
        if contacts is None:
            return truth, values + robot
        touch_set = set(touching)
        foot_flags = [1.0 if f in touch_set else 0.0 for f in self._foot_names]
        others = len(touching) - int(sum(foot_flags))
        values += [*foot_flags, float(others), support_n, *robot]
        values += [x for cop in cops for x in cop]
        values += normals
        return truth, values
