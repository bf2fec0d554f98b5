"""The telemetry package's parts: geometry from MJCF (every geom type, read back from a saved
recording), forward kinematics, frame decimation, the series layout, the event log."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest
import rerun as rr

from bus.errors import ConfigError
from bus.messages import BoardState, Fault, Mode
from hil.config import CONFIG_DIR, load_scenario
from hil.telemetry import BODY_SIGNALS, ScalarLayout, read_recording, select_signals
from hil.telemetry.events import EventLog
from hil.telemetry.geometry import CAPSULE, log_links, moving_bodies, shapes_of
from hil.telemetry.overlays import convex_hull, sole_corners
from hil.telemetry.poses import Kinematics, frame_count, frame_rows, qpos_source

MJCF = """
<mujoco>
  <asset>
    <mesh name="tet" vertex="0 0 0  0.1 0 0  0 0.1 0  0 0 0.1"/>
  </asset>
  <worldbody>
    <geom name="floor" type="plane" size="3 3 0.1"/>
    <body name="base" pos="0 0 1">
      <freejoint/>
      <geom name="box" type="box" size="0.1 0.05 0.02" pos="0.01 0.02 0.03"
            quat="0.9238795 0 0.3826834 0"/>
      <geom name="cap" type="capsule" size="0.02 0.1" pos="0 0.1 0" euler="0.3 0.2 0.1"/>
      <body name="arm" pos="0.2 0 0">
        <joint name="hinge" type="hinge" axis="0 1 0"/>
        <geom name="cyl" type="cylinder" size="0.03 0.05" pos="0.05 0 0" euler="0 1.2 0"/>
        <geom name="ball" type="sphere" size="0.04" pos="0.1 0 0"/>
        <geom name="egg" type="ellipsoid" size="0.04 0.02 0.01" pos="0 0 0.1"/>
        <geom name="tetra" type="mesh" mesh="tet" pos="0 0 -0.1" euler="0.5 0 0"/>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


def _quat_mat(xyzw: list[float]) -> np.ndarray:
    m = np.empty(9)
    mujoco.mju_quat2Mat(m, np.array([xyzw[3], xyzw[0], xyzw[1], xyzw[2]]))
    return m.reshape(3, 3)


def test_every_geom_type_is_drawn_where_mujoco_puts_it(tmp_path: Path) -> None:
    """Log the model's links, read the file back, compose each body's pose with each shape's
    and compare with MuJoCo's own geom poses (a random configuration)."""
    model = mujoco.MjModel.from_xml_string(MJCF)
    data = mujoco.MjData(model)
    data.qpos[:7] = [0.3, -0.2, 0.9, 0.9, 0.1, -0.3, 0.2]
    data.qpos[7] = 0.7
    mujoco.mj_kinematics(model, data)
    rec = rr.RecordingStream("test", recording_id="geom")
    rec.save(str(tmp_path / "g.rrd"))
    links = moving_bodies(model)
    paths = log_links(rec, "world/robot", model, links)
    rec.flush()
    rec.disconnect()
    got = read_recording(tmp_path / "g.rrd")
    assert set(paths.values()) == {"world/robot/base", "world/robot/arm"}

    def world(body: int, local: np.ndarray) -> np.ndarray:
        return data.xpos[body] + data.xmat[body].reshape(3, 3) @ local

    for g in range(1, model.ngeom):  # all but the floor
        body = int(model.geom_bodyid[g])
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g)
        e = got[f"/{paths[body]}/{name}"].static
        R_geom = data.geom_xmat[g].reshape(3, 3)
        R_body = data.xmat[body].reshape(3, 3)
        kind = int(model.geom_type[g])
        if kind == CAPSULE:  # Rerun: from its translation along +z for its length
            start = world(body, np.array(e["Capsules3D:translations"][0]))
            axis = R_body @ _quat_mat(e["Capsules3D:quaternions"][0]) @ [0, 0, 1]
            length = e["Capsules3D:lengths"][0]
            np.testing.assert_allclose(start + axis * length / 2, data.geom_xpos[g], atol=1e-6)
            np.testing.assert_allclose(axis, R_geom[:, 2], atol=1e-6)
            assert e["Capsules3D:radii"][0] == pytest.approx(0.02)
        elif name == "tetra":
            verts = np.array(e["Mesh3D:vertex_positions"])
            vert0 = model.mesh_vert[: model.mesh_vertnum[0]]
            np.testing.assert_allclose([world(body, v) for v in verts],
                                       [data.geom_xpos[g] + R_geom @ v for v in vert0],
                                       atol=1e-6)  # fmt: skip
            assert len(e["Mesh3D:triangle_indices"]) == 4
        else:
            key = {"box": "Boxes3D", "cyl": "Cylinders3D", "ball": "Ellipsoids3D",
                   "egg": "Ellipsoids3D"}[name]  # fmt: skip
            np.testing.assert_allclose(world(body, np.array(e[f"{key}:centers"][0])),
                                       data.geom_xpos[g], atol=1e-6)  # fmt: skip
            R = R_body @ _quat_mat(e[f"{key}:quaternions"][0])
            np.testing.assert_allclose(R, R_geom, atol=1e-6)
            if key == "Cylinders3D":
                assert e["Cylinders3D:lengths"][0] == pytest.approx(0.1)
            elif name == "ball":
                np.testing.assert_allclose(e["Ellipsoids3D:half_sizes"][0], [0.04] * 3)
            else:
                np.testing.assert_allclose(e[f"{key}:half_sizes"][0], model.geom_size[g],
                                           rtol=1e-6)  # fmt: skip


