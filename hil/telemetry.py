"""Telemetry to Rerun: the trace's signals as scalar time series on the ``sim_time`` timeline.

Modes: ``none``; ``save`` (an ``.rrd`` file, headless/CI); ``spawn`` (a local viewer);
``serve`` (gRPC server + web viewer, for docker). Columns are sent in chunks with
``rr.send_columns`` so logging costs little per tick.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Literal

import numpy as np

from hil.trace import TraceRecorder

RerunMode = Literal["none", "save", "spawn", "serve"]


def entity_path(signal: str) -> str:
    """``board/joint/voltage_v`` → ``signals/board/joint/voltage_v``."""
    return "signals/" + signal.strip("/")


class RerunSink:
    """Streams the columns of a :class:`TraceRecorder` to a Rerun recording."""

    def __init__(self, mode: RerunMode, out_dir: Path, app_id: str = "humanoid_hil") -> None:
        self.mode = mode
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
        for name in signals or trace.names():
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
