"""The OS processes of a multi-process run: started with ``subprocess`` (never ``fork`` after
opening Zenoh), each one's output pumped line by line into its log file and, when asked, to a
callback (``hil up`` prints them prefixed by the node's name); stopped together.

Two kinds of process: *nodes* (they finish when the run is done) and *services* (the Zenoh
router: they must stay up for the whole run; one exiting is a failure like a node's).
"""

from __future__ import annotations

import re
import signal
import socket
import subprocess
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import IO

from bus.errors import PeerTimeoutError
from hil.runtime.fault_log import FAULT_LINE
from hil.runtime.timing import EXIT_GRACE_S

LineSink = Callable[[str, str], None]
"""``(process name, one line of its output without the newline)``."""

_EXC_LINE = re.compile(r"^[A-Za-z_][\w.]*(Error|Exception|Exit|Interrupt)\b.*$", re.M)
STOP_TIMEOUT_S = 10.0
"""A process that has not exited this long after SIGTERM is killed."""


class ProcessGroup:
    """The processes of one run, by name, with their logs in ``log_dir``."""

    def __init__(self, log_dir: Path, env: dict[str, str], on_line: LineSink | None = None):
        self.log_dir = log_dir
        self.env = env
        self.on_line = on_line
        self.procs: dict[str, subprocess.Popen[bytes]] = {}
        self.logs: dict[str, Path] = {}
        self.services: set[str] = set()
        self._pumps: list[threading.Thread] = []

    def start(self, name: str, cmd: Sequence[str], *, service: bool = False) -> int:
        """Start ``cmd`` as process ``name``; returns its pid."""
        log = self.log_dir / (name.replace("/", "_") + ".log")
        self.logs[name] = log
        p = subprocess.Popen(
            list(cmd), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env=self.env
        )
        self.procs[name] = p
        if service:
            self.services.add(name)
        assert p.stdout is not None
        t = threading.Thread(target=self._pump, args=(name, p.stdout, log), daemon=True)
        t.start()
        self._pumps.append(t)
        return p.pid

    def _pump(self, name: str, out: IO[bytes], log: Path) -> None:
        with log.open("wb") as f:
            for raw in iter(out.readline, b""):
                f.write(raw)
                f.flush()
                if self.on_line is not None:
                    self.on_line(name, raw.decode(errors="replace").rstrip("\n"))

    @property
    def nodes(self) -> dict[str, subprocess.Popen[bytes]]:
        return {n: p for n, p in self.procs.items() if n not in self.services}

    def _failed(self, name: str) -> bool:
        """A service that exited at all, or a node that exited with an error (a node that
        exits 0 has run all its ticks — in real time it may end before the supervisor has
        read its last trace chunks, which a missing chunk's timeout still catches)."""
        rc = self.procs[name].poll()
        return rc is not None and (rc != 0 or name in self.services)

    def any_exited(self) -> bool:
        """A node exited with an error before the run ended, or a service exited at all."""
        return any(self._failed(n) for n in self.procs)

    def wait_nodes(self, timeout_s: float) -> None:
        """Wait for every node (not the services) to finish its last tick and exit."""
        for p in self.nodes.values():
            p.wait(timeout=timeout_s)

    def exit_report(self) -> str:
        """Why the run failed: the first process that exited (code and log tail) and, after a
        short grace for its peers to fail too (they time out on it), every other exited
        process's error, the fault lines every process printed (:mod:`hil.runtime.fault_log`)
        and those still running (a stalled node is the one its peers name)."""
        first = next(n for n in self.procs if self._failed(n))
        deadline = time.monotonic() + EXIT_GRACE_S
        while time.monotonic() < deadline and any(p.poll() is None for p in self.nodes.values()):
            time.sleep(0.05)
        self._drain(first)
        tail = self.logs[first].read_text(errors="replace")[-3000:]
        lines = [f"node '{first}' exited with code {self.procs[first].returncode}:\n{tail}"]
        for n, p in self.procs.items():
            if n != first and p.returncode is not None:
                found = list(_EXC_LINE.finditer(self.logs[n].read_text(errors="replace")))
                why = found[-1].group(0) if found else "(no error in its log)"
                lines.append(f"node '{n}' exited with code {p.returncode}: {why}")
        for n in self.procs:
            faults = FAULT_LINE.findall(self.logs[n].read_text(errors="replace"))
            if faults:
                lines.append(f"node '{n}' reported: " + "; ".join(faults[-4:]))
        running = [n for n, p in self.procs.items() if p.returncode is None]
        if running:
            lines.append(f"still running: {', '.join(running)}")
        return "\n".join(lines)

    def _drain(self, name: str, timeout_s: float = 1.0) -> None:
        """Give the pump of an exited process a moment to write its last lines."""
        i = list(self.procs).index(name)
        self._pumps[i].join(timeout=timeout_s)

    def stop(self) -> None:
        """SIGTERM every process still running (SIGCONT too: a stopped one takes SIGTERM only
        then), wait, SIGKILL the ones that do not exit."""
        for p in self.procs.values():
            if p.poll() is None:
                p.terminate()
                if hasattr(signal, "SIGCONT"):
                    p.send_signal(signal.SIGCONT)
        for p in self.procs.values():
            try:
                p.wait(timeout=STOP_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        for t in self._pumps:
            t.join(timeout=2.0)


def wait_listening(endpoint: str, timeout_s: float, alive: Callable[[], bool]) -> None:
    """Block until a TCP ``endpoint`` (``tcp/<host>:<port>``) accepts connections (a health
    check of a router before anyone connects to it). PeerTimeoutError after ``timeout_s``;
    returns early (the caller reports) when ``alive()`` turns false."""
    host, port = endpoint.split("/", 1)[1].rsplit(":", 1)
    host = "127.0.0.1" if host in ("0.0.0.0", "[::]") else host.strip("[]")
    deadline = time.monotonic() + timeout_s
    while alive():
        try:
            with socket.create_connection((host, int(port)), timeout=0.5):
                return
        except OSError:
            if time.monotonic() > deadline:
                raise PeerTimeoutError(
                    f"nothing listens on {endpoint} after {timeout_s:g} s: is the router up?"
                ) from None
            time.sleep(0.05)
