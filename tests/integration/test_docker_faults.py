"""Faults across real network boundaries (issue 18, item 4), on the single joint's compose
file as it is (``docker/compose.yaml``: router, plant, boards, pc, supervisor, each its own
container on the internal network): the PC's container killed, a host cut off with ``docker
network disconnect`` (and connected again), the router restarted; in lockstep and in real
time. What must happen is the README's "Faults across hosts" table. The image and the
deployments are ``conftest.py``'s (one image build per session; everything removed after
each test, also on failure). Short runs with a short peer timeout (``HIL_PEER_TIMEOUT_S``).
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from bus.messages import BoardState, Fault
from hil.runtime.timing import SUPERVISOR_MARGIN_S

Deployment = Any  # conftest.py's
PEER_TIMEOUT_S = 4.0
"""The peer timeout of the runs that must fail: short, so the tests are."""
SLACK_S = 60.0
"""Beyond the timeouts, for containers to notice and exit on a loaded machine."""
NODES = ("plant", "boards", "pc", "supervisor")
J = "board/joint"
COMM_TIMEOUT = int(Fault.COMM_TIMEOUT)


def _start(deploy: Callable[..., Deployment], out: Path, duration: float, **env: str) -> Deployment:
    d = deploy("compose.yaml", out, duration, env)
    d.run("up", "-d", "--no-build")
    d.wait_ticking(NODES)
    return d


def _failed_within(d: Deployment, services: tuple[str, ...], timeout_s: float) -> None:
    codes = d.wait_exited(services, timeout_s)
    assert all(c != 0 for c in codes.values()), f"{codes}\n{d.logs()}"


def _finished(d: Deployment, out: Path, timeout_s: float) -> tuple[dict[str, Any], Any]:
    """The supervisor exited 0 — no: it serves the viewer after the run; so metrics.json
    appeared and every node exited 0. The metrics and the trace (trace.npz)."""
    deadline = time.monotonic() + timeout_s
    while not (out / "trace.npz").exists():
        c = d.containers()
        bad = {s: c[s]["State"]["ExitCode"] for s in NODES if c[s]["State"]["Status"] == "exited"}
        assert not {s: v for s, v in bad.items() if v != 0}, f"{bad}\n{d.logs()}"
        assert time.monotonic() < deadline, f"no trace.npz after {timeout_s:g} s\n{d.logs()}"
        time.sleep(0.5)
    time.sleep(1.0)  # written in one go after metrics.json; let it finish
    codes = d.wait_exited(("plant", "boards", "pc"), 60.0)
    assert codes == {"plant": 0, "boards": 0, "pc": 0}, d.logs()
    return json.loads((out / "metrics.json").read_text()), np.load(out / "trace.npz")


def _column(trace: Any, name: str) -> np.ndarray:
    names = list(trace["names"])
    return np.asarray(trace["values"][names.index(name)])


def _longest_hole(mask: np.ndarray) -> tuple[int, int]:
    """``[lo, hi)`` of the longest run of True in ``mask``."""
    edges = np.diff(np.concatenate(([0], mask.astype(np.int8), [0])))
    starts, ends = np.nonzero(edges == 1)[0], np.nonzero(edges == -1)[0]
    assert starts.size, "no hole"
    i = int(np.argmax(ends - starts))
    return int(starts[i]), int(ends[i])


def _first(mask: np.ndarray) -> int:
    (idx,) = np.nonzero(mask)
    assert idx.size, "never"
    return int(idx[0])


@pytest.mark.slow
@pytest.mark.parametrize("clock", ["lockstep", "realtime"])
def test_a_killed_pc_is_named_and_in_real_time_the_boards_latch_their_watchdog(
    clock: str, deploy: Callable[..., Deployment], tmp_path: Path
) -> None:
    """``docker kill`` of the PC mid-run. Lockstep: the boards wait for the PC's CAN batch
    and fail naming it within the peer timeout; the plant (waiting for the boards) too; the
    supervisor exits non-zero naming the PC as the silent one. Real time: the boards keep
    ticking on the plant's clock, latch COMM_TIMEOUT by their watchdog (DAMPING) and say so
    on their log; the supervisor names the PC whose trace stopped; nothing hangs."""
    d = _start(deploy, tmp_path, 600.0, HIL_CLOCK=clock, HIL_PEER_TIMEOUT_S=f"{PEER_TIMEOUT_S:g}")
    d.docker("kill", d.containers()["pc"]["Id"])
    _failed_within(
        d, ("plant", "boards", "supervisor"), 2 * PEER_TIMEOUT_S + SUPERVISOR_MARGIN_S + SLACK_S
    )
    sup, boards = d.log("supervisor"), d.log("boards")
    if clock == "lockstep":
        assert "silent: pc (named by the nodes that waited for it)" in sup, sup[-3000:]
        assert "no batch" in boards and "from 'pc'" in boards, boards[-3000:]
        assert f"within {PEER_TIMEOUT_S:g} s" in boards, boards[-3000:]
    else:
        assert "fault: boards/rig: board joint faults COMM_TIMEOUT at t" in boards, boards[-3000:]
        assert f"no trace from 'pc' for {PEER_TIMEOUT_S:g} s" in sup, sup[-3000:]


@pytest.mark.slow
def test_a_cut_pc_in_real_time_latches_the_boards_and_traffic_resumes_after_reconnect(
    deploy: Callable[..., Deployment], tmp_path: Path
) -> None:
    """The PC's host cut off for 3 s (``docker network disconnect``), then connected again,
    in real time (peer timeout 20 s: a cut shorter than it heals). While cut the boards
    hear no command: COMM_TIMEOUT within their watchdog, FAULT in DAMPING, and it stays
    latched to the end (the project's PC sends no ClearFaults by itself). The PC's Zenoh
    session is back after the reconnect: STATUS reaches it again (its received-frames
    counter increases again) and it sees the latched fault; the run ends with every node
    exiting 0, the ticks the PC missed NaN."""
    d = _start(deploy, tmp_path, 10.0, HIL_CLOCK="realtime", HIL_SAVE_TRACE="1")
    pc = d.containers()["pc"]["Id"]
    time.sleep(1.0)
    d.docker("network", "disconnect", "--force", d.network, pc)
    time.sleep(3.0)
    d.docker("network", "connect", d.network, pc)
    m, tr = _finished(d, tmp_path, 120.0)
    faults = _column(tr, f"{J}/faults")
    state = _column(tr, f"{J}/state")
    ok = np.isfinite(faults)
    k_fault = _first(ok & (np.nan_to_num(faults).astype(int) & COMM_TIMEOUT != 0))
    assert np.all(np.nan_to_num(faults[k_fault:], nan=COMM_TIMEOUT).astype(int) & COMM_TIMEOUT)
    assert np.all(state[k_fault:][np.isfinite(state[k_fault:])] == BoardState.FAULT)
    assert m["faults"]["joint"]["final"] == ["COMM_TIMEOUT"], m["faults"]
    assert m["counters"][f"{J}/watchdog_trips"] == 1
    # traffic resumed: STATUS reaches the PC again, which sees the latched fault (and, as a
    # PC should, sends no command to a board in FAULT: it re-enables none by itself)
    seen = _column(tr, "pc/joint/status_faults")
    k_seen = _first(np.isfinite(seen) & (np.nan_to_num(seen).astype(int) & COMM_TIMEOUT != 0))
    assert k_seen > k_fault
    received = _column(tr, "can/rig/frames_received")
    assert np.nanmax(received[k_seen:]) > received[k_seen]
    assert "fault: boards/rig: board joint faults COMM_TIMEOUT at t" in d.log("boards")
    assert "fault: pc:" not in d.log("pc")  # (the joint PC has no boards-lost signal)


@pytest.mark.slow
def test_a_cut_board_host_in_lockstep_fails_the_run_naming_it(
    deploy: Callable[..., Deployment], tmp_path: Path
) -> None:
    """The boards' host cut off in lockstep: the PC and the plant wait for its messages and
    fail naming it within the peer timeout; the supervisor names it silent; the cut host
    fails too (waiting for the PC); nothing hangs."""
    d = _start(deploy, tmp_path, 600.0, HIL_PEER_TIMEOUT_S=f"{PEER_TIMEOUT_S:g}")
    d.docker("network", "disconnect", "--force", d.network, d.containers()["boards"]["Id"])
    _failed_within(d, NODES, 2 * PEER_TIMEOUT_S + SUPERVISOR_MARGIN_S + SLACK_S)
    sup = d.log("supervisor")
    assert "silent: boards/rig (named by the nodes that waited for it)" in sup, sup[-3000:]
    assert "from 'boards.rig'" in d.log("pc")
    assert "from boards/rig within" in d.log("plant")


@pytest.mark.slow
def test_a_restarted_router_fails_lockstep_naming_the_loss(
    deploy: Callable[..., Deployment], tmp_path: Path
) -> None:
    """``docker restart`` of the router in lockstep: the messages in flight are lost, every
    node waits for a peer's and fails within the peer timeout, saying so (the clients are
    back on the new router: their last words reach the supervisor, which says a message
    was lost on the way); nothing hangs."""
    d = _start(deploy, tmp_path, 600.0, HIL_PEER_TIMEOUT_S=f"{PEER_TIMEOUT_S:g}")
    d.docker("restart", "--time", "1", d.containers()["router"]["Id"])
    _failed_within(d, NODES, 2 * PEER_TIMEOUT_S + SUPERVISOR_MARGIN_S + SLACK_S)
    sup = d.log("supervisor")
    assert "every node timed out waiting for another: a message was lost" in sup, sup[-3000:]
    for node in ("plant", "boards/rig", "pc"):
        assert f"node '{node}' failed at tick" in sup, sup[-3000:]


@pytest.mark.slow
def test_a_restarted_router_in_real_time_resumes_and_reports_the_interruption(
    deploy: Callable[..., Deployment], tmp_path: Path
) -> None:
    """``docker restart`` of the router in real time: every client reconnects to the new
    router, traffic resumes (STATUS reaches the PC again) and the run ends with every
    node exiting 0. The interruption is reported: the ticks the boards could not run are
    NaN rows, trace chunks lost on the way are counted in ``trace_ticks_lost`` (and said
    by the supervisor); a fault a board raised meanwhile is still latched at the end."""
    d = _start(deploy, tmp_path, 10.0, HIL_CLOCK="realtime", HIL_SAVE_TRACE="1")
    time.sleep(1.0)
    d.docker("restart", "--time", "1", d.containers()["router"]["Id"])
    m, tr = _finished(d, tmp_path, 120.0)
    assert set(m["trace_ticks_lost"]) == {"plant", "boards/rig", "pc"}  # counted (often > 0)
    state = _column(tr, f"{J}/state")
    lo, hi = _longest_hole(np.isnan(state))  # the outage: ticks the boards did not run
    assert hi - lo > 100 and np.isfinite(state[-1]), (lo, hi)  # ~1 s and more; then ticking
    received = _column(tr, "can/rig/frames_received")  # STATUS at the PC
    assert np.nanmax(received[hi:]) > np.nanmax(received[:lo])  # flows again after it
    joint = m["faults"]["joint"]
    assert set(joint["final"]) == set(joint["ever"]), joint  # whatever rose stays latched
