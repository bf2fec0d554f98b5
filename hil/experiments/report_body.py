"""The report's whole-body sections (Fig. 4d–f, Fig. 5, Fig. 6), each decided from the runs'
measured numbers (:mod:`hil.experiments.report_runs`); the section dicts are described in
:mod:`hil.experiments.report_text`."""

from __future__ import annotations

import itertools
import math
from pathlib import Path
from typing import Any

from hil.experiments import report_figures as figs

ROLL_DEG = 1.0
"""A sole tilted more than this (deg) has rolled onto an edge: its pad is compressed on one
side by more than its ~1 mm of travel across a 5–10 cm sole."""
FIG6 = {
    "single_foot": "(a) balance on a single foot",
    "push_front": "(b, c) pushes (here horizontal, on the waist)",
    "push_back": "(b, c) pushes (here horizontal, on the waist)",
    "push_side": "(b, c) pushes (here horizontal, on the waist)",
    "squat": "(d) squatting",
    "yaw_1hz": "(e) rotation about the vertical axis",
    "yaw_0p5hz": "(e) rotation about the vertical axis, 0.5 Hz",
    "genuflect": "(f) genuflection",
    "circle_hands": "(g) circles with the hands",
    "three_contacts": "(h) balance on three contacts",
}


def fmt(x: float | None, unit: str = "", digits: int = 3) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "n/a"
    return f"{x:.{digits}g}{' ' + unit if unit else ''}"


def _rms_noise(s: dict[str, Any], est: str) -> float | None:
    """RMS of the step-to-step change of an estimator's yaw error (100 Hz series): its noise."""
    err = [
        None if a is None or b is None else math.remainder(a - b, math.tau)
        for a, b in zip(s[f"{est}_yaw_rad"], s["base_yaw_rad"], strict=True)
    ]
    d = [b - a for a, b in itertools.pairwise(err) if a is not None and b is not None]
    return math.sqrt(sum(x * x for x in d) / len(d)) if d else None


def fig4d(parts: dict[str, Any], out: Path) -> dict[str, Any]:
    g = parts["fig6"]["genuflect"]
    m = g["metrics"]
    b = m["within_bounds"]["torso_rms_error_rad"]
    figs.genuflection(out / "fig4d.png", g)
    return {
        "key": "fig4d",
        "title": "Fig. 4d: rapid genuflection",
        "claim": "The robot genuflects (torso pitch 0.3 rad at 0.25 Hz) fast and stably, with a "
        "small remaining pitch error from the low Cartesian PD gains and the model mismatch.",
        "measured": f"{'fell' if m['fell'] else 'stayed up'}; torso RMS error "
        f"{fmt(m['torso_rms_error_rad'], 'rad')} (bound {b['bound']:g}), CoM RMS error "
        f"{fmt(m['com_rms_error_m'], 'm')}, on the as-built robot.",
        "numbers": {k: m[k] for k in ("fell", "torso_rms_error_rad", "com_rms_error_m")},
        "agree": (not m["fell"]) and bool(b["ok"]),
        "rule": "not fallen and torso RMS error within the scenario's bound",
        "figures": ["fig4d.png"],
    }


def fig4e(parts: dict[str, Any], out: Path) -> dict[str, Any]:
    y = parts["fig6"]["yaw_1hz"]
    e = y["metrics"]["estimators"]
    n = {
        est: {
            "yaw_rms_rad": e[est]["yaw_rms_rad"],
            "yaw_noise_rms_rad": _rms_noise(y["series"], est),
        }
        for est in ("staged", "kinematic")
    }
    figs.yaw_estimates(out / "fig4e.png", y)
    return {
        "key": "fig4e",
        "title": "Fig. 4e: base yaw while rotating at 1 Hz",
        "claim": "Rotating about the vertical axis at 1 Hz, the staged estimator's base yaw is "
        "smooth and right where the kinematic estimator's is noisy (coarse post-spring encoders).",
        "measured": f"yaw RMS error staged {fmt(n['staged']['yaw_rms_rad'], 'rad')} vs kinematic "
        f"{fmt(n['kinematic']['yaw_rms_rad'], 'rad')}; noise (RMS step of the error at 100 Hz) "
        f"{fmt(n['staged']['yaw_noise_rms_rad'], 'rad')} vs "
        f"{fmt(n['kinematic']['yaw_noise_rms_rad'], 'rad')}.",
        "numbers": n,
        "agree": (n["staged"]["yaw_rms_rad"] or math.inf) < (n["kinematic"]["yaw_rms_rad"] or 0.0),
        "rule": "the staged estimator's yaw RMS error is lower than the kinematic one's",
        "figures": ["fig4e.png"],
    }


