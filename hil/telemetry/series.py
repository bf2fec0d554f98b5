"""The time series of a recording: trace signals under :class:`ScalarLayout`'s paths, plus
what the sink derives from them.

Derived, per estimator with its base pose in the trace: ``estimator/<name>/error/{x_m, y_m,
z_m}`` (estimate − truth, base position, m), ``error/yaw_rad`` (wrapped), ``error/tilt_rad``
(the angle between estimated and true base orientation) and ``error/com_z_m`` (CoM height).
In-process, the PC's wall time per tick: ``timing/pc/{estimators_ms, wbc_ms}`` (``wbc_ms``:
model update, eq. 13 build and solve). Each entity gets a static ``SeriesLines`` name (all in
one static batch).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import rerun as rr

from hil.body_metrics import matrices_from_wxyz, rotation_angles, wrap_angle, yaw_from_wxyz
from hil.telemetry.batch import Columns
from hil.telemetry.layout import ScalarLayout
from hil.telemetry.poses import TRUE_BASE, estimated_base

ESTIMATORS = ("staged", "kinematic")
TIMINGS = ("estimators_ms", "wbc_ms")
NAMES = rr.SeriesLines.descriptor_names()


def error_signals(estimator: str) -> tuple[str, ...]:
    """The trace signals :func:`estimator_errors` reads for ``estimator``."""
    pre = f"pc/est/{estimator}"
    return (*TRUE_BASE, "plant/com/position_z_m", *estimated_base(estimator),
            f"{pre}/yaw_rad", f"{pre}/com_z_m")  # fmt: skip


def estimator_errors(estimator: str, v: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """``error/<name>`` → values (see the module doc), from ``v`` (:func:`error_signals`)."""
    pre = f"pc/est/{estimator}"
    out = {f"{a}_m": v[f"{pre}/base_{a}_m"] - v[f"plant/base/position_{a}_m"] for a in "xyz"}
    q_true = np.stack([v[f"plant/base/orientation_{a}"] for a in "wxyz"], axis=1)
    q_est = np.stack([v[f"{pre}/base_q{a}"] for a in "wxyz"], axis=1)
    out["yaw_rad"] = wrap_angle(v[f"{pre}/yaw_rad"] - yaw_from_wxyz(q_true))
    out["tilt_rad"] = rotation_angles(matrices_from_wxyz(q_est), matrices_from_wxyz(q_true))
    out["com_z_m"] = v[f"{pre}/com_z_m"] - v["plant/com/position_z_m"]
    return out


def series_name(signal: str) -> str:
    """A legend name: the signal without its node and unit-free where short enough."""
    return signal.split("/", 1)[-1]


class SeriesLogger:
    """Sends chunks of trace rows as scalar columns (see the module doc). ``chosen``: the
    trace signals to plot; ``names``: every trace signal (derived series need theirs)."""

    def __init__(self, layout: ScalarLayout, chosen: Sequence[str], names: set[str]) -> None:
        self.layout = layout
        self.chosen = list(chosen)
        self.paths = [layout.path(s) for s in self.chosen]
        self.estimators = [e for e in ESTIMATORS if set(error_signals(e)) <= names]

        self.derived_signals = tuple(
            dict.fromkeys(s for e in self.estimators for s in error_signals(e))
        )

    def log_styles(self, rec: rr.RecordingStream, timings: bool) -> None:
        out = Columns(None)
        for signal, path in zip(self.chosen, self.paths, strict=True):
            out.texts(path, NAMES, [series_name(signal)])
        for e in self.estimators:
            for k in ("x_m", "y_m", "z_m", "yaw_rad", "tilt_rad", "com_z_m"):
                out.texts(f"estimator/{e}/error/{k}", NAMES, [f"{e} {k}"])
        if timings:
            for k in TIMINGS:
                out.texts(f"timing/pc/{k}", NAMES, [f"pc {k}"])
        out.send(rec)

    def add(
        self,
        out: Columns,
        chosen: np.ndarray,
        derived: Mapping[str, np.ndarray],
        timings: Mapping[str, np.ndarray] | None = None,
    ) -> None:
        """One chunk into ``out`` (its rows are the plotted ticks): ``chosen``
        (``(len(self.chosen), rows)``), ``derived`` (each of :attr:`derived_signals`) and
        ``timings`` (the PC's wall times, ms)."""
        out.many_scalars(self.paths, chosen)
        for e in self.estimators:
            for k, vals in estimator_errors(e, derived).items():
                out.scalars(f"estimator/{e}/error/{k}", vals)
        for k, vals in (timings or {}).items():
            out.scalars(f"timing/pc/{k}", vals)
