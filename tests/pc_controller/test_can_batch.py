"""The batch codecs of the PC (pc_controller.can_batch) against the frame-by-frame bus.can.codec,
and the whole-body joint state built on them against the JointStateAssembler's rules."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bus.can.codec import decode_frame, encode_command, encode_status
from bus.messages import BoardState, Command, Fault, Mode, Status
from pc_controller.body_config import BodyJointConfig
from pc_controller.body_state import BodyJointState
from pc_controller.can_batch import CommandEncoder, StatusDecoder

MS = 1_000_000


def _status(node: int, seq: int, rng: np.random.Generator, nan: bool = False) -> Status:
    pos, link, vel, tau, cur, volt = rng.uniform(-3.0, 3.0, 6)
    if nan:
        link = math.nan
    return Status(
        node, seq, BoardState.ENABLED, Mode.TORQUE, Fault(int(rng.integers(0, 4))),
        pos, link, vel, tau, cur, volt, int(rng.integers(0, 3)), int(rng.integers(0, 255)),
    )  # fmt: skip


def test_status_decoder_matches_decode_frame() -> None:
    rng = np.random.default_rng(3)
    dec = StatusDecoder()
    sts = [_status(n, n * 7, rng, nan=n == 3) for n in range(1, 9)]
    frames = [encode_status(st, fd=True)[0] for st in sts]
    out = dec.decode([f.data for f in frames])
    for row, f in zip(out, frames, strict=True):
        ref = decode_frame(f.arbitration_id, f.data)
        assert isinstance(ref, Status)
        for name, value in (
            ("MotorPosition", ref.motor_position_rad),
            ("LinkPosition", ref.link_position_rad),
            ("MotorVelocity", ref.motor_velocity_rad_s),
            ("Torque", ref.torque_nm),
            ("Seq", ref.seq),
            ("Faults", int(ref.faults)),
            ("StateMode", (int(ref.state) << 4) | int(ref.mode)),
        ):
            got = row[dec.column[name]]
            assert (math.isnan(got) and math.isnan(value)) or got == value, name


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_command_encoder_is_byte_identical_to_encode_command(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = 8
    nodes = list(range(1, n + 1))
    kind = rng.integers(0, 3, n)  # torque, position, voltage
    kind[:3] = (0, 1, 2)
    position = [bool(k == 1) for k in kind]
    voltage = [bool(k == 2) for k in kind]
    enc = CommandEncoder(nodes, position, voltage)
    seq = rng.integers(0, 256, n)
    value = rng.uniform(-80.0, 80.0, n)  # beyond the torque range: saturates
    value[0] = 0.001  # exactly half a step: round half to even
    value[1] = math.nan
    accel = rng.uniform(-4000.0, 4000.0, n)
    payload = enc.encode(seq, value, accel)
    for i in range(n):
        mode = Mode.POSITION if position[i] else Mode.VOLTAGE if voltage[i] else Mode.TORQUE
        ref = encode_command(Command(nodes[i], mode, int(seq[i]), float(value[i]), float(accel[i])))
        assert enc.ids[i] == ref.arbitration_id
        assert payload[i * enc.length : (i + 1) * enc.length] == ref.data
        assert enc.is_fd == ref.is_fd


def _joints() -> list[BodyJointConfig]:
    return [
        BodyJointConfig(
            name=f"j{i}", bus="a" if i < 2 else "b", node_id=1 + i % 2,
            spring_stiffness_nm_rad=100.0, torque_limit_nm=10.0,
        )
        for i in range(4)
    ]  # fmt: skip


def test_body_state_fd_classic_gaps_stale_and_bad_frames() -> None:
    rng = np.random.default_rng(0)
    st = BodyJointState(_joints(), [0.1, 0.2, 0.3, 0.4], stale_after_ns=2 * MS)
    s_a1 = _status(1, 5, rng)
    s_b2 = _status(2, 9, rng)
    frames = {
        "a": [encode_status(s_a1, fd=True, t_ns=1 * MS)[0]],
        "b": [*encode_status(s_b2, fd=False, t_ns=1 * MS)],  # classic: two halves
    }
    st.update(2 * MS, frames)
    assert st.valid.tolist() == [True, False, False, True]
    assert st.position_rad[0] == pytest.approx(s_a1.link_position_rad, abs=1e-4)
    assert st.position_rad[1] == 0.2  # no STATUS yet: the initial position
    assert st.position_rad[3] == pytest.approx(s_b2.link_position_rad, abs=1e-4)
    assert st.velocity_rad_s[0] == pytest.approx(s_a1.motor_velocity_rad_s, abs=1e-3)
    assert st.velocity_rad_s[3] == 0.0  # classic: no velocity from a first STATUS
    assert st.state.tolist() == [2, -1, -1, 2] and st.enabled.tolist() == [True, False, False, True]
    assert st.faults == s_a1.faults | s_b2.faults
    # next tick: seq gap on a/1 (5 -> 7), classic velocity by differencing, a bad frame
    s_a1b = _status(1, 7, rng)
    s_b2b = Status(
        **{**_as_dict(s_b2), "seq": 10, "motor_position_rad": s_b2.motor_position_rad + 0.01}
    )
    frames = {
        "a": [encode_status(s_a1b, fd=True, t_ns=2 * MS)[0]],
        "b": [*encode_status(s_b2b, fd=False, t_ns=3 * MS)],
    }
    frames["a"].append(type(frames["a"][0])(0x7FF, b"\x00", 0))
    st.update(3 * MS, frames)
    c = st.counters()
    assert c["seq_gaps"] == 1 and c["malformed_frames"] == 1
    assert st.velocity_rad_s[3] == pytest.approx(0.01 / 2e-3, rel=1e-3)
    # joints 1 and 2 never reported: stale every tick; the others are fresh
    assert c["stale_ticks"] == 4


def _as_dict(st: Status) -> dict:
    return {f: getattr(st, f) for f in st.__struct_fields__}


def test_body_state_takes_several_status_of_a_board_in_order() -> None:
    """A late PC tick finds two or three STATUS of a board: each board's frames apply in the
    order they came (the last one is held, every one is counted, gaps are seen between them)."""
    rng = np.random.default_rng(1)
    joints = [
        BodyJointConfig(name=f"j{i}", bus="a", node_id=1 + i, spring_stiffness_nm_rad=100.0,
                        torque_limit_nm=10.0)
        for i in range(3)
    ]  # fmt: skip
    st = BodyJointState(joints, [0.0, 0.0, 0.0], stale_after_ns=5 * MS)
    sent = {1: [5, 6, 8], 2: [40], 3: [200, 201]}  # node: seqs, arriving interleaved
    statuses = {n: [_status(n, s, rng) for s in seqs] for n, seqs in sent.items()}
    order = [(1, 0), (3, 0), (2, 0), (1, 1), (3, 1), (1, 2)]
    frames = [encode_status(statuses[n][r], fd=True, t_ns=(1 + r) * MS)[0] for n, r in order]
    st.update(4 * MS, {"a": frames})
    assert st.updates.tolist() == [3, 1, 2]
    assert st.counters()["seq_gaps"] == 1  # 6 -> 8 on node 1; 200 -> 201 is none
    for i, n in enumerate((1, 2, 3)):
        last = statuses[n][-1]
        assert st.position_rad[i] == pytest.approx(last.link_position_rad, abs=1e-4)
        assert st.torque_nm[i] == pytest.approx(last.torque_nm, abs=1e-2)
    assert st.status_t_ns.tolist() == [3 * MS, 1 * MS, 2 * MS]
