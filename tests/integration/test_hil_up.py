"""``hil up``: the whole system as OS processes through a Zenoh router of the project's own
(``hil router``), bit-identical to in-process; a node killed makes it exit non-zero naming
that node, in bounded time, leaving no process behind."""

from __future__ import annotations

import json
import os
import queue
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from bus.zenoh.session import loopback_endpoint
from hil.config import CONFIG_DIR
from hil.runtime import load_scenario, run_scenario

ROOT = Path(__file__).resolve().parents[2]
SINGLE_JOINT = CONFIG_DIR / "single_joint.yaml"
ENV = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
UP_TIMEOUT_S = 120.0
"""Far above a healthy run's seconds: a hang fails the test instead of stalling the suite."""


def hil_up(*args: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "hil.cli", "up", *args],
        cwd=ROOT,
        env=ENV,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )


def lines_of(proc: subprocess.Popen[str]) -> queue.Queue[str | None]:
    """``proc``'s output lines as they come (None at its end)."""
    q: queue.Queue[str | None] = queue.Queue()

    def pump() -> None:
        assert proc.stdout is not None
        for line in proc.stdout:
            q.put(line.rstrip("\n"))
        q.put(None)

    threading.Thread(target=pump, daemon=True).start()
    return q


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def test_hil_up_through_a_router_matches_inprocess(tmp_path: Path) -> None:
    router = loopback_endpoint()
    proc = hil_up(
        str(SINGLE_JOINT), "--duration", "0.5", "--out", str(tmp_path), "--router", router
    )
    out, _ = proc.communicate(timeout=UP_TIMEOUT_S)
    assert proc.returncode == 0, out
    for name in ("router", "plant", "boards/rig", "pc"):
        assert f"hil up: started {name} pid" in out, out
    for node in ("plant", "boards/rig", "pc"):
        assert f"hil up: {node} ready" in out, out
    assert re.search(r"^\s+router \| router \S+ listening on " + re.escape(router), out, re.M)
    assert re.search(r"t\s+0\.500 / 0\.500 s\s+RTF", out), out
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    ref = run_scenario(load_scenario(SINGLE_JOINT, duration_s=0.5))
    assert metrics["trace_sha256"] == ref.trace.sha256


@pytest.mark.slow
def test_hil_up_of_the_whole_body_one_process_per_bus_matches_inprocess(tmp_path: Path) -> None:
    stance = CONFIG_DIR / "scenarios" / "stance.yaml"
    proc = hil_up(
        str(stance), "--duration", "0.3", "--out", str(tmp_path), "--router", loopback_endpoint()
    )
    out, _ = proc.communicate(timeout=UP_TIMEOUT_S * 2)
    assert proc.returncode == 0, out
    for bus in ("left_arm", "left_leg", "right_arm", "right_leg", "waist"):
        assert f"hil up: started boards/{bus} pid" in out, out
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    ref = run_scenario(load_scenario(stance, duration_s=0.3))
    assert metrics["trace_sha256"] == ref.trace.sha256


@pytest.mark.parametrize("victim", ["boards/rig", "router"])
def test_hil_up_names_the_process_that_died(victim: str, tmp_path: Path) -> None:
    proc = hil_up(
        str(SINGLE_JOINT),
        *("--duration", "600", "--out", str(tmp_path), "--router", loopback_endpoint()),
    )
    q = lines_of(proc)
    pids: dict[str, int] = {}
    seen: list[str] = []
    try:
        deadline = time.monotonic() + UP_TIMEOUT_S
        while True:
            line = q.get(timeout=max(deadline - time.monotonic(), 0.1))
            assert line is not None, "\n".join(seen)
            seen.append(line)
            m = re.match(r"hil up: started (\S+) pid (\d+)", line)
            if m:
                pids[m.group(1)] = int(m.group(2))
            if line == "hil up: pc ready":
                break
        os.kill(pids[victim], signal.SIGKILL)
        code = proc.wait(timeout=UP_TIMEOUT_S)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    while (line := q.get(timeout=10)) is not None:
        seen.append(line)
    out = "\n".join(seen)
    assert code == 1, out
    assert f"hil up failed: node '{victim}' exited with code -9" in out, out
    for name, pid in pids.items():
        assert not alive(pid), f"{name} (pid {pid}) still runs after hil up exited"


def test_hil_up_in_real_time_reports_the_boards_watchdog_when_the_pc_dies(
    tmp_path: Path,
) -> None:
    """The PC killed in real time: the boards go on on the plant's clock, latch COMM_TIMEOUT
    and print it as it happens; hil up exits 1 naming the PC and quotes the boards' fault."""
    proc = hil_up(
        str(SINGLE_JOINT),
        *("--clock", "realtime", "--duration", "600", "--out", str(tmp_path)),
        *("--router", loopback_endpoint(), "--peer-timeout", "5"),
    )
    q = lines_of(proc)
    pids: dict[str, int] = {}
    seen: list[str] = []
    try:
        deadline = time.monotonic() + UP_TIMEOUT_S
        while True:
            line = q.get(timeout=max(deadline - time.monotonic(), 0.1))
            assert line is not None, "\n".join(seen)
            seen.append(line)
            m = re.match(r"hil up: started (\S+) pid (\d+)", line)
            if m:
                pids[m.group(1)] = int(m.group(2))
            if line == "hil up: pc ready":
                break
        time.sleep(1.0)  # under way
        os.kill(pids["pc"], signal.SIGKILL)
        code = proc.wait(timeout=UP_TIMEOUT_S)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    while (line := q.get(timeout=10)) is not None:
        seen.append(line)
    out = "\n".join(seen)
    assert code == 1, out
    assert "hil up failed: node 'pc' exited with code -9" in out, out
    fault = "fault: boards/rig: board joint faults COMM_TIMEOUT at t"
    assert re.search(r"boards/rig \| " + fault, out), out  # as it happened
    assert f"node 'boards/rig' reported: {fault}" in out, out  # and in the report
