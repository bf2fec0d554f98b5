"""``hil up``: the whole node graph as OS processes on this machine, docker-compose style.

It is the multi-process runtime (:func:`hil.runtime.multiprocess.run_multiprocess`, one code
path) laid out by the scenario's ``deploy`` section (a Zenoh router when it names one, one
board-host process per CAN bus or all in one), with what a person at the bench wants to see:
every process's output prefixed by its name, the health handshake (each node ready before
the clock starts), a live status line (simulated time, real-time factor, bus loads, deadline
misses, faults), a clean stop on Ctrl-C/SIGTERM or when any process dies, and an error that
names the node that failed.
"""

from __future__ import annotations

import math
import signal
import threading
import time
from pathlib import Path
from types import FrameType
from typing import Any

from rich.console import Console
from rich.live import Live
from rich.text import Text

from hil.config import Scenario
from hil.runtime.multiprocess import ROUTER, RunMonitor, run_multiprocess
from hil.runtime.result import RunResult
from hil.runtime.topology import topology
from hil.telemetry import RerunMode
from hil.trace import TraceRecorder

STATUS_PERIOD_S = 0.25
"""Wall seconds between two updates of the status line."""
STATUS_LINE_PERIOD_S = 2.0
"""Wall seconds between two printed status lines (:class:`StatusLines`)."""


class UpMonitor(RunMonitor):
    """Prints the processes, the handshake and the log lines; keeps the status line."""

    status_period_s = STATUS_PERIOD_S
    prefix = "hil up"

    def __init__(self, console: Console, scenario: Scenario) -> None:
        self.console = console
        self.period_s = 1.0 / scenario.rates.control_hz
        self.buses = list(topology(scenario).bus_names)
        self.faults = [f"board/{j}/faults" for j in scenario.joint_order]
        self.status = Text("hil up: starting")
        self.live = Live(self.status, console=console, auto_refresh=False, transient=False)
        self._lock = threading.Lock()
        self._shown = 0.0

    def line(self, name: str, text: str) -> None:
        self.console.print(f"{name:>12} | {text}", markup=False, highlight=False, soft_wrap=True)

    def started(self, name: str, pid: int) -> None:
        self.console.print(
            f"{self.prefix}: started {name} pid {pid}", highlight=False, soft_wrap=True
        )

    def ready(self, node: str) -> None:
        self.console.print(f"{self.prefix}: {node} ready", highlight=False, soft_wrap=True)

    def progress(self, trace: TraceRecorder, ticks: int, n_ticks: int, wall_s: float) -> None:
        now = time.monotonic()
        if ticks < n_ticks and now - self._shown < self.status_period_s:
            return
        self._shown = now
        sim = ticks * self.period_s
        rtf = sim / wall_s if wall_s > 0 else float("nan")
        loads = " ".join(f"{b} {100 * _last(trace, f'can/{b}/bus_load'):.0f}%" for b in self.buses)
        misses = sum(int(_last(trace, f"can/{b}/deadline_misses")) for b in self.buses)
        faulted = [f.split("/")[1] for f in self.faults if _last(trace, f) != 0.0]
        fault_text = (
            f"faults {len(faulted)}: {', '.join(faulted[:4])}" if faulted else "faults none"
        )
        with self._lock:
            self.status.plain = (
                f"t {sim:7.3f} / {n_ticks * self.period_s:.3f} s  RTF {rtf:5.2f}  "
                f"bus load {loads}  deadline misses {misses}  {fault_text}"
            )
            self.show()

    def trace_gap(self, node: str, first: int, ticks: int) -> None:
        t = first * self.period_s
        self.console.print(
            f"{self.prefix}: trace of {node} lost {ticks} ticks from t {t:.3f} s on the way "
            "(NaN rows, counted in trace_ticks_lost)",
            highlight=False,
            soft_wrap=True,
        )

    def show(self) -> None:
        self.live.refresh()


def _last(trace: TraceRecorder, name: str) -> float:
    """The signal's value at the last hashed tick; 0 where it has none or it is NaN (in real
    time a tick a node skipped, or whose trace was lost on the way)."""
    v = trace.last(name, 0.0)
    return v if math.isfinite(v) else 0.0


class StatusLines(UpMonitor):
    """The same figures as lines, every ``STATUS_LINE_PERIOD_S`` (``hil supervise`` in a
    container: a log, not a terminal)."""

    status_period_s = STATUS_LINE_PERIOD_S
    prefix = "supervisor"

    def show(self) -> None:
        self.console.print(f"status: {self.status.plain}", highlight=False, soft_wrap=True)


def up(
    scenario: Scenario,
    console: Console,
    *,
    out_dir: Path,
    rerun: RerunMode = "none",
) -> RunResult:
    """Run ``scenario`` as ``hil up`` does (see the module doc). SIGTERM stops it as Ctrl-C
    does (KeyboardInterrupt): every process is stopped before this returns or raises."""
    deploy = scenario.deploy
    roles = topology(scenario).process_roles(deploy.boards)
    monitor = UpMonitor(console, scenario)
    layout = ", ".join(([ROUTER] if deploy.router else []) + roles + ["supervisor"])
    console.print(f"hil up: {scenario.name}: {layout}", highlight=False, soft_wrap=True)
    previous = _stop_on_sigterm()
    try:
        with monitor.live:
            result = run_multiprocess(
                scenario,
                out_dir=out_dir,
                rerun=rerun,
                roles=roles,
                router=deploy.router,
                on_line=monitor.line,
                monitor=monitor,
            )
    finally:
        signal.signal(signal.SIGTERM, previous)
        if not console.is_terminal:  # no live line there: its last state, on a line of its own
            console.print()
    return result


def _stop_on_sigterm() -> Any:
    def on_term(signum: int, frame: FrameType | None) -> None:
        raise KeyboardInterrupt("SIGTERM")

    return signal.signal(signal.SIGTERM, on_term)
