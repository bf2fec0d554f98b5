"""Whole-system runs of the single-joint bench: determinism, bad input, telemetry."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from bus.messages import Fault
from hil.config import CONFIG_DIR, load_scenario
from hil.runtime import run_scenario
from hil.telemetry import (
    ScalarLayout,
    blueprint_views,
    limbs_of,
    read_scalar_series,
    serving_urls,
    stop_serving,
)


@pytest.fixture(scope="module")
def short():
    return load_scenario(CONFIG_DIR / "single_joint.yaml", duration_s=0.6)


def test_inprocess_is_deterministic_and_seed_matters(short) -> None:
    a = run_scenario(short)
    b = run_scenario(short)
    assert a.trace.sha256 == b.trace.sha256
    c = run_scenario(short.model_copy(update={"seed": short.seed + 1}))
    assert c.trace.sha256 != a.trace.sha256


def test_multiprocess_matches_inprocess(short) -> None:
    a = run_scenario(short)
    m = run_scenario(short, runtime="multiprocess")
    assert m.runtime == "multiprocess" and len(m.trace.ticks) == len(a.trace.ticks)
    assert m.trace.sha256 == a.trace.sha256


def test_default_scenario_tracks_and_writes_metrics(tmp_path: Path) -> None:
    s = load_scenario(CONFIG_DIR / "single_joint.yaml", duration_s=2.0)
    r = run_scenario(s, out_dir=tmp_path)
    m = r.write(tmp_path)
    on_disk = json.loads((tmp_path / "metrics.json").read_text())
    for key in ("trace_sha256", "sim_time_s", "wall_time_s", "rtf"):
        assert key in on_disk
    assert on_disk["sim_time_s"] == pytest.approx(2.0)
    assert m["faults"]["joint"]["ever"] == {}
    # the link follows the 0.3 rad sine within a few hundredths of a radian
    assert m["rms_position_error_rad"]["joint"] < 0.05


def test_bad_input_is_flagged_counted_and_survived(tmp_path: Path) -> None:
    s = load_scenario(CONFIG_DIR / "single_joint_bad_input.yaml")
    r = run_scenario(s)
    m = r.write(tmp_path)
    tr = r.trace
    ever = m["faults"]["joint"]["ever"]
    for bit in ("CMD_LENGTH", "UNKNOWN_ID", "CMD_NAN", "CMD_RANGE", "COMM_TIMEOUT"):
        assert bit in ever, (bit, ever)
    # each rose at (or just after) its injection time, in order
    assert ever["CMD_LENGTH"] < ever["CMD_NAN"] < ever["CMD_RANGE"] < ever["COMM_TIMEOUT"]
    c = m["counters"]
    assert c["board/joint/rejected_length"] >= 1
    assert c["board/joint/rejected_nan"] >= 1
    assert c["board/joint/rejected_range"] >= 1
    assert c["board/joint/watchdog_trips"] == 1
    assert c["boardhost/rig/unknown_frames"] >= 1
    # the board kept running: STATUS kept arriving at the PC every tick to the end
    gaps = tr.column("pc/joint/status_seq_gaps")
    assert gaps[-1] == 0
    # after the PC cleared the latched fault, the board is enabled and tracking again
    assert m["faults"]["joint"]["final"] == []
    state = tr.column("board/joint/state")
    t = tr.time_s()
    assert np.all(state[t > 2.2] == 2)  # ENABLED
    faults = tr.column("board/joint/faults").astype(int)
    assert np.any(faults[(t > 1.53) & (t < 1.9)] & int(Fault.COMM_TIMEOUT))


def test_rerun_recording_holds_the_signals(tmp_path: Path) -> None:
    s = load_scenario(CONFIG_DIR / "single_joint.yaml", duration_s=0.7)
    r = run_scenario(s, out_dir=tmp_path, rerun="save")
    series = read_scalar_series(tmp_path / "recording.rrd")
    layout = ScalarLayout(limbs_of(s))
    for signal in (
        "board/joint/tau_ref_nm",
        "board/joint/torque_nm",
        "plant/joint/motor_position_rad",
        "plant/joint/link_position_rad",
        "board/joint/voltage_v",
        "board/joint/current_a",
        "can/rig/bus_load",
    ):
        got = series["/" + layout.path(signal)]
        assert len(got) == 700, signal  # the single joint plots every tick
        np.testing.assert_array_equal(got, r.trace.column(signal))
    assert np.max(series["/bus/rig/bus_load"]) > 0
    # its own blueprint: link angle, τ_ref vs τ, voltage, current, bus load (and the rig)
    views = blueprint_views(tmp_path / "recording.rrd")
    assert views == {
        "link angle (rad)": "TimeSeries", "τ_ref vs τ (N·m)": "TimeSeries",
        "voltage (V)": "TimeSeries", "current (A)": "TimeSeries", "bus load": "TimeSeries",
        "rig": "3D", "faults and events": "TextLog",
    }  # fmt: skip


def test_rerun_serve_mode_serves_the_web_viewer(tmp_path: Path) -> None:
    import urllib.request

    s = load_scenario(CONFIG_DIR / "single_joint.yaml", duration_s=0.2)
    r = run_scenario(s, out_dir=tmp_path, rerun="serve")
    try:
        url = r.extra["telemetry"]["url"]
        assert serving_urls()[-1] == url  # still serving after the run
        with urllib.request.urlopen(url, timeout=10) as resp:
            assert resp.status == 200
            assert b"<html" in resp.read(4096).lower()
    finally:
        stop_serving()
    assert serving_urls() == []