def test_kinematics_matches_a_forward_pass_and_fills_qpos_by_name() -> None:
    model = mujoco.MjModel.from_xml_string(MJCF)
    src, skipped = qpos_source(model, [f"b{i}" for i in range(7)], "j/{joint}")
    assert src.signals == (*(f"b{i}" for i in range(7)), "j/hinge") and skipped == []
    values = np.array([[0.1, 0.2], [0, 0], [1, 1.1], [1, 1], [0, 0], [0, 0], [0, 0], [0.3, -0.4]])
    qpos = src.qpos(model.qpos0, values)
    links = moving_bodies(model)
    f = Kinematics(model, links).frames(qpos)
    data = mujoco.MjData(model)
    for i in range(2):
        data.qpos[:] = qpos[i]
        mujoco.mj_forward(model, data)
        np.testing.assert_allclose(f.body_pos[i], data.xpos)
        np.testing.assert_allclose(f.com[i], data.subtree_com[links[0]], atol=1e-12)
        np.testing.assert_allclose(f.body_quat_xyzw[i][:, [3, 0, 1, 2]], data.xquat)


@pytest.mark.parametrize("rate", [60.0, 250.0, 333.0, 1000.0])
def test_frames_are_the_first_tick_after_each_boundary_whatever_the_chunks(rate: float) -> None:
    ticks = np.arange(2000)
    whole = frame_rows(ticks, rate, 1000.0)
    assert whole.size == frame_count(2000, rate, 1000.0)
    assert whole.size == int(np.floor(1999 * rate / 1000)) + 1
    chunked = np.concatenate([frame_rows(ticks[a : a + 500], rate, 1000.0) + a
                              for a in range(0, 2000, 500)])  # fmt: skip
    np.testing.assert_array_equal(chunked, whole)
    # each frame is the first tick at or after its boundary i / rate
    boundaries = np.arange(whole.size) / rate
    np.testing.assert_array_equal(whole, np.ceil(boundaries * 1000 - 1e-9).astype(int))


def test_layout_puts_joint_signals_under_their_limb() -> None:
    layout = ScalarLayout({"left_leg": ("LKneeSag",), "rig": ("joint",)})
    assert layout.path("pc/LKneeSag/tau_ref_nm") == "joints/left_leg/LKneeSag/tau/ref"
    assert (
        layout.path("plant/LKneeSag/link_position_rad") == "joints/left_leg/LKneeSag/position/link"
    )
    assert layout.path("pc/LKneeSag/position_rad") == "joints/left_leg/LKneeSag/position/measured"
    assert layout.path("board/joint/torque_nm") == "joints/rig/joint/tau/board"
    assert layout.path("plant/joint/friction_nm") == "joints/rig/joint/plant/friction_nm"
    assert layout.path("pc/est/staged/yaw_rad") == "estimator/staged/yaw_rad"
    assert layout.path("can/left_leg/bus_load") == "bus/left_leg/bus_load"
    assert layout.path("boardhost/rig/frames_in") == "bus/rig/host/frames_in"
    assert layout.path("plant/contact/LFoot/cop_x_m") == "contacts/true/LFoot/cop_x_m"
    assert layout.path("pc/faults") == "controller/faults"


