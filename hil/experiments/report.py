"""``hil report --out DIR [--quick]``: the paper's results reproduced on the emulator, in one
Markdown report (``report.md``), its HTML rendering (``report.html``), the figures beside
them and ``report.json`` (every number the report states).

What runs (each part in its own folder of ``DIR``, its own files as the commands write them):

* ``fig4a/``: the Bode experiment (:mod:`hil.experiments.bode`; PI, FF, FF+P on the board and
  FF+P on the PC behind the link);
* ``fig4bc/``: holding (:mod:`hil.experiments.holding`);
* ``push/``: the push search (:mod:`hil.experiments.push`), front and side; stance is then
  pushed at :data:`PUSH_FRACTIONS` of each direction's largest survived impulse, with the
  estimators' figures, for Fig. 5;
* the whole-body runs (:mod:`hil.experiments.report_runs`, cached in ``cache/``): every
  scenario of ``configs/scenarios/`` (Fig. 6's table, Fig. 4d ``genuflect``, Fig. 4e
  ``yaw_1hz``, the timings), ``yaw_0p5hz`` with the kinematic estimator in the loop and with
  added joint damping (Fig. 4f), and those pushes (Fig. 5);
* ``identification/``: ``hil identify --robot coman`` (every joint; ``--quick``: one joint
  per limb, :data:`QUICK_JOINTS`).

The as-built robot is each scenario file's (seed 1); the controllers know the nominal one.
The verdicts are decided in :mod:`hil.experiments.report_text` from these measured numbers.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from hil.config import CONFIG_DIR, load_scenario
from hil.experiments import push as push_exp
from hil.experiments.bode import run_bode
from hil.experiments.cells import run_cells
from hil.experiments.common import deep_update, write_json
from hil.experiments.holding import run_holding
from hil.experiments.identify import run_identify
from hil.experiments.report_runs import run_body
from hil.runtime.result import json_safe

SCENARIOS = CONFIG_DIR / "scenarios"
FIG4F = "yaw_0p5hz"
DAMPING_NM_S_PER_RAD = 1.0
"""Fig. 4f's added joint damping (the paper gives no value): enough to halve the staged run's
foot slip at 0.5 Hz, small beside the WBC's torques."""
QUICK_JOINTS = ("LHipSag", "RKneeSag", "WaistYaw", "LShSag", "RElbj")
"""One joint per limb for ``--quick``'s identification (the full report identifies all 23)."""
PUSH_DIRECTIONS = ("front", "side")
PUSH_FRACTIONS = (0.5, 0.75, 1.0)
"""Fig. 5's pushes, as fractions of the largest survived impulse of each direction."""


@dataclass(frozen=True)
class ReportSettings:
    """What one report runs: the scenarios' duration (None: each file's, 10 s), whether the
    experiments run their quick settings, and which joints are identified (all if empty)."""

    quick: bool = False
    scenario_s: float | None = None
    identify_joints: tuple[str, ...] = ()
    workers: int | None = None


QUICK = ReportSettings(quick=True, scenario_s=5.0, identify_joints=QUICK_JOINTS)


def scenario_files() -> list[Path]:
    return sorted(p for p in SCENARIOS.glob("*.yaml") if p.name != "defaults.yaml")


def _load(path: Path, st: ReportSettings) -> Any:
    return load_scenario(path, **({} if st.scenario_s is None else {"duration_s": st.scenario_s}))


def body_cells(st: ReportSettings) -> list[dict[str, Any]]:
    """The scenario runs (Fig. 6, 4d, 4e, the timings) and Fig. 4f's two variants."""
    cells = [
        {"part": "fig6", "name": p.stem, "scenario": _load(p, st).model_dump_json()}
        for p in scenario_files()
    ]
    base = _load(SCENARIOS / f"{FIG4F}.yaml", st)
    for name, change in (
        ("kinematic_in_loop", {"pc.estimator_in_loop": "kinematic"}),
        ("joint_damping", {"pc.joint_damping_nm_s_per_rad": DAMPING_NM_S_PER_RAD}),
    ):
        s = deep_update(base, {**change, "name": f"{FIG4F}_{name}"})
        cells.append({"part": "fig4f", "name": name, "scenario": s.model_dump_json()})
    return cells


def push_cells(push: dict[str, Any], quick: bool) -> list[dict[str, Any]]:
    """Fig. 5's runs: stance pushed with :data:`PUSH_FRACTIONS` of the largest survived impulse
    of each direction; the estimators' errors over the push and the second after it."""
    ps = replace(push_exp.QUICK if quick else push_exp.PushSettings(), workers=1)
    stance = load_scenario(SCENARIOS / "stance.yaml")
    window = [ps.push_at_s, ps.push_at_s + ps.push_duration_s + 1.0]
    out = []
    for d in PUSH_DIRECTIONS:
        for frac in PUSH_FRACTIONS if push.get(d) else ():
            impulse = round(frac * float(push[d]), 3)
            s = push_exp.pushed(stance, ps, d, impulse)
            out.append(
                {"part": "fig5", "name": f"push_{d}_{impulse:g}", "impulse_n_s": impulse,
                 "scenario": s.model_dump_json(), "window": window}
            )  # fmt: skip
    return out


def _records(cells: list[dict[str, Any]], records: list[dict[str, Any]]) -> dict[str, Any]:
    by: dict[str, dict[str, Any]] = {}
    for c, r in zip(cells, records, strict=True):
        extra = {"impulse_n_s": c["impulse_n_s"]} if "impulse_n_s" in c else {}
        by.setdefault(c["part"], {})[c["name"]] = {**r, **extra}
    return by


def run_report(
    out: Path, quick: bool = False, *, settings: ReportSettings | None = None, progress: bool = True
) -> dict[str, Any]:
    """Run every part (resuming from ``out/cache``), write the report; return report.json's
    content."""
    from hil.experiments import report_text
    from hil.machine import cpu_model

    t0 = time.perf_counter()
    st = settings or (QUICK if quick else ReportSettings())
    out.mkdir(parents=True, exist_ok=True)
    parts: dict[str, Any] = {
        "fig4a": run_bode(out / "fig4a", quick=st.quick),
        "fig4bc": run_holding(out / "fig4bc", quick=st.quick),
    }
    push = push_exp.run_push(
        out / "push", quick=st.quick, directions=PUSH_DIRECTIONS, workers=st.workers or 2
    )
    parts["push"] = {d: push[d] for d in PUSH_DIRECTIONS}
    cells = body_cells(st) + push_cells(push, st.quick)
    run = run_cells(
        run_body, cells, out / "cache", workers=st.workers, label="report runs", progress=progress
    )
    parts.update(_records(cells, run.records))
    parts["identification"] = run_identify(
        out / "identification", "coman", quick=st.quick, joints=st.identify_joints
    )
    report = report_text.build(parts, out)
    report["push"] = parts["push"]  # the largest survived impulse per direction, N·s
    report["settings"] = {
        "quick": st.quick,
        "scenario_s": st.scenario_s,
        "identified_joints": list(parts["identification"]["joints"]),
        "fig4f_damping_nm_s_per_rad": DAMPING_NM_S_PER_RAD,
        "cpu": cpu_model(),
        "runs": {"total": len(cells), "cached": run.cached, "ran": run.ran},
        "wall_s": time.perf_counter() - t0,
    }
    write_json(out / "report.json", json_safe(report))
    (out / "report.md").write_text(report_text.markdown(report))
    (out / "report.html").write_text(report_text.html(report))
    return report
