"""Closed-loop torque frequency response τ/τ_ref, paper Fig. 4a.

Stepped sine: one run per frequency, τ_ref a sine of ``AMPLITUDE_NM``; gain and phase come from
a least-squares fit at the excitation frequency over whole periods after the transient. Phase
lag is taken where the loop sees it: τ_ref and τ on the board for the on-board loops, on the PC
(τ from STATUS after the link's return trip) for the PC loop. Two loads, stated in the summary:

* ``free`` (the primary result, the paper's condition: "track sinusoidal trajectories on single
  joints", θ̈_ref given to the torque tracker): the link free with its inertia, moving; the
  motor's back-EMF matters. The PC's inverse dynamics sends θ̈_ref = τ_ref/I + τ̈_ref/k_s
  (data-sheet link inertia and spring) with τ_ref;
* ``held`` (full runs only, in ``loads.held``): the hand holds the link (``HOLD_STIFFNESS``,
  ``HOLD_DAMPING`` to q = 0), so the loop works against the series spring, rotor inertia and
  friction with the motor nearly still — the spring/rotor resonance is in the result; here
  θ̈_ref = τ̈_ref/k_s. With no back-EMF to compensate, a stiff PI does well on this load.

The model-based laws use θ̈_ref; the PI ignores it. The PI and the on-board FF+P gains are each
the best of a documented sweep: the highest −3 dB bandwidth whose resonance peak stays ≤ +3 dB
(ties: the better gain at 1 Hz). The PC loop runs eq. 2–4 with c = 1 (``PC_COULOMB_FACTOR``:
every c < 1 tried, 0.5–0.99, puts a phase lead of its own into the delayed loop, 2–25 ms at
1 Hz, which would hide the link's delay) and predicts θ̇ over the measured round trip for
eq. 2's back-EMF term (``pc.pc_loop_velocity_prediction``; without it the free link's
back-EMF, 16 ms stale, costs 5.8 dB at 1 Hz).
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hil.config import Scenario
from hil.experiments.common import (
    base_scenario,
    deep_update,
    fit_sinusoid,
    parallel_map,
    write_json,
)
from hil.runtime import run_scenario
from hil.trace import TraceRecorder

AMPLITUDE_NM = {"held": 3.0, "free": 1.0}
HOLD_STIFFNESS, HOLD_DAMPING = 1000.0, 5.0
PC_LINK_ONE_WAY_NS = 7_000_000  # + the 1 ms CAN cycle each way = 16 ms round trip on the wire
# The documented sweeps: kp in V/N·m, ki in V/(N·m·s).
PI_SWEEP = tuple(
    (kp, ki) for kp in (1.0, 2.0, 4.0, 8.0, 16.0) for ki in (30.0, 100.0, 300.0, 1000.0)
)
FFP_SWEEP = (2.0, 4.0, 8.0, 16.0)
PC_FFP_KP = 0.05
PC_COULOMB_FACTOR = 1.0
PRIMARY_LOAD, OTHER_LOAD = "free", "held"
PEAK_LIMIT_DB = 3.0


@dataclass(frozen=True)
class Controller:
    key: str
    law: dict[str, Any]
    pc_loop: bool = False


def pi(kp: float, ki: float, key: str | None = None) -> Controller:
    return Controller(
        key or f"pi_{kp:g}_{ki:g}", {"law": "pi", "kp_v_per_nm": kp, "ki_v_per_nm_s": ki}
    )


def ffp(kp: float, key: str | None = None) -> Controller:
    return Controller(
        key or f"ffp_{kp:g}", {"law": "ffp", "kp_v_per_nm": kp, "coulomb_factor": 0.95}
    )


def controllers(pi_gains: tuple[float, float], ffp_kp: float) -> list[Controller]:
    return [
        pi(*pi_gains, key="pi_onboard"),
        Controller("ff_onboard", {"law": "ff"}),
        ffp(ffp_kp, key="ffp_onboard"),
        Controller(
            "ffp_pc_15ms",
            {"law": "ffp", "kp_v_per_nm": PC_FFP_KP, "coulomb_factor": PC_COULOMB_FACTOR},
            pc_loop=True,
        ),
    ]


def frequencies(quick: bool) -> list[float]:
    """15 log-spaced from 0.5 to 50 Hz, plus 1 Hz. ``quick`` keeps the grid (a sparser one
    stepped over the PI's resonance peaks and chose a PI peaking at 3.7 dB) and shortens the
    runs instead (:func:`_timing`)."""
    n = 15
    f = set(np.round(np.logspace(math.log10(0.5), math.log10(50.0), n), 3).tolist())
    f.add(1.0)
    return sorted(f)


def _timing(freq: float, quick: bool) -> tuple[float, float]:
    """(settle, measure) seconds for one stepped-sine run."""
    if quick:
        return max(0.3, 1.0 / freq), max(0.5, 2.0 / freq)
    return max(0.4, 2.0 / freq), max(1.0, 3.0 / freq)


def _link_inertia(base: Scenario) -> float:
    """The link's inertia about the joint, kg m² (data sheet: rotor side excluded)."""
    return base.rig.link_inertia_kg_m2 + base.rig.link_mass_kg * base.rig.link_length_m**2


def scenario_for(
    base: Scenario, c: Controller, freq: float, quick: bool, load: str = PRIMARY_LOAD
) -> Scenario:
    settle, measure = _timing(freq, quick)
    duration = settle + measure
    law = {**base.boards.torque_law.model_dump(), **c.law}
    # the data sheet's, as the PC knows it
    k_s = base.actuator(base.joint_order[0]).spring_stiffness_nm_rad
    inertia = _link_inertia(base)
    hand = [{"start_s": 0.0, "end_s": duration + 1.0, "stiffness_nm_rad": HOLD_STIFFNESS,
             "damping_nm_s_rad": HOLD_DAMPING, "hold_position_rad": 0.0}]  # fmt: skip
    changes: dict[str, Any] = {
        "duration_s": duration,
        "plant.rig.hand": hand if load == "held" else [],
        "boards.torque_law": law,
        "pc.mode": "pc_loop" if c.pc_loop else "onboard",
        "pc.trajectory": {
            "kind": "torque_sine",
            "amplitude": AMPLITUDE_NM[load],
            "frequency_hz": freq,
            "start_s": 0.02,
            "fade_in_s": min(0.2, settle / 2),
            "torque_accel_model": "held_spring" if load == "held" else "free_link",
            "model_spring_stiffness_nm_rad": k_s,
            "model_link_inertia_kg_m2": inertia,
        },
        "pc.injections": [],
        "pc_link.latency_ns": PC_LINK_ONE_WAY_NS if c.pc_loop else 0,
    }  # fmt: skip
    return deep_update(base, changes)


def _measure(job: tuple[str, bool, float, float]) -> complex:
    scenario_json, pc_loop, freq, settle_s = job
    h, _ = measure(Scenario.model_validate_json(scenario_json), pc_loop, freq, settle_s)
    return h


def measure(
    s: Scenario, pc_loop: bool, freq: float, settle_s: float
) -> tuple[complex, TraceRecorder]:
    """Run ``s`` and fit τ/τ_ref at ``freq`` over whole periods after ``settle_s``, where the
    loop sees them (on the board, or on the PC for ``pc_loop``); the response and the trace."""
    tr = run_scenario(s).trace
    side = "pc" if pc_loop else "board"
    ref = tr.column(f"{side}/joint/tau_ref_nm")
    tau = tr.column("pc/joint/status_torque_nm" if side == "pc" else "board/joint/torque_nm")
    t = tr.time_s()
    period = 1.0 / freq
    n_per = math.floor((t[-1] - settle_s) / period)
    sel = t >= t[-1] - n_per * period
    a_ref = fit_sinusoid(t[sel], ref[sel], freq)
    a_tau = fit_sinusoid(t[sel], tau[sel], freq)
    return a_tau / a_ref, tr


def response(
    base: Scenario, cs: list[Controller], freqs: list[float], quick: bool, load: str
) -> dict[str, np.ndarray]:
    jobs = []
    for c in cs:
        for f in freqs:
            s = scenario_for(base, c, f, quick, load)
            jobs.append((s.model_dump_json(), c.pc_loop, f, _timing(f, quick)[0]))
    h = parallel_map(_measure, jobs)
    return {c.key: np.asarray(h[i * len(freqs) : (i + 1) * len(freqs)]) for i, c in enumerate(cs)}


def bandwidth_hz(freqs: list[float], h: np.ndarray) -> tuple[float, bool]:
    """The −3 dB bandwidth against the ideal τ = τ_ref (0 dB): the first frequency, from the
    lowest up, where the gain falls below −3 dB (log-interpolated). Returns (frequency, True),
    or (top frequency, False) if it never falls; a loop already below −3 dB at the lowest
    frequency gets that frequency."""
    g = 20 * np.log10(np.abs(h))
    if g[0] < -3.0:
        return float(freqs[0]), True
    for i in range(1, len(freqs)):
        if g[i] < -3.0:
            lf = np.interp(-3.0, [g[i], g[i - 1]], [math.log10(freqs[i]), math.log10(freqs[i - 1])])
            return float(10**lf), True
    return float(freqs[-1]), False


def summarise(freqs: list[float], h: np.ndarray) -> dict[str, Any]:
    i1 = freqs.index(1.0)
    bw, crossed = bandwidth_hz(freqs, h)
    phase = float(np.angle(h[i1]))
    return {
        "bandwidth_hz": bw,
        "bandwidth_within_range": crossed,
        "phase_lag_ms_at_1hz": -phase / (2 * math.pi * 1.0) * 1000.0,
        "gain_db_at_1hz": float(20 * np.log10(abs(h[i1]))),
        "peak_gain_db": float(np.max(20 * np.log10(np.abs(h)))),
    }


def best_of(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Highest bandwidth with peak ≤ PEAK_LIMIT_DB (ties: better gain at 1 Hz)."""
    ok = [r for r in rows if r["peak_gain_db"] <= PEAK_LIMIT_DB] or rows
    return max(ok, key=lambda r: (r["bandwidth_hz"], r["gain_db_at_1hz"]))


def sweep(
    base: Scenario, cs: list[Controller], freqs: list[float], quick: bool, load: str
) -> list[dict[str, Any]]:
    hs = response(base, cs, freqs, quick, load)
    return [{**c.law, **summarise(freqs, hs[c.key])} for c in cs]


def run_load(
    base: Scenario, freqs: list[float], quick: bool, load: str
) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    pi_rows = sweep(base, [pi(kp, ki) for kp, ki in PI_SWEEP], freqs, quick, load)
    ffp_rows = sweep(base, [ffp(kp) for kp in FFP_SWEEP], freqs, quick, load)
    best_pi, best_ffp = best_of(pi_rows), best_of(ffp_rows)
    cs = controllers((best_pi["kp_v_per_nm"], best_pi["ki_v_per_nm_s"]), best_ffp["kp_v_per_nm"])
    hs = response(base, cs, freqs, quick, load)
    s: dict[str, Any] = {c.key: summarise(freqs, hs[c.key]) for c in cs}
    crit = f"highest -3 dB bandwidth with peak <= +{PEAK_LIMIT_DB:g} dB"
    s["pi_sweep"] = {
        "criterion": crit,
        "rows": pi_rows,
        "chosen": {
            "kp_v_per_nm": best_pi["kp_v_per_nm"],
            "ki_v_per_nm_s": best_pi["ki_v_per_nm_s"],
        },
    }
    s["ffp_sweep"] = {
        "criterion": crit,
        "rows": ffp_rows,
        "chosen": {"kp_v_per_nm": best_ffp["kp_v_per_nm"]},
    }
    s["bandwidth_ratio_ffp_over_pi"] = (
        s["ffp_onboard"]["bandwidth_hz"] / s["pi_onboard"]["bandwidth_hz"]
    )
    # FF+P still above −3 dB at the top frequency: its bandwidth, and the ratio, are at least this
    s["bandwidth_ratio_is_lower_bound"] = not s["ffp_onboard"]["bandwidth_within_range"]
    s["pc_minus_onboard_lag_ms"] = (
        s["ffp_pc_15ms"]["phase_lag_ms_at_1hz"] - s["ffp_onboard"]["phase_lag_ms_at_1hz"]
    )
    s["claims"] = {
        "ffp_onboard_lag_at_most_5ms": s["ffp_onboard"]["phase_lag_ms_at_1hz"] <= 5.0,
        "pc_loop_lags_15ms_and_12ms_more": s["ffp_pc_15ms"]["phase_lag_ms_at_1hz"] >= 15.0
        and s["pc_minus_onboard_lag_ms"] >= 12.0,
        "ffp_bandwidth_above_pi": s["bandwidth_ratio_ffp_over_pi"] > 1.0,
    }
    return s, hs


def run_bode(out: Path, quick: bool = False) -> dict[str, Any]:
    base = base_scenario()
    freqs = frequencies(quick)
    loads = (PRIMARY_LOAD,) if quick else (PRIMARY_LOAD, OTHER_LOAD)
    out.mkdir(parents=True, exist_ok=True)
    per_load = {}
    for load in loads:
        s, hs = run_load(base, freqs, quick, load)
        per_load[load] = s
        suffix = "" if load == PRIMARY_LOAD else f"_{load}"
        _write_csv(out / f"bode{suffix}.csv", freqs, hs)
        _plot(out / f"bode{suffix}.png", freqs, hs, load)
    summary: dict[str, Any] = {"load": PRIMARY_LOAD, **per_load[PRIMARY_LOAD]}
    summary["loads"] = {k: v for k, v in per_load.items() if k != PRIMARY_LOAD}
    summary["setup"] = {
        "load": "free: link free with its inertia "
        f"({_link_inertia(base):g} kg m²), moving as the paper tracks trajectories"
        + (
            f"; held (in loads.held): the hand holds the link ({HOLD_STIFFNESS:g} N·m/rad, "
            f"{HOLD_DAMPING:g} N·m·s/rad to q = 0)"
            if not quick
            else ""
        ),
        "reference_amplitude_nm": AMPLITUDE_NM,
        "frequencies_hz": freqs,
        "pc_link_one_way_ms": PC_LINK_ONE_WAY_NS / 1e6,
        "spring_stiffness_nm_rad": base.actuator(base.joint_order[0]).spring_stiffness_nm_rad,
        "reflected_rotor_inertia_kg_m2": base.actuator(base.joint_order[0]).rotor_inertia_kg_m2
        * base.actuator(base.joint_order[0]).gear_ratio ** 2,
        "quick": quick,
    }
    write_json(out / "summary.json", summary)
    return summary


def _write_csv(path: Path, freqs: list[float], hs: dict[str, np.ndarray]) -> None:
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["controller", "frequency_hz", "gain_db", "phase_deg"])
        for key, h in hs.items():
            for fr, x in zip(freqs, h, strict=True):
                w.writerow([key, fr, 20 * math.log10(abs(x)), math.degrees(np.angle(x))])


def _plot(path: Path, freqs: list[float], hs: dict[str, np.ndarray], load: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=(7, 6))
    for key, h in hs.items():
        ax1.semilogx(freqs, 20 * np.log10(np.abs(h)), marker="o", label=key)
        ax2.semilogx(freqs, np.degrees(np.unwrap(np.angle(h))), marker="o", label=key)
    ax1.axhline(-3, color="grey", lw=0.8, ls="--")
    ax1.set_ylabel("gain τ/τ_ref (dB)")
    ax2.set_ylabel("phase (deg)")
    ax2.set_xlabel("frequency (Hz)")
    ax1.legend()
    ax1.grid(True, which="both", alpha=0.3)
    ax2.grid(True, which="both", alpha=0.3)
    fig.suptitle(f"Closed-loop torque tracking (link {load}), cf. paper Fig. 4a")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