def fig4f(parts: dict[str, Any], out: Path) -> dict[str, Any]:
    runs = {
        "staged in the loop": parts["fig6"]["yaw_0p5hz"],
        "kinematic in the loop": parts["fig4f"]["kinematic_in_loop"],
        "staged + joint damping": parts["fig4f"]["joint_damping"],
    }
    keys = ("fell", "torso_rms_error_rad", "com_rms_error_m", "max_foot_slip_m")
    n = {k: {f: r["metrics"][f] for f in keys} for k, r in runs.items()}
    figs.rotation_variants(out / "fig4f.png", runs)
    base = n["staged in the loop"]["torso_rms_error_rad"] or math.inf
    worse = [k for k in list(n)[1:] if (n[k]["torso_rms_error_rad"] or 0.0) > base]
    text = "; ".join(
        f"{k}: torso {fmt(v['torso_rms_error_rad'], 'rad')}, CoM {fmt(v['com_rms_error_m'], 'm')}, "
        f"slip {fmt(v['max_foot_slip_m'], 'm')}"
        for k, v in n.items()
    )
    return {
        "key": "fig4f",
        "title": "Fig. 4f: rotation at 0.5 Hz with the kinematic estimator, and with damping",
        "claim": "Putting the simple kinematic estimator in the loop, or adding joint damping at "
        "the torque level, spoils the tracking of the 0.5 Hz rotation (damping steadies the "
        "robot).",
        "measured": text + ".",
        "numbers": n,
        "agree": len(worse) == 2,
        "rule": "both variants' torso RMS error is above the staged run's",
        "figures": ["fig4f.png"],
    }


def _condition(name: str, run: dict[str, Any]) -> dict[str, Any]:
    m = run["metrics"]
    feet = [f for f in (m.get("feet") or {}).values() if f.get("contact_ticks")]
    reach = max((float(f["cop_reach_max"]) for f in feet), default=None)
    lifted: float | None = None
    if "window" in run:
        w = run["window"]
        tilt, lifted = w["max_sole_tilt_deg"], w["foot_left_floor_s"]
        est = {k: w[k]["com_height_rms_m"] for k in ("staged", "kinematic")}
        where = f"{w['from_s']:g}–{w['to_s']:g} s"
    else:
        tilt = max(math.degrees(float(f["max_tilt_rad"])) for f in feet) if feet else None
        est = {k: m["estimators"][k]["com_height_rms_m"] for k in ("staged", "kinematic")}
        where = "the whole run"
    staged, kinematic = (est[k] if est[k] is not None else math.inf for k in est)
    return {
        "condition": name,
        "impulse_n_s": run.get("impulse_n_s"),
        "fell": m["fell"],
        "max_tilt_deg": tilt,
        "cop_reach_max": reach,
        "foot_left_floor_s": lifted,
        "rolled": tilt is not None and tilt >= ROLL_DEG,
        "window": where,
        "com_height_rms_m": est,
        "winner": "staged" if staged < kinematic else "kinematic",
    }


