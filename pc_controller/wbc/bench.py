"""``time_wbc``: build and solve times of eq. 13 on the standing COMAN (for ``hil bench``).

The scenario: both feet flat on the ground with slightly bent knees, the CoM, torso
orientation and both hand-position tasks active, references equal to the current state
(balance), and small seeded random velocities so every cycle is a different problem.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from pc_controller.robot import RobotModel
from pc_controller.wbc.config import QpSolverConfig, WbcConfig
from pc_controller.wbc.controller import OrientationReference, PositionReference, WholeBodyId
from pc_controller.wbc.qp import build_qp
from pc_controller.wbc.solver import QpSolver

DEFAULT_MJCF = Path(__file__).resolve().parents[2] / "plant" / "robots" / "coman" / "coman.xml"

# Standing: hips and ankles pitched by −0.2 rad and knees by +0.4 rad keep the soles flat.
STANDING_JOINTS_RAD = {
    "RHipSag": -0.2, "RKneeSag": 0.4, "RAnkSag": -0.2,
    "LHipSag": -0.2, "LKneeSag": 0.4, "LAnkSag": -0.2,
    "RShSag": 0.2, "LShSag": 0.2, "RElbj": -0.5, "LElbj": -0.5,
}  # fmt: skip


def standing_configuration(robot: RobotModel) -> np.ndarray:
    """q of COMAN standing with its soles at z = 0 (world), upright."""
    joints = np.zeros(robot.n_joints)
    for name, angle in STANDING_JOINTS_RAD.items():
        joints[robot.joint_index(name)] = angle
    q = robot.neutral(joints)
    robot.update(q, np.zeros(robot.nv), dynamics=False)
    q[2] -= 0.5 * (robot.position("l_sole")[2] + robot.position("r_sole")[2])
    return q


def standing_references(robot: RobotModel, config: WbcConfig) -> dict:
    """References equal to the model's current state for every task of ``config``."""
    refs: dict = {}
    for t in config.tasks:
        if t.kind == "com":
            refs[t.name] = PositionReference(robot.com)
            continue
        assert t.frame is not None
        pos = PositionReference(robot.position(t.frame))
        ori = OrientationReference(robot.rotation(t.frame))
        refs[t.name] = {"position": pos, "orientation": ori}.get(t.kind)
        if t.kind == "pose":
            from pc_controller.wbc.controller import PoseReference

            refs[t.name] = PoseReference(pos, ori)
    return refs


def time_wbc(
    n: int = 2000,
    *,
    mjcf_path: str | Path = DEFAULT_MJCF,
    unconstrained_shortcut: bool | None = None,
    seed: int = 0,
) -> dict[str, float]:
    """Median and p99 (ms) of the model update (``update``, not in the build), the task PD laws
    (``task_pd``, eq. 14–16), the eq. 13 arrays (``build_qp``), ``build`` = both, the
    ``solve`` (checks + the shortcut or piqp) and ``build_solve``, and
    ``build_solve_piqp_every_tick`` (the same problem, solved again in the same cycle with
    piqp whatever the shortcut says: a side-by-side figure), over ``n`` cycles after 50
    warm-up cycles. ``unconstrained_shortcut``: override :class:`QpSolverConfig` (None: default)."""
    robot = RobotModel(mjcf_path)
    solver_cfg = QpSolverConfig()
    if unconstrained_shortcut is not None:
        solver_cfg = QpSolverConfig(unconstrained_shortcut=unconstrained_shortcut)
    config = WbcConfig(solver=solver_cfg)
    wbc = WholeBodyId(robot, config)
    # the same problems, solved in the same cycle with piqp every time: a side-by-side ratio
    every_tick = QpSolver(solver_cfg.model_copy(update={"unconstrained_shortcut": False}))
    q = standing_configuration(robot)
    robot.update(q, np.zeros(robot.nv))
    refs = standing_references(robot, config)
    rng = np.random.default_rng(seed)
    upd, pd, qp, bld, slv, tot, tot_piqp, piqp_used = [], [], [], [], [], [], [], 0
    failures = 0
    for i in range(n + 50):
        v = rng.normal(0.0, 0.01, robot.nv)
        t0 = time.perf_counter()
        robot.update(q, v)
        t1 = time.perf_counter()
        acc = wbc.task_accelerations(refs)
        t1b = time.perf_counter()
        problem = build_qp(wbc.layout, acc)
        t2 = time.perf_counter()
        result = wbc.solver.solve(problem)
        t3 = time.perf_counter()
        every_tick.solve(problem)
        t4 = time.perf_counter()
        if i < 50:
            continue
        failures += not result.ok
        piqp_used += result.used_piqp
        upd.append(t1 - t0)
        pd.append(t1b - t1)
        qp.append(t2 - t1b)
        bld.append(t2 - t1)
        slv.append(t3 - t2)
        tot.append(t3 - t1)
        tot_piqp.append(t2 - t1 + t4 - t3)
    out: dict[str, float] = {
        "n": float(n),
        "failures": float(failures),
        "piqp_fraction": piqp_used / n,
    }
    series = (
        ("update", upd),
        ("task_pd", pd),
        ("build_qp", qp),
        ("build", bld),
        ("solve", slv),
        ("build_solve", tot),
        ("build_solve_piqp_every_tick", tot_piqp),
    )
    for name, xs in series:
        arr = np.array(xs) * 1e3
        out[f"{name}_median_ms"] = float(np.median(arr))
        out[f"{name}_p99_ms"] = float(np.percentile(arr, 99))
    return out
