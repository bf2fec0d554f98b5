"""A real browser on ``--rerun serve``: headless Chromium (Debian's ``chromium``; ``make
browser`` installs it where run as root) opens the web viewer of a short whole-body run,
driven over the DevTools protocol, and takes screenshots until the page shows the recording:
the viewer reports streaming from the run's gRPC server, and it has drawn the robot (its
blue links) and the ghost (green) in the 3D view, the torques and the event log, none of
which the empty viewer has. The screenshot is kept in
``out/test-artifacts/rerun_web_viewer.png``; ``make screenshot`` copies it to the README's
``docs/img/rerun-whole-body.png``."""

from __future__ import annotations

import base64
import io
import json
import os
import re
import shutil
import signal
import subprocess
import time
import urllib.request
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from bus.zenoh.session import free_tcp_port
from hil.config import CONFIG_DIR, load_scenario
from hil.runtime import run_scenario
from hil.telemetry import stop_serving

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
ARTEFACT = Path(__file__).resolve().parents[2] / "out" / "test-artifacts" / "rerun_web_viewer.png"
WIDTH, HEIGHT = 1280, 800
TIMEOUT_S = 600.0  # software rendering (SwiftShader) on a loaded 2-core machine is slow
pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(
        CHROMIUM is None,
        reason="headless Chromium is not installed (Debian: `make browser`, or apt-get "
        "install chromium, as root)",
    ),
]


class DevTools:
    """The DevTools protocol of one page: commands and the events seen so far."""

    def __init__(self, ws_url: str) -> None:
        from websockets.sync.client import ClientConnection, connect

        self.ws: ClientConnection = connect(ws_url, max_size=1 << 28).__enter__()
        self.n = 0
        self.console: list[str] = []

    def call(self, method: str, **params: Any) -> dict[str, Any]:
        self.n += 1
        self.ws.send(json.dumps({"id": self.n, "method": method, "params": params}))
        while True:
            m = json.loads(self.ws.recv(timeout=60))
            if m.get("id") == self.n:
                return dict(m.get("result", {}))
            self._event(m)

    def pump(self, seconds: float) -> None:
        deadline = time.monotonic() + seconds
        while (left := deadline - time.monotonic()) > 0:
            try:
                self._event(json.loads(self.ws.recv(timeout=left)))
            except TimeoutError:
                return

    def _event(self, m: dict[str, Any]) -> None:
        if m.get("method") == "Runtime.consoleAPICalled":
            args = m["params"]["args"]
            self.console.append(
                " ".join(str(a.get("value", a.get("description", ""))) for a in args)
            )

    def screenshot(self) -> tuple[np.ndarray, bytes]:
        """The page as RGB pixels, and as the PNG Chromium made."""
        from PIL import Image

        png = base64.b64decode(self.call("Page.captureScreenshot", format="png")["data"])
        return np.asarray(Image.open(io.BytesIO(png)).convert("RGB")), png


def drawn(rgb: np.ndarray) -> dict[str, int]:
    """What the viewer has drawn, in pixels of the layout of the whole-body blueprint:
    blue (the robot's links) and green (the ghost) in the 3D view (left, below the top
    bar), coloured lines in the torque panel (top right), green ``INFO`` levels of rows of
    the event log (bottom right)."""
    h, w, _ = rgb.shape
    px = rgb.astype(int)
    view = px[int(0.08 * h) : int(0.9 * h), : int(0.55 * w)]
    r, g, b = view[..., 0], view[..., 1], view[..., 2]
    plot = px[int(0.08 * h) : int(0.4 * h), int(0.62 * w) :]
    log = px[int(0.86 * h) : int(0.96 * h), int(0.62 * w) :]
    return {
        "robot": int(((b > r + 40) & (b > g + 15) & (b > 120)).sum()),
        "ghost": int(((g > r + 30) & (g > b + 10)).sum()),
        "plot": int((plot.max(axis=2) - plot.min(axis=2) > 80).sum()),
        "log": int(((log[..., 1] > log[..., 0] + 40) & (log[..., 1] > log[..., 2] + 20)).sum()),
    }


def loaded(seen: dict[str, int]) -> bool:
    """Everything of the run drawn: the viewer ingests the stream in order, a piece per
    frame, and the event log is the last thing a flush logs (after the plots and the 3D
    scene), so rows in the log mean the scene before them is in; an empty viewer (or one
    still loading) has none of these."""
    return seen["robot"] > 300 and seen["ghost"] > 100 and seen["plot"] > 300 and seen["log"] > 50


def test_the_web_viewer_shows_the_served_recording(tmp_path: Path) -> None:
    pytest.importorskip("websockets.sync.client", reason="the dev extra's websockets")
    s = load_scenario(CONFIG_DIR / "scenarios" / "stance.yaml", duration_s=0.1).with_telemetry(
        grpc_port=free_tcp_port(), web_port=free_tcp_port()
    )
    r = run_scenario(s, out_dir=tmp_path, rerun="serve")
    assert CHROMIUM is not None
    log = tmp_path / "chromium.log"
    browser = subprocess.Popen(
        [CHROMIUM, "--headless=new", "--no-sandbox", "--use-angle=swiftshader",
         "--enable-unsafe-swiftshader", "--no-first-run", "--remote-debugging-port=0",
         f"--window-size={WIDTH},{HEIGHT}", f"--user-data-dir={tmp_path / 'profile'}",
         "about:blank"],
        stdout=subprocess.DEVNULL, stderr=log.open("w"), start_new_session=True,
    )  # fmt: skip
    try:
        ws_url = None
        for _ in range(120):
            if m := re.search(r"DevTools listening on (ws://\S+)", log.read_text()):
                ws_url = m.group(1)
                break
            time.sleep(0.5)
        assert ws_url, f"Chromium did not start its DevTools server: {log.read_text()[-2000:]}"
        port = re.search(r":(\d+)/", ws_url).group(1)  # type: ignore[union-attr]
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=10) as f:
            page = next(t for t in json.load(f) if t["type"] == "page")
        dt = DevTools(page["webSocketDebuggerUrl"])
        dt.call("Runtime.enable")
        dt.call("Page.enable")
        dt.call("Emulation.setDeviceMetricsOverride", width=WIDTH, height=HEIGHT,
                deviceScaleFactor=1, mobile=False)  # fmt: skip
        dt.call("Page.navigate", url=r.extra["telemetry"]["url"])
        needle = f"port: {s.telemetry.grpc_port} "  # the viewer's log names the server
        deadline = time.monotonic() + TIMEOUT_S
        while time.monotonic() < deadline:
            dt.pump(10.0)
            streaming = any("Streaming messages from gRPC" in c and needle in c
                            for c in dt.console)  # fmt: skip
            rgb, png = dt.screenshot()
            seen = drawn(rgb)
            if streaming and loaded(seen):
                break
        (tmp_path / "viewer.png").write_bytes(png)
        ARTEFACT.parent.mkdir(parents=True, exist_ok=True)
        ARTEFACT.write_bytes(png)
        assert streaming, f"the viewer never streamed from the run: {dt.console[-20:]}"
        assert loaded(seen), f"not all drawn after {TIMEOUT_S:g} s ({seen}); see {ARTEFACT}"
        assert rgb.shape == (HEIGHT, WIDTH, 3)
    finally:
        stop_serving()
        if "dt" in locals():
            dt.ws.close()
        os.killpg(browser.pid, signal.SIGTERM)
        try:
            browser.wait(timeout=20)
        except subprocess.TimeoutExpired:
            os.killpg(browser.pid, signal.SIGKILL)
            browser.wait()
