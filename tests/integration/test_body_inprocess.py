"""The whole robot in the in-process lockstep: 23 boards on five CAN FD buses, the PC seeing
it only through CAN and the IMU/F-T topics. A short stance run enables every board, runs the
legs and waist in TORQUE mode and the arms in POSITION mode, stays up, and repeats bit for
bit."""

from __future__ import annotations

import numpy as np
import pytest

from bus.messages import BoardState, Mode
from hil.config import CONFIG_DIR, load_scenario
from hil.runtime.inprocess import run_inprocess
from hil.runtime.topology import topology
from hil.telemetry import ScalarLayout, limbs_of, read_scalar_series
from pc_controller.whole_body import TIMING_WINDOW_TICKS

STANCE = CONFIG_DIR / "scenarios" / "stance.yaml"


@pytest.fixture(scope="module")
def runs():
    s = load_scenario(STANCE).model_copy(update={"duration_s": 0.4})
    return s, run_inprocess(s), run_inprocess(s)


def test_same_seed_same_trace(runs) -> None:
    _, a, b = runs
    assert a.trace.sha256 == b.trace.sha256


def test_every_board_enabled_in_its_mode_without_faults(runs) -> None:
    s, r, _ = runs
    tr = r.trace
    arms = set(s.pc.position_joints)
    assert arms and len(arms) < len(s.joint_order)
    for j in s.joint_order:
        assert tr.last(f"board/{j}/state") == BoardState.ENABLED, j
        want = Mode.POSITION if j in arms else Mode.TORQUE
        assert tr.last(f"board/{j}/mode") == want, j
        assert tr.column(f"board/{j}/faults").max() == 0, j
    assert tr.last("pc/wbc/qp_failures") == 0
    assert tr.last("pc/faults") == 0


def test_the_robot_stands_and_the_controller_tracks(runs) -> None:
    s, r, _ = runs
    tr = r.trace
    z = tr.column("plant/base/position_z_m")
    assert z.min() > s.fell_base_height_m
    assert tr.column("plant/contact/other_bodies_count").max() == 0
    com = np.stack([tr.column(f"plant/com/position_{a}_m") for a in "xyz"], axis=1)
    ref = np.stack([tr.column(f"pc/ref/com/{a}_m") for a in "xyz"], axis=1)
    assert np.linalg.norm(com - ref, axis=1)[100:].max() < 0.01
    # the torque the board measures follows what the WBC asked for (knee carries ~5.7 N·m)
    tau = tr.column("board/RKneeSag/torque_nm")[200:]
    ref_tau = tr.column("pc/RKneeSag/tau_ref_nm")[200:]
    assert abs(np.mean(tau - ref_tau)) < 0.5
    assert -8 < np.mean(ref_tau) < -3


def test_trace_has_every_node_in_order(runs) -> None:
    s, r, _ = runs
    assert topology(s).node_names == ["plant", *(f"boards/{b}" for b in sorted(s.buses)), "pc"]
    names = r.trace.names()
    for prefix in ("plant/", "board/", "boardhost/", "pc/", "can/"):
        assert any(n.startswith(prefix) for n in names), prefix


def test_rerun_recording_holds_the_whole_body_selection(tmp_path) -> None:  # type: ignore[no-untyped-def]
    # every tick plotted here (the scenarios' default is 200 Hz: tests/integration/
    # test_rerun_recording.py checks the decimation)
    s = load_scenario(STANCE).model_copy(update={"duration_s": 0.15}).with_telemetry(plot_hz=None)
    r = run_inprocess(s, out_dir=tmp_path, rerun="save")
    series = read_scalar_series(tmp_path / "recording.rrd")
    layout = ScalarLayout(limbs_of(s))
    for signal in (
        "plant/base/position_z_m",
        "plant/com/position_x_m",
        "pc/est/staged/base_z_m",
        "pc/est/kinematic/yaw_rad",
        "pc/ref/com/z_m",
        "pc/RKneeSag/tau_ref_nm",
        "plant/RKneeSag/spring_torque_nm",
        "plant/RKneeSag/current_a",
        "can/left_leg/bus_load",
    ):
        got = series["/" + layout.path(signal)]
        np.testing.assert_array_equal(got, r.trace.column(signal))
    assert np.max(series["/bus/left_leg/bus_load"]) > 0
    # the selection: no per-board internals (the trace has them, the recording need not)
    assert not any("/board/" in k or "/tau/board" in k for k in series)
    assert len(series) < len(r.trace.names()) / 2


def test_pc_wall_times_are_kept_per_tick_in_a_bounded_window(runs) -> None:
    _, r, _ = runs
    timings = r.extra["pc_timings_ms"]
    for key in ("wbc_ms", "estimators_ms"):
        series = timings[key]
        assert len(series) == 400 and min(series) > 0.0, key  # one per tick of the 0.4 s run
        assert series.maxlen == TIMING_WINDOW_TICKS  # a long real-time run stays bounded
