"""Whole-body run metrics from the trace: ground truth against references and estimates.

:func:`body_metrics` reads only the trace (and the controller's timings in ``result.extra``):

* ``fell`` / ``fell_at_s``: the first tick where the true base height is below
  ``scenario.fell_base_height_m``, or where a body other than the feet touches the floor
  (``plant/contact/other_bodies_count`` > 0), or where the true base position is not finite
  (the simulation diverged);
* ``com_rms_error_m``: 3-D RMS of true CoM − ``pc/ref/com``;
* ``torso_rms_error_rad``: RMS of the angle of ``R_ref⁻¹ R_true`` with ``R_true`` the torso
  frame's world rotation by Pinocchio forward kinematics on the TRUE link angles and the TRUE
  base pose (``R_ref`` from ``pc/ref/<torso task>/q*``);
* ``max_foot_slip_m``: per sole frame (same FK), the largest horizontal distance from where
  the sole was when its foot's contact began (``plant/contact/<foot>`` rising) while the
  contact lasts; the maximum over both feet (``foot_slip_m`` per foot);
* ``feet``: per foot, its tilt and how far its true CoP went toward the border of its support
  rectangle (:mod:`hil.foot_metrics`: the precondition of the paper's Fig. 5);
* ``estimators``: per estimator (``staged``, ``kinematic``; ``in_loop`` names the one the
  WBC used) RMS errors against truth of the base position (3-D, m), the base linear
  velocity in world (3-D, m/s; truth by central differences of the true base position: the
  plant logs no base velocity), yaw (rad, wrapped to (−π, π]) and CoM height (m);
* ``wbc_solve_ms`` / ``estimator_ms``: median and p99 of the PC's per-tick wall times
  (``result.extra["pc_timings_ms"]``; every tick, at most the last
  ``pc_controller.whole_body.TIMING_WINDOW_TICKS``; not in the trace hash; None if absent);
* ``qp_failures`` (the PC's counter at the last tick), ``trace_sha256``;
* ``within_bounds``: per bound of ``scenario.bounds`` ``{value, bound, ok}``; ``passed``:
  not fallen and every bound met.

Windows: every RMS and the foot slip skip the first :data:`SKIP_S` s (start-up: the
references latch and the springs settle at the first ticks) and stop at the fall if the
robot fell (what follows a fall is not tracking). If that window is empty (a fall within the
start-up), it is the ticks before the fall (at least the first). ``rms_window_s`` states
the window used. Ticks where a reference or estimate is NaN are left out of that figure.
Every figure is a finite float or None (never NaN), so the output is strict JSON.
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import TYPE_CHECKING, Any

import numpy as np

from bus.errors import HilError
from hil.foot_metrics import foot_figures
from hil.trace import TraceRecorder

if TYPE_CHECKING:
    from hil.config import Scenario
    from hil.runtime.result import RunResult

SKIP_S = 0.1
"""Start-up left out of the RMS figures and the foot slip, s."""

ESTIMATORS = ("staged", "kinematic")
BASE_POS = tuple(f"plant/base/position_{a}_m" for a in "xyz")
BASE_QUAT = tuple(f"plant/base/orientation_{a}" for a in "wxyz")
COM = tuple(f"plant/com/position_{a}_m" for a in "xyz")
OTHER_CONTACTS = "plant/contact/other_bodies_count"


def rms(x: np.ndarray) -> float | None:
    """RMS of a 1-D array or of the row norms of a 2-D one, over the rows without NaN."""
    a = np.asarray(x, dtype=float)
    sq = a * a if a.ndim == 1 else np.sum(a * a, axis=1)
    sq = sq[np.isfinite(sq)]
    return float(np.sqrt(np.mean(sq))) if sq.size else None


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Angles wrapped to (−π, π]."""
    return -((-np.asarray(a, dtype=float) + math.pi) % (2 * math.pi) - math.pi)


