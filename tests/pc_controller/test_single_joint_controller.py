"""The PC component on its own: ENABLE until enabled, one command per tick in the mode's frame,
injections, and the PC torque loop's use of the CmdSeq echo."""

from __future__ import annotations

import math

from bus.can.codec import (
    FC_CMD_TORQUE,
    FC_CMD_VOLTAGE,
    FC_ENABLE,
    decode_frame,
    encode_status,
    split_id,
)
from bus.messages import (
    BoardState,
    CanFrame,
    Command,
    Enable,
    Fault,
    Mode,
    PcInputs,
    PcOutputs,
    Status,
)
from pc_controller import PcControllerConfig, SingleJointController
from pc_controller.config import InjectionConfig, TrajectoryConfig

MS = 1_000_000


def _status(state: BoardState, seq: int, cmd_seq: int = 0) -> tuple:
    st = Status(
        1, seq, state, Mode.TORQUE, Fault.NONE, 0.01, 0.0, 0.0, 0.5, 0.1, 1.0, cmd_seq=cmd_seq
    )
    return encode_status(st, fd=True, t_ns=seq * MS)


def _sent(out: PcOutputs) -> tuple[CanFrame, ...]:
    """The frames of the one bus the controller drives (``rig``, the config's default)."""
    assert [b for b, _ in out.frames] == ["rig"]
    return out.frames[0][1]


def _run(cfg: PcControllerConfig, ticks: int, state: BoardState = BoardState.ENABLED):
    pc = SingleJointController()
    pc.reset(cfg)
    out = []
    for k in range(ticks):
        frames = _status(state if k > 0 else BoardState.IDLE, k, cmd_seq=max(0, k - 3) & 0xFF)
        out.append(
            [
                decode_frame(f.arbitration_id, f.data)
                for f in _sent(pc.step(k * MS, PcInputs((("rig", frames),))))
            ]
        )
    return pc, out


def test_enables_then_sends_one_torque_command_per_tick() -> None:
    cfg = PcControllerConfig(trajectory=TrajectoryConfig(kind="sine", start_s=0.0))
    _, out = _run(cfg, 20)
    assert isinstance(out[0][0], Enable) and out[0][0].enable
    cmds = [[m for m in tick if isinstance(m, Command)] for tick in out[1:]]
    assert all(len(c) == 1 and c[0].mode == Mode.TORQUE for c in cmds)
    seqs = [c[0].seq for c in cmds]
    assert seqs == list(range(len(seqs)))


def test_pc_loop_and_voltage_pd_send_voltage_commands() -> None:
    for mode in ("pc_loop", "voltage_pd"):
        _, out = _run(PcControllerConfig(mode=mode), 10)
        cmds = [m for tick in out[1:] for m in tick if isinstance(m, Command)]
        assert cmds and all(c.mode == Mode.VOLTAGE and math.isfinite(c.value) for c in cmds)


def test_silence_suppresses_commands_and_reenable_clears_faults() -> None:
    inj = InjectionConfig(at_s=0.005, kind="silence", duration_s=0.005, reenable_after_s=0.002)
    _, out = _run(PcControllerConfig(injections=(inj,)), 16)
    silent = [any(isinstance(m, Command) for m in out[k]) for k in range(5, 10)]
    assert not any(silent)
    enables = [m for m in out[12] if isinstance(m, Enable)]
    assert enables and enables[0].clear_faults


def test_nan_and_out_of_range_injections_reach_the_wire_as_commands() -> None:
    injs = (
        InjectionConfig(at_s=0.003, kind="nan_command"),
        InjectionConfig(at_s=0.004, kind="out_of_range"),
    )
    pc = SingleJointController()
    pc.reset(PcControllerConfig(injections=injs))
    frames = {}
    for k in range(6):
        frames[k] = _sent(pc.step(k * MS, PcInputs((("rig", _status(BoardState.ENABLED, k)),))))
    torque = [f for f in frames[3] if split_id(f.arbitration_id)[0] == FC_CMD_TORQUE]
    assert any(math.isnan(decode_frame(f.arbitration_id, f.data).value) for f in torque)
    big = [
        decode_frame(f.arbitration_id, f.data).value
        for f in frames[4]
        if split_id(f.arbitration_id)[0] == FC_CMD_TORQUE
    ]
    assert max(big) > 60.0  # saturated on the wire, still far above any board's limit
    assert FC_ENABLE not in {split_id(f.arbitration_id)[0] for f in frames[5]}
    assert FC_CMD_VOLTAGE not in {split_id(f.arbitration_id)[0] for f in frames[5]}