def test_the_whole_body_selection_maps_to_distinct_entities() -> None:
    from hil.runtime.inprocess import run_inprocess

    s = load_scenario(CONFIG_DIR / "scenarios" / "stance.yaml", duration_s=0.005)
    names = run_inprocess(s).trace.names()
    layout = ScalarLayout({b: js for b, (_, js) in s.buses.items()})
    chosen = select_signals(BODY_SIGNALS)(names)
    assert 200 < len(chosen) < len(names) / 2
    paths = [layout.path(n) for n in chosen]
    assert len(set(paths)) == len(paths) and not any(p.startswith("signals/") for p in paths)
    assert not any(n.startswith("board/") for n in chosen)  # boards: the event log


def test_support_polygon_hull_and_sole_corners() -> None:
    pts = np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0.5], [0.5, 0.0]])
    hull = convex_hull(pts)
    assert len(hull) == 4 and {tuple(p) for p in hull} == {(0, 0), (1, 0), (1, 1), (0, 1)}
    model = mujoco.MjModel.from_xml_string(MJCF)
    base = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "base")
    corners = sole_corners(model, base)
    assert corners is not None and corners.shape == (4, 3)
    box = shapes_of(model, base)[0]
    np.testing.assert_allclose(corners.mean(axis=0), box.pos + _quat_mat(list(box.quat_xyzw))
                               @ [0, 0, -0.02], atol=1e-12)  # fmt: skip


class _Rec:
    def __init__(self) -> None:
        self.sent: dict[str, list[str]] = {}

    def send_columns(self, entity: str, indexes: object, columns: object) -> None:
        (text, _level) = list(columns)  # type: ignore[call-overload]
        self.sent.setdefault(entity, []).extend(x[0] for x in text.as_arrow_array().to_pylist())


def test_events_log_state_changes_and_faults_once_across_chunks() -> None:
    names = {"board/J/state", "board/J/mode", "board/J/faults", "plant/contact/LFoot"}
    log = EventLog(names, ["J"], ["LFoot"])
    enabled, torque = float(BoardState.ENABLED), float(Mode.TORQUE)
    state = np.array([0, 1, 1, enabled, enabled, float(BoardState.FAULT)])
    mode = np.array([0, 0, 0, torque, torque, 0])
    faults = np.array([0, 0, 0, 0, 0, float(Fault.COMM_TIMEOUT | Fault.CMD_NAN)])
    contact = np.array([1.0, 1, 1, 0, 0, 1])
    rec = _Rec()
    t = np.arange(6) * 1e-3
    for lo, hi in ((0, 4), (4, 6)):  # two chunks: no event repeated at the seam
        sl = slice(lo, hi)
        rows = {"board/J/state": state[sl], "board/J/mode": mode[sl],
                "board/J/faults": faults[sl], "plant/contact/LFoot": contact[sl]}  # fmt: skip
        log.log(rec, t[sl], rows)  # type: ignore[arg-type]
    assert rec.sent["log/boards/J"] == [
        "J: BOOT", "J: BOOT → IDLE", "J: IDLE → ENABLED/TORQUE", "J: ENABLED/TORQUE → FAULT",
        "J: fault COMM_TIMEOUT|CMD_NAN raised (now COMM_TIMEOUT|CMD_NAN)",
    ]  # fmt: skip
    assert rec.sent["log/plant"] == ["LFoot touches down", "LFoot lifts off", "LFoot touches down"]


