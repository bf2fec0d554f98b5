"""Link poses per 3D frame: MuJoCo forward kinematics on a private model, from trace rows.

The sink picks the 3D frames of a chunk of ticks (:func:`frame_rows`), fills one ``qpos``
per frame from trace signals (:class:`QposSource`: the plant's true base pose and link
angles, or an estimator's base pose and the measured angles for the ghost) and runs
``mj_kinematics`` per frame on its own ``MjModel``/``MjData`` (:class:`Kinematics`), never
the plant's. Off the control path: only the trace's recorded values are read.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

FREE = int(mujoco.mjtJoint.mjJNT_FREE)
HINGE = int(mujoco.mjtJoint.mjJNT_HINGE)
SLIDE = int(mujoco.mjtJoint.mjJNT_SLIDE)


def frame_rows(ticks: Sequence[int] | np.ndarray, rate_hz: float, control_hz: float) -> np.ndarray:
    """Indices into ``ticks`` of the frames at ``rate_hz``: tick ``k`` is a frame iff it is 0
    or the first tick at or after a ``1 / rate_hz`` boundary (``floor(k r / f)`` steps up).
    ``rate_hz >= control_hz``: every tick."""
    k = np.asarray(ticks, dtype=np.int64)
    if rate_hz >= control_hz:
        return np.arange(k.size)
    step = np.floor(k * rate_hz / control_hz)
    prev = np.floor((k - 1) * rate_hz / control_hz)
    return np.flatnonzero((k == 0) | (step != prev))


def frame_count(n_ticks: int, rate_hz: float, control_hz: float) -> int:
    """How many frames :func:`frame_rows` picks from ticks ``0 … n_ticks - 1``."""
    if n_ticks <= 0:
        return 0
    if rate_hz >= control_hz:
        return n_ticks
    return int(np.floor((n_ticks - 1) * rate_hz / control_hz)) + 1


@dataclass(frozen=True)
class QposSource:
    """Which trace signal fills each ``qpos`` entry: ``signals[i]`` → ``qpos[index[i]]``;
    entries not named keep the model's ``qpos0``."""

    index: np.ndarray
    signals: tuple[str, ...]

    def qpos(self, qpos0: np.ndarray, values: np.ndarray) -> np.ndarray:
        """``(frames, nq)`` from ``values`` (``(len(signals), frames)``, the signals' rows)."""
        out = np.repeat(qpos0[None, :], values.shape[1], axis=0)
        out[:, self.index] = values.T
        return out


def qpos_source(
    model: mujoco.MjModel, base: Sequence[str], joint_signal: str
) -> tuple[QposSource, list[str]]:
    """The source of a robot's ``qpos``: the free joint (the base, if any) from the seven
    ``base`` signals (x, y, z, qw, qx, qy, qz), each hinge or slide joint ``J`` from
    ``joint_signal.format(joint=J)``. Also returns the joints it could not place (ball joints,
    a second free joint): they stay at ``qpos0``."""
    index: list[int] = []
    signals: list[str] = []
    skipped = []
    free_done = False
    for j in range(model.njnt):
        kind = int(model.jnt_type[j])
        adr = int(model.jnt_qposadr[j])
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) or f"joint{j}"
        if kind == FREE and not free_done:
            index += list(range(adr, adr + 7))
            signals += list(base)
            free_done = True
        elif kind in (HINGE, SLIDE):
            index.append(adr)
            signals.append(joint_signal.format(joint=name))
        else:
            skipped.append(name)
    return QposSource(np.array(index, dtype=np.intp), tuple(signals)), skipped


TRUE_BASE = tuple(f"plant/base/position_{a}_m" for a in "xyz") + tuple(
    f"plant/base/orientation_{a}" for a in "wxyz"
)
"""The plant's true base pose in the trace: position (m), orientation quaternion w, x, y, z."""
TRUE_JOINT = "plant/{joint}/link_position_rad"


def estimated_base(estimator: str) -> tuple[str, ...]:
    """An estimator's base pose in the trace (``pc/est/<name>/...``), as :data:`TRUE_BASE`."""
    pre = f"pc/est/{estimator}"
    return tuple(f"{pre}/base_{a}_m" for a in "xyz") + tuple(f"{pre}/base_q{a}" for a in "wxyz")


MEASURED_JOINT = "pc/{joint}/position_rad"
"""The link angle the PC controller measured (link encoder), as it used it."""


@dataclass
class Frames:
    """Forward kinematics of a run of frames: per frame and body, world position (m),
    orientation (x, y, z, w) and rotation matrix (world ← body); per frame the centre of mass
    of ``com_bodies`` (m); per frame and site, position (m) and rotation matrix."""

    body_pos: np.ndarray  # (frames, nbody, 3)
    body_quat_xyzw: np.ndarray  # (frames, nbody, 4)
    body_mat: np.ndarray  # (frames, nbody, 3, 3)
    com: np.ndarray  # (frames, 3)
    site_pos: np.ndarray  # (frames, nsite, 3)
    site_mat: np.ndarray  # (frames, nsite, 3, 3)


class Kinematics:
    """``mj_kinematics`` on a private ``MjData`` of ``model``, one call per frame."""

    def __init__(self, model: mujoco.MjModel, com_bodies: Sequence[int]) -> None:
        self.model = model
        self.data = mujoco.MjData(model)
        self.com_bodies = np.asarray(com_bodies, dtype=np.intp)
        mass = model.body_mass[self.com_bodies]
        self._mass = mass / mass.sum() if mass.sum() > 0 else mass

    def frames(self, qpos: np.ndarray) -> Frames:
        """Poses at each row of ``qpos`` (``(frames, nq)``)."""
        m, d = self.model, self.data
        n = qpos.shape[0]
        out = Frames(
            np.empty((n, m.nbody, 3)),
            np.empty((n, m.nbody, 4)),
            np.empty((n, m.nbody, 3, 3)),
            np.empty((n, 3)),
            np.empty((n, m.nsite, 3)),
            np.empty((n, m.nsite, 3, 3)),
        )
        kin = mujoco.mj_kinematics
        for i in range(n):
            d.qpos[:] = qpos[i]
            kin(m, d)
            out.body_pos[i] = d.xpos
            out.body_quat_xyzw[i] = d.xquat[:, [1, 2, 3, 0]]
            out.body_mat[i] = d.xmat.reshape(-1, 3, 3)
            out.com[i] = self._mass @ d.xipos[self.com_bodies]
            out.site_pos[i] = d.site_xpos
            out.site_mat[i] = d.site_xmat.reshape(-1, 3, 3)
        return out
