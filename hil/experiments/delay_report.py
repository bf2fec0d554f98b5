"""The delay-placement sweep's outputs: one row per (delay, placement) from its cells'
records, the claims decided from the measured numbers, ``results.csv``, ``results.md``,
``summary.json`` and the two plots."""

from __future__ import annotations

import csv
import itertools
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from hil.experiments.common import write_json
from hil.experiments.plots import Line, Panel, save_panels
from hil.runtime.result import json_safe

COLUMNS = (
    "delay_ms", "placement", "pc_kp_v_per_nm",
    "stance_fell", "stance_com_rms_error_m", "stance_torso_rms_error_rad",
    "stance_torque_rms_error_nm",
    "yaw_fell", "yaw_com_rms_error_m", "yaw_torso_rms_error_rad", "yaw_torque_rms_error_nm",
    "yaw_torque_lag_ms_at_1hz",
    "push_front_n_s", "push_side_n_s",
    "joint_phase_lag_ms_at_1hz", "joint_gain_db_at_1hz",
    "faults",
)  # fmt: skip
# At 0 ms one way the PC loop still has its shortest round trip: the command and the STATUS
# each wait one CAN cycle and one PC tick (~3–4 ms at 1 kHz), so "close" allows that much lag
# and a quarter of the impulse (one bisection step of the quick search). At 7.5 ms one way the
# link adds 15 ms of round trip: "measurably worse" is at least 10 ms more lag than on board
# and a smaller survivable impulse (the smaller of front and side).
CLOSE_LAG_MS, CLOSE_IMPULSE_REL = 5.0, 0.25
WORSE_LAG_MS = 10.0


def fault_of(rec: dict[str, Any]) -> str | None:
    """What went wrong in a cell's run: its error, or the board faults it raised (None: no)."""
    if "error" in rec:
        return str(rec["error"])
    raised = rec.get("faults_raised") or {}
    return ", ".join(f"{j} {sorted(f)}" for j, f in sorted(raised.items())) or None


def _fault_text(kind: str, rec: dict[str, Any]) -> str | None:
    if "error" in rec:
        return f"{kind}: {rec['error']}"
    fault = fault_of(rec)
    return None if fault is None else f"{kind}: board faults {fault}"


def row_of(
    records: dict[str, dict[str, Any]],
    delay_ms: float,
    placement: str,
    pc_kp: float | None = None,
) -> dict[str, Any]:
    """One (delay, placement) row; a cell that raised a fault or broke has None for its
    numbers and says why in ``faults``. ``pc_kp``: the PC loop's P gain (PC rows)."""
    row: dict[str, Any] = {
        "delay_ms": delay_ms,
        "placement": placement,
        "pc_kp_v_per_nm": pc_kp if placement == "pc" else None,
    }
    faults = []
    for kind in ("stance", "yaw"):
        rec = records[kind]
        bad = _fault_text(kind, rec)
        ok = bad is None
        if bad:
            faults.append(bad)
        row[f"{kind}_fell"] = rec.get("fell") if ok else None
        for k in ("com_rms_error_m", "torso_rms_error_rad", "torque_rms_error_nm"):
            row[f"{kind}_{k}"] = rec.get(k) if ok else None
    row["yaw_torque_lag_ms_at_1hz"] = (
        records["yaw"].get("torque_lag_ms") if _fault_text("yaw", records["yaw"]) is None else None
    )
    for d in ("front", "side"):
        rec = records[f"push_{d}"]
        bad = _fault_text(f"push_{d}", rec)
        if bad:
            faults.append(bad)
        row[f"push_{d}_n_s"] = rec.get("survived_n_s") if bad is None else None
    rec = records["bode"]
    bad = _fault_text("joint", rec)
    if bad:
        faults.append(bad)
    row["joint_phase_lag_ms_at_1hz"] = rec.get("phase_lag_ms_at_1hz") if bad is None else None
    row["joint_gain_db_at_1hz"] = rec.get("gain_db_at_1hz") if bad is None else None
    row["faults"] = "; ".join(faults)
    return row


