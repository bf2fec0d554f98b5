"""``hil experiment delay-placement``: where should the torque loops run, and what does the
PC link's delay cost? (paper §II and Fig. 4a: the on-board loop against the PC loop behind a
~15 ms round trip).

The whole robot (``configs/scenarios/``), the PC link's one-way delay swept over
:data:`DELAYS_MS` × the torque-loop placement {on-board, PC} (``pc.torque_loop``; on the PC
the boards' FF+P law, :data:`PC_LAW`, with the P gain tuned for each delay: of
:data:`PC_GAINS`, the one whose quiet stance tracks torque best, ``tune`` cells). Per cell:

* ``stance`` (quiet stance) and ``yaw`` (the 1 Hz vertical rotation, ``yaw_1hz``): fell, CoM and
  torso RMS error, torque-tracking RMS error (the plant's spring torque against the PC's τ_ref,
  over the torque joints, after the start) and, in ``yaw``, the phase lag at 1 Hz of the
  torque behind τ_ref on the joint with the largest 1 Hz τ_ref;
* ``push_front``, ``push_side``: the largest survivable impulse at the waist, by bisection
  (:mod:`hil.experiments.push`);
* ``bode``: the single joint's torque loop at 1 Hz (:mod:`hil.experiments.bode`: on the board,
  or on the PC behind the same link), gain and phase lag where the loop sees them.

A cell whose run raised a board fault (or broke) reports it in its row instead of numbers.
Cells are cached by their configuration's hash under ``OUT/cache`` and run in parallel
(:mod:`hil.experiments.cells`): locally, or on a Dask cluster.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from hil.config import CONFIG_DIR, Scenario, load_scenario
from hil.experiments import bode
from hil.experiments.cells import run_cells
from hil.experiments.common import base_scenario, deep_update, fit_sinusoid
from hil.experiments.delay_report import fault_of, summarise, write_outputs
from hil.experiments.push import PushSettings, Search, _Inline, _search

DELAYS_MS = (0.0, 1.0, 2.0, 5.0, 7.5, 10.0)
PLACEMENTS = ("onboard", "pc")
PC_LAW = {"law": "ffp", "kp_v_per_nm": bode.PC_FFP_KP, "coulomb_factor": bode.PC_COULOMB_FACTOR}
PC_GAINS = (0.05, 0.25, 1.0, 4.0)
"""The PC loop's P gains (V/N·m) tried at each delay: 0.05 is the Bode experiment's for the
paper's ~15 ms round trip, 4.0 the boards' own. At each delay the PC runs the gain whose quiet
stance tracks torque best (:func:`chosen_gains`), as a team tunes its loop for the link it has:
one gain for every delay compares a loop tuned for 15 ms with one tuned for none."""
SCENARIOS = CONFIG_DIR / "scenarios"
SETTLE_S = 0.5  # the start the tracking errors leave out


@dataclass(frozen=True)
class Settings:
    """Durations of one sweep (simulated seconds)."""

    stance_s: float = 5.0
    yaw_s: float = 5.0
    push: PushSettings = field(
        default_factory=lambda: PushSettings(baseline=False, directions=("front",), workers=1)
    )
    bode_settle_s: float = 2.0
    bode_measure_s: float = 3.0
    delays_ms: tuple[float, ...] = DELAYS_MS
    placements: tuple[str, ...] = PLACEMENTS
    tune_s: float = 3.0
    pc_gains: tuple[float, ...] = PC_GAINS


QUICK = Settings(
    stance_s=1.5,
    yaw_s=2.5,  # the rotation at full amplitude from 1.5 s: one whole period
    push=PushSettings(
        push_at_s=0.3, after_s=1.0, steps=3, baseline=False, directions=("front",), workers=1
    ),
    bode_settle_s=1.0,
    bode_measure_s=2.0,
    tune_s=1.0,
    # 4.0, the boards' own gain, tracked worse than 1.0 even at 0 ms in the full sweep
    pc_gains=PC_GAINS[:3],
)


def pc_law(kp_v_per_nm: float) -> dict[str, Any]:
    """The PC's torque law with P gain ``kp_v_per_nm``."""
    return {**PC_LAW, "kp_v_per_nm": kp_v_per_nm}


def body_scenario(
    name: str, delay_ms: float, placement: str, duration_s: float, pc_kp: float = bode.PC_FFP_KP
) -> Scenario:
    """Scenario ``name`` of ``configs/scenarios/`` at this delay and placement (on the PC,
    with P gain ``pc_kp``)."""
    s = load_scenario(SCENARIOS / f"{name}.yaml", duration_s=duration_s)
    change: dict[str, Any] = {
        "pc_link.latency_ns": round(delay_ms * 1e6),
        "pc.torque_loop": placement,
    }
    if placement == "pc":
        change["pc.pc_torque_law"] = pc_law(pc_kp)
    return deep_update(s, change)


