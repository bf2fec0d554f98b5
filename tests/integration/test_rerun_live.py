"""``--rerun spawn`` and ``--rerun serve`` in both runtimes: what reaches a viewer.

A viewer here is Rerun's own CLI saving what it receives (``rerun --port P --save F``: what
``spawn`` finds listening and streams to; ``rerun URL --save F``: a client of ``serve``'s
gRPC server), so the test reads what a viewer would show with Rerun's reader."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest

from bus.zenoh.session import free_tcp_port
from hil.config import CONFIG_DIR, load_scenario
from hil.runtime import run_scenario
from hil.telemetry import blueprint_views, read_recording, serving_urls, stop_serving

STANCE = CONFIG_DIR / "scenarios" / "stance.yaml"
RERUN = shutil.which("rerun", path=str(Path(sys.executable).parent))
pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(RERUN is None, reason="the rerun CLI (rerun-sdk) is not installed"),
    # a viewer's file has no footer until it closes: the reader scans it, and says so
    pytest.mark.filterwarnings("ignore:RRD file has no footer"),
]


@contextmanager
def rerun_cli(*args: str) -> Iterator[subprocess.Popen[bytes]]:
    """Rerun's CLI in its own process group, stopped with Ctrl-C (SIGINT) at the end."""
    assert RERUN is not None
    p = subprocess.Popen([RERUN, *args], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                         start_new_session=True)  # fmt: skip
    try:
        yield p
    finally:
        os.killpg(p.pid, signal.SIGINT)
        try:
            p.wait(timeout=20)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()


def wait_for_frames(path: Path, entity: str, frames: int, timeout_s: float = 60.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if path.exists() and path.stat().st_size > 0:
            try:
                got = read_recording(path).get(entity)
            except Exception:  # a message half written: read again
                got = None
            if got is not None and len(got.rows("Transform3D:translation")) >= frames:
                return
        time.sleep(0.5)
    raise AssertionError(f"{entity}: fewer than {frames} frames reached {path}")


def check(path: Path) -> None:
    rec = read_recording(path)
    assert len(rec["/world/robot/LFoot"].rows("Transform3D:translation")) == 6  # 0.1 s at 60 Hz
    assert len(rec["/world/ghost/LFoot"].rows("Transform3D:translation")) == 6
    assert "/world/robot/LFoot/l_sole_pad" in rec and "/world/com/true" in rec
    assert blueprint_views(path)["robot (ghost: estimate)"] == "3D"


@pytest.mark.parametrize("runtime", ["inprocess", "multiprocess"])
def test_spawn_streams_to_the_viewer_it_finds(runtime: str, tmp_path: Path) -> None:
    port = free_tcp_port()
    got = tmp_path / "viewer.rrd"
    s = load_scenario(STANCE, duration_s=0.1).with_telemetry(grpc_port=port)
    with rerun_cli("--port", str(port), "--save", str(got)):
        time.sleep(2.0)  # the stand-in viewer listening
        r = run_scenario(s, runtime=runtime, out_dir=tmp_path, rerun="spawn")
        assert r.extra["telemetry"]["frames_3d"] == 6
        wait_for_frames(got, "/world/robot/LFoot", 6)
    check(got)


@pytest.mark.parametrize("runtime", ["inprocess", "multiprocess"])
def test_serve_keeps_serving_the_run_after_it(runtime: str, tmp_path: Path) -> None:
    s = load_scenario(STANCE, duration_s=0.1).with_telemetry(
        grpc_port=free_tcp_port(), web_port=free_tcp_port()
    )
    r = run_scenario(s, runtime=runtime, out_dir=tmp_path, rerun="serve")
    try:
        url = r.extra["telemetry"]["url"]
        assert url in serving_urls() and f":{s.telemetry.web_port}/?url=" in url
        grpc = f"rerun+http://127.0.0.1:{s.telemetry.grpc_port}/proxy"
        got = tmp_path / "client.rrd"
        with rerun_cli(grpc, "--save", str(got), "--port", str(free_tcp_port())):
            wait_for_frames(got, "/world/robot/LFoot", 6)  # the whole run, after it ended
        check(got)
    finally:
        stop_serving()