def _impulse(row: dict[str, Any]) -> float | None:
    xs = [row[f"push_{d}_n_s"] for d in ("front", "side")]
    return None if any(x is None for x in xs) else min(xs)


def claims(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """The issue's claims from the rows: at 0 ms the placements are close, at 7.5 ms one way
    the PC loop is worse in phase lag and survivable impulse, and the PC's phase lag grows
    with the delay. A claim whose numbers are missing (a fault, a cell not swept) is None."""
    at = {(r["delay_ms"], r["placement"]): r for r in rows}
    out: dict[str, Any] = {}

    def figures(d: float) -> tuple[list[Any], list[Any]] | None:
        """([lag on board, lag on PC], [impulse on board, on PC]) at delay ``d``."""
        a, b = at.get((d, "onboard")), at.get((d, "pc"))
        if a is None or b is None:
            return None
        lags = [a["joint_phase_lag_ms_at_1hz"], b["joint_phase_lag_ms_at_1hz"]]
        return lags, [_impulse(a), _impulse(b)]

    zero = figures(0.0)
    if zero is not None:
        (la, lb), (ia, ib) = zero
        holds = None
        if None not in (la, lb, ia, ib):
            holds = abs(lb - la) <= CLOSE_LAG_MS and abs(ib - ia) <= CLOSE_IMPULSE_REL * max(ia, ib)
        out["close_at_0ms"] = {
            "holds": holds,
            "lag_ms": [la, lb],
            "impulse_n_s": [ia, ib],
            "within": {"lag_ms": CLOSE_LAG_MS, "impulse_rel": CLOSE_IMPULSE_REL},
        }
    paper = figures(7.5)
    if paper is not None:
        (la, lb), (ia, ib) = paper
        worse = None if None in (la, lb, ia, ib) else lb - la >= WORSE_LAG_MS and ib < ia
        out["pc_worse_at_7_5ms"] = {
            "holds": worse,
            "lag_ms": [la, lb],
            "impulse_n_s": [ia, ib],
            "by": {"lag_ms": WORSE_LAG_MS},
        }
    pc = sorted(
        (r["delay_ms"], r["joint_phase_lag_ms_at_1hz"]) for r in rows if r["placement"] == "pc"
    )
    pc = [(d, lag) for d, lag in pc if lag is not None]
    if len(pc) >= 2:
        out["pc_lag_follows_delay"] = {
            "holds": all(b[1] > a[1] for a, b in itertools.pairwise(pc)),
            "delay_ms": [d for d, _ in pc],
            "lag_ms": [lag for _, lag in pc],
        }
    return out


def summarise(
    cells: list[dict[str, Any]],
    records: list[dict[str, Any]],
    delays_ms: Sequence[float],
    placements: Sequence[str],
    settings: dict[str, Any],
    pc_gains: dict[float, dict[str, Any]] | None = None,
) -> dict[str, Any]:
    """The summary of a sweep: its rows (delay-major), claims, every cell's record and, in
    ``pc_gain_tuning``, how each delay's PC gain was chosen (``pc_gains``)."""
    by: dict[tuple[float, str], dict[str, dict[str, Any]]] = {}
    for c, r in zip(cells, records, strict=True):
        by.setdefault((c["delay_ms"], c["placement"]), {})[c["kind"]] = r
    keys = [(d, p) for d in delays_ms for p in placements]
    gains = pc_gains or {}
    rows = [row_of(by[k], *k, gains.get(k[0], {}).get("kp_v_per_nm")) for k in keys]
    return json_safe(
        {
            "rows": rows,
            "claims": claims(rows),
            "records": {f"{d:g}ms/{p}": by[(d, p)] for d, p in keys},
            "settings": settings,
            "pc_gain_tuning": {f"{d:g}ms": g for d, g in gains.items()},
        }
    )


def _cell(v: Any) -> str:
    if v is None:
        return "—"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.4g}" if math.isfinite(v) else "nan"
    return str(v)


