"""The report's sections: for each of the paper's figures, its claim in a sentence, what the
emulator measured, and whether they agree, decided here from the measured numbers; then the
Markdown and HTML renderings.

Each section is a dict: ``key``, ``title``, ``claim``, ``measured`` (a sentence built from
``numbers``), ``numbers``, ``agree`` (True / False; the rule is in ``rule``), ``figures``
(paths relative to the report) and optionally ``table`` (Markdown).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

from hil.experiments import report_figures as figs

PAPER_ESTIMATOR_MS = 0.2
PAPER_WBC_MS = {2: 0.7, 4: 1.1}
TIMING_FACTOR = 2.0
"""Timings "agree" within this factor of the paper's (another CPU, Python and piqp instead of
CVXGEN's generated C)."""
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


def _f(x: float | None, unit: str = "", digits: int = 3) -> str:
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


def fig4a(parts: dict[str, Any], out: Path) -> dict[str, Any]:
    b = parts["fig4a"]
    n = {
        k: {
            "bandwidth_hz": b[k]["bandwidth_hz"],
            "phase_lag_ms_at_1hz": b[k]["phase_lag_ms_at_1hz"],
        }
        for k in ("pi_onboard", "ff_onboard", "ffp_onboard", "ffp_pc_15ms")
    }
    at_least = "≥ " if b["bandwidth_ratio_is_lower_bound"] else ""
    bw = {k: _f(v["bandwidth_hz"], "Hz") for k, v in n.items()}
    return {
        "key": "fig4a",
        "title": "Fig. 4a: torque tracking, Bode of PI, FF and FF+P",
        "claim": "The basic PI tracks torque poorly; the feed-forward of the inverted motor model "
        "with the friction estimate (FF) and FF with a P gain widen the bandwidth; the ~15 ms "
        "phase lag left comes from running the torque loop on the PC behind the delayed link.",
        "measured": f"−3 dB bandwidth on the board: PI {bw['pi_onboard']}, FF {bw['ff_onboard']}, "
        f"FF+P {at_least}{bw['ffp_onboard']}; FF+P on the PC: {bw['ffp_pc_15ms']}. Lag at 1 Hz: "
        f"FF+P on the board {_f(n['ffp_onboard']['phase_lag_ms_at_1hz'], 'ms')}, on the PC "
        f"{_f(n['ffp_pc_15ms']['phase_lag_ms_at_1hz'], 'ms')} "
        f"({_f(b['pc_minus_onboard_lag_ms'], 'ms')} more).",
        "numbers": {**n, "claims": b["claims"]},
        "agree": all(b["claims"].values()),
        "rule": "every claim of the Bode experiment holds: " + ", ".join(b["claims"]),
        "figures": ["fig4a/bode.png"],
    }


def fig4bc(parts: dict[str, Any], out: Path) -> dict[str, Any]:
    c = parts["fig4bc"]["claim"]
    why = "; ".join(c["why_not"]) or "every check holds"
    alt = "holds" if c["without_accel_ref"]["holds"] else "does not hold"
    return {
        "key": "fig4bc",
        "title": "Fig. 4b–c: tracking while a hand holds the joint",
        "claim": c["statement"],
        "measured": f"{why}. The same law without θ̈_ref: the claim {alt}.",
        "numbers": c,
        "agree": bool(c["holds"]),
        "rule": "checks lag_measurable, lags_less and less_error_held all hold",
        "figures": ["fig4bc/holding.png"],
    }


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
        f"{_f(m['torso_rms_error_rad'], 'rad')} (bound {b['bound']:g}), CoM RMS error "
        f"{_f(m['com_rms_error_m'], 'm')}, on the as-built robot.",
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
        "measured": f"yaw RMS error staged {_f(n['staged']['yaw_rms_rad'], 'rad')} vs kinematic "
        f"{_f(n['kinematic']['yaw_rms_rad'], 'rad')}; noise (RMS step of the error at 100 Hz) "
        f"{_f(n['staged']['yaw_noise_rms_rad'], 'rad')} vs "
        f"{_f(n['kinematic']['yaw_noise_rms_rad'], 'rad')}.",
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
        f"{k}: torso {_f(v['torso_rms_error_rad'], 'rad')}, CoM {_f(v['com_rms_error_m'], 'm')}, "
        f"slip {_f(v['max_foot_slip_m'], 'm')}"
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
            f"| {r['condition']} | {_f(r['impulse_n_s'], 'N·s')} | {_f(r['max_tilt_deg'], '°')} | "
            f"{_f(r['cop_reach_max'])} | {_f(r['foot_left_floor_s'], 's')} | "
            f"{'yes' if r['rolled'] else 'no'} | {_f(e['staged'], 'm')} | "
            f"{_f(e['kinematic'], 'm')} | {r['window']} |"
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
        f"{name}, {_f(top['max_tilt_deg'], '°')} (plotted).",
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
            f"{_f(b[k]['value'])} / {b[k]['bound']:g}" + ("" if b[k]["ok"] else " ✗")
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


