"""BoardHost as a component: joints it owns, STATUS frames, start-up, signals, config checks.

Each test runs on the production (native) host and on the Python oracle."""

from __future__ import annotations

import math

import pytest
from pydantic import ValidationError

from boards import COUNTER_NAMES, BoardConfig, BoardHost, BoardHostConfig, ReferenceBoardHost
from bus.can.codec import (
    FC_STATUS_A,
    decode_frame,
    encode_command,
    encode_enable,
    merge_classic_status,
    split_id,
)
from bus.messages import (
    BoardHostInputs,
    BoardState,
    CanFrame,
    Command,
    Enable,
    Fault,
    Mode,
    PlantSensors,
    Status,
)

MS = 1_000_000
AnyHost = BoardHost | ReferenceBoardHost
HostType = type[BoardHost] | type[ReferenceBoardHost]


@pytest.fixture(params=["native", "reference"])
def host_cls(request: pytest.FixtureRequest) -> HostType:
    return BoardHost if request.param == "native" else ReferenceBoardHost


def _sensors(t_ns: int, n: int, current: float = 0.25) -> PlantSensors:
    z = (0.0,) * n
    return PlantSensors(t_ns, t_ns // MS, tuple(0.1 * i for i in range(n)), z, z, (current,) * n)


def _two_of_three(host_cls: HostType) -> AnyHost:
    boards = (
        BoardConfig(node_id=4, joint_index=2, joint_name="knee"),
        BoardConfig(node_id=2, joint_index=0, joint_name="hip"),
    )
    return host_cls(BoardHostConfig(bus="leg", n_joints=3, boards=boards))


def test_host_drives_only_its_joints_and_reports_them(host_cls: HostType) -> None:
    host = _two_of_three(host_cls)
    assert host.joint_indices == (0, 2)  # node-id order: node 2 (joint 0), node 4 (joint 2)
    host.step(0, BoardHostInputs(None))
    frames = [encode_enable(Enable(n, True)) for n in (2, 4)]
    host.step(MS, BoardHostInputs(_sensors(0, 3), tuple(frames)))
    cmds = (
        encode_command(Command(2, Mode.VOLTAGE, 0, 1.5)),
        encode_command(Command(4, Mode.VOLTAGE, 0, -2.5)),
    )
    out = host.step(2 * MS, BoardHostInputs(_sensors(MS, 3), cmds))
    assert out.voltages.voltage_v == (1.5, 0.0, -2.5)
    assert out.voltages.t_ns == 2 * MS and out.voltages.seq == 2
    sts = [decode_frame(f.arbitration_id, f.data) for f in out.frames]
    assert [s.node_id for s in sts] == [2, 4]  # type: ignore[union-attr]
    knee = sts[1]
    assert isinstance(knee, Status)
    assert knee.motor_position_rad == pytest.approx(0.2) and knee.current_a == pytest.approx(0.25)
    assert knee.voltage_v == 0.0 and knee.mode == Mode.VOLTAGE  # sample voltage (2 ticks back)
    host.step(3 * MS, BoardHostInputs(_sensors(2 * MS, 3), cmds))
    out = host.step(4 * MS, BoardHostInputs(_sensors(3 * MS, 3), cmds))
    knee = decode_frame(out.frames[1].arbitration_id, out.frames[1].data)
    assert isinstance(knee, Status) and knee.voltage_v == pytest.approx(-2.5)


def test_start_up_without_sensors_gives_zero_volts_and_still_sends_status(
    host_cls: HostType,
) -> None:
    host = _two_of_three(host_cls)
    host.step(0, BoardHostInputs(None))
    host.step(MS, BoardHostInputs(None, (encode_enable(Enable(2, True)),)))
    out = host.step(
        2 * MS, BoardHostInputs(None, (encode_command(Command(2, Mode.VOLTAGE, 0, 5.0)),))
    )
    assert out.voltages.voltage_v == (0.0, 0.0, 0.0) and len(out.frames) == 2
    st = decode_frame(out.frames[0].arbitration_id, out.frames[0].data)
    assert isinstance(st, Status) and st.state == BoardState.ENABLED and st.mode == Mode.VOLTAGE
    assert math.isnan(st.motor_position_rad) and math.isnan(st.current_a)


def test_classic_can_sends_status_a_and_b(host_cls: HostType) -> None:
    cfg = BoardHostConfig(fd=False, boards=(BoardConfig(node_id=3),))
    host = host_cls(cfg)
    host.step(0, BoardHostInputs(None))
    out = host.step(MS, BoardHostInputs(_sensors(0, 1, current=1.5)))
    assert len(out.frames) == 2 and all(len(f.data) == 8 and not f.is_fd for f in out.frames)
    a, b = (decode_frame(f.arbitration_id, f.data) for f in out.frames)
    assert isinstance(a, dict) and a["_fc"] == FC_STATUS_A and isinstance(b, dict)
    st = merge_classic_status(3, a, b)
    assert st.state == BoardState.IDLE and st.current_a == pytest.approx(1.5)
    assert split_id(out.frames[0].arbitration_id) == (FC_STATUS_A, 3)


def test_status_sequence_wraps_at_8_bits(host_cls: HostType) -> None:
    host = host_cls(BoardHostConfig(boards=(BoardConfig(node_id=1),)))
    seqs = []
    for k in range(300):
        f = host.step(k * MS, BoardHostInputs(None)).frames[0]
        st = decode_frame(f.arbitration_id, f.data)
        assert isinstance(st, Status)
        seqs.append(st.seq)
    assert seqs[255] == 255 and seqs[256] == 0 and seqs[299] == 43


def test_signals_are_named_per_joint_in_a_fixed_order(host_cls: HostType) -> None:
    host = _two_of_three(host_cls)
    out = host.step(0, BoardHostInputs(None, (CanFrame(0x7FF, b""),)))
    sig = host.signals()
    names = list(sig)
    assert names[:3] == ["board/hip/voltage_v", "board/hip/tau_ref_nm", "board/hip/torque_nm"]
    for base in ("voltage_v", "tau_ref_nm", "torque_nm", "state", "mode", "faults", *COUNTER_NAMES):
        assert f"board/knee/{base}" in sig
    assert sig["board/knee/faults"] == float(Fault.UNKNOWN_ID)
    assert sig["board/hip/rejected_unknown"] == 1.0
    assert sig["board/knee/state"] == float(BoardState.BOOT)
    assert sig["boardhost/leg/unknown_frames"] == 1.0
    assert all(isinstance(v, float) for v in sig.values())
    host.step(MS, BoardHostInputs(_sensors(0, 3)))
    assert list(host.signals()) == names
    assert len(out.frames) == 2


def test_host_config_is_checked() -> None:
    with pytest.raises(ValidationError, match="unique"):
        BoardHostConfig(
            boards=(BoardConfig(node_id=1), BoardConfig(node_id=1, joint_index=1)), n_joints=2
        )
    with pytest.raises(ValidationError, match="n_joints"):
        BoardHostConfig(boards=(BoardConfig(node_id=1, joint_index=1),))
    with pytest.raises(ValidationError, match="foreign"):
        BoardHostConfig(boards=(BoardConfig(node_id=1),), foreign_node_ids=(1,))