def markdown(summary: dict[str, Any]) -> str:
    titles = (
        "delay (ms, one way)", "loop", "PC P gain (V/N·m)", "stance fell", "stance CoM RMS (mm)",
        "stance torso RMS (mrad)", "stance τ RMS (N·m)", "yaw fell", "yaw CoM RMS (mm)",
        "yaw torso RMS (mrad)", "yaw τ RMS (N·m)", "yaw τ lag @1 Hz (ms)", "push front (N·s)",
        "push side (N·s)", "joint lag @1 Hz (ms)", "joint gain @1 Hz (dB)", "faults",
    )  # fmt: skip
    head = "| " + " | ".join(titles) + " |"
    lines = [
        "# Delay and torque-loop placement (the whole COMAN)",
        "",
        "One row per PC-link delay and placement of the joint torque loops; a cell whose run "
        "raised a board fault shows — and says why in the last column.",
        "",
        head,
        "|" + "---|" * (head.count("|") - 1),
    ]
    scale = {"com_rms_error_m": 1e3, "torso_rms_error_rad": 1e3}
    for r in summary["rows"]:
        cells = [_cell(r["delay_ms"]), r["placement"]]
        for k in COLUMNS[2:-1]:
            v = r[k]
            f = next((s for suffix, s in scale.items() if k.endswith(suffix)), 1.0)
            cells.append(_cell(v * f if isinstance(v, float) else v))
        cells.append(r["faults"] or "")
        lines.append("| " + " | ".join(cells) + " |")
    lines += ["", "Claims (decided from the numbers above):", ""]
    for k, c in summary["claims"].items():
        verdict = {True: "holds", False: "does NOT hold", None: "not decided (numbers missing)"}
        lines.append(f"- `{k}`: {verdict[c['holds']]} — {c}")
    return "\n".join(lines) + "\n"


def write_outputs(out: Path, summary: dict[str, Any]) -> None:
    out.mkdir(parents=True, exist_ok=True)
    with (out / "results.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(COLUMNS))
        w.writeheader()
        for r in summary["rows"]:
            w.writerow({k: r[k] for k in COLUMNS})
    (out / "results.md").write_text(markdown(summary))
    write_json(out / "summary.json", summary)
    _plots(out, summary["rows"])


def _plots(out: Path, rows: list[dict[str, Any]]) -> None:
    placements = sorted({r["placement"] for r in rows})

    def line(p: str, key: str, style: str, label: str) -> Line:
        pts = [(r["delay_ms"], r[key]) for r in rows if r["placement"] == p and r[key] is not None]
        return Line([d for d, _ in pts], [v for _, v in pts], style, label)

    delay = "PC link delay, one way (ms)"
    impulses = [
        line(p, f"push_{d}_n_s", style, f"{p} loop, {d}")
        for p in placements
        for d, style in (("front", "-o"), ("side", "--s"))
    ]
    save_panels(
        out / "impulse_vs_delay.png",
        [Panel(impulses, "largest survived impulse (N·s)")],
        xlabel=delay,
        title="Push recovery against the PC link's delay",
    )
    lags = [
        ln
        for p in placements
        for ln in (
            line(p, "joint_phase_lag_ms_at_1hz", "-o", f"{p} loop: single joint τ/τ_ref"),
            line(p, "yaw_torque_lag_ms_at_1hz", "--s", f"{p} loop: whole body, 1 Hz rotation"),
        )
    ]
    save_panels(
        out / "phase_lag_vs_delay.png",
        [Panel(lags, "torque phase lag at 1 Hz (ms)")],
        xlabel=delay,
        title="Torque tracking lag against the PC link's delay",
    )