def yaw_from_wxyz(q: np.ndarray) -> np.ndarray:
    """Yaw (Z of Z-Y-X Euler angles) of unit quaternions ``q[:, (w, x, y, z)]``."""
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    return np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def matrices_from_wxyz(q: np.ndarray) -> np.ndarray:
    """(n, 3, 3) rotation matrices of quaternions ``q[:, (w, x, y, z)]`` (normalised here)."""
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=1,
    )


def rotation_angles(R_a: np.ndarray, R_b: np.ndarray) -> np.ndarray:
    """Angle (rad, in [0, π]) of ``R_aᵀ R_b`` per row of two (n, 3, 3) stacks."""
    E = np.einsum("nji,njk->nik", R_a, R_b)
    s = 0.5 * np.stack([E[:, 2, 1] - E[:, 1, 2], E[:, 0, 2] - E[:, 2, 0], E[:, 1, 0] - E[:, 0, 1]])
    c = 0.5 * (E[:, 0, 0] + E[:, 1, 1] + E[:, 2, 2] - 1.0)
    return np.arctan2(np.linalg.norm(s, axis=0), c)


def fall(trace: TraceRecorder, fell_base_height_m: float) -> tuple[bool, int | None]:
    """Whether and at which trace row the robot fell (see the module doc)."""
    z = trace.column(BASE_POS[2])
    mask = ~np.isfinite(z) | (np.nan_to_num(z, nan=-np.inf) < fell_base_height_m)
    if OTHER_CONTACTS in trace.names():
        mask |= np.nan_to_num(trace.column(OTHER_CONTACTS)) > 0
    if not mask.any():
        return False, None
    return True, int(np.argmax(mask))


def trace_columns(trace: TraceRecorder, names: tuple[str, ...] | list[str]) -> np.ndarray:
    known = set(trace.names())
    missing = [n for n in names if n not in known]
    if missing:
        raise HilError(f"body metrics: the trace has no signal(s) {missing[:5]} (whole-body run?)")
    return np.column_stack([trace.column(n) for n in names]) if names else np.empty((0, 0))


@lru_cache(maxsize=4)
def _robot(mjcf: str) -> Any:
    from pc_controller.robot import RobotModel

    return RobotModel(mjcf)