def fig5(parts: dict[str, Any], out: Path) -> dict[str, Any]:
    runs = {"yaw_1hz": parts["fig6"]["yaw_1hz"], **parts.get("fig5", {})}
    rows = [_condition(k, r) for k, r in runs.items()]
    rolled = [r for r in rows if r["rolled"] and not r["fell"]]
    top = max(rows, key=lambda r: r["max_tilt_deg"] or -1.0)
    name = top["condition"]
    figs.com_height(out / "fig5.png", runs[name], f"Fig. 5: CoM height, {name}")
    table = [
        "| condition | impulse | largest tilt on the floor | CoP reach | a foot off the floor | "
        "rolled | CoM z RMS staged | CoM z RMS kinematic | over |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        e = r["com_height_rms_m"]
        table.append(
            f"| {r['condition']} | {fmt(r['impulse_n_s'], 'N·s')} | "
            f"{fmt(r['max_tilt_deg'], '°')} | "
            f"{fmt(r['cop_reach_max'])} | {fmt(r['foot_left_floor_s'], 's')} | "
            f"{'yes' if r['rolled'] else 'no'} | {fmt(e['staged'], 'm')} | "
            f"{fmt(e['kinematic'], 'm')} | {r['window']} |"
        )
    wins = [r["condition"] for r in rolled if r["winner"] == "staged"]
    listed = ", ".join(r["condition"] for r in rolled) or "none"
    return {
        "key": "fig5",
        "title": "Fig. 5: CoM height when the feet tilt",
        "claim": "When the CoP reaches a foot's border the foot tilts or rolls, the foot centre is "
        "no longer fixed, and the kinematic estimator's CoM height departs from the staged one's, "
        "whose chain starts from the CoP.",
        "measured": f"the feet rolled (tilt on the floor ≥ {ROLL_DEG:g}°, robot up) in "
        f"{len(rolled)} of {len(rows)} conditions: {listed}"
        f"; the staged estimator's CoM height was the better in {len(wins)} of them. Largest tilt: "
        f"{name}, {fmt(top['max_tilt_deg'], '°')} (plotted).",
        "numbers": {
            "conditions": rows,
            "rolled": [r["condition"] for r in rolled],
            "staged_wins": wins,
        },
        "agree": bool(rolled) and len(wins) == len(rolled),
        "rule": f"the feet rolled (≥ {ROLL_DEG:g}°) in at least one condition the robot survived, "
        "and in every such condition the staged estimator's CoM-height RMS error is the lower",
        "figures": ["fig5.png"],
        "table": "\n".join(table),
    }


def fig6(parts: dict[str, Any], out: Path) -> dict[str, Any]:
    table = [
        "| scenario | paper | fell | CoM RMS / bound | torso RMS / bound | slip / bound | passed |",
        "|---|---|---|---|---|---|---|",
    ]
    rows = {}
    for name, r in parts["fig6"].items():
        m = r.get("metrics")
        if m is None:  # the run raised: its error is the row
            rows[name] = {"passed": False, "error": r.get("error")}
            table.append(f"| {name} | {FIG6.get(name, '')} | error: {r.get('error')} | | | | no |")
            continue
        b = m["within_bounds"]
        cells = [
            f"{fmt(b[k]['value'])} / {b[k]['bound']:g}" + ("" if b[k]["ok"] else " ✗")
            for k in ("com_rms_error_m", "torso_rms_error_rad", "max_foot_slip_m")
        ]
        fell = f"at {m['fell_at_s']:.2f} s" if m["fell"] else "no"
        table.append(
            f"| {name} | {FIG6.get(name, '')} | {fell} | "
            + " | ".join(cells)
            + f" | {'yes' if m['passed'] else 'no'} |"
        )
        rows[name] = {"passed": m["passed"], "fell": m["fell"]}
    n_pass = sum(bool(r["passed"]) for r in rows.values())
    return {
        "key": "fig6",
        "title": "Fig. 6: the demonstrations, as scenarios",
        "claim": "Torque control with whole-body inverse dynamics performs every one of these "
        "tasks compliantly, without violating the contact constraints.",
        "measured": f"{n_pass} of {len(rows)} scenarios stayed up within their stated bounds "
        "(m, rad, m; ✗ a bound not met).",
        "numbers": rows,
        "agree": n_pass == len(rows),
        "rule": "every scenario passed (not fallen, every bound met)",
        "figures": [],
        "table": "\n".join(table),
    }
