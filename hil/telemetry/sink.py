"""The telemetry sink: a run's trace rows to a Rerun recording, off the control path.

The runtimes record every node's signals per tick in a :class:`TraceRecorder` and call
:meth:`RerunSink.flush` every few hundred ticks; the sink reads the new rows and sends, on the
``sim_time`` timeline, the robot in 3D (:mod:`hil.telemetry.scene`, at
``telemetry.rate_3d_hz``), the controller's overlays (:mod:`hil.telemetry.overlays`), the time
series (:mod:`hil.telemetry.series`, every tick or at ``telemetry.plot_hz``) and the event log
(:mod:`hil.telemetry.events`), with the blueprint of :mod:`hil.telemetry.blueprint`. No
component knows about it; the link poses come from forward kinematics on the sink's own model.

What a send costs is mostly Rerun's, per chunk (one per entity and send, ~45 µs of CPU
whatever its rows: ~340 entities for the whole body), so a ``save`` sink sends only when
:data:`SAVE_SEND_TICKS` ticks are pending, and at the last flush (``final``) or
:meth:`RerunSink.close`; the live modes send at every flush.

Modes: ``none``; ``save`` (``OUT/recording.rrd``); ``spawn`` (a native viewer); ``serve``
(gRPC server + web viewer: the URL to open is printed and kept in :attr:`RerunSink.url`; the
server outlives the run until :func:`stop_serving`, which :func:`serve_until_interrupted`
calls on Ctrl-C).
"""

from __future__ import annotations

import socket
import sys
import time
import urllib.parse
from collections.abc import Callable, Mapping, Sequence
from itertools import islice
from pathlib import Path
from typing import Any

import numpy as np

from bus.zenoh.session import free_tcp_port
from hil.telemetry.config import TIMELINE, RerunMode, TelemetryConfig
from hil.telemetry.layout import ScalarLayout, entity_path, limbs_of, telemetry_selection
from hil.trace import TraceRecorder

SAVE_SEND_TICKS = 1000
"""``save``: ticks a send holds at least (the runtimes flush every 500), the last excepted."""

_SERVING: list[tuple[Any, str]] = []
"""The recording streams of ``serve`` sinks and their web viewers' URLs, kept alive after
their run."""


