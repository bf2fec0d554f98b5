"""1 Hz tracking while a hand holds the link and then lets go, paper Fig. 4b–c.

A low-gain outer position PID (the user holding the link can almost stop it) produces τ_ref
and θ̈_ref for the on-board torque loop. From ``HOLD_START_S`` to ``HOLD_END_S`` the hand holds
the link (a stiff spring-damper to where it is); then it lets go. We compare the paper's law
(FF + friction estimate + P, eq. 2–4) with the momentum-based friction observer of Le Tien et
al. (the paper's [10]), whose observer gain L is the best of a documented sweep, and, as a
diagnostic, the paper's law without θ̈_ref. Lag is the cross-correlation delay of τ behind
τ_ref (both as the board sees them) while held, searched within ±``MAX_LAG_S``: a peak on that
window's edge, or no correlation, is reported as not measurable with its reason, never as a
number (:mod:`hil.experiments.lag`). The claim is decided from these measured numbers.

θ̈_ref is what the paper gives the torque tracker: "the double derivative of the desired
trajectory" (§V.A). Eq. 4 integrates J_m (θ̈_ref − θ̈) + (τ_ref − τ), so τ settles on
τ_ref + J_m (θ̈_ref − θ̈): where the link does not follow the plan (held), the rotor's missing
acceleration becomes a torque error. ``rotor`` in each result measures that term.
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
# observer gain L (rad/s); forward Euler is stable for L·dt < 2, and L·dt = 1 is eq. 3's
# one-step estimate
LE_TIEN_GAINS = (10.0, 20.0, 50.0, 100.0, 200.0, 400.0, 1000.0)
LE_TIEN_GAINS_QUICK = (20.0, 100.0, 400.0, 1000.0)
FREQ_HZ = float(TRAJECTORY["frequency_hz"])  # type: ignore[arg-type]
_SWEEP_FIELDS = ("rms_torque_error_nm", "rms_torque_error_held_nm", "lag_ms", "lag_error",
                 "lag_fundamental_ms")  # fmt: skip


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
    """Delay of τ's 1 Hz component behind τ_ref's (ms), from their fitted phases (±500 ms)."""
    h = fit_sinusoid(t, tau, FREQ_HZ) / fit_sinusoid(t, ref, FREQ_HZ)
    return float(-np.angle(h) / (2 * np.pi * FREQ_HZ) * 1e3)


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(x**2)))


def _evaluate(job: tuple[str, float]) -> dict[str, Any]:
    """Run one scenario and score it from its trace; ``job[1]`` is the data-sheet J_m N²
    (kg m², the law's model) for the rotor-acceleration diagnosis."""
    scenario_json, rotor_inertia = job
    s = Scenario.model_validate_json(scenario_json)
    tr = run_scenario(s).trace
    t = tr.time_s()
    ref = tr.column("board/joint/tau_ref_nm")
    tau = tr.column("board/joint/torque_nm")
    accel_ref = tr.column("pc/joint/accel_ref_rad_s2")  # the θ̈_ref the PC sent
    # the rotor's true acceleration at the output (scoring only: the plant's ground truth)
    accel = np.gradient(tr.column("plant/joint/motor_velocity_rad_s"), t)
    err = ref - tau
    ok = np.isfinite(err)
    run = (t >= 1.0) & ok
    held = (t >= HOLD_START_S + 0.2) & (t < HOLD_END_S) & ok
    release = (t >= HOLD_END_S) & (t < HOLD_END_S + 0.5) & ok
    free = (t >= HOLD_END_S + 0.5) & ok
    # eq. 4's equilibrium: τ − τ_ref → J_m (θ̈_ref − θ̈), the rotor inertia times the
    # acceleration it was told to have and did not
    mismatch = rotor_inertia * (accel_ref - accel)
    return {
        "rms_torque_error_nm": _rms(err[run]),
        "rms_torque_error_held_nm": _rms(err[held]),
        "rms_torque_error_free_nm": _rms(err[free]),
        "peak_torque_error_after_release_nm": float(np.max(np.abs(err[release]))),
        **lag_by_xcorr(t[held], ref[held], tau[held], MAX_LAG_S).as_dict("lag"),
        **lag_by_xcorr(t[free], ref[free], tau[free], MAX_LAG_S).as_dict("lag_free"),
        "lag_fundamental_ms": _phase_lag_ms(t[held], ref[held], tau[held]),
        "peak_torque_ref_held_nm": float(np.max(np.abs(ref[held]))),
        "rotor": {
            "accel_ref_amplitude_held_rad_s2": abs(fit_sinusoid(t[held], accel_ref[held], FREQ_HZ)),
            "accel_amplitude_held_rad_s2": abs(fit_sinusoid(t[held], accel[held], FREQ_HZ)),
            "accel_mismatch_rms_held_nm": _rms(mismatch[held]),
            "error_vs_accel_mismatch_correlation_held": float(
                np.corrcoef(-err[held], mismatch[held])[0, 1]
            ),
            "note": "J_m N² (data sheet) × (θ̈_ref sent − θ̈ of the rotor) while held; the "
            "correlation is of τ − τ_ref with it",
        },
        "motor_side": _motor_side(t[held], ref[held], tau[held], rotor_inertia * accel_ref[held],
                                  rotor_inertia * accel[held]),
        "series": {"t": t.tolist(), "tau_ref": ref.tolist(), "tau": tau.tolist(),
                   "hand": tr.column("plant/joint/hand_active").tolist()},
    }  # fmt: skip


def _motor_side(
    t: np.ndarray, ref: np.ndarray, tau: np.ndarray, j_acc_ref: np.ndarray, j_acc: np.ndarray
) -> dict[str, Any]:
    """The held errors before the rotor's inertia: τ + J_m θ̈ against τ_ref + J_m θ̈_ref, the
    torque eq. 4 drives to its reference (one reading of Fig. 4c's "desired torque (before
    the spring)"). The verdict stays on τ, what the torque sensor measures."""
    ref_m, tau_m = ref + j_acc_ref, tau + j_acc
    return {
        "rms_torque_error_held_nm": _rms(ref_m - tau_m),
        **lag_by_xcorr(t, ref_m, tau_m, MAX_LAG_S).as_dict("lag"),
        "note": "τ + J_m θ̈ against τ_ref + J_m θ̈_ref while held (J_m N² of the data sheet, θ̈"
        " of the plant's rotor)",
    }


def _verdict(paper: dict[str, Any], le_tien: dict[str, Any]) -> dict[str, Any]:
    """Fig. 4b–c's claim on the measured numbers: while held the paper's law follows τ_ref
    (its lag is a lag: measurable), with less delay and less error than the Le Tien observer.
    A Le Tien lag that is not measurable counts as larger than a measured one."""
    p_lag, l_lag = paper["lag_ms"], le_tien["lag_ms"]
    p_rms, l_rms = paper["rms_torque_error_held_nm"], le_tien["rms_torque_error_held_nm"]
    checks = {
        "lag_measurable": p_lag is not None,
        "lags_less": p_lag is not None and (l_lag is None or abs(p_lag) < abs(l_lag)),
        "less_error_held": p_rms < l_rms,
    }
    why = []
    if p_lag is None:
        why.append(f"its held lag is not measurable: {paper['lag_error']}")
    elif not checks["lags_less"]:
        why.append(f"its held lag {p_lag:.1f} ms is not below Le Tien's {l_lag:.1f} ms")
    if not checks["less_error_held"]:
        why.append(
            f"its held RMS error {p_rms:.3f} N·m is {p_rms / l_rms:.1f}× Le Tien's {l_rms:.3f}"
        )
    return {"holds": all(checks.values()), "checks": checks, "why_not": why}


def run_holding(out: Path, quick: bool = False) -> dict[str, Any]:
    """Run the comparison, write ``summary.json`` and ``holding.png`` under ``out``.
    ``quick``: the Le Tien sweep over fewer gains (the full sweep's best among them)."""
    base = base_scenario()
    act = base.actuator("joint")  # the data sheet: what the controllers know
    rotor_inertia = act.rotor_inertia_kg_m2 * act.gear_ratio**2
    gains = LE_TIEN_GAINS_QUICK if quick else LE_TIEN_GAINS
    laws = [PAPER_LAW] + [
        {"law": "le_tien", "kp_v_per_nm": LE_TIEN_KP, "observer_gain_rad_s": g} for g in gains
    ]
    jobs = [(scenario(base, law).model_dump_json(), rotor_inertia) for law in laws]
    jobs.append((scenario(base, PAPER_LAW, accel_ff=False).model_dump_json(), rotor_inertia))
    results = parallel_map(_evaluate, jobs)
    paper, sweep, paper_no_acc = results[0], results[1:-1], results[-1]
    best_i = int(np.argmin([r["rms_torque_error_nm"] for r in sweep]))
    le_tien = sweep[best_i]

    def public(r: dict[str, Any]) -> dict[str, Any]:
        return {k: v for k, v in r.items() if k != "series"}

    summary: dict[str, Any] = {
        "le_tien": {
            **public(le_tien),
            "observer_gain_rad_s": gains[best_i],
            "kp_v_per_nm": LE_TIEN_KP,
            "gain_sweep": [
                {"gain": g, **{k: r[k] for k in _SWEEP_FIELDS}}
                for g, r in zip(gains, sweep, strict=True)
            ],
            "chosen_by": "lowest rms torque error over the run",
        },
        "paper": {
            **public(paper),
            **{k: v for k, v in PAPER_LAW.items() if k != "law"},
            "accel_ref": "q̈ of the desired trajectory (paper §V.A)",
        },
        "paper_without_accel_ref": {
            **public(paper_no_acc),
            "note": "diagnostic: the paper's law with θ̈_ref = 0 (no rotor feed-forward)",
        },
    }
    summary["claim"] = {
        "statement": "while a hand holds the link, the paper's law follows τ_ref (a measurable"
        " cross-correlation lag of τ behind τ_ref) with a smaller |lag| and a smaller RMS"
        " error than the Le Tien observer (paper Fig. 4b–c)",
        **_verdict(paper, le_tien),
        "paper_lag_ms": paper["lag_ms"],
        "paper_lag_error": paper["lag_error"],
        "le_tien_lag_ms": le_tien["lag_ms"],
        "le_tien_lag_error": le_tien["lag_error"],
        "rms_error_held_ratio_paper_over_le_tien": paper["rms_torque_error_held_nm"]
        / le_tien["rms_torque_error_held_nm"],
        "without_accel_ref": _verdict(paper_no_acc, le_tien),
        "motor_side_reading": _verdict(paper["motor_side"], le_tien["motor_side"]),
    }
    summary["setup"] = {
        "hand": f"{HOLD_STIFFNESS} N·m/rad, {HOLD_DAMPING} N·m·s/rad "
        f"from {HOLD_START_S} s to {HOLD_END_S} s",
        "trajectory": TRAJECTORY,
        "outer_pid": OUTER,
        "lag_window_ms": 1e3 * MAX_LAG_S,
        "rotor_inertia_model_kg_m2": rotor_inertia,
        "as_built": base.plant.as_built.model_dump() if base.plant.as_built else None,
        "quick": quick,
    }
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / "summary.json", summary)
    _plot(out / "holding.png", le_tien, gains[best_i], paper, paper_no_acc)
    return summary


def _lag_text(r: dict[str, Any]) -> str:
    return "lag not measurable" if r["lag_ms"] is None else f"lag {r['lag_ms']:.1f} ms"


def _plot(
    path: Path, le_tien: dict[str, Any], gain: float, paper: dict[str, Any], no_acc: dict[str, Any]
) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, sharex=True, figsize=(8, 8))
    for ax, r, title in (
        (axes[0], le_tien, f"Le Tien observer (L = {gain:g} rad/s), cf. Fig. 4b"),
        (axes[1], paper, "paper's law (FF + friction estimate + P), cf. Fig. 4c"),
        (axes[2], no_acc, "paper's law without θ̈_ref"),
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
            f"{title}\nheld: {_lag_text(r)}, rms {r['rms_torque_error_held_nm']:.3f} N·m",
            fontsize=10,
        )
        ax.legend(loc="upper right")
    axes[-1].set_xlabel("time (s)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
