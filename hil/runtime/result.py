"""What a run leaves behind: the trace, timing and ``metrics.json``."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from bus.messages import Fault
from hil.trace import TraceRecorder


@dataclass
class RunResult:
    runtime: str
    seed: int
    trace: TraceRecorder
    sim_time_s: float
    wall_time_s: float
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def rtf(self) -> float:
        return self.sim_time_s / self.wall_time_s if self.wall_time_s > 0 else math.inf

    def run_info(self) -> dict[str, Any]:
        """What every run's ``metrics.json`` starts with: runtime, seed, hash, ticks, timing."""
        tr = self.trace
        return {
            "runtime": self.runtime,
            "seed": self.seed,
            "trace_sha256": tr.sha256,
            "ticks": len(tr.ticks),
            "sim_time_s": self.sim_time_s,
            "wall_time_s": self.wall_time_s,
            "rtf": self.rtf,
        }

    def metrics(self) -> dict[str, Any]:
        """The single-joint metrics (whole-body runs: :func:`hil.body_metrics.body_metrics`)."""
        tr = self.trace
        m = self.run_info()
        m.update(tracking_metrics(tr))
        m["faults"] = fault_report(tr)
        lost = lost_report(tr)
        if lost is not None:
            m["boards_lost"] = lost
        m["counters"] = {
            n: tr.last(n)
            for n in tr.names()
            if any(w in n for w in ("count", "rejected", "trips", "frames", "lost", "late", "miss"))
            or n.endswith(("stale_ticks", "seq_gaps", "saturations", "estops"))
        }
        m["bus"] = {n: tr.last(n) for n in tr.names() if n.startswith("can/")}
        loads = [
            tr.column(n) for n in tr.names() if n.startswith("can/") and n.endswith("bus_load")
        ]
        if loads:
            m["bus_load_median"] = float(np.nanmedian(np.concatenate(loads)))
        external = external_report(tr)
        if external:
            m["external"] = external
        m.update(self.extra)
        return m

    def save_trace(self, out_dir: Path, name: str = "trace.npz") -> Path:
        """The trace's columns in ``out_dir/name`` (numpy ``.npz``): ``names`` (signals),
        ``ticks`` and ``values`` (signals × ticks, float64; NaN where a node logged nothing,
        skipped the tick, or its trace was lost on the way)."""
        tr = self.trace
        names = tr.names()
        out_dir.mkdir(parents=True, exist_ok=True)
        path = out_dir / name
        np.savez_compressed(
            path, names=np.array(names), ticks=np.asarray(tr.ticks), values=tr.columns(names)
        )
        return path

    def write(self, out_dir: Path, metrics: dict[str, Any] | None = None) -> dict[str, Any]:
        """Write ``out_dir/metrics.json``: ``metrics`` if given, else :meth:`metrics`."""
        m = self.metrics() if metrics is None else metrics
        write_metrics(out_dir, m)
        return m


def write_metrics(out_dir: Path, m: dict[str, Any], name: str = "metrics.json") -> Path:
    """``m`` as strict JSON (non-finite floats as null) in ``out_dir/name``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / name
    path.write_text(json.dumps(json_safe(m), indent=2, sort_keys=True))
    return path


def json_safe(x: Any) -> Any:
    """``x`` with every non-finite float replaced by None (strict JSON has no NaN/inf)."""
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: json_safe(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [json_safe(v) for v in x]
    if isinstance(x, np.floating | np.integer | np.bool_):
        return json_safe(x.item())
    return x


def _rms(x: np.ndarray) -> float:
    x = x[np.isfinite(x)]
    return float(np.sqrt(np.mean(x * x))) if x.size else math.nan


def tracking_metrics(tr: TraceRecorder) -> dict[str, Any]:
    """RMS torque error (board: τ_ref vs torque sensor) and position error (PC)."""
    out: dict[str, Any] = {}
    for n in tr.names():
        if n.startswith("board/") and n.endswith("/tau_ref_nm"):
            joint = n.split("/")[1]
            tau = tr.column(f"board/{joint}/torque_nm")
            out.setdefault("rms_torque_error_nm", {})[joint] = _rms(tr.column(n) - tau)
        if n.startswith("pc/") and n.endswith("/q_ref_rad"):
            joint = n.split("/")[1]
            q = tr.column(f"pc/{joint}/status_motor_position_rad")
            out.setdefault("rms_position_error_rad", {})[joint] = _rms(tr.column(n) - q)
    return out


def external_report(tr: TraceRecorder) -> dict[str, dict[str, int]]:
    """An external PC's frames per bus (the gateway's ``gateway/<bus>/<counter>`` signals:
    ``frames_in``, ``frames_out``, ``rejected``); empty without a gateway."""
    out: dict[str, dict[str, int]] = {}
    for n in tr.names():
        if n.startswith("gateway/"):
            _, bus, counter = n.split("/")
            col = tr.column(n)
            col = col[np.isfinite(col)]  # (a real-time node's skipped ticks are NaN)
            out.setdefault(bus, {})[counter] = int(col[-1]) if col.size else 0
    return out


def lost_report(tr: TraceRecorder) -> dict[str, Any] | None:
    """The PC's lost boards (``pc/boards_lost``, ``pc/buses_lost``: a bit per bus in sorted
    order), or None when none was lost: when, which buses, how many boards, and the cause in
    words."""
    if "pc/boards_lost" not in tr.names():
        return None
    count = np.nan_to_num(tr.column("pc/boards_lost"))
    hit = np.flatnonzero(count > 0)
    if not hit.size:
        return None
    buses = sorted({n.split("/")[1] for n in tr.names() if n.startswith("can/")})
    mask = int(np.nan_to_num(tr.column("pc/buses_lost"))[-1])
    lost = [b for i, b in enumerate(buses) if mask >> i & 1]
    at_s = float(tr.ticks[int(hit[0])] * tr.period_ns * 1e-9)
    return {
        "at_s": at_s,
        "buses": lost,
        "boards": int(count[-1]),
        "cause": f"no STATUS from {int(count[-1])} board(s) on {', '.join(lost)} (board host "
        f"dead or bus cut): lost at {at_s:.3f} s; the PC commanded every other board to "
        "DAMPING",
    }


def fault_report(tr: TraceRecorder) -> dict[str, Any]:
    """Every fault bit that was ever raised, per board signal, with the tick it first rose."""
    rep: dict[str, Any] = {}
    for n in tr.names():
        if n.startswith("board/") and n.endswith("/faults"):
            col = np.nan_to_num(tr.column(n)).astype(np.int64)
            seen = int(np.bitwise_or.reduce(col)) if col.size else 0
            first = {}
            for bit in Fault:
                if bit and seen & bit:
                    first[bit.name] = float(
                        tr.ticks[int(np.argmax(col & bit != 0))] * tr.period_ns * 1e-9
                    )
            rep[n.split("/")[1]] = {
                "ever": first,
                "final": [b.name for b in Fault if b and int(col[-1]) & b],
            }
    return rep