def test_telemetry_rates_are_validated() -> None:
    s = load_scenario(CONFIG_DIR / "single_joint.yaml")
    assert s.telemetry.rate_3d_hz == 60.0 and s.telemetry.plot_hz is None
    assert s.with_telemetry(plot_hz=100.0).telemetry.plot_hz == 100.0
    with pytest.raises(ConfigError, match="above the control rate"):
        s.with_telemetry(rate_3d_hz=2000.0)
    with pytest.raises(ConfigError, match="rate_3d_hz"):
        s.with_telemetry(rate_3d_hz=-1.0)
    with pytest.raises(ConfigError, match="telemetry"):
        load_scenario(CONFIG_DIR / "single_joint.yaml", telemetry={"rate_3d_hz": 5000})
    body = load_scenario(CONFIG_DIR / "scenarios" / "stance.yaml")
    assert body.telemetry.plot_hz == 200.0  # the whole-body scenarios' default


def test_batched_columns_have_the_arrow_types_of_rerun_s_own_components() -> None:
    """The viewer refuses a component whose Arrow type differs from its semantic type's
    (e.g. nullable float items in a vector): each column the sink batches has exactly the
    type Rerun's own component batch makes."""
    from hil.telemetry.batch import ORIGINS, POSITIONS, QUATERNION, TRANSLATION, Columns

    c = Columns(np.array([0.0, 0.001]))
    c.scalars("s", np.array([1.0, 2.0]))
    c.vectors("t", TRANSLATION, np.zeros((2, 3)))
    c.vectors("q", QUATERNION, np.zeros((2, 4)))
    c.vectors("p", POSITIONS, np.zeros((2, 3)), np.array([True, False]))
    c.vectors("o", ORIGINS, np.zeros((2, 3)), np.array([False, True]))
    c.strips("l", [np.zeros((5, 3)), None])
    c.strip_rows("r", np.zeros((2, 5, 3)))
    official = {
        "s": rr.components.ScalarBatch([1.0]),
        "t": rr.components.Translation3DBatch(np.zeros((1, 3))),
        "q": rr.components.RotationQuatBatch(np.zeros((1, 4))),
        "p": rr.components.Position3DBatch(np.zeros((1, 3))),
        "o": rr.components.Position3DBatch(np.zeros((1, 3))),
        "l": rr.components.LineStrip3DBatch([np.zeros((2, 3))]),
        "r": rr.components.LineStrip3DBatch([np.zeros((2, 3))]),
    }
    for f, arr in zip(c.fields, c.arrays, strict=True):
        entity = f.name.split(":")[0]
        want = official[entity].as_arrow_array().type
        got = arr.type.value_type if entity in "polr" else arr.type  # partitioned rows
        assert got == want, (entity, got, want)
        assert f.metadata[b"rerun:entity_path"] == entity.encode()


def test_a_saved_recording_holds_every_tick_once_whatever_the_flushes(tmp_path: Path) -> None:
    """``save`` holds flushes until :data:`SAVE_SEND_TICKS` ticks are pending; the final flush
    (or ``close``) sends the rest: every tick is in the file once, in order."""
    from hil.telemetry.reader import read_scalar_series
    from hil.telemetry.sink import SAVE_SEND_TICKS, RerunSink
    from hil.trace import TraceRecorder

    def run(out: Path, n: int, final: bool) -> tuple[list[int], dict[str, np.ndarray]]:
        trace = TraceRecorder(["a"], 1_000_000)
        sink = RerunSink("save", out)
        sent = []
        for k in range(n):
            trace.add_rows(k, [(("a/x",), (float(k),))])
            if (k + 1) % 500 == 0:
                sink.flush(trace)
                sent.append(sink.stats()["ticks"])
        if final:
            sink.flush(trace, final=True)
        sink.close()
        assert sink.stats()["ticks"] == n
        return sent, read_scalar_series(out / "recording.rrd")

    assert SAVE_SEND_TICKS == 1000
    sent, series = run(tmp_path / "final", 2700, final=True)
    assert sent == [0, 1000, 1000, 2000, 2000]  # held, then 1000 ticks a send
    np.testing.assert_array_equal(series["/signals/a/x"], np.arange(2700.0))
    _, series = run(tmp_path / "close", 700, final=False)  # close sends what is held
    np.testing.assert_array_equal(series["/signals/a/x"], np.arange(700.0))