def _port_free(port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        try:
            s.bind(("0.0.0.0", port))
        except OSError:
            return False
    return True


def web_viewer_url(web_port: int, grpc_uri: str) -> str:
    """The address of the web viewer at ``web_port`` showing the gRPC stream ``grpc_uri``."""
    return f"http://127.0.0.1:{web_port}/?url={urllib.parse.quote(grpc_uri, safe='')}"


class RerunSink:
    """Streams the rows of a :class:`TraceRecorder` to a Rerun recording (module doc).

    ``scenario``: the run's :class:`hil.config.Scenario`; with it the recording has the
    robot's layout, 3D scene, events and blueprint, without it only ``signals/<signal>``
    series. ``select``: which trace signals to plot (default: the scenario's selection, or
    all). ``timings``: the PC's per-tick wall-time windows (``estimators_ms``, ``wbc_ms``), in
    process only.
    """

    def __init__(
        self,
        mode: RerunMode,
        out_dir: Path,
        app_id: str = "humanoid_hil",
        select: Callable[[Sequence[str]], list[str]] | None = None,
        *,
        scenario: Any = None,
        timings: Mapping[str, Sequence[float]] | None = None,
    ) -> None:
        self.mode = mode
        self.scenario = scenario
        self.config: TelemetryConfig = (
            scenario.telemetry if scenario is not None else TelemetryConfig()
        )
        self._select = select if select is not None else telemetry_selection(scenario)
        self._chosen: list[str] | None = None
        self._timings = timings
        self.path = out_dir / "recording.rrd"
        self.url: str | None = None
        self.busy_s = 0.0
        """Wall time spent in :meth:`flush` and :meth:`close`, s."""
        self.frames_3d = 0
        self._sent = 0
        self._held: tuple[TraceRecorder, Sequence[str] | None] | None = None
        self._rec: Any = None
        self._parts: Any = None
        if mode == "none":
            return
        import rerun as rr

        t0 = time.perf_counter()
        self._rr = rr
        self._rec = rr.RecordingStream(app_id, recording_id="humanoid-hil-run")
        blueprint = self._blueprint()
        if mode == "save":
            out_dir.mkdir(parents=True, exist_ok=True)
            self._rec.save(str(self.path), default_blueprint=blueprint)
        elif mode == "spawn":
            self._rec.spawn(port=self.config.grpc_port, default_blueprint=blueprint)
        else:
            cfg = self.config
            grpc = cfg.grpc_port if _port_free(cfg.grpc_port) else free_tcp_port()
            web = cfg.web_port if _port_free(cfg.web_port) else free_tcp_port()
            uri = self._rec.serve_grpc(grpc_port=grpc, default_blueprint=blueprint)
            rr.serve_web_viewer(web_port=web, open_browser=False, connect_to=uri)
            self.url = web_viewer_url(web, uri)
            _SERVING.append((self._rec, self.url))
            print(f"rerun: open {self.url} (gRPC {uri})", file=sys.stderr, flush=True)
        if scenario is not None:
            self._parts = _Parts(scenario, self._rec, timings)
        self.busy_s += time.perf_counter() - t0

    def _blueprint(self) -> Any:
        s = self.scenario
        if s is None:
            return None
        from hil.telemetry.blueprint import body_blueprint, joint_blueprint
        from hil.telemetry.series import ESTIMATORS

        limbs = limbs_of(s)
        if s.pc.controller == "whole_body":
            return body_blueprint(limbs, ESTIMATORS, self._timings is not None)
        bus, joints = next(iter(limbs.items()))
        return joint_blueprint(bus, joints[0], has_3d=True)

    # ------------------------------------------------------------------ per chunk

    def flush(
        self, trace: TraceRecorder, signals: Sequence[str] | None = None, *, final: bool = False
    ) -> None:
        """Send every tick recorded since the last send (``signals``: plot these instead of
        the selection); ``save`` holds them until :data:`SAVE_SEND_TICKS` are pending, or
        ``final`` (the run's last flush)."""
        if self._rec is None or len(trace.ticks) == self._sent:
            return
        if self.mode == "save" and not final and len(trace.ticks) - self._sent < SAVE_SEND_TICKS:
            self._held = (trace, signals)
            return
        self._held = None
        t0 = time.perf_counter()
        lo, hi = self._sent, len(trace.ticks)
        if signals is None:
            if self._chosen is None:
                names = trace.names()
                self._chosen = self._select(names) if self._select else list(names)
            signals = self._chosen
        ticks = np.asarray(trace.ticks[lo:hi], dtype=np.int64)
        t_s = ticks.astype(np.float64) * (trace.period_ns * 1e-9)
        if self.scenario is None:
            self._flush_signals(trace, signals, lo, hi, t_s)
        else:
            self.frames_3d += self._parts.flush(self._rec, trace, signals, lo, hi, ticks, t_s)
        self._sent = hi
        self.busy_s += time.perf_counter() - t0

    def _flush_signals(
        self, trace: TraceRecorder, signals: Sequence[str], lo: int, hi: int, t_s: np.ndarray
    ) -> None:
        rr = self._rr
        times = [rr.TimeColumn(TIMELINE, duration=t_s)]
        for name, vals in zip(signals, trace.columns(signals, lo, hi), strict=True):
            self._rec.send_columns(
                entity_path(name), indexes=times, columns=rr.Scalars.columns(scalars=vals)
            )

    def stats(self) -> dict[str, Any]:
        """What the sink did: mode, ticks sent, 3D frames, wall time spent in it (s), the
        recording's path (``save``) or the viewer's URL (``serve``)."""
        out: dict[str, Any] = {"mode": self.mode, "ticks": self._sent,
                               "frames_3d": self.frames_3d, "busy_s": self.busy_s}  # fmt: skip
        if self.mode == "save":
            out["path"] = str(self.path)
        if self.url is not None:
            out["url"] = self.url
        return out

    def close(self) -> None:
        """Send what is held, flush the stream; ``save`` closes the file, ``serve`` keeps
        serving."""
        if self._rec is None:
            return
        if self._held is not None:
            self.flush(*self._held, final=True)
        t0 = time.perf_counter()
        self._rec.flush()
        if self.mode == "save":
            self._rec.disconnect()
        self.busy_s += time.perf_counter() - t0


class _Parts:
    """The recording's parts for one scenario: the 3D scene, overlays and their static data
    at once; the event log and the series at the first flush (they need the trace's names)."""

    def __init__(
        self, scenario: Any, rec: Any, timings: Mapping[str, Sequence[float]] | None
    ) -> None:
        from hil.telemetry.geometry import robot_model
        from hil.telemetry.overlays import Overlays
        from hil.telemetry.scene import RobotScene
        from hil.telemetry.series import TIMINGS

        cfg: TelemetryConfig = scenario.telemetry
        self.scenario = scenario
        self.control_hz = float(scenario.rates.control_hz)
        self.rate_3d = cfg.rate_3d_hz
        self.plot_hz = cfg.plot_hz or self.control_hz
        self.layout = ScalarLayout(limbs_of(scenario))
        model = robot_model(scenario)
        whole_body = scenario.pc.controller == "whole_body"
        # the whole-body PC logs each estimator's base pose and the measured angles
        self.scene = RobotScene(model, cfg.ghost if whole_body else None)
        self.feet = _foot_bodies(scenario)
        contacts = scenario.whole_body_pc.wbc.contacts if whole_body else ()
        self.overlays = (
            Overlays(model, self.feet, contacts, scenario.plant.pushes) if whole_body else None
        )
        self.timings = {k: timings[k] for k in TIMINGS if k in timings} if timings else None
        self.scene.log_static(rec)
        if self.overlays is not None:
            self.overlays.log_styles(rec)
        self.series: Any = None
        self.events: Any = None
        self.per_frame: tuple[str, ...] = ()
        self.extra: list[str] = []

    def flush(
        self,
        rec: Any,
        trace: TraceRecorder,
        chosen: Sequence[str],
        lo: int,
        hi: int,
        ticks: np.ndarray,
        t_s: np.ndarray,
    ) -> int:
        """One chunk of rows ``[lo, hi)``; returns how many 3D frames it logged. A signal
        the trace lacks reads as NaN, and what needs it is not drawn."""
        from hil.telemetry.batch import Columns

        if self.series is None:
            from hil.telemetry.events import EventLog
            from hil.telemetry.series import SeriesLogger

            names = set(trace.names())
            self.series = SeriesLogger(self.layout, chosen, names)
            self.series.log_styles(rec, self.timings is not None)
            self.events = EventLog(names, self.scenario.joint_order, self.feet)
            overlays = self.overlays
            self.per_frame = (*self.scene.signals, *(overlays.signals if overlays else ()))
            self.extra = list(dict.fromkeys([*self.series.derived_signals, *self.per_frame,
                                             *self.events.signals]))  # fmt: skip
        series, events, overlays = self.series, self.events, self.overlays
        per_frame_signals, extra = self.per_frame, self.extra
        block = trace.columns([*series.chosen, *extra], lo, hi)
        chosen_vals, extra_vals = block[: len(series.chosen)], block[len(series.chosen) :]
        row = dict(zip(extra, extra_vals, strict=True))

        plot = _rows(ticks, self.plot_hz, self.control_hz)
        derived = {s: row[s][plot] for s in series.derived_signals}
        timings = None
        if self.timings is not None:
            timings = {}
            for k, window in self.timings.items():
                # the window's last hi - lo entries are this chunk's ticks (one per tick)
                tail = np.array(list(islice(reversed(window), hi - lo))[::-1], dtype=float)
                if tail.size == hi - lo:
                    timings[k] = tail[plot]
        plots = Columns(t_s[plot])
        series.add(plots, chosen_vals[:, plot], derived, timings)
        plots.send(rec)

        frames = _rows(ticks, self.rate_3d, self.control_hz)
        if frames.size:
            per_frame = {s: row[s][frames] for s in per_frame_signals}
            scene = Columns(t_s[frames])
            true, ghost = self.scene.log_frames(rec, scene, per_frame)
            if overlays is not None:
                overlays.add(scene, per_frame, true, ghost)
            scene.send(rec)
        events.log(rec, t_s, {s: row[s] for s in events.signals})
        return int(frames.size)


def _rows(ticks: np.ndarray, rate_hz: float, control_hz: float) -> np.ndarray:
    from hil.telemetry.poses import frame_rows

    return frame_rows(ticks, rate_hz, control_hz)


def _foot_bodies(scenario: Any) -> tuple[str, ...]:
    """The plant's foot bodies (none without a contact report)."""
    contacts = scenario.plant_config().contacts
    return tuple(contacts.foot_bodies) if contacts is not None else ()


def serving_urls() -> list[str]:
    """The web-viewer URLs of the ``serve`` sinks still serving, oldest first."""
    return [url for _, url in _SERVING]


def stop_serving() -> None:
    """Shut the gRPC servers of every ``serve`` sink down."""
    while _SERVING:
        _SERVING.pop()[0].disconnect()


def serve_until_interrupted() -> None:
    """Keep the ``serve`` sinks' servers up until Ctrl-C (returns at once if none)."""
    if not _SERVING:
        return
    try:
        while True:
            time.sleep(0.5)
    except KeyboardInterrupt:
        pass
    finally:
        stop_serving()
