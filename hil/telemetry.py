"""Telemetry to Rerun: the trace's signals as scalar time series on the ``sim_time`` timeline.

Modes: ``none``; ``save`` (an ``.rrd`` file, headless/CI); ``spawn`` (a local viewer);
``serve`` (gRPC server + web viewer, for docker). Columns are sent in chunks with
``rr.send_columns`` so logging costs little per tick.
"""

from __future__ import annotations

import fnmatch
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Literal

import numpy as np

from hil.trace import TraceRecorder

RerunMode = Literal["none", "save", "spawn", "serve"]


BODY_SIGNALS = (
    "plant/base/*", "plant/com/*", "plant/contact/*", "plant/push_active",
    "plant/*/spring_torque_nm", "plant/*/link_position_rad", "plant/*/voltage_v",
    "plant/*/current_a", "pc/est/*", "pc/ref/*", "pc/wbc/*", "pc/faults",
    "pc/*/tau_ref_nm", "can/*/bus_load*", "can/*/late_frames", "can/*/deadline_misses",
)  # fmt: skip
"""What a whole-body recording holds (the trace has ~900 signals per tick, 230 MB per 10 s):
true and estimated base and CoM, references, contacts, per-joint torque (reference and spring),
link angle, voltage and current, bus load and faults."""


def select_signals(patterns: Sequence[str]) -> Callable[[Sequence[str]], list[str]]:
    """A selector keeping the signals matching any of the shell-style ``patterns``."""

    def select(names: Sequence[str]) -> list[str]:
        return [n for n in names if any(fnmatch.fnmatchcase(n, p) for p in patterns)]

    return select


def telemetry_selection(scenario: object) -> Callable[[Sequence[str]], list[str]] | None:
    """The whole body records :data:`BODY_SIGNALS`; the single joint records everything."""
    if getattr(getattr(scenario, "pc", None), "controller", "") == "whole_body":
        return select_signals(BODY_SIGNALS)
    return None


def entity_path(signal: str) -> str:
    """``board/joint/voltage_v`` → ``signals/board/joint/voltage_v``."""
    return "signals/" + signal.strip("/")


class RerunSink:
    """Streams the columns of a :class:`TraceRecorder` to a Rerun recording."""

    def __init__(
        self,
        mode: RerunMode,
        out_dir: Path,
        app_id: str = "humanoid_hil",
        select: Callable[[Sequence[str]], list[str]] | None = None,
    ) -> None:
        """``select``: which of the trace's signals to send (default: all of them)."""
        self.mode = mode
        self._select = select
        self._chosen: list[str] | None = None
        self.path = out_dir / "recording.rrd"
        self._sent = 0
        self._rec = None
        if mode == "none":
            return
        import rerun as rr

        self._rr = rr
        self._rec = rr.RecordingStream(app_id, recording_id="humanoid-hil-run")
        if mode == "save":
            out_dir.mkdir(parents=True, exist_ok=True)
            self._rec.save(str(self.path))
        elif mode == "spawn":
            self._rec.spawn()
        else:
            uri = self._rec.serve_grpc()
            rr.serve_web_viewer(connect_to=uri, open_browser=False)

    def flush(self, trace: TraceRecorder, signals: Sequence[str] | None = None) -> None:
        """Send every tick recorded since the last flush."""
        if self._rec is None or len(trace.ticks) == self._sent:
            return
        rr = self._rr
        lo, hi = self._sent, len(trace.ticks)
        t = np.asarray(trace.ticks[lo:hi], dtype=np.int64) * trace.period_ns
        times = rr.TimeColumn("sim_time", duration=t.astype(np.float64) * 1e-9)
        if signals is None:
            if self._chosen is None:
                names = trace.names()
                self._chosen = self._select(names) if self._select else list(names)
            signals = self._chosen
        for name in signals:
            vals = trace.column(name, lo, hi)
            self._rec.send_columns(
                entity_path(name), indexes=[times], columns=rr.Scalars.columns(scalars=vals)
            )
        self._sent = hi

    def close(self) -> None:
        if self._rec is not None:
            self._rec.flush()
            if self.mode == "save":
                self._rec.disconnect()


def read_scalar_series(path: Path) -> dict[str, np.ndarray]:
    """Every scalar series of a saved ``.rrd`` recording, by entity path, read back with
    Rerun's own reader (for checks and offline analysis)."""
    import rerun.chunk as rc

    series: dict[str, list[float]] = {}
    for chunk in rc.RrdReader(str(path)).store().stream().to_chunks():
        rb = chunk.to_record_batch()
        names = rb.schema.names
        if "Scalars:scalars" not in names:
            continue
        vals = [v[0] for v in rb.column(names.index("Scalars:scalars")).to_pylist()]
        series.setdefault(str(chunk.entity_path), []).extend(vals)
    return {k: np.asarray(v) for k, v in series.items()}
