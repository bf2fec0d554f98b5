"""``hil run --can-log DIR``: every bus's traffic captured at its board host through python-can's
writers, read back with python-can and decoded with cantools against the run's own trace."""

from __future__ import annotations

import collections
from pathlib import Path

import can
import cantools
import pytest
from typer.testing import CliRunner

from bus.can import codec
from hil.cli import app
from hil.config import CONFIG_DIR
from hil.runtime import load_scenario, run_scenario

DB = cantools.database.load_file(str(codec.DBC_PATH))
STANCE = CONFIG_DIR / "scenarios" / "stance.yaml"


def _counts(msgs: list[can.Message]) -> collections.Counter[tuple[str, bool]]:
    return collections.Counter(
        (DB.get_message_by_frame_id(m.arbitration_id).name, m.is_rx) for m in msgs
    )


def test_a_whole_body_capture_decodes_to_the_runs_trace(tmp_path: Path) -> None:
    cap = tmp_path / "can"
    args = ["run", str(STANCE), "--duration", "0.2", "--out", str(tmp_path / "run")]
    r = CliRunner().invoke(app, [*args, "--can-log", str(cap), "--can-log-format", "blf"])
    assert r.exit_code == 0, r.output
    s = load_scenario(STANCE, duration_s=0.2)
    result = run_scenario(s)  # lockstep: the same trace as the CLI's run
    tr, ticks = result.trace, len(result.trace.ticks)
    assert sorted(p.stem for p in cap.iterdir()) == sorted(s.buses)
    for host in s.board_host_configs():
        msgs = list(can.LogReader(str(cap / f"{host.bus}.blf")))
        counts = _counts(msgs)
        for b in host.boards:
            joint = s.joint_order[b.joint_index]
            # one STATUS per tick sent, every command received (torque, position, damping…)
            # is one the board took
            assert counts[(f"STATUS_{b.node_id}", False)] == ticks
            accepted = tr.last(f"board/{joint}/commands_ok")
            assert accepted > 0.9 * ticks
            commands = sum(
                n for (name, rx), n in counts.items()
                if rx and name.startswith("CMD_") and name.endswith(f"_{b.node_id}")
            )  # fmt: skip
            assert commands == accepted
            status_id = DB.get_message_by_name(f"STATUS_{b.node_id}").frame_id
            m = [m for m in msgs if m.arbitration_id == status_id][150]
            k = round(m.timestamp * 1e3)  # simulated time of the tick, s
            d = DB.decode_message(m.arbitration_id, bytes(m.data))
            torque = tr.column(f"board/{joint}/torque_nm", k, k + 1)[0]
            position = tr.column(f"board/{joint}/motor_position_rad", k, k + 1)[0]
            assert d["Torque"] == pytest.approx(torque, abs=0.002)  # the DBC's resolution
            assert d["MotorPosition"] == pytest.approx(position, abs=1e-6)


def test_the_multiprocess_runtime_captures_too(tmp_path: Path) -> None:
    s = load_scenario(
        CONFIG_DIR / "single_joint.yaml",
        duration_s=0.3,
        can_log={"folder": str(tmp_path), "format": "log"},
    )
    result = run_scenario(s, runtime="multiprocess")
    msgs = list(can.LogReader(str(tmp_path / "rig.log")))
    counts = _counts(msgs)
    assert counts[("STATUS_1", False)] == len(result.trace.ticks)
    assert counts[("CMD_TORQUE_1", True)] == result.trace.last("board/joint/commands_ok")