def bode_scenario(
    delay_ms: float,
    placement: str,
    settle_s: float,
    measure_s: float,
    pc_kp: float = bode.PC_FFP_KP,
) -> Scenario:
    """The rig's torque loop driven by a 1 Hz τ_ref sine, on the board or on the PC (with P
    gain ``pc_kp``)."""
    base = base_scenario()
    if placement == "pc":
        c = bode.Controller("ffp_pc", pc_law(pc_kp), pc_loop=True)
    else:  # the boards' FF+P gain, the same feed-forward (c) as the PC's: only the place differs
        kp = base.boards.torque_law.kp_v_per_nm
        c = bode.Controller("ffp_onboard", {**PC_LAW, "kp_v_per_nm": kp})
    s = bode.scenario_for(base, c, 1.0, quick=True)
    return deep_update(
        s,
        {"duration_s": settle_s + measure_s, "pc_link.latency_ns": round(delay_ms * 1e6)},
    )


def tuning_cells(settings: Settings) -> list[dict[str, Any]]:
    """Quiet stance on the PC loop at every delay and gain of ``settings.pc_gains``."""
    return [
        {"delay_ms": d, "placement": "pc", "kind": "tune", "kp_v_per_nm": g,
         "scenario": body_scenario("stance", d, "pc", settings.tune_s, g).model_dump_json()}
        for d in settings.delays_ms
        for g in settings.pc_gains
    ]  # fmt: skip


def chosen_gains(
    cells: list[dict[str, Any]], records: list[dict[str, Any]]
) -> dict[float, dict[str, Any]]:
    """Per delay: ``kp_v_per_nm``, the gain of the tuning run with the lowest torque-tracking
    RMS error among those that stood without a fault (the smallest gain if none did, with a
    ``note``), and ``tried``: every gain's figures."""
    by: dict[float, list[dict[str, Any]]] = {}
    for c, r in zip(cells, records, strict=True):
        by.setdefault(c["delay_ms"], []).append(
            {"kp_v_per_nm": c["kp_v_per_nm"], "fell": r.get("fell"),
             "torque_rms_error_nm": r.get("torque_rms_error_nm"),
             "fault": fault_of(r)}
        )  # fmt: skip
    out: dict[float, dict[str, Any]] = {}
    for d, tried in by.items():
        ok = [t for t in tried if t["fell"] is False and t["fault"] is None]
        if ok:
            best = min(ok, key=lambda t: t["torque_rms_error_nm"])
            out[d] = {"kp_v_per_nm": best["kp_v_per_nm"], "tried": tried}
        else:
            low = min(t["kp_v_per_nm"] for t in tried)
            out[d] = {"kp_v_per_nm": low, "tried": tried, "note": "no gain stood: the smallest"}
    return out


def cells(settings: Settings, pc_kp: dict[float, float] | None = None) -> list[dict[str, Any]]:
    """Every cell of the sweep, JSON-ready (the scenario in it: its hash is the cache key);
    the PC loop at delay d with P gain ``pc_kp[d]`` (default: the Bode experiment's)."""
    out = []
    for d in settings.delays_ms:
        kp = (pc_kp or {}).get(d, bode.PC_FFP_KP)
        for p in settings.placements:
            at = {"delay_ms": d, "placement": p}
            for kind, name, dur in (
                ("stance", "stance", settings.stance_s),
                ("yaw", "yaw_1hz", settings.yaw_s),
            ):
                s = body_scenario(name, d, p, dur, kp)
                out.append({**at, "kind": kind, "scenario": s.model_dump_json()})
            for direction in ("front", "side"):
                s = body_scenario("stance", d, p, settings.push.duration_s, kp)
                push = replace(settings.push, directions=(direction,))
                out.append(
                    {**at, "kind": f"push_{direction}", "scenario": s.model_dump_json(),
                     "push": {k: v for k, v in asdict(push).items() if k != "scenario_json"}}
                )  # fmt: skip
            s = bode_scenario(d, p, settings.bode_settle_s, settings.bode_measure_s, kp)
            out.append(
                {**at, "kind": "bode", "scenario": s.model_dump_json(),
                 "settle_s": settings.bode_settle_s}
            )  # fmt: skip
    return out


def run_cell(cell: dict[str, Any]) -> dict[str, Any]:
    """One cell's record (in a worker process)."""
    kind = cell["kind"]
    if kind in ("stance", "yaw", "tune"):
        return _body_cell(Scenario.model_validate_json(cell["scenario"]), kind == "yaw")
    if kind.startswith("push_"):
        return _push_cell(cell)
    if kind == "bode":
        return _bode_cell(Scenario.model_validate_json(cell["scenario"]), cell["settle_s"])
    raise ValueError(f"unknown cell kind {kind!r}")


