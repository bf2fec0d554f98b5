"""Closed-loop torque frequency response τ/τ_ref, paper Fig. 4a.

Load: the link is held by the hand for the whole run (a spring-damper of ``HOLD_STIFFNESS``
to its initial position), so the torque loop works against the series spring, the rotor
inertia and friction — the spring/rotor resonance is in the result. τ_ref is a sine of
``AMPLITUDE_NM`` at each frequency (stepped sine, one run per frequency); gain and phase
come from a least-squares fit at the excitation frequency over whole periods after the
transient. Phase lag is taken where the loop sees it: τ_ref and τ on the board for the
on-board loops, on the PC (τ from STATUS after the link's return trip) for the PC loop.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hil.config import SingleJointScenario
from hil.experiments.common import base_scenario, deep_update, fit_sinusoid, parallel_map, write_json
from hil.runtime import run_scenario

AMPLITUDE_NM = 3.0
HOLD_STIFFNESS = 1000.0
HOLD_DAMPING = 5.0
PC_LINK_ONE_WAY_NS = 7_000_000  # + the 1 ms CAN cycle each way = 16 ms round trip on the wire
# The PI sweep (documented): kp in V/N·m, ki in V/(N·m·s).
PI_KP = (0.2, 0.5, 1.0, 2.0)
PI_KI = (5.0, 20.0, 60.0)
FFP_KP = 4.0
PC_FFP_KP = 0.05
PC_COULOMB_FACTOR = 0.9


@dataclass(frozen=True)
class Controller:
    key: str
    law: dict[str, Any]
    pc_loop: bool = False


def controllers(pi_kp: float, pi_ki: float) -> list[Controller]:
    return [
        Controller("pi_onboard", {"law": "pi", "kp_v_per_nm": pi_kp, "ki_v_per_nm_s": pi_ki}),
        Controller("ff_onboard", {"law": "ff"}),
        Controller("ffp_onboard", {"law": "ffp", "kp_v_per_nm": FFP_KP, "coulomb_factor": 0.95}),
        Controller(
            "ffp_pc_15ms",
            {"law": "ffp", "kp_v_per_nm": PC_FFP_KP, "coulomb_factor": PC_COULOMB_FACTOR},
            pc_loop=True,
        ),
    ]


def frequencies(quick: bool) -> list[float]:
    n = 7 if quick else 15
    f = set(np.round(np.logspace(math.log10(0.5), math.log10(50.0), n), 3).tolist())
    f.add(1.0)
    return sorted(f)


def scenario_for(base: SingleJointScenario, c: Controller, freq: float, quick: bool) -> SingleJointScenario:
    settle = max(0.4, 2.0 / freq) if not quick else max(0.3, 1.0 / freq)
    measure = max(1.0, 3.0 / freq) if not quick else max(0.5, 2.0 / freq)
    duration = settle + measure
    law = {**base.board.torque_law.model_dump(), **c.law}
    changes: dict[str, Any] = {
        "duration_s": duration,
        "rig.hand": [
            {"start_s": 0.0, "end_s": duration + 1.0, "stiffness_nm_rad": HOLD_STIFFNESS,
             "damping_nm_s_rad": HOLD_DAMPING, "hold_position_rad": 0.0}
        ],
        "board.torque_law": law,
        "pc.mode": "pc_loop" if c.pc_loop else "onboard",
        "pc.trajectory": {"kind": "torque_sine", "amplitude": AMPLITUDE_NM, "frequency_hz": freq,
                          "start_s": 0.02, "fade_in_s": min(0.2, settle / 2)},
        "pc.injections": [],
        "bus.pc_link.latency_ns": PC_LINK_ONE_WAY_NS if c.pc_loop else 0,
    }  # fmt: skip
    s = deep_update(base, changes)
    return s.model_copy(update={"duration_s": duration})


def _measure(job: tuple[str, str, float, float]) -> complex:
    scenario_json, key, freq, settle_s = job
    s = SingleJointScenario.model_validate_json(scenario_json)
    tr = run_scenario(s).trace
    side = "pc" if key == "ffp_pc_15ms" else "board"
    ref = tr.column(f"{side}/joint/tau_ref_nm")
    tau = tr.column("pc/joint/status_torque_nm" if side == "pc" else "board/joint/torque_nm")
    t = tr.time_s()
    period = 1.0 / freq
    n_per = math.floor((t[-1] - settle_s) / period)
    sel = t >= t[-1] - n_per * period
    a_ref = fit_sinusoid(t[sel], ref[sel], freq)
    a_tau = fit_sinusoid(t[sel], tau[sel], freq)
    return a_tau / a_ref


def response(
    base: SingleJointScenario, cs: list[Controller], freqs: list[float], quick: bool
) -> dict[str, np.ndarray]:
    jobs = []
    for c in cs:
        for f in freqs:
            s = scenario_for(base, c, f, quick)
            settle = s.duration_s - (max(1.0, 3.0 / f) if not quick else max(0.5, 2.0 / f))
            jobs.append((s.model_dump_json(), c.key, f, settle))
    h = parallel_map(_measure, jobs)
    return {c.key: np.asarray(h[i * len(freqs) : (i + 1) * len(freqs)]) for i, c in enumerate(cs)}


def bandwidth_hz(freqs: list[float], h: np.ndarray) -> tuple[float, bool]:
    """First −3 dB crossing (log-interpolated); (top frequency, False) if never crossed."""
    g = 20 * np.log10(np.abs(h))
    for i in range(1, len(freqs)):
        if g[i] < -3.0 <= g[i - 1]:
            lf = np.interp(-3.0, [g[i], g[i - 1]], [math.log10(freqs[i]), math.log10(freqs[i - 1])])
            return float(10**lf), True
    if g[0] < -3.0:
        return float(freqs[0]), True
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


def pi_sweep(base: SingleJointScenario, freqs: list[float], quick: bool) -> list[dict[str, Any]]:
    kps, kis = (PI_KP[1:3], PI_KI[:2]) if quick else (PI_KP, PI_KI)
    cs = [Controller(f"pi_{kp}_{ki}", {"law": "pi", "kp_v_per_nm": kp, "ki_v_per_nm_s": ki})
          for kp in kps for ki in kis]  # fmt: skip
    hs = response(base, cs, freqs, quick)
    rows = []
    for c in cs:
        s = summarise(freqs, hs[c.key])
        rows.append({"kp_v_per_nm": c.law["kp_v_per_nm"], "ki_v_per_nm_s": c.law["ki_v_per_nm_s"], **s})
    return rows


def run_bode(out: Path, quick: bool = False) -> dict[str, Any]:
    base = base_scenario()
    freqs = frequencies(quick)
    sweep = pi_sweep(base, freqs, quick)
    ok = [r for r in sweep if r["peak_gain_db"] <= 3.0] or sweep
    best = max(ok, key=lambda r: r["bandwidth_hz"])
    cs = controllers(best["kp_v_per_nm"], best["ki_v_per_nm_s"])
    hs = response(base, cs, freqs, quick)
    summary: dict[str, Any] = {c.key: summarise(freqs, hs[c.key]) for c in cs}
    out.mkdir(parents=True, exist_ok=True)
    _write_csv(out / "bode.csv", freqs, hs)
    _plot(out / "bode.png", freqs, hs)
    s = summary
    summary["pi_sweep"] = {"criterion": "highest -3 dB bandwidth with peak <= +3 dB", "rows": sweep,
                           "chosen": {"kp_v_per_nm": best["kp_v_per_nm"], "ki_v_per_nm_s": best["ki_v_per_nm_s"]}}  # fmt: skip
    summary["bandwidth_ratio_ffp_over_pi"] = s["ffp_onboard"]["bandwidth_hz"] / s["pi_onboard"]["bandwidth_hz"]
    summary["pc_minus_onboard_lag_ms"] = (
        s["ffp_pc_15ms"]["phase_lag_ms_at_1hz"] - s["ffp_onboard"]["phase_lag_ms_at_1hz"]
    )
    summary["setup"] = {
        "load": f"link held by the hand: {HOLD_STIFFNESS} N·m/rad, {HOLD_DAMPING} N·m·s/rad to q = 0",
        "reference": f"torque sine {AMPLITUDE_NM} N·m, stepped over {len(freqs)} frequencies",
        "pc_link_one_way_ms": PC_LINK_ONE_WAY_NS / 1e6,
        "spring_stiffness_nm_rad": base.actuators.actuator.spring_stiffness_nm_rad,
        "reflected_rotor_inertia_kg_m2": base.actuators.actuator.rotor_inertia_kg_m2
        * base.actuators.actuator.gear_ratio**2,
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


def _plot(path: Path, freqs: list[float], hs: dict[str, np.ndarray]) -> None:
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
    fig.suptitle("Closed-loop torque tracking (link held), cf. paper Fig. 4a")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