def identification(parts: dict[str, Any], out: Path) -> dict[str, Any]:
    r = parts["identification"]
    worst = max(r["joints"].items(), key=lambda kv: kv[1]["max_rel_error"])
    table = (out / "identification" / "identification.md").read_text().split("\n", 2)[2]
    return {
        "key": "identification",
        "title": "§II.A: identification of the joints",
        "claim": "Each joint's k_t = k_e, R and J_m are adjusted from the data sheet and τ_co, "
        "τ_v fitted from the joint's own torque sensor, one joint at a time.",
        "measured": f"{len(r['joints'])} joints of the as-built robot identified; the largest "
        f"relative error {100 * r['max_rel_error']:.2f} % ({worst[0]}).",
        "numbers": {"max_rel_error": r["max_rel_error"], "joints": list(r["joints"])},
        "agree": r["max_rel_error"] <= 0.05,
        "rule": "every parameter of every joint within 5 % of the as-built truth",
        "figures": [],
        "table": table.strip(),
    }


def timings(parts: dict[str, Any], out: Path) -> dict[str, Any]:
    from hil.machine import cpu_model

    two, three = parts["fig6"]["stance"]["metrics"], parts["fig6"]["three_contacts"]["metrics"]
    med = {
        "estimators_ms_2_contacts": (two["estimator_ms"] or {}).get("median"),
        "wbc_ms_2_contacts": (two["wbc_solve_ms"] or {}).get("median"),
        "wbc_ms_3_contacts": (three["wbc_solve_ms"] or {}).get("median"),
    }
    ok = (med["estimators_ms_2_contacts"] or math.inf) <= TIMING_FACTOR * PAPER_ESTIMATOR_MS and (
        med["wbc_ms_2_contacts"] or math.inf
    ) <= TIMING_FACTOR * PAPER_WBC_MS[2]
    return {
        "key": "timings",
        "title": "§III–IV: estimator and WBC timings",
        "claim": f"The two estimator stages take {PAPER_ESTIMATOR_MS} ms; the QP inverse dynamics "
        f"{PAPER_WBC_MS[2]}–{PAPER_WBC_MS[4]} ms with 2 to 4 contacts, on a modern computer.",
        "measured": f"medians per tick on {cpu_model()}: estimators "
        f"{_f(med['estimators_ms_2_contacts'], 'ms')}, WBC (build + solve) "
        f"{_f(med['wbc_ms_2_contacts'], 'ms')} with 2 contacts (stance), "
        f"{_f(med['wbc_ms_3_contacts'], 'ms')} with 3 (three_contacts).",
        "numbers": med,
        "agree": ok,
        "rule": f"estimators and the 2-contact WBC within {TIMING_FACTOR:g}× of the paper's",
        "figures": [],
    }


SECTIONS: tuple[Callable[[dict[str, Any], Path], dict[str, Any]], ...] = (
    fig4a,
    fig4bc,
    fig4d,
    fig4e,
    fig4f,
    fig5,
    fig6,
    identification,
    timings,
)


def build(parts: dict[str, Any], out: Path) -> dict[str, Any]:
    """Every section, its figures written under ``out``."""
    return {"sections": [s(parts, out) for s in SECTIONS]}


def markdown(report: dict[str, Any]) -> str:
    st = report["settings"]
    head = [
        "# The paper, reproduced on the emulator",
        "",
        f"`hil report{' --quick' if st['quick'] else ''}`: COMAN as built (seed 1 of each "
        "scenario's tolerances; the controllers know the nominal robot), "
        f"CPU {st['cpu']}. Scenario runs of {st['scenario_s'] or 'each file'}'s duration"
        f"{' s' if st['scenario_s'] else ''}.",
        "",
        "| | the paper | agree |",
        "|---|---|---|",
    ]
    head += [
        f"| {s['title']} | {s['claim']} | {'yes' if s['agree'] else '**no**'} |"
        for s in report["sections"]
    ]
    body = []
    for s in report["sections"]:
        body += [
            "",
            f"## {s['title']}",
            "",
            f"**Paper.** {s['claim']}",
            "",
            f"**Measured.** {s['measured']}",
            "",
            f"**Agree: {'yes' if s['agree'] else 'no'}** ({s['rule']}).",
            "",
        ]
        if s.get("table"):
            body += [s["table"], ""]
        body += [f"![{s['title']}]({f})" for f in s["figures"]]
    return "\n".join(head + body) + "\n"


def html(report: dict[str, Any]) -> str:
    from markdown_it import MarkdownIt

    body = MarkdownIt("commonmark").enable("table").render(markdown(report))
    style = (
        "body{font-family:sans-serif;max-width:60em;margin:2em auto;line-height:1.4}"
        "table{border-collapse:collapse}td,th{border:1px solid #ccc;padding:.2em .5em}"
        "img{max-width:100%}"
    )
    return (
        '<!doctype html>\n<html><head><meta charset="utf-8"><title>humanoid-hil report</title>'
        f"<style>{style}</style></head><body>\n{body}</body></html>\n"
    )
