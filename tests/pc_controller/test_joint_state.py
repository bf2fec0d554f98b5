"""Joint-state assembly from STATUS frames: FD and classic, gaps, staleness, bad frames."""

from __future__ import annotations

import math

import pytest

from bus.can.codec import encode_command, encode_status
from bus.messages import BoardState, CanFrame, Command, Fault, Mode, Status
from pc_controller.joint_state import JointStateAssembler

MS = 1_000_000


def _status(node: int, seq: int, pos: float, faults: Fault = Fault.NONE) -> Status:
    return Status(node, seq, BoardState.ENABLED, Mode.TORQUE, faults, pos, 0.1, 0.5, 1.5, 0.2, 3.0)


def test_fd_status_updates_the_joint_with_its_send_time() -> None:
    a = JointStateAssembler([1, 2], stale_after_ns=5 * MS)
    (f,) = encode_status(_status(1, 7, 0.25), fd=True, t_ns=3 * MS)
    a.update(4 * MS, [f])
    j = a.joints[1]
    assert j.valid and j.t_ns == 3 * MS and j.received_t_ns == 4 * MS
    assert j.status is not None and j.status.motor_position_rad == pytest.approx(0.25)
    assert j.velocity_rad_s == pytest.approx(0.5)
    assert not a.joints[2].valid


def test_classic_pair_is_merged_and_velocity_differenced() -> None:
    a = JointStateAssembler([3], stale_after_ns=5 * MS)
    for k, pos in enumerate((0.100, 0.102)):
        a.update((k + 1) * MS, encode_status(_status(3, k, pos), fd=False, t_ns=k * MS))
    j = a.joints[3]
    assert j.updates == 2 and j.status is not None and math.isnan(j.status.motor_velocity_rad_s)
    assert j.velocity_rad_s == pytest.approx(2.0, rel=1e-3)  # 0.002 rad in 1 ms


def test_gaps_staleness_unknown_nodes_and_malformed_frames_are_counted() -> None:
    a = JointStateAssembler([1], stale_after_ns=2 * MS)
    a.update(MS, encode_status(_status(1, 0, 0.0), t_ns=0))
    a.update(2 * MS, encode_status(_status(1, 2, 0.0), t_ns=MS))  # seq 1 missing
    assert a.joints[1].seq_gaps == 1
    a.update(3 * MS, encode_status(_status(5, 0, 0.0), t_ns=2 * MS))  # not ours
    assert a.counters.unknown_nodes == 1
    bad = CanFrame(0x181, b"\x00\x01", 3 * MS)  # STATUS id, wrong length
    a.update(4 * MS, [bad, encode_command(Command(1, Mode.TORQUE, 0, 1.0))])
    assert a.counters.malformed_frames == 1 and a.counters.foreign_frames == 1
    a.update(10 * MS, [])
    assert a.counters.stale_ticks >= 1


def test_faults_of_all_joints_are_or_ed() -> None:
    a = JointStateAssembler([1, 2], stale_after_ns=5 * MS)
    a.update(MS, encode_status(_status(1, 0, 0.0, Fault.CMD_NAN), t_ns=0))
    a.update(MS, encode_status(_status(2, 0, 0.0, Fault.COMM_TIMEOUT), t_ns=0))
    assert a.faults() == Fault.CMD_NAN | Fault.COMM_TIMEOUT
