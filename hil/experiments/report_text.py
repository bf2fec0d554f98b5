"""The report's sections: for each of the paper's figures, its claim in a sentence, what the
emulator measured, and whether they agree, decided here from the measured numbers; then the
Markdown and HTML renderings.

Each section is a dict: ``key``, ``title``, ``claim``, ``measured`` (a sentence built from
``numbers``), ``numbers``, ``agree`` (True / False; the rule is in ``rule``), ``figures``
(paths relative to the report) and optionally ``table`` (Markdown).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

from hil.experiments.report_body import fig4d, fig4e, fig4f, fig5, fig6, fmt

PAPER_ESTIMATOR_MS = 0.2
PAPER_WBC_MS = {2: 0.7, 4: 1.1}
TIMING_FACTOR = 2.0
"""Timings "agree" within this factor of the paper's (another CPU, Python and piqp instead of
CVXGEN's generated C)."""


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
    bw = {k: fmt(v["bandwidth_hz"], "Hz") for k, v in n.items()}
    return {
        "key": "fig4a",
        "title": "Fig. 4a: torque tracking, Bode of PI, FF and FF+P",
        "claim": "The basic PI tracks torque poorly; the feed-forward of the inverted motor model "
        "with the friction estimate (FF) and FF with a P gain widen the bandwidth; the ~15 ms "
        "phase lag left comes from running the torque loop on the PC behind the delayed link.",
        "measured": f"−3 dB bandwidth on the board: PI {bw['pi_onboard']}, FF {bw['ff_onboard']}, "
        f"FF+P {at_least}{bw['ffp_onboard']}; FF+P on the PC: {bw['ffp_pc_15ms']}. Lag at 1 Hz: "
        f"FF+P on the board {fmt(n['ffp_onboard']['phase_lag_ms_at_1hz'], 'ms')}, on the PC "
        f"{fmt(n['ffp_pc_15ms']['phase_lag_ms_at_1hz'], 'ms')} "
        f"({fmt(b['pc_minus_onboard_lag_ms'], 'ms')} more).",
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
        f"{fmt(med['estimators_ms_2_contacts'], 'ms')}, WBC (build + solve) "
        f"{fmt(med['wbc_ms_2_contacts'], 'ms')} with 2 contacts (stance), "
        f"{fmt(med['wbc_ms_3_contacts'], 'ms')} with 3 (three_contacts).",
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


def _table_cell(text: str) -> str:
    """``text`` inside a Markdown table cell (its pipes escaped)."""
    return text.replace("|", r"\|")


def markdown(report: dict[str, Any]) -> str:
    st = report["settings"]
    head = [
        "# The paper, reproduced on the emulator",
        "",
        f"`hil report{' --quick' if st['quick'] else ''}`: COMAN as built (seed 1 of each "
        "scenario's tolerances; the controllers know the nominal robot), "
        f"CPU {st['cpu']}, {st['wall_s'] / 60:.1f} min in all. Scenario runs: "
        + (f"{st['scenario_s']:g} s each." if st["scenario_s"] else "each file's duration."),
        "",
        "| | the paper | agree |",
        "|---|---|---|",
    ]
    head += [
        f"| {s['title']} | {_table_cell(s['claim'])} | {'yes' if s['agree'] else '**no**'} |"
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
