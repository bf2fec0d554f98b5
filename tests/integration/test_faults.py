"""Faults of issue 17 on the single-joint bench, asserted on the trace: the fault bits, the
ticks from the fault to DAMPING, and the counters (see README "Faults")."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from bus.link import LinkModel
from bus.messages import BoardState, Fault, Mode
from hil.config import CONFIG_DIR, FaultsSection, load_scenario
from hil.runtime import run_scenario

J = "board/joint"


def _first(mask: np.ndarray) -> int:
    (idx,) = np.nonzero(mask)
    assert idx.size, "never"
    return int(idx[0])


@pytest.fixture(scope="module")
def estop():
    return load_scenario(CONFIG_DIR / "single_joint_estop.yaml")


def test_estop_damps_the_board_within_one_can_cycle(estop, tmp_path: Path) -> None:
    r = run_scenario(estop)
    tr = r.trace
    k_frame = round(estop.faults.estop_at_s * estop.rates.control_hz)
    state = tr.column(f"{J}/state")
    mode = tr.column(f"{J}/mode")
    faults = tr.column(f"{J}/faults").astype(int)
    estops = tr.column(f"{J}/estops")
    assert np.all(state[:k_frame] != BoardState.ESTOP) and np.all(estops[:k_frame] == 0)
    assert state[k_frame - 1] == BoardState.ENABLED  # tracking when the frame was sent
    k_stop = _first(state == BoardState.ESTOP)
    # acted on in the tick the frame arrives: the next one (one CAN cycle; pc_link latency 0
    # here, and a frame is usable one receiver period after its send at the earliest)
    assert estop.pc_link.latency_ns == 0
    assert k_stop - k_frame == 1
    after = slice(k_stop, None)
    assert np.all(state[after] == BoardState.ESTOP)  # latched: nothing cleared it
    assert np.all(mode[after] == Mode.DAMPING)
    assert np.all(faults[after] & int(Fault.ESTOP))
    assert not np.any(faults[after] & int(Fault.COMM_TIMEOUT))
    assert np.all(estops[after] == 1)  # one frame, counted once
    # damping: the voltage opposes the motor's velocity (v = -kd * velocity)
    v = tr.column(f"{J}/voltage_v")[k_stop + 2 :]
    w = tr.column(f"{J}/motor_velocity_rad_s")[k_stop + 2 :]
    assert np.all(v * w <= 0) and np.any(v != 0)
    m = r.write(tmp_path)
    assert "ESTOP" in m["faults"]["joint"]["final"]
    assert m["counters"][f"{J}/estops"] == 1
    assert len(tr.ticks) == round(estop.duration_s * estop.rates.control_hz)


def test_estop_trace_is_the_same_in_both_runtimes(estop) -> None:
    short = estop.model_copy(update={"duration_s": 0.6})
    a = run_scenario(short)
    m = run_scenario(short, runtime="multiprocess")
    assert m.trace.sha256 == a.trace.sha256
    assert m.trace.last(f"{J}/estops") == 1


def test_silent_pc_trips_the_watchdog_then_reenable_by_command(tmp_path: Path) -> None:
    s = load_scenario(CONFIG_DIR / "single_joint_pc_silent.yaml")
    r = run_scenario(s)
    tr = r.trace
    hz = s.rates.control_hz
    (host,) = s.board_host_configs()
    (board,) = host.boards
    watchdog_ticks = round(board.watchdog_timeout_ms * 1e-3 * hz)
    k_from = round(s.faults.pc_silent_from_s * hz)
    k_until = round(s.faults.pc_silent_until_s * hz)
    state = tr.column(f"{J}/state")
    mode = tr.column(f"{J}/mode")
    faults = tr.column(f"{J}/faults").astype(int)
    trips = tr.column(f"{J}/watchdog_trips")
    cmds = tr.column(f"{J}/commands_ok")
    sent = tr.column(f"can/{host.bus}/frames_sent")  # the PC's endpoint (node order: pc last)
    # the PC sent nothing over [from, until), and resumed after
    assert np.all(np.diff(sent[k_from - 1 : k_until]) == 0)
    assert sent[k_until] > sent[k_until - 1]
    # the last command reached the board before the silence; the watchdog trips in time
    k_last_cmd = _first(np.diff(cmds[k_from - 5 :]) == 0) + k_from - 5
    assert np.all(cmds[k_last_cmd:k_until] == cmds[k_last_cmd])
    k_fault = _first(state == BoardState.FAULT)
    assert watchdog_ticks <= k_fault - k_last_cmd <= watchdog_ticks + 1
    assert np.all(faults[k_fault:k_until] & int(Fault.COMM_TIMEOUT))
    assert np.all(state[k_fault:k_until] == BoardState.FAULT)
    assert np.all(mode[k_fault:k_until] == Mode.DAMPING)
    assert np.all(trips[:k_fault] == 0) and np.all(trips[k_fault:] == 1)  # latched: once
    # re-enabled by command: ENABLE(clear_faults) in the first tick back, then tracking
    k_back = _first((state == BoardState.ENABLED) & (np.arange(len(state)) > k_fault))
    assert k_until < k_back <= k_until + 2
    assert np.all(state[k_back:] == BoardState.ENABLED)
    assert np.all(faults[k_back:] == 0)
    assert cmds[-1] > cmds[k_until]
    m = r.write(tmp_path)
    assert m["faults"]["joint"]["final"] == []
    assert "COMM_TIMEOUT" in m["faults"]["joint"]["ever"]
    assert m["counters"][f"{J}/watchdog_trips"] == 1
    # no node stopped: every tick traced, STATUS reached the PC every tick to the end
    assert len(tr.ticks) == round(s.duration_s * hz)
    assert tr.column("pc/joint/status_seq_gaps")[-1] == 0
    # the link left its sine while damped, and tracks again by the end
    err = np.abs(tr.column("pc/joint/q_ref_rad") - tr.column("pc/joint/status_link_position_rad"))
    assert np.max(err[k_from - 100 : k_from]) < 0.05
    assert np.max(err[k_fault:k_until]) > 0.2
    assert np.max(err[-100:]) < 0.05


def test_lossy_link_counters_match_the_injected_drops_and_delays() -> None:
    """Every STATUS (one per tick, sent at tick i) takes draw i of the PC link's seeded
    stream: lost iff u_i < p, else usable at the first tick >= its wire end + latency + j_i.
    The PC's counters must match that replay exactly (lost) and within the wire time
    (delivered: the end is after the send, before the next tick)."""
    s = load_scenario(CONFIG_DIR / "single_joint_lossy_link.yaml")
    tr = run_scenario(s).trace
    (bus,) = s.bus_configs().values()
    link = bus.pc_link
    p = round(1e9 / s.rates.control_hz)
    n = len(tr.ticks)
    u, j = LinkModel.for_link(link, s.seed, f"can/{bus.name}/boards->pc").draw_block()
    assert n <= len(u)
    lost_i = u[:n] < link.loss_probability
    lost = tr.column(f"can/{bus.name}/frames_lost")
    expected_lost = np.concatenate(([0], np.cumsum(lost_i)[:-1]))  # tick k drew frames < k
    assert np.array_equal(lost, expected_lost)
    assert lost[-1] == expected_lost[-1] > 20  # ~5 % of 1000
    t_i = np.arange(n, dtype=np.int64) * p
    at_lo = -(-(t_i + link.latency_ns + j[:n]) // p)  # ticks; the wire end > send time
    ok = ~lost_i
    k = np.arange(n)
    lo = np.array([np.count_nonzero(ok & (at_lo + 1 <= kk)) for kk in k])
    hi = np.array([np.count_nonzero(ok & (at_lo <= kk)) for kk in k])
    delivered = tr.column(f"can/{bus.name}/frames_delivered")
    assert np.all((lo <= delivered) & (delivered <= hi))
    # every frame is lost, delivered or still on its way at the end (at most 4 ms of them)
    in_flight = np.count_nonzero(ok & (at_lo + 1 > n - 1))
    assert delivered[-1] + lost[-1] + in_flight >= n - 1
    # the delays were really drawn: the PC saw gaps and late STATUS, and kept running
    assert tr.column("pc/joint/status_seq_gaps")[-1] >= lost[-1]


def test_faulty_link_counters_match_the_injected_outcomes_exactly() -> None:
    """Loss, duplication and reordering: STATUS i (one per tick, sent at tick i) takes
    draw i of the PC link's seeded stream, its uniform u_i picking lost / twice / held back
    by consecutive ranges of [0, 1). The PC endpoint's counters, tick by tick, equal that
    replay; the duplicates and the held-back frames reach the PC controller, which counts
    each as a sequence gap and keeps control."""
    s = load_scenario(CONFIG_DIR / "single_joint_faulty_link.yaml")
    tr = run_scenario(s).trace
    (bus,) = s.bus_configs().values()
    link = bus.pc_link
    n = len(tr.ticks)
    assert n == round(s.duration_s * s.rates.control_hz)  # no node stopped
    u, _ = LinkModel.for_link(link, s.seed, f"can/{bus.name}/boards->pc").draw_block()
    u = u[:n]
    p_loss, p_dup = link.loss_probability, link.duplicate_probability
    injected = {
        "frames_lost": u < p_loss,
        "frames_duplicated": (p_loss <= u) & (u < p_loss + p_dup),
        "frames_reordered": (p_loss + p_dup <= u) & (u < p_loss + p_dup + link.reorder_probability),
    }
    for name, hit in injected.items():
        expected = np.concatenate(([0], np.cumsum(hit)[:-1]))  # tick k drew the frames < k
        got = tr.column(f"can/{bus.name}/{name}")
        assert np.array_equal(got, expected), name
        assert got[-1] > 10, name  # ~2-3 % of 1000
    counts = {k: tr.column(f"can/{bus.name}/{k}")[-1] for k in injected}
    assert tr.column("pc/joint/status_seq_gaps")[-1] >= sum(counts.values())
    # every STATUS that got through reached the PC: once, or twice if duplicated
    delivered = tr.column(f"can/{bus.name}/frames_delivered")[-1]
    in_flight = n - 1 - tr.column(f"can/{bus.name}/frames_received")[-1]
    assert delivered <= n - counts["frames_lost"] + counts["frames_duplicated"]
    assert delivered >= n - counts["frames_lost"] + counts["frames_duplicated"] - 5 - in_flight
    q_ref, q = tr.column("pc/joint/q_ref_rad"), tr.column("pc/joint/status_link_position_rad")
    ok = np.isfinite(q_ref) & np.isfinite(q)
    assert ok.sum() > n // 2 and np.max(np.abs(q_ref[ok] - q[ok])) < 0.1


def test_estop_damps_every_board_of_the_whole_robot() -> None:
    s = load_scenario(CONFIG_DIR / "scenarios" / "stance.yaml", duration_s=0.12)
    s = s.model_copy(update={"faults": FaultsSection(estop_at_s=0.06)})
    tr = run_scenario(s).trace
    k_frame = round(0.06 * s.rates.control_hz)
    joints = [b.joint_name for h in s.board_host_configs() for b in h.boards]
    assert len(joints) == 23 and len(s.buses) == 5
    for j in joints:
        state = tr.column(f"board/{j}/state")
        assert state[k_frame] != BoardState.ESTOP, j
        k_stop = _first(state == BoardState.ESTOP)
        # usable at the first tick after its wire end + the 1 ms PC link: the same for all
        assert k_stop - k_frame == 1 + round(s.pc_link.latency_ns * 1e-9 * s.rates.control_hz), j
        assert np.all(tr.column(f"board/{j}/mode")[k_stop:] == Mode.DAMPING), j
        assert np.all(tr.column(f"board/{j}/estops")[k_stop:] == 1), j
    assert len(tr.ticks) == round(s.duration_s * s.rates.control_hz)


def test_silent_pc_on_the_whole_robot_damps_every_board_and_reenables() -> None:
    s = load_scenario(CONFIG_DIR / "scenarios" / "stance.yaml", duration_s=0.3)
    faults = FaultsSection(pc_silent_from_s=0.05, pc_silent_until_s=0.15)
    s = s.model_copy(update={"faults": faults})
    tr = run_scenario(s).trace
    hz = s.rates.control_hz
    k_from, k_until = round(0.05 * hz), round(0.15 * hz)
    link = round(s.pc_link.latency_ns * 1e-9 * hz)
    boards = [b for h in s.board_host_configs() for b in h.boards]
    assert len(boards) == 23
    for b in boards:
        j = f"board/{b.joint_name}"
        wd = round(b.watchdog_timeout_ms * 1e-3 * hz)
        state = tr.column(f"{j}/state")
        cmds = tr.column(f"{j}/commands_ok")
        k_last_cmd = int(np.nonzero(np.diff(cmds[:k_until]))[0][-1]) + 1
        assert k_last_cmd <= k_from + link
        k_fault = _first(state == BoardState.FAULT)
        assert wd <= k_fault - k_last_cmd <= wd + 1, j
        window = slice(k_fault, k_until)
        assert np.all(tr.column(f"{j}/faults")[window].astype(int) & int(Fault.COMM_TIMEOUT))
        assert np.all(tr.column(f"{j}/mode")[window] == Mode.DAMPING), j
        assert tr.last(f"{j}/watchdog_trips") == 1, j
        k_back = _first((state == BoardState.ENABLED) & (np.arange(len(state)) > k_fault))
        assert k_until < k_back <= k_until + 2 + link, j
        assert np.all(state[k_back:] == BoardState.ENABLED), j
    z = tr.column("plant/base/position_z_m")
    assert z[k_from] - z[k_until] > 5e-4  # sank 0.87 mm while damped (0.31 mm standing)
    assert len(tr.ticks) == round(s.duration_s * hz)  # no node stopped


def test_a_dead_board_host_is_noticed_and_every_other_board_damped() -> None:
    """The left leg's board host dies at 0.3 s (silent, its drivers at 0 V): the PC notices
    the missing STATUS ``board_lost_after_ms`` after the last one, latches the fault naming
    the bus, commands the 17 other boards to DAMPING (they stay ENABLED: commanded every
    tick, no watchdog trips), no node stops, the metrics name the cause; the multi-process
    runtime gives the same trace."""
    from hil.body_metrics import body_run_metrics
    from hil.runtime.multiprocess import run_multiprocess

    s = load_scenario(CONFIG_DIR / "scenarios" / "stance.yaml", duration_s=0.4)
    s = s.model_copy(
        update={"faults": FaultsSection(board_host_dies_at_s=0.3, board_host="left_leg")}
    )
    r = run_scenario(s)
    tr = r.trace
    hz = s.rates.control_hz
    n, k_die = round(s.duration_s * hz), round(0.3 * hz)
    assert len(tr.ticks) == n
    hosts = {h.bus: h for h in s.board_host_configs()}
    dead = {b.joint_name for b in hosts["left_leg"].boards}
    others = [b for h in hosts.values() for b in h.boards if h.bus != "left_leg"]
    assert len(dead) == 6 and len(others) == 17
    for j in dead:
        state = tr.column(f"board/{j}/state")
        assert np.all(np.isfinite(state[:k_die])) and np.all(np.isnan(state[k_die:])), j
    # the last STATUS of the dead host was sent at k_die - 1: lost once older than the limit
    # (the scenario's board_lost_after_ms beyond the PC link's delay)
    lost_ms = s.pc_config().board_lost_after_ms
    assert lost_ms == s.whole_body_pc.board_lost_after_ms + s.link_delay_ms
    k_lost = k_die - 1 + round(lost_ms * 1e-3 * hz) + 1
    boards_lost = tr.column("pc/boards_lost")
    assert _first(boards_lost > 0) == k_lost
    assert np.all(boards_lost[k_lost:] == 6)
    bit = sorted(s.buses).index("left_leg")
    assert np.all(tr.column("pc/buses_lost")[k_lost:] == 1 << bit)
    link = round(s.pc_link.latency_ns * 1e-9 * hz)
    for b in others:
        j = f"board/{b.joint_name}"
        mode, state = tr.column(f"{j}/mode"), tr.column(f"{j}/state")
        assert np.all(mode[k_lost - 5 : k_lost + 1] != Mode.DAMPING), j
        k_damp = _first(mode == Mode.DAMPING)
        assert k_lost < k_damp <= k_lost + 1 + link, j  # the next tick after the link
        assert np.all(mode[k_damp:] == Mode.DAMPING), j
        assert np.all(state[k_damp:] == BoardState.ENABLED), j
        assert tr.last(f"{j}/watchdog_trips") == 0, j
    m = body_run_metrics(r, s)
    lost = m["boards_lost"]
    assert lost["buses"] == ["left_leg"] and lost["boards"] == 6
    assert lost["at_s"] == pytest.approx(k_lost / hz) and "left_leg" in lost["cause"]
    assert run_multiprocess(s).trace.sha256 == tr.sha256