def true_frames(
    trace: TraceRecorder, mjcf: str, frames: tuple[str, ...]
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """World (positions (n, 3), rotations (n, 3, 3)) of ``frames`` per trace row, by Pinocchio
    forward kinematics on the true base pose and the true link angles."""
    import pinocchio as pin

    robot = _robot(mjcf)
    joints = [f"plant/{j}/link_position_rad" for j in robot.joint_names]
    qj = trace_columns(trace, joints)
    pos = trace_columns(trace, BASE_POS)
    quat = trace_columns(trace, BASE_QUAT)  # w, x, y, z
    n = len(trace.ticks)
    q = np.empty((n, robot.nq))
    q[:, 0:3] = pos
    q[:, 3:6] = quat[:, 1:4]
    q[:, 6] = quat[:, 0]
    q[:, 7:] = qj
    ids = [robot.frame_id(f) for f in frames]
    out = {f: (np.full((n, 3), np.nan), np.full((n, 3, 3), np.nan)) for f in frames}
    model, data = robot.model, robot.data
    ok = np.all(np.isfinite(q), axis=1)
    for k in np.flatnonzero(ok):
        qk = q[k].copy()
        qk[3:7] /= np.linalg.norm(qk[3:7])
        pin.framesForwardKinematics(model, data, qk)
        for f, fid in zip(frames, ids, strict=True):
            M = data.oMf[fid]
            out[f][0][k] = M.translation
            out[f][1][k] = M.rotation
    return out


def foot_slip(xy: np.ndarray, contact: np.ndarray) -> float:
    """Largest horizontal distance of ``xy`` (n, 2) from its value at the start of each run of
    ``contact`` (n, truthy = touching), over every such run; 0.0 if never in contact."""
    c = np.nan_to_num(contact) > 0.5
    worst = 0.0
    k, n = 0, len(c)
    while k < n:
        if not c[k]:
            k += 1
            continue
        end = k
        while end < n and c[end]:
            end += 1
        seg = xy[k:end]
        d = np.linalg.norm(seg - seg[0], axis=1)
        d = d[np.isfinite(d)]
        if d.size:
            worst = max(worst, float(d.max()))
        k = end
    return worst


def _spread(xs: Any) -> dict[str, float | None] | None:
    a = np.asarray(xs if xs is not None else [], dtype=float)
    a = a[np.isfinite(a)]
    if not a.size:
        return None
    return {"median": float(np.median(a)), "p99": float(np.percentile(a, 99)), "n": int(a.size)}


def _window(t: np.ndarray, fall_row: int | None, skip_s: float) -> tuple[int, int]:
    n = len(t)
    i0 = int(np.searchsorted(t, skip_s - 1e-12))
    i1 = n if fall_row is None else fall_row
    if i1 <= i0:
        i0, i1 = 0, max(1, min(i1, n))
    return i0, i1


def task_name(scenario: Scenario, kind: str, frame: str | None = None) -> str | None:
    for t in scenario.whole_body_pc.wbc.tasks:
        if t.kind == kind and (frame is None or t.frame == frame):
            return t.name
    return None


def _sole_rectangle(scenario: Scenario, sole: str) -> tuple[float, float, float, float]:
    """``(x_min, x_max, y_min, y_max)`` of the WBC's support rectangle of the foot contact on
    ``sole`` (the default rectangle if no foot contact names that frame), m."""
    from pc_controller.wbc.config import SoleRectangle

    r = next(
        (
            c.sole
            for c in scenario.whole_body_pc.wbc.contacts
            if c.kind == "foot" and c.frame == sole
        ),
        SoleRectangle(),
    )
    return (r.x_min_m, r.x_max_m, r.y_min_m, r.y_max_m)


def estimator_errors(
    trace: TraceRecorder, name: str, i0: int, i1: int, truth: dict[str, np.ndarray]
) -> dict[str, float | None]:
    """RMS errors of estimator ``name`` against ``truth`` over trace rows ``[i0, i1)``."""
    p = f"pc/est/{name}/"
    pos = trace_columns(trace, [p + f"base_{a}_m" for a in "xyz"])[i0:i1]
    vel = trace_columns(trace, [p + f"base_v{a}_m_s" for a in "xyz"])[i0:i1]
    yaw = trace.column(p + "yaw_rad")[i0:i1]
    com_z = trace.column(p + "com_z_m")[i0:i1]
    return {
        "base_position_rms_m": rms(pos - truth["pos"][i0:i1]),
        "base_velocity_rms_m_s": rms(vel - truth["vel"][i0:i1]),
        "yaw_rms_rad": rms(wrap_angle(yaw - truth["yaw"][i0:i1])),
        "com_height_rms_m": rms(com_z - truth["com"][i0:i1, 2]),
    }


def body_metrics(
    result: RunResult, scenario: Scenario, *, skip_s: float = SKIP_S
) -> dict[str, Any]:
    """The whole-body figures of a run (see the module doc for each field and the windows)."""
    tr = result.trace
    t = tr.time_s()
    n = len(t)
    if n == 0:
        raise HilError("body metrics: the trace is empty")
    fell, fall_row = fall(tr, scenario.fell_base_height_m)
    i0, i1 = _window(t, fall_row, skip_s)
    w = slice(i0, i1)

    com_true = trace_columns(tr, COM)
    com_task = task_name(scenario, "com") or "com"
    com_ref = trace_columns(tr, [f"pc/ref/{com_task}/{a}_m" for a in "xyz"])
    com_err = rms((com_true - com_ref)[w])

    feet = scenario.plant_config().contacts
    assert feet is not None  # a whole-body robot has an MJCF, and the plant reports its feet
    torso_task = task_name(scenario, "orientation", "torso") or "torso"
    frames = ("torso", *feet.sole_sites)
    fk = true_frames(tr, scenario.mjcf, frames)
    q_ref = trace_columns(tr, [f"pc/ref/{torso_task}/q{a}" for a in "wxyz"])
    ok = np.all(np.isfinite(q_ref), axis=1) & np.all(np.isfinite(fk["torso"][1]), axis=(1, 2))
    ang = np.full(n, np.nan)
    if ok.any():
        ang[ok] = rotation_angles(matrices_from_wxyz(q_ref[ok]), fk["torso"][1][ok])
    torso_err = rms(ang[w])

    slips: dict[str, float] = {}
    feet_figures: dict[str, Any] = {}
    for foot, sole in zip(feet.foot_bodies, feet.sole_sites, strict=True):
        contact = trace_columns(tr, [f"plant/contact/{foot}"])[:, 0]
        slips[foot] = foot_slip(fk[sole][0][w, :2], contact[w])
        cop = trace_columns(tr, [f"plant/contact/{foot}/cop_{a}_m" for a in "xyz"])
        feet_figures[foot] = foot_figures(
            fk[sole][0][w], fk[sole][1][w], cop[w], contact[w], _sole_rectangle(scenario, sole)
        )
    max_slip = max(slips.values()) if slips else 0.0

    pos = trace_columns(tr, BASE_POS)
    dt = tr.period_ns * 1e-9
    vel = np.gradient(pos, dt, axis=0) if n > 1 else np.zeros_like(pos)
    truth = {
        "pos": pos,
        "vel": vel,
        "yaw": yaw_from_wxyz(trace_columns(tr, BASE_QUAT)),
        "com": com_true,
    }
    estimators: dict[str, Any] = {"in_loop": scenario.whole_body_pc.estimator_in_loop}
    for name in ESTIMATORS:
        estimators[name] = estimator_errors(tr, name, i0, i1, truth)

    timings = result.extra.get("pc_timings_ms") or {}
    qp_fail = tr.last("pc/wbc/qp_failures")
    values = {
        "com_rms_error_m": com_err,
        "torso_rms_error_rad": torso_err,
        "max_foot_slip_m": max_slip,
    }
    assert scenario.bounds is not None  # the schema requires them for whole_body
    bounds = scenario.bounds.model_dump()
    within = {
        k: {
            "value": v,
            "bound": bounds[k],
            "ok": v is not None and v <= bounds[k],
        }
        for k, v in values.items()
    }
    return {
        "scenario": scenario.name,
        "fell": fell,
        "fell_at_s": None if fall_row is None else float(t[fall_row]),
        **values,
        "foot_slip_m": slips,
        "feet": feet_figures,
        "estimators": estimators,
        "wbc_solve_ms": _spread(timings.get("wbc_ms")),
        "estimator_ms": _spread(timings.get("estimators_ms")),
        "qp_failures": int(qp_fail) if math.isfinite(qp_fail) else None,
        "trace_sha256": tr.sha256,
        "skip_s": skip_s,
        "rms_window_s": [float(t[i0]), float(t[i1 - 1])],
        "within_bounds": within,
        "passed": (not fell) and all(b["ok"] for b in within.values()),
    }


def body_run_metrics(result: RunResult, scenario: Scenario) -> dict[str, Any]:
    """``metrics.json`` of a whole-body run: :meth:`RunResult.run_info` (runtime, seed, hash,
    ticks, sim_time_s, wall_time_s, rtf), the runtime's ``extra`` figures but the raw PC
    timings, :func:`body_metrics` and the board faults raised."""
    from hil.runtime.result import fault_report, lost_report

    m = result.run_info()
    # the runtime's own figures (e.g. per-node CPU of the multi-process runtime), not the
    # raw per-tick timings (summarised by body_metrics)
    m.update({k: v for k, v in result.extra.items() if k != "pc_timings_ms"})
    m.update(body_metrics(result, scenario))
    m["faults_raised"] = {
        j: f["ever"] for j, f in fault_report(result.trace).items() if f["ever"] or f["final"]
    }
    lost = lost_report(result.trace)
    if lost is not None:
        m["boards_lost"] = lost
    return m


__all__ = ["SKIP_S", "body_metrics", "body_run_metrics", "fall", "foot_slip", "rms"]
