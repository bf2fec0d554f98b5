"""What a node and the supervisor say when something fails across hosts: a node's fault lines
(:mod:`hil.runtime.fault_log`), the supervisor's view of lost trace chunks, last words and
silent nodes (:class:`hil.runtime.trace_link.ChunkCollector`), the peer timeout's config."""

from __future__ import annotations

import math
import struct
import time
from types import SimpleNamespace

import numpy as np
import pytest

from bus.errors import ConfigError
from bus.messages import Ack, NodeFailed, TraceChunk, encode
from hil.config import CONFIG_DIR
from hil.deploy_config import DeployConfig
from hil.runtime.fault_log import FaultLog, fault_names
from hil.runtime.trace_link import ChunkCollector, ChunkWriter

NAMES = ("board/joint/faults", "board/joint/state", "pc/boards_lost", "pc/buses_lost")


def test_a_fault_line_per_change_of_a_fault_signal_none_for_nan() -> None:
    got: list[str] = []
    log = FaultLog("boards/rig", 1_000_000, ("waist", "left_leg"), out=got.append)
    log.add(0, NAMES, (0.0, 2.0, 0.0, 0.0))
    log.add(1, NAMES, (1.0, 3.0, 0.0, 0.0))  # COMM_TIMEOUT latched
    log.add(2, NAMES, (1.0, 3.0, 0.0, 0.0))
    log.add(3, NAMES, (math.nan,) * 4)  # a dead host's row: no change
    packed = struct.pack("<4d", 5.0, 3.0, 6.0, 1.0)  # native rows come packed
    log.add(1500, NAMES, packed)
    assert got == [
        "fault: boards/rig: board joint faults COMM_TIMEOUT at t 0.001 s",
        "fault: boards/rig: board joint faults COMM_TIMEOUT|CMD_RANGE at t 1.500 s",
        "fault: boards/rig: boards lost 6 at t 1.500 s",
        "fault: boards/rig: buses lost left_leg at t 1.500 s",  # bit 0: sorted first
    ]
    assert log.tick == 1500 and fault_names(0) == "none"


def _chunk(node: str, tick: int, count: int, value: float, names: bool) -> SimpleNamespace:
    vals = np.full(count, value, dtype="<f8").tobytes()
    c = TraceChunk(node, tick, count, 0, ("x",) if names else None, vals)
    return SimpleNamespace(payload=SimpleNamespace(to_bytes=lambda: encode(c)), key_expr="k")


def test_real_time_lost_chunks_become_counted_nan_rows_lockstep_fails() -> None:
    gaps: list[tuple[str, int, int]] = []
    col = ChunkCollector(["a"], fill_gaps=True, on_gap=lambda *g: gaps.append(g))
    col.on_sample(_chunk("a", 0, 2, 1.0, True))
    col.on_sample(_chunk("a", 5, 2, 2.0, False))  # ticks 2..4 lost on the way
    assert not col.errors and col.available() == 7
    rows = [np.frombuffer(r[0][1], "<f8")[0] for _, r in col.take(7)]
    assert (
        rows[:2] == [1.0, 1.0] and all(math.isnan(v) for v in rows[2:5]) and rows[5:] == [2.0, 2.0]
    )
    assert col.lost == {"a": 3} and gaps == [("a", 2, 3)]
    strict = ChunkCollector(["a"])
    strict.on_sample(_chunk("a", 0, 2, 1.0, True))
    strict.on_sample(_chunk("a", 5, 2, 2.0, False))
    assert strict.errors and "expected 2" in strict.errors[0]


def _failed(node: str, error: str) -> SimpleNamespace:
    m = NodeFailed(node, 7, error)
    return SimpleNamespace(payload=SimpleNamespace(to_bytes=lambda: encode(m)), key_expr="k")


def test_the_last_words_name_the_silent_node_or_the_loss() -> None:
    col = ChunkCollector(["plant", "boards/rig", "pc"])
    col.on_sample(_failed("boards/rig", "PeerTimeoutError: no batch 7 within 4 s from 'pc'"))
    col.on_sample(_failed("plant", "PeerTimeoutError: ... from boards/rig within 4.0 s"))
    report = col.failure_report()
    assert report.splitlines()[0] == "silent: pc (named by the nodes that waited for it)"
    assert "node 'boards/rig' failed at tick 7: PeerTimeoutError: no batch 7" in report
    col.on_sample(_failed("pc", "PeerTimeoutError: no batch 7 within 4 s from 'boards.rig'"))
    assert col.failure_report().startswith("every node timed out waiting for another")


