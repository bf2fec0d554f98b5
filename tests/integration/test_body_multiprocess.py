"""The whole-body robot in the multi-process lockstep runtime: the same trace as in-process,
and a clear error (not a hang) when a node process dies."""

from __future__ import annotations

import os
import signal
import threading
from pathlib import Path

import pytest

from bus.errors import TransportError
from hil.config import CONFIG_DIR, Scenario, load_scenario
from hil.runtime import multiprocess
from hil.runtime.inprocess import run_inprocess
from hil.runtime.multiprocess import process_roles, run_multiprocess
from hil.runtime.node_main import load_scenario_json
from hil.runtime.result import RunResult
from hil.runtime.topology import topology
from hil.runtime.trace_link import ChunkCollector

STANCE = CONFIG_DIR / "scenarios" / "stance.yaml"


@pytest.fixture(scope="module")
def short() -> Scenario:
    return load_scenario(STANCE).model_copy(update={"duration_s": 0.25})


@pytest.fixture(scope="module")
def inprocess(short: Scenario) -> RunResult:
    return run_inprocess(short)


def test_scenario_survives_the_json_the_nodes_read(short: Scenario) -> None:
    again = load_scenario_json(short.model_dump_json())
    assert isinstance(again, Scenario) and again == short
    names = topology(short).node_names
    assert multiprocess.node_names(short) == names
    assert process_roles(short) == ["plant", "boards", "pc"]
    topology(short).check_roles(names)  # one process per node hosts each node once


def test_multiprocess_matches_inprocess(short: Scenario, inprocess: RunResult) -> None:
    m = run_multiprocess(short)
    assert m.runtime == "multiprocess"
    assert len(m.trace.ticks) == len(inprocess.trace.ticks) == 250
    assert m.trace.names() == inprocess.trace.names()
    assert m.trace.sha256 == inprocess.trace.sha256
    assert set(m.extra["nodes"]) == {"plant", "boards", "pc"}
    # the run did something: the PC commanded torques over CAN and frames were delivered
    assert m.trace.last("can/left_leg/frames_delivered") > 0


def _children(role: str) -> list[int]:
    """The pids of this process's node_main children running ``role``."""
    pids = []
    for task in Path("/proc/self/task").iterdir():
        try:
            children = (task / "children").read_text().split()
        except FileNotFoundError:  # a thread that ended since the listing
            continue
        for pid in children:
            try:
                argv = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
            except FileNotFoundError:
                continue
            if b"hil.runtime.node_main" in argv and role.encode() in argv:
                pids.append(int(pid))
    return pids


@pytest.mark.parametrize("victim", ["pc"])
def test_a_node_that_dies_mid_run_fails_the_run_naming_it(
    short: Scenario, monkeypatch: pytest.MonkeyPatch, victim: str
) -> None:
    killed = threading.Event()

    class KillOnFirstChunk(ChunkCollector):
        """Once the first ticks have been hashed, SIGKILL the victim node (a crash)."""

        def take(self, upto):  # type: ignore[no-untyped-def]
            if not killed.is_set():
                pids = _children(victim)
                assert len(pids) == 1, pids
                os.kill(pids[0], signal.SIGKILL)
                killed.set()
            return super().take(upto)

    monkeypatch.setattr(multiprocess, "ChunkCollector", KillOnFirstChunk)
    long = short.model_copy(update={"duration_s": 30.0})
    with pytest.raises(TransportError, match=rf"node '{victim}' exited with code -9") as e:
        run_multiprocess(long)
    assert killed.is_set()
    others = [r for r in process_roles(short) if r != victim]
    assert f"still running: {', '.join(others)}" in str(e.value)  # they were waiting on it
    assert _children("plant") == []  # every other node was stopped too
