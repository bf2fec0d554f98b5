"""A saved whole-body recording, read back with Rerun's own reader (``rerun.chunk``): the
robot in 3D, the ghost, CoM/CoP/force entities, the series, the event log and the blueprint,
with sample counts from the run's ticks and the configured decimation."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

from hil.config import CONFIG_DIR, load_scenario
from hil.runtime.inprocess import run_inprocess
from hil.runtime.multiprocess import run_multiprocess
from hil.runtime.result import RunResult
from hil.telemetry import ScalarLayout, blueprint_views, limbs_of, read_recording
from hil.telemetry.geometry import moving_bodies, robot_model
from hil.telemetry.overlays import FORCE_SCALE_M_PER_N
from hil.telemetry.reader import Entity

STANCE = CONFIG_DIR / "scenarios" / "stance.yaml"
TICKS = 500  # 0.5 s at 1 kHz
RATE_3D, PLOT_HZ = 60, 250
SHAPES = ("Boxes3D:half_sizes", "Capsules3D:lengths", "Cylinders3D:lengths",
          "Ellipsoids3D:half_sizes", "Mesh3D:vertex_positions")  # fmt: skip


def first_ticks_after_boundaries(n_ticks: int, rate_hz: int, control_hz: int = 1000) -> np.ndarray:
    """The ticks a decimation to ``rate_hz`` keeps: the first tick at or after each
    ``i / rate_hz`` (computed here with integers, independently of the sink)."""
    ticks = sorted(
        {-(-i * control_hz // rate_hz) for i in range(n_ticks * rate_hz // control_hz + 2)}
    )
    return np.array([k for k in ticks if k < n_ticks])


@pytest.fixture(scope="module")
def saved(
    tmp_path_factory: pytest.TempPathFactory,
) -> tuple[object, RunResult, dict[str, Entity], Path]:
    out = tmp_path_factory.mktemp("rec")
    s = load_scenario(STANCE, duration_s=TICKS / 1000).with_telemetry(
        rate_3d_hz=RATE_3D, plot_hz=PLOT_HZ
    )
    r = run_inprocess(s, out_dir=out, rerun="save")
    return s, r, read_recording(out / "recording.rrd"), out / "recording.rrd"


def link_names(s: object) -> list[str]:
    m = robot_model(s)
    return [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b) for b in moving_bodies(m)]


def test_every_link_has_geometry_and_a_transform_per_3d_frame(saved) -> None:  # type: ignore[no-untyped-def]
    s, r, rec, _ = saved
    frames = first_ticks_after_boundaries(TICKS, RATE_3D)
    assert len(frames) == 30 and r.extra["telemetry"]["frames_3d"] == 30
    links = link_names(s)
    assert len(links) == 26  # COMAN: the waist and every link below it
    for root in ("/world/robot", "/world/ghost"):
        for link in links:
            e = rec[f"{root}/{link}"]
            times = e.times("Transform3D:translation")
            np.testing.assert_allclose(times, frames * 1e-3, atol=1e-9)
            assert len(e.rows("Transform3D:quaternion")) == len(frames)
            shapes = [
                p for p, g in rec.items()
                if p.startswith(f"{root}/{link}/") and any(c in g.static for c in SHAPES)
            ]  # fmt: skip
            assert shapes, f"{root}/{link} has no geometry"


def test_the_robot_is_where_the_plant_put_it_and_the_ghost_where_the_estimate_did(saved) -> None:  # type: ignore[no-untyped-def]
    _, r, rec, _ = saved
    frames = first_ticks_after_boundaries(TICKS, RATE_3D)
    base = np.stack([r.trace.column(f"plant/base/position_{a}_m")[frames] for a in "xyz"], 1)
    got = np.array([row[0] for row in rec["/world/robot/Waist"].rows("Transform3D:translation")])
    np.testing.assert_allclose(got, base, atol=1e-6)  # float32 in the recording
    est = np.stack([r.trace.column(f"pc/est/staged/base_{a}_m")[frames] for a in "xyz"], 1)
    ghost = np.array([row[0] for row in rec["/world/ghost/Waist"].rows("Transform3D:translation")])
    np.testing.assert_allclose(ghost, est, atol=1e-6)
    # the ghost is the estimate, not a copy of the truth: close (mm), not equal
    foot = [np.array([row[0] for row in rec[f"/world/{w}/LFoot"].rows("Transform3D:translation")])
            for w in ("robot", "ghost")]  # fmt: skip
    gap = np.linalg.norm(foot[0] - foot[1], axis=1)
    assert 0 < gap.max() < 0.02
    # translucent: the ghost's colours have alpha < 255, the robot's are opaque
    alpha = {w: rec[f"/world/{w}/LFoot/l_sole_pad"].static["Boxes3D:colors"][0] & 0xFF
             for w in ("robot", "ghost")}  # fmt: skip
    assert alpha["robot"] == 255 and alpha["ghost"] < 128


def test_com_cop_forces_soles_and_support_polygon(saved) -> None:  # type: ignore[no-untyped-def]
    s, r, rec, _ = saved
    frames = first_ticks_after_boundaries(TICKS, RATE_3D)
    col = r.trace.column
    for k in ("true", "estimated", "reference"):
        assert len(rec[f"/world/com/{k}"].rows("Points3D:positions")) == len(frames), k
    com = np.array([row[0] for row in rec["/world/com/true"].rows("Points3D:positions")])
    true = np.stack([col(f"plant/com/position_{a}_m")[frames] for a in "xyz"], 1)
    np.testing.assert_allclose(com, true, atol=1e-6)
    est = np.array([row[0] for row in rec["/world/com/estimated"].rows("Points3D:positions")])
    assert np.abs(est - true).max() < 0.02  # the nominal model at the estimate
    weight = 0.0
    for foot in ("LFoot", "RFoot"):
        cops = rec[f"/world/feet/{foot}/cop"].rows("Points3D:positions")
        forces = rec[f"/world/feet/{foot}/force"].rows("Arrows3D:vectors")
        origins = rec[f"/world/feet/{foot}/force"].rows("Arrows3D:origins")
        soles = rec[f"/world/feet/{foot}/sole"].rows("LineStrips3D:strips")
        assert len(cops) == len(forces) == len(soles) == len(frames)
        normal = col(f"plant/contact/{foot}/normal_force_n")[frames]
        np.testing.assert_allclose([f[0][2] for f in forces], normal * FORCE_SCALE_M_PER_N,
                                   rtol=1e-5)  # fmt: skip
        np.testing.assert_allclose([o[0] for o in origins], [c[0] for c in cops], atol=1e-7)
        assert all(len(strip[0]) == 5 for strip in soles)  # a closed quadrilateral
        weight += normal[-1]
    m = robot_model(s)
    assert weight == pytest.approx(float(m.body_subtreemass[1]) * 9.81, rel=0.1)
    for c in ("l_foot", "r_foot"):  # the WBC's planned wrench
        planned = rec[f"/world/contacts/{c}/planned"].rows("Arrows3D:vectors")
        assert len(planned) == len(frames) and planned[-1][0][2] > 0.05
    support = rec["/world/support_polygon"].rows("LineStrips3D:strips")
    assert len(support) == len(frames)
    ring = np.array(support[-1][0])
    assert np.allclose(ring[0], ring[-1]) and np.ptp(ring[:, 1]) > 0.2  # both feet inside
    assert "/world/pushes" in rec  # styled, empty without a scripted push


def test_series_follow_the_layout_at_the_plot_rate(saved) -> None:  # type: ignore[no-untyped-def]
    s, r, rec, _ = saved
    plotted = first_ticks_after_boundaries(TICKS, PLOT_HZ)
    assert len(plotted) == 125
    layout = ScalarLayout(limbs_of(s))
    signals = (
        "pc/RKneeSag/tau_ref_nm",
        "plant/RKneeSag/spring_torque_nm",
        "pc/LAnkSag/position_rad",
        "can/waist/bus_load",
        "pc/est/staged/base_x_m",
    )
    for signal in signals:
        e = rec["/" + layout.path(signal)]
        np.testing.assert_allclose(e.times("Scalars:scalars"), plotted * 1e-3, atol=1e-9)
        got = [row[0] for row in e.rows("Scalars:scalars")]
        np.testing.assert_array_equal(got, r.trace.column(signal)[plotted])
    assert layout.path("pc/RKneeSag/tau_ref_nm") == "joints/right_leg/RKneeSag/tau/ref"
    assert layout.path("plant/RKneeSag/spring_torque_nm") == "joints/right_leg/RKneeSag/tau/spring"
    # estimator errors, derived in the sink from the trace
    err = rec["/estimator/staged/error/x_m"].rows("Scalars:scalars")
    x = r.trace.column("pc/est/staged/base_x_m") - r.trace.column("plant/base/position_x_m")
    np.testing.assert_allclose([row[0] for row in err], x[plotted], atol=1e-12)
    for k in ("y_m", "z_m", "yaw_rad", "tilt_rad", "com_z_m"):
        assert len(rec[f"/estimator/kinematic/error/{k}"].rows("Scalars:scalars")) == 125
    # in process, the PC's wall times
    assert len(rec["/timing/pc/wbc_ms"].rows("Scalars:scalars")) == 125
    # every series' legend name and every overlay's style, static
    assert rec["/" + layout.path("pc/RKneeSag/tau_ref_nm")].static["SeriesLines:names"] == [
        "RKneeSag/tau_ref_nm"
    ]
    assert rec["/estimator/staged/error/tilt_rad"].static["SeriesLines:names"] == [
        "staged tilt_rad"
    ]
    assert rec["/timing/pc/wbc_ms"].static["SeriesLines:names"] == ["pc wbc_ms"]
    sole = rec["/world/feet/LFoot/sole"].static
    assert sole["LineStrips3D:radii"] == [pytest.approx(0.002)]
    assert len(sole["LineStrips3D:colors"]) == 1


def test_board_states_are_events(saved) -> None:  # type: ignore[no-untyped-def]
    s, _, rec, _ = saved
    for joint in s.joint_order:
        texts = [row[0] for row in rec[f"/log/boards/{joint}"].rows("TextLog:text")]
        assert texts[0] == f"{joint}: BOOT" and any("→ ENABLED/" in t for t in texts), texts


def test_the_blueprint_is_in_the_file(saved) -> None:  # type: ignore[no-untyped-def]
    s, _, _, path = saved
    views = blueprint_views(path)
    assert views["robot (ghost: estimate)"] == "3D"
    for limb in limbs_of(s):
        assert views[f"{limb}: τ_ref vs τ spring (N·m)"] == "TimeSeries"
    assert views["estimator errors (m, rad)"] == "TimeSeries"
    assert views["bus load"] == "TimeSeries" and views["faults and events"] == "TextLog"


def test_the_multiprocess_runtime_records_the_same_scene(saved, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    s, _, rec, _ = saved
    mp = run_multiprocess(s.model_copy(update={"duration_s": 0.2}), out_dir=tmp_path, rerun="save")
    got = read_recording(tmp_path / "recording.rrd")
    frames = first_ticks_after_boundaries(200, RATE_3D)
    assert mp.extra["telemetry"]["frames_3d"] == len(frames)
    # the same entities but the in-process PC's wall times
    assert set(got) == {p for p in rec if not p.startswith("/timing")}
    for path in ("/world/robot/LFoot", "/world/ghost/RForearm"):
        a = rec[path].rows("Transform3D:translation")[: len(frames)]
        assert got[path].rows("Transform3D:translation") == a  # the same trace, the same poses
    assert blueprint_views(tmp_path / "recording.rrd")["robot (ghost: estimate)"] == "3D"


def test_the_command_line_sets_rates_and_the_ghost(tmp_path: Path) -> None:
    from typer.testing import CliRunner

    from hil.cli import app

    runner = CliRunner()
    out = tmp_path / "run"
    args = ["run", str(STANCE), "--duration", "0.1", "--out", str(out), "--rerun", "save"]
    args += ["--rerun-3d-hz", "30", "--rerun-plot-hz", "0", "--rerun-ghost", "kinematic"]
    r = runner.invoke(app, args)
    assert r.exit_code == 0, r.output
    assert "recording.rrd" in r.output
    rec = read_recording(out / "recording.rrd")
    frames = first_ticks_after_boundaries(100, 30)
    assert len(frames) == 3
    ghost = rec["/world/ghost/Waist"]
    np.testing.assert_allclose(ghost.times("Transform3D:translation"), frames * 1e-3, atol=1e-9)
    est_x = rec["/estimator/kinematic/base_x_m"]  # every tick plotted (0: no decimation)
    assert len(est_x.rows("Scalars:scalars")) == 100
    x = np.array([row[0] for row in est_x.rows("Scalars:scalars")])[frames]
    np.testing.assert_allclose([row[0][0] for row in ghost.rows("Transform3D:translation")], x,
                               atol=1e-6)  # the kinematic estimate places the ghost  # fmt: skip
    bad = runner.invoke(app, ["run", str(STANCE), "--duration", "0.1", "--out", str(out),
                              "--rerun-3d-hz", "5000"])  # fmt: skip
    assert bad.exit_code == 2 and "above the control rate" in " ".join(bad.output.split())
    missing = runner.invoke(app, ["view", str(tmp_path / "none.rrd")])
    assert missing.exit_code == 2 and "no such recording" in " ".join(missing.output.split())


@pytest.mark.parametrize("runtime", ["inprocess", "multiprocess"])
def test_real_time_runs_record_the_robot_too(runtime: str, tmp_path: Path) -> None:
    """``--rerun save`` in real-time mode (``clock: realtime``), both runtimes: the robot,
    the ghost and the blueprint are in the file, one 3D frame per 60 Hz boundary of the
    ticks the run made (the telemetry is off the control path: late ticks drop no frame)."""
    from hil.runtime import run_scenario

    s = load_scenario(STANCE, duration_s=0.2, clock="realtime").with_telemetry(rate_3d_hz=RATE_3D)
    r = run_scenario(s, runtime=runtime, out_dir=tmp_path, rerun="save")
    got = read_recording(tmp_path / "recording.rrd")
    ticks = r.extra["realtime"]["ticks"]
    frames = first_ticks_after_boundaries(ticks, RATE_3D)
    assert r.extra["telemetry"]["frames_3d"] == len(frames)
    for name in link_names(s):
        assert len(got[f"/world/robot/{name}"].rows("Transform3D:translation")) == len(frames)
    assert "/world/ghost/RForearm" in got
    assert blueprint_views(tmp_path / "recording.rrd")["robot (ghost: estimate)"] == "3D"