def test_in_real_time_a_node_whose_trace_stopped_is_silent() -> None:
    col = ChunkCollector(["plant", "pc"])
    start = time.monotonic() - 10.0
    w = ChunkWriter(
        lambda b: col.on_sample(
            SimpleNamespace(payload=SimpleNamespace(to_bytes=lambda: b), key_expr="k")
        ),
        "plant",
        1,
    )
    w.add(0, ("x",), (1.0,))
    assert col.silent(start, 5.0) == ["pc"]  # the plant went on, the PC never spoke
    assert col.silent(start, 20.0) == []
    assert ChunkCollector(["plant", "pc"]).silent(start, 5.0) == []  # all quiet: no one named


def test_the_peer_timeout_is_configured_and_checked() -> None:
    assert DeployConfig().peer_timeout_s == 20.0
    assert DeployConfig(peer_timeout_s=3).peer_timeout_s == 3.0
    with pytest.raises(ValueError):
        DeployConfig(peer_timeout_s=0)
    from hil.cli import Clock, _deployed

    s = _deployed(CONFIG_DIR / "single_joint.yaml", 0.5, None, Clock("realtime"), 4.0)
    assert s.deploy.peer_timeout_s == 4.0 and s.clock == "realtime" and s.duration_s == 0.5
    with pytest.raises(ConfigError, match="peer_timeout_s"):
        _deployed(CONFIG_DIR / "single_joint.yaml", None, None, None, -1.0)


def test_the_status_line_takes_a_real_time_nan_row_as_nothing() -> None:
    """In real time a skipped tick's (or a lost chunk's) row is NaN: the supervisor's
    status line shows no load, misses or fault for it, and never fails on it."""
    import io

    from rich.console import Console

    from hil.runtime import load_scenario
    from hil.trace import TraceRecorder
    from hil.up import StatusLines

    s = load_scenario(CONFIG_DIR / "single_joint.yaml")
    names = ("can/rig/bus_load", "can/rig/deadline_misses", "board/joint/faults")
    tr = TraceRecorder(["boards/rig"], 1_000_000)
    tr.add_tick(0, {"boards/rig": (names, (0.25, 2.0, 1.0))})
    tr.add_tick(1, {"boards/rig": (names, (math.nan,) * 3)})
    buf = io.StringIO()
    StatusLines(Console(file=buf, width=200), s).progress(tr, 2, 10, 1.0)
    assert "bus load rig 0%  deadline misses 0  faults none" in buf.getvalue()


def test_a_waiting_plant_sends_progress_marks_and_fails_naming_a_gone_supervisor() -> None:
    from bus.errors import PeerTimeoutError
    from bus.zenoh.session import close_session, open_session
    from hil.runtime.node_parts import SupervisorGate

    session = open_session()
    try:
        gate = SupervisorGate(session, "rig", lag=100, timeout_s=1.2)
        marks: list[int] = []
        gate.mark = lambda: marks.append(1)
        gate.wait(50)  # within the lag: no wait
        assert marks == []
        with pytest.raises(PeerTimeoutError, match=r"hashed only 0 ticks, no ack for 1\.2 s"):
            gate.wait(500)
        assert len(marks) >= 1  # marked while it waited
    finally:
        close_session(session)


def test_a_progress_mark_fills_in_the_lost_chunks_in_real_time_only() -> None:
    col = ChunkCollector(["a"], fill_gaps=True)
    col.on_sample(_chunk("a", 0, 2, 1.0, True))
    mark = SimpleNamespace(payload=SimpleNamespace(to_bytes=lambda: encode(Ack("a", 6))))
    col.on_sample(mark)  # every chunk < 6 was sent: 2..5 lost on the way
    assert col.available() == 6 and col.lost == {"a": 4} and not col.errors
    col.on_sample(_chunk("a", 6, 1, 3.0, False))
    assert col.available() == 7
    strict = ChunkCollector(["a"])
    strict.on_sample(_chunk("a", 0, 2, 1.0, True))
    strict.on_sample(mark)
    assert strict.available() == 2 and not strict.lost
