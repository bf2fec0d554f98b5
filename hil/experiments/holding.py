"""1 Hz tracking while a hand holds the link and then lets go, paper Fig. 4b–c.

A low-gain outer position PID (the user holding the link can almost stop it) produces τ_ref
and θ̈_ref for the on-board torque loop. From ``HOLD_START_S`` to ``HOLD_END_S`` the hand holds
the link (a stiff spring-damper to where it is); then it lets go. We compare the paper's law
(FF + friction estimate + P, eq. 2–4) with the momentum-based friction observer of Le Tien et
al. (the paper's [10]), whose observer gain L is the best of a documented sweep. Lag is the
cross-correlation delay of τ behind τ_ref (both as the board sees them) while held.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from hil.config import Scenario
from hil.experiments.common import (
    base_scenario,
    deep_update,
    fit_sinusoid,
    lag_by_xcorr,
    parallel_map,
    write_json,
)
from hil.runtime import run_scenario

DURATION_S = 8.0
HOLD_START_S, HOLD_END_S = 2.5, 5.5
HOLD_STIFFNESS, HOLD_DAMPING = 40.0, 1.0
OUTER = {"kp_nm_rad": 6.0, "kd_nm_s_rad": 0.3, "ki_nm_rad_s": 0.0, "feedforward_inertia_kg_m2": 0.1}
TRAJECTORY = {
    "kind": "sine",
    "amplitude": 0.5,
    "frequency_hz": 1.0,
    "start_s": 0.05,
    "fade_in_s": 0.5,
}
PAPER_LAW = {"law": "ffp", "kp_v_per_nm": 4.0, "coulomb_factor": 0.95}
LE_TIEN_KP = 2.0
MAX_LAG_S = 0.1  # xcorr search window: well under half the 1 Hz period
LE_TIEN_GAINS = (10.0, 20.0, 50.0, 100.0, 200.0, 400.0)  # observer gain L, rad/s


def scenario(base: Scenario, law: dict[str, Any], accel_ff: bool = True) -> Scenario:
    return deep_update(
        base,
        {
            "duration_s": DURATION_S,
            "plant.rig.hand": [{"start_s": HOLD_START_S, "end_s": HOLD_END_S,
                          "stiffness_nm_rad": HOLD_STIFFNESS, "damping_nm_s_rad": HOLD_DAMPING}],
            "boards.torque_law": {**base.boards.torque_law.model_dump(), **law},
            "pc.mode": "onboard",
            "pc.accel_feedforward": accel_ff,
            "pc.trajectory": TRAJECTORY,
            "pc.outer_pid": {**base.joint_pc.outer_pid.model_dump(), **OUTER},
            "pc.injections": [],
        },
    )  # fmt: skip


def _phase_lag_ms(t: np.ndarray, ref: np.ndarray, tau: np.ndarray) -> float:
    """Delay of τ's 1 Hz component behind τ_ref's (ms), from their fitted phases."""
    f = float(TRAJECTORY["frequency_hz"])  # type: ignore[arg-type]
    h = fit_sinusoid(t, tau, f) / fit_sinusoid(t, ref, f)
    return float(-np.angle(h) / (2 * np.pi * f) * 1e3)


def _evaluate(scenario_json: str) -> dict[str, Any]:
    s = Scenario.model_validate_json(scenario_json)
    tr = run_scenario(s).trace
    t = tr.time_s()
    ref = tr.column("board/joint/tau_ref_nm")
    tau = tr.column("board/joint/torque_nm")
    err = ref - tau
    run = (t >= 1.0) & np.isfinite(err)
    held = (t >= HOLD_START_S + 0.2) & (t < HOLD_END_S) & np.isfinite(err)
    free = (t >= HOLD_END_S + 0.5) & np.isfinite(err)
    return {
        "rms_torque_error_nm": float(np.sqrt(np.mean(err[run] ** 2))),
        "rms_torque_error_held_nm": float(np.sqrt(np.mean(err[held] ** 2))),
        "lag_ms": 1e3 * lag_by_xcorr(t[held], ref[held], tau[held], MAX_LAG_S),
        "lag_free_ms": 1e3 * lag_by_xcorr(t[free], ref[free], tau[free], MAX_LAG_S),
        "lag_fundamental_ms": _phase_lag_ms(t[held], ref[held], tau[held]),
        "peak_torque_ref_held_nm": float(np.max(np.abs(ref[held]))),
        "series": {"t": t.tolist(), "tau_ref": ref.tolist(), "tau": tau.tolist(),
                   "hand": tr.column("plant/joint/hand_active").tolist()},
    }  # fmt: skip


def run_holding(out: Path) -> dict[str, Any]:
    base = base_scenario()
    laws = [PAPER_LAW] + [
        {"law": "le_tien", "kp_v_per_nm": LE_TIEN_KP, "observer_gain_rad_s": g}
        for g in LE_TIEN_GAINS
    ]
    jobs = [scenario(base, law).model_dump_json() for law in laws]
    jobs.append(scenario(base, PAPER_LAW, accel_ff=False).model_dump_json())
    results = parallel_map(_evaluate, jobs)
    paper, sweep, paper_no_acc = results[0], results[1:-1], results[-1]
    best_i = int(np.argmin([r["rms_torque_error_nm"] for r in sweep]))
    le_tien = sweep[best_i]

    def public(r: dict[str, Any]) -> dict[str, Any]:
        return {k: v for k, v in r.items() if k != "series"}

    summary: dict[str, Any] = {
        "le_tien": {
            **public(le_tien),
            "observer_gain_rad_s": LE_TIEN_GAINS[best_i],
            "kp_v_per_nm": LE_TIEN_KP,
            "gain_sweep": [
                {
                    "gain": g,
                    **{k: r[k] for k in ("rms_torque_error_nm", "lag_ms", "lag_fundamental_ms")},
                }
                for g, r in zip(LE_TIEN_GAINS, sweep, strict=True)
            ],
            "chosen_by": "lowest rms torque error over the run",
        },
        "paper": {**public(paper), **{k: v for k, v in PAPER_LAW.items() if k != "law"}},
    }
    summary["paper_without_accel_ref"] = {
        **public(paper_no_acc),
        "note": "diagnostic: the paper's law with θ̈_ref = 0 (no rotor feed-forward)",
    }
    # a delay either way counts: negative lag means τ leads τ_ref
    lag_ok = abs(paper["lag_ms"]) < abs(le_tien["lag_ms"])
    summary["claim"] = {
        "statement": "under holding, the paper's law lags less than the Le Tien observer"
        " (|cross-correlation delay| of τ behind τ_ref while held)",
        "holds": bool(lag_ok),
        "paper_lag_ms": paper["lag_ms"],
        "le_tien_lag_ms": le_tien["lag_ms"],
        "rms_error_ratio_le_tien_over_paper": le_tien["rms_torque_error_nm"]
        / paper["rms_torque_error_nm"],
    }
    summary["setup"] = {
        "hand": f"{HOLD_STIFFNESS} N·m/rad, {HOLD_DAMPING} N·m·s/rad "
        f"from {HOLD_START_S} s to {HOLD_END_S} s",
        "trajectory": TRAJECTORY,
        "outer_pid": OUTER,
    }
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / "summary.json", summary)
    _plot(out / "holding.png", paper, le_tien, LE_TIEN_GAINS[best_i])
    return summary


def _plot(path: Path, paper: dict[str, Any], le_tien: dict[str, Any], gain: float) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 1, sharex=True, figsize=(8, 6))
    for ax, r, title in (
        (axes[0], le_tien, f"Le Tien observer (L = {gain:g} rad/s), cf. Fig. 4b"),
        (axes[1], paper, "paper's law (FF + friction estimate + P), cf. Fig. 4c"),
    ):
        s = r["series"]
        t = np.asarray(s["t"])
        ax.fill_between(t, -1e3, 1e3, where=np.asarray(s["hand"]) > 0.5, color="0.9", label="held")
        ax.plot(t, s["tau_ref"], label="τ_ref")
        ax.plot(t, s["tau"], label="τ")
        lim = 1.2 * np.nanmax(np.abs(s["tau_ref"]))
        ax.set_ylim(-lim, lim)
        ax.set_ylabel("torque (N·m)")
        ax.set_title(
            f"{title}: lag {r['lag_ms']:.1f} ms held, rms {r['rms_torque_error_nm']:.3f} N·m"
        )
        ax.legend(loc="upper right")
    axes[1].set_xlabel("time (s)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
