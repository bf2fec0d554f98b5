"""Real-time mode (``clock: realtime``) in both runtimes: runs complete, the rig tracks its
sine, and ``metrics.json``'s ``realtime`` figures exist and agree with each other. Real-time
runs are not deterministic and this machine is shared: nothing here asserts a wall-clock
threshold tighter than a loose band."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from bus.errors import ConfigError
from hil.config import CONFIG_DIR, load_scenario
from hil.runtime import run_file, run_scenario
from hil.runtime.inprocess import run_inprocess

RIG = CONFIG_DIR / "single_joint.yaml"
STANCE = CONFIG_DIR / "scenarios" / "stance.yaml"
RIG_RMS_BOUND_RAD = 0.12  # lockstep: ~0.076 rad over 3 s (sine of 0.3 rad, hand at 2 s)


def _check_consistent(rt: dict[str, Any], ticks: int) -> None:
    """The figures of one real-time loop agree with each other (see hil.runtime.realtime)."""
    assert rt["clock"] == "realtime" and rt["ticks"] == ticks
    assert 0 <= rt["deadline_misses"] <= ticks
    assert rt["deadline_miss_rate"] == pytest.approx(rt["deadline_misses"] / ticks)
    assert rt["slip_s"] >= 0
    # wall = ticks · P + slip (run late, no burst), so the rate follows from the slip
    period_s = rt["period_us"] * 1e-6
    assert rt["wall_s"] == pytest.approx(ticks * period_s + rt["slip_s"], rel=1e-9)
    assert rt["achieved_rate_hz"] == pytest.approx(ticks / rt["wall_s"])
    assert rt["achieved_rate_hz"] <= 1 / period_s * (1 + 1e-9)
    if rt["deadline_misses"] == 0:
        assert rt["slip_s"] == 0
    j = rt["jitter_us"]
    assert 0 <= j["p50"] <= j["p99"] <= j["max"]
    assert rt["late_frames_total"] == sum(sum(v.values()) for v in rt["late_frames"].values())


def test_inprocess_rig_in_real_time(tmp_path: Path) -> None:
    """The single joint (~14x real time in-process when the machine is quiet) keeps a
    rate near 1 kHz, tracks its sine, and — one loop, the project's PC — computes exactly
    what lockstep computes: pacing changes when, never what."""
    m = run_file(RIG, tmp_path, clock="realtime", duration_s=3.0)
    rt = m["realtime"]
    _check_consistent(rt, 3000)
    assert 300 <= rt["achieved_rate_hz"] <= 1000.0 + 1e-6  # loose: a shared machine
    assert rt["late_frames"] == {"rig": {"to_boards": 0, "to_pc": 0}}  # one process
    assert m["rms_position_error_rad"]["joint"] < RIG_RMS_BOUND_RAD
    assert m["wall_time_s"] == pytest.approx(rt["wall_s"])
    lockstep = run_inprocess(load_scenario(RIG, duration_s=3.0))
    assert "realtime" not in lockstep.metrics()
    assert m["trace_sha256"] == lockstep.trace.sha256


@pytest.mark.slow
def test_multiprocess_rig_in_real_time(tmp_path: Path) -> None:
    """Three processes: the plant paces, board host and PC tick on it, nobody waits for a
    CAN batch; what was late or skipped is counted, and the rig still tracks. The board's
    watchdog is 250 ms here, not 20 ms: a PC process this loaded machine does not schedule
    for 20 ms trips it (as it should: COMM_TIMEOUT, latched), which is not what this test
    is about."""
    lenient = tmp_path / "rig_lenient_watchdog.yaml"
    lenient.write_text(f"extends: {RIG}\nboards: {{watchdog_timeout_ms: 250}}\n")
    m = run_file(lenient, tmp_path, runtime="multiprocess", clock="realtime", duration_s=3.0)
    rt = m["realtime"]
    _check_consistent(rt, 3000)
    assert 300 <= rt["achieved_rate_hz"] <= 1000.0 + 1e-6
    assert set(rt["late_frames"]) == {"rig"}
    assert set(rt["nodes"]) >= {"boards", "pc"}
    for role in ("boards", "pc"):
        n = rt["nodes"][role]
        assert n["ticks_run"] + n["ticks_skipped"] == 3000 and n["ticks_run"] > 1000
    assert len(m["trace_sha256"]) == 64
    assert m["rms_position_error_rad"]["joint"] < RIG_RMS_BOUND_RAD * 1.5


@pytest.mark.slow
def test_whole_body_in_real_time_completes_and_counts_its_misses(tmp_path: Path) -> None:
    """The whole body runs slower than real time in-process today (issue 16): in real time
    it still completes every tick, runs late instead of bursting, and says so."""
    m = run_file(STANCE, tmp_path, clock="realtime", duration_s=0.5)
    rt = m["realtime"]
    _check_consistent(rt, 500)
    assert len(m["trace_sha256"]) == 64 and m["sim_time_s"] == pytest.approx(0.5)
    if rt["achieved_rate_hz"] < 990:  # slower than the control rate only by missing
        assert rt["deadline_misses"] > 0 and rt["slip_s"] > 0
    assert m["fell"] is False


def test_an_external_pc_refuses_lockstep() -> None:
    path = CONFIG_DIR / "single_joint_external.yaml"
    with pytest.raises(ConfigError, match="--clock realtime"):
        load_scenario(path, clock="lockstep")
    s = load_scenario(path)
    assert s.clock == "realtime" and s.external_pc
    with pytest.raises(ConfigError, match="needs clock: realtime"):
        run_scenario(s, clock="lockstep")


def test_the_clock_is_a_scenario_field_and_a_run_option() -> None:
    s = load_scenario(RIG, duration_s=0.05)
    assert s.clock == "lockstep"
    assert load_scenario(RIG, clock="realtime").clock == "realtime"
    with pytest.raises(ConfigError, match="clock"):
        load_scenario(RIG, clock="fast")
    r = run_scenario(s, clock="realtime")
    assert r.extra["realtime"]["ticks"] == 50