def _body_cell(s: Scenario, yaw: bool) -> dict[str, Any]:
    from hil.body_metrics import body_run_metrics
    from hil.runtime import run_scenario

    r = run_scenario(s)
    m = body_run_metrics(r, s)
    rec: dict[str, Any] = {
        "fell": m["fell"],
        "fell_at_s": m["fell_at_s"],
        "com_rms_error_m": m["com_rms_error_m"],
        "torso_rms_error_rad": m["torso_rms_error_rad"],
        "faults_raised": m["faults_raised"],
        "trace_sha256": m["trace_sha256"],
    }
    tr = r.trace
    t = tr.time_s()
    arms = set(s.whole_body_pc.position_joints)
    joints = [j for j in s.joint_order if j not in arms]
    end = len(t) if m["fell_at_s"] is None else int(np.searchsorted(t, m["fell_at_s"]))
    keep = slice(int(np.searchsorted(t, SETTLE_S)), end)
    ref = np.stack([tr.column(f"pc/{j}/tau_ref_nm") for j in joints])
    tau = np.stack([tr.column(f"plant/{j}/spring_torque_nm") for j in joints])
    err = (tau - ref)[:, keep]
    rec["torque_rms_error_nm"] = float(np.sqrt(np.mean(err * err))) if err.size else math.nan
    if yaw:
        rec.update(_torque_lag_at_1hz(t, joints, ref, tau, s, m["fell"]))
    return rec


def _torque_lag_at_1hz(
    t: np.ndarray, joints: list[str], ref: np.ndarray, tau: np.ndarray, s: Scenario, fell: bool
) -> dict[str, Any]:
    """Phase lag (ms) at 1 Hz of τ behind τ_ref, whole periods once the motion's fade-in is
    over, on the joint whose τ_ref has the largest 1 Hz amplitude."""
    motion = s.whole_body_pc.motions[0].trajectories[0]
    start = motion.start_s + motion.fade_s
    periods = math.floor(t[-1] + (t[1] - t[0]) - start + 1e-9)  # t[-1]: the last tick's start
    if fell or periods < 1:
        why = "fell" if fell else f"no whole 1 Hz period after {start:g} s"
        return {"torque_lag_ms": None, "torque_lag_note": why}
    sel = t >= t[-1] - periods
    a_ref = [fit_sinusoid(t[sel], r[sel], 1.0) for r in ref]
    i = int(np.argmax(np.abs(a_ref)))
    a_tau = fit_sinusoid(t[sel], tau[i][sel], 1.0)
    lag = -float(np.angle(a_tau / a_ref[i])) / (2 * math.pi) * 1e3
    return {"torque_lag_ms": lag, "torque_lag_joint": joints[i], "torque_lag_periods": periods}


def _push_cell(cell: dict[str, Any]) -> dict[str, Any]:
    push = dict(cell["push"])
    push["directions"] = tuple(push["directions"])
    settings = PushSettings(**push, scenario_json=cell["scenario"])
    searches, _ = _search(settings, _Inline().submit)
    (search,) = searches.values()
    return _push_record(search)


def _push_record(search: Search) -> dict[str, Any]:
    errors = [t["error"] for t in search.trials if "error" in t]
    return {
        "survived_n_s": search.survived,
        "fell_n_s": search.fell,
        "trials": [
            {k: t.get(k) for k in ("impulse_n_s", "survived", "fell_at_s")} for t in search.trials
        ],
        **({"error": "; ".join(errors)} if errors else {}),
    }


def _bode_cell(s: Scenario, settle_s: float) -> dict[str, Any]:
    from hil.runtime.result import fault_report

    pc = s.joint_pc.mode == "pc_loop"
    h, tr = bode.measure(s, pc, 1.0, settle_s)
    faults = {j: f["ever"] for j, f in fault_report(tr).items() if f["ever"] or f["final"]}
    return {
        "gain_db_at_1hz": float(20 * np.log10(abs(h))),
        "phase_lag_ms_at_1hz": -float(np.angle(h)) / (2 * math.pi) * 1e3,
        "faults_raised": faults,
    }


def run_delay_placement(
    out: Path,
    quick: bool = False,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    settings: Settings | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Run (or resume) the sweep; write ``results.csv``, ``results.md``, ``summary.json`` and
    the plots to ``out``; return the summary."""
    st = settings or (QUICK if quick else Settings())
    tune = tuning_cells(st) if "pc" in st.placements else []
    tuned = run_cells(
        run_cell,
        tune,
        out / "cache",
        workers=workers,
        scheduler=scheduler,
        label="PC gain per delay",
        progress=progress,
    )
    gains = chosen_gains(tune, tuned.records)
    cs = cells(st, {d: g["kp_v_per_nm"] for d, g in gains.items()})
    run = run_cells(
        run_cell,
        cs,
        out / "cache",
        workers=workers,
        scheduler=scheduler,
        label="delay-placement",
        progress=progress,
    )
    described = {
        "delays_ms": list(st.delays_ms),
        "placements": list(st.placements),
        "stance_s": st.stance_s,
        "yaw_s": st.yaw_s,
        "push_duration_s": st.push.duration_s,
        "push_steps": st.push.steps,
        "bode_measure_s": st.bode_measure_s,
        "tune_s": st.tune_s,
        "pc_gains_v_per_nm": list(st.pc_gains),
    }
    summary = summarise(cs, run.records, st.delays_ms, st.placements, described, gains)
    summary["cells"] = {
        "total": len(cs) + len(tune),
        "cached": run.cached + tuned.cached,
        "ran": run.ran + tuned.ran,
    }
    summary["quick"] = quick
    write_outputs(out, summary)
    return summary
