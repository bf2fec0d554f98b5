"""``pc: {controller: external}``: the emulated rig runs alone in real time and a separate
program — python-can, cantools and the DBC only (``examples/external_controller.py``) — drives
it over ``hil_zenoh`` at the endpoint the emulator writes to ``OUT/external.json``.

Wall-clock figures here are loose by design (real time, a shared machine); the one tight
bound is the PC link's: 15 ms each way in simulated time can only take longer in wall time.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from bus.can.codec import DBC_PATH
from bus.messages import Fault
from hil.config import CONFIG_DIR

HERE = Path(__file__).parent
EXTERNAL = HERE.parents[1] / "examples" / "external_controller.py"
SCENARIO = CONFIG_DIR / "single_joint_external.yaml"
COMM_TIMEOUT = int(Fault.COMM_TIMEOUT)


def _drive(
    tmp: Path,
    scenario: Path,
    runtime: str,
    emulate_s: float,
    command_s: float,
    extra: tuple[str, ...] = (),
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Start the emulator (``hil run``), then the external program at the endpoint it
    announced; return (the program's summary, the emulator's metrics.json)."""
    out = tmp / "run"
    log = (tmp / "emulator.log").open("wb")
    emu = subprocess.Popen(
        [sys.executable, "-m", "hil.cli", "run", str(scenario), "--runtime", runtime,
         "--duration", str(emulate_s), "--out", str(out)],
        stdout=log, stderr=subprocess.STDOUT,
    )  # fmt: skip
    try:
        info_path = out / "external.json"
        deadline = time.monotonic() + 120
        while not info_path.exists():
            assert emu.poll() is None, (tmp / "emulator.log").read_text()
            assert time.monotonic() < deadline, "the emulator never announced its endpoint"
            time.sleep(0.1)
        info = json.loads(info_path.read_text())
        assert info["interface"] == "hil_zenoh" and info["channels"] == ["rig"]
        result = tmp / "external.json"
        ext = subprocess.run(
            [sys.executable, str(EXTERNAL), "--connect", info["connect"][0],
             "--channel", "rig", "--robot", info["robot"], "--dbc", str(DBC_PATH),
             "--seconds", str(command_s), "--out", str(result), *extra],
            capture_output=True, timeout=180,
        )  # fmt: skip
        assert ext.returncode == 0, ext.stderr.decode()
        assert emu.wait(timeout=180) == 0, (tmp / "emulator.log").read_text()
    finally:
        if emu.poll() is None:
            emu.kill()
        log.close()
    return json.loads(result.read_text()), json.loads((out / "metrics.json").read_text())


@pytest.mark.slow
@pytest.mark.parametrize("runtime", ["inprocess", "multiprocess"])
def test_an_external_program_drives_the_rig(tmp_path: Path, runtime: str) -> None:
    ext, m = _drive(tmp_path, SCENARIO, runtime, emulate_s=6.0, command_s=4.0)
    # the program enabled the board, commanded a 1 Hz sine and the link followed it
    assert ext["enabled_position_seen"]
    assert ext["status_frames"] > 1000 and ext["commands_sent"] > 1000
    lo, hi = ext["position_range_rad"]
    assert lo < -0.2 and hi > 0.2  # the reference swings ±0.3 rad
    assert ext["rms_error_rad"] < 0.1
    assert ext["round_trip_ms_median"] is not None and ext["round_trips"] > 100
    # the emulator ran in real time, took the program's frames, rejected none
    rt = m["realtime"]
    assert rt["ticks"] == 6000 and 0 <= rt["deadline_misses"] <= rt["ticks"]
    gw = m["external"]["rig"]
    assert gw["frames_in"] > 1000 and gw["frames_out"] > 1000 and gw["rejected"] == 0
    assert m["bus"]["can/rig/frames_delivered"] == gw["frames_out"]


@pytest.mark.slow
def test_the_pc_link_applies_to_external_frames(tmp_path: Path) -> None:
    """15 ms each way and 10 % loss: a command's echo comes back no sooner than 30 ms, and
    the boards → PC losses are counted at the rate injected."""
    scenario = tmp_path / "external_delayed.yaml"
    scenario.write_text(
        f"extends: {SCENARIO}\npc_link: {{latency_ns: 15000000, loss_probability: 0.1}}\n"
    )
    ext, m = _drive(tmp_path, scenario, "inprocess", emulate_s=4.0, command_s=2.5)
    assert ext["round_trips"] > 20
    assert ext["round_trip_ms_median"] >= 30.0
    lost, delivered = m["bus"]["can/rig/frames_lost"], m["bus"]["can/rig/frames_delivered"]
    assert 0.05 < lost / (lost + delivered) < 0.15


def test_the_whole_body_runs_alone_with_every_bus_open(tmp_path: Path) -> None:
    """COMAN with an external PC and nobody connected (no wait): the gateway sends every
    board's STATUS out on each of the five buses and announces where to connect."""
    from hil.config import load_scenario
    from hil.runtime import run_scenario

    stance = CONFIG_DIR / "scenarios" / "stance.yaml"
    pc = {"controller": "external", "wait_for_controller_s": 0}
    s = load_scenario(stance, pc=pc, clock="realtime", duration_s=0.2)
    r = run_scenario(s, out_dir=tmp_path)
    m = r.metrics()
    info = json.loads((tmp_path / "external.json").read_text())
    assert info["robot"] == "coman" and info["channels"] == sorted(m["external"])
    assert len(info["channels"]) == 5 and "imu" not in r.trace.names()
    for bus, c in m["external"].items():
        assert c["frames_in"] == 0 and c["frames_out"] > 0, bus
    assert r.extra["realtime"]["ticks"] == 200


@pytest.mark.slow
def test_a_cut_zenoh_link_trips_the_watchdog_and_resumes_by_command(tmp_path: Path) -> None:
    """The program's sessions closed at 1.5 s and reopened 0.4 s later: the board latches
    COMM_TIMEOUT (its 20 ms watchdog) and goes to FAULT in DAMPING, STATUS shows it after
    the reopening, the program re-enables with ClearFaults and the rig tracks again; both
    processes exit cleanly (nothing hangs)."""
    ext, m = _drive(
        tmp_path, SCENARIO, "inprocess", emulate_s=6.0, command_s=4.0,
        extra=("--cut-at", "1.5", "--cut-for", "0.4"),
    )  # fmt: skip
    cut = ext["cut"]
    assert cut["reopened_s"] - cut["closed_s"] >= 0.4
    assert cut["faults_after"] & COMM_TIMEOUT  # latched while cut, reported after
    assert cut["recovered_s"] is not None  # back in ENABLED/POSITION after the reopening
    assert ext["reenables"] >= 1 and ext["rms_error_rad"] < 0.15
    c = m["counters"]
    assert c["board/joint/watchdog_trips"] >= 1
    assert "COMM_TIMEOUT" in m["faults"]["joint"]["ever"]
    # re-enabled by command: not in FAULT at the end (the program's stop left it IDLE)
    assert m["faults"]["joint"]["final"] == []
