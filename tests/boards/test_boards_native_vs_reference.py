"""The native board host is bit-identical to the Python oracle, tick by tick.

Hypothesis drives :class:`boards.host.BoardHost` (``hw_native.BoardHostCore``) and
:class:`boards.reference.ReferenceBoardHost` side by side on random hosts (1–4 boards, every
torque law, CAN FD and classic CAN, 500–2000 Hz, foreign nodes) with random frame sequences
(valid commands in every mode, enables/disables/clears, estops with good and bad magic,
syncs, CONFIG frames with good and bad values, NaN and out-of-range references, wrong
lengths, unknown and foreign ids, other boards' STATUS, junk) and random sensor samples
(NaN, ±inf, overcurrent, stale, late, missing, going backwards). Every tick the voltages,
the STATUS frames (id, bytes, time, FD flag), every trace signal and the host counters must
be equal bit for bit.
"""

from __future__ import annotations

import math
import struct
from typing import Any

import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from boards.config import BoardConfig, BoardHostConfig, MotorModel, TorqueLawConfig
from boards.host import BoardHost
from boards.params import PARAM_IDS
from boards.reference import ReferenceBoardHost
from bus.can.codec import (
    FC_CONFIG,
    FC_STATUS,
    FC_STATUS_A,
    FC_STATUS_B,
    encode_command,
    encode_config,
    encode_enable,
    encode_sync,
    frame_id,
)
from bus.clock import TickClock
from bus.messages import (
    BoardHostInputs,
    BoardHostOutputs,
    CanFrame,
    Command,
    ConfigParam,
    Enable,
    Mode,
    PlantSensors,
)

SETTINGS = settings(
    max_examples=70,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
MODES = (Mode.TORQUE, Mode.VOLTAGE, Mode.POSITION, Mode.DAMPING)
BAD = (math.nan, math.inf, -math.inf)


def _bits(values: tuple[float, ...]) -> bytes:
    return struct.pack(f"<{len(values)}d", *values)


# ----------------------------------------------------------------- hosts


@st.composite
def law_configs(draw: st.DrawFn) -> TorqueLawConfig:
    model = draw(
        st.one_of(
            st.just(MotorModel()),
            st.builds(
                MotorModel,
                gear_ratio=st.floats(50, 160),
                torque_constant_nm_a=st.floats(0.02, 0.08),
                back_emf_v_s_rad=st.floats(0.02, 0.08),
                resistance_ohm=st.floats(0.5, 4.0),
                rotor_inertia_kg_m2=st.floats(1e-6, 2e-5),
                coulomb_friction_nm=st.floats(0, 2),
                viscous_friction_nm_s_rad=st.floats(0, 1),
            ),
        )
    )
    return TorqueLawConfig(
        law=draw(st.sampled_from(["pi", "ff", "ffp", "le_tien"])),
        kp_v_per_nm=draw(st.floats(0, 3)),
        ki_v_per_nm_s=draw(st.floats(0, 80)),
        coulomb_factor=draw(st.floats(0, 1.5)),
        observer_gain_rad_s=draw(st.floats(1, 1500)),
        velocity_filter_hz=draw(st.floats(5, 500)),
        friction_estimate_limit_nm=draw(st.none() | st.floats(0.05, 5)),
        model=model,
    )


@st.composite
def host_configs(draw: st.DrawFn) -> BoardHostConfig:
    nodes = draw(st.lists(st.integers(1, 8), min_size=1, max_size=4, unique=True))
    n_joints = len(nodes) + draw(st.integers(0, 2))
    joints = draw(st.permutations(range(n_joints)))[: len(nodes)]
    boards = tuple(
        BoardConfig(
            node_id=n,
            joint_index=j,
            joint_name=f"j{j}",
            torque_law=draw(law_configs()),
            watchdog_timeout_ms=draw(st.sampled_from([1.0, 3.0, 5.5, 20.0])),
            voltage_limit_v=draw(st.sampled_from([6.0, 12.0, 24.0])),
            torque_limit_nm=draw(st.sampled_from([5.0, 30.0])),
            current_limit_a=draw(st.sampled_from([2.0, 9.0])),
        )
        for n, j in zip(nodes, joints, strict=True)
    )
    others = [n for n in range(1, 9) if n not in nodes]
    foreign = draw(st.lists(st.sampled_from(others), unique=True)) if others else []
    return BoardHostConfig(
        bus="prop",
        fd=draw(st.booleans()),
        tick_hz=draw(st.sampled_from([500.0, 1000.0, 2000.0])),
        n_joints=n_joints,
        boards=boards,
        foreign_node_ids=tuple(foreign),
    )


# ----------------------------------------------------------------- frames

REFERENCE = st.one_of(
    st.floats(-4, 4),
    st.floats(-70, 70),
    st.sampled_from([0.0, 1.5, 29.999, 30.0, 30.002, 24.0, 24.001, -3.0, 3.0, 3.001, math.nan]),
)
ACCEL = st.one_of(st.just(0.0), st.floats(-3300, 3300), st.just(math.nan))
CONFIG_VALUES = st.one_of(
    st.sampled_from([0.0, 0.5, 1.0, 2.0, 3.0, 7.0, 10.0, 50.0, 200.0, -1.0, 1e-3, 0.95, math.nan]),
    st.floats(-5, 500, width=32),
)


FRAME_KINDS = {
    # calm: a PC commanding its boards (and clearing faults now and then)
    "calm": ["cmd"] * 12 + ["enable", "sync"],
    # wild: everything a bus can carry
    "wild": ["cmd"] * 8
    + ["enable"] * 3
    + ["estop", "sync", "config", "config", "status"]
    + ["raw", "short"],
}


@st.composite
def frames(draw: st.DrawFn, own: tuple[int, ...], chaos: str) -> CanFrame:
    node = (
        draw(st.sampled_from(own))
        if chaos == "calm"
        else draw(st.sampled_from(own) | st.integers(1, 8))
    )
    kind = draw(st.sampled_from(FRAME_KINDS[chaos]))
    if kind == "cmd":
        mode = draw(st.sampled_from(MODES))
        cmd = Command(node, mode, draw(st.integers(0, 255)), draw(REFERENCE), draw(ACCEL))
        return encode_command(cmd)
    if kind == "enable":
        return encode_enable(Enable(node, draw(st.booleans()), draw(st.booleans())))
    if kind == "estop":
        return CanFrame(0, bytes([draw(st.sampled_from([0xE5, 0xE5, 0x00, 0x01]))]))
    if kind == "sync":
        return encode_sync(draw(st.integers(0, 255)))
    if kind == "config":
        pid = draw(st.sampled_from([*PARAM_IDS.values(), 0, 17, 99, 255]))
        return encode_config(ConfigParam(node, pid, draw(CONFIG_VALUES)))
    if kind == "status":
        fc = draw(st.sampled_from([FC_STATUS, FC_STATUS_A, FC_STATUS_B]))
        size = 20 if fc == FC_STATUS else 8
        return CanFrame(frame_id(fc, node), draw(st.binary(min_size=size, max_size=size)))
    if kind == "short":  # a frame of the protocol with the wrong length
        fid = draw(st.sampled_from([frame_id(fc, node) for fc in (4, 5, 6, 7, 0xA, FC_CONFIG)]))
        fid = draw(st.sampled_from([fid, 0, 0x80]))
        return CanFrame(fid, draw(st.binary(max_size=12)))
    aid = draw(st.integers(-3, 0x900) | st.sampled_from([0x7FF, 0x81, 0x209, 1 << 40]))
    return CanFrame(aid, draw(st.binary(max_size=20)))


# ----------------------------------------------------------------- sensors

SENSOR = st.floats(-3, 3)
CURRENT = st.floats(-1.5, 1.5)
BAD_SENSOR = st.sampled_from([*BAD, 9.5, -9.5, 2.5, 1e6])


def _sensors(draw: st.DrawFn, t_ns: int, period: int, last: int | None, n: int, chaos: str) -> Any:
    timing = ["fresh"] * 12 + ["late", "stale", "now", "none", "back"]
    choice = draw(st.sampled_from(timing if chaos == "wild" else ["fresh"] * 20 + ["stale"]))
    if choice == "none":
        return None
    t_s = {
        "fresh": t_ns - period,
        "late": t_ns - 2 * period,
        "stale": last if last is not None else t_ns - period,
        "now": t_ns,
        "back": t_ns - 5 * period,
    }[choice]
    cols = [[draw(SENSOR) for _ in range(n)] for _ in range(3)]
    cols.append([draw(CURRENT) for _ in range(n)])
    if draw(st.integers(0, 99)) < (15 if chaos == "wild" else 2):  # one bad reading
        cols[draw(st.integers(0, 3))][draw(st.integers(0, n - 1))] = draw(BAD_SENSOR)
    return PlantSensors(t_s, t_ns // period, *(tuple(c) for c in cols))


def _assert_same(k: int, a: BoardHostOutputs, b: BoardHostOutputs) -> None:
    assert _bits(a.voltages.voltage_v) == _bits(b.voltages.voltage_v), k
    assert (a.voltages.t_ns, a.voltages.seq) == (b.voltages.t_ns, b.voltages.seq), k
    fa = [(f.arbitration_id, f.data, f.t_ns, f.is_fd) for f in a.frames]
    fb = [(f.arbitration_id, f.data, f.t_ns, f.is_fd) for f in b.frames]
    assert fa == fb, k


@pytest.mark.parametrize("chaos", ["calm", "wild"])
@SETTINGS
@given(cfg=host_configs(), data=st.data())
def test_native_host_is_bit_identical_to_the_oracle(
    chaos: str, cfg: BoardHostConfig, data: st.DataObject
) -> None:
    native, oracle = BoardHost(cfg), ReferenceBoardHost(cfg)
    assert native.signal_names == oracle.signal_names
    assert _bits(native.signal_values()) == _bits(oracle.signal_values())
    own = tuple(b.node_id for b in cfg.boards)
    period = TickClock(cfg.tick_hz).period_ns
    enable = tuple(encode_enable(Enable(n, True)) for n in own)
    last_t: int | None = None
    torque_ticks = 0
    for k in range(data.draw(st.integers(5, 40), label="ticks")):
        t = k * period
        frames_k = data.draw(st.lists(frames(own, chaos), max_size=5), label=f"frames {k}")
        if k in (1, 2) and data.draw(st.booleans(), label=f"enable {k}"):
            frames_k = [*enable, *frames_k]  # most runs enable their boards early
        sensors = _sensors(data.draw, t, period, last_t, cfg.n_joints, chaos) if k else None
        if sensors is not None:
            last_t = sensors.t_ns
        inputs = BoardHostInputs(sensors, tuple(frames_k))
        _assert_same(k, native.step(t, inputs), oracle.step(t, inputs))
        assert _bits(native.signal_values()) == _bits(oracle.signal_values()), k
        assert native.counters == oracle.counters, k
        torque_ticks += any(b.state == 2 and b.mode == Mode.TORQUE for b in oracle.boards)
    _coverage_events(oracle, torque_ticks)


def _coverage_events(oracle: ReferenceBoardHost, torque_ticks: int) -> None:
    """What the example reached (``pytest --hypothesis-show-statistics`` lists them)."""
    if torque_ticks:
        event("ran a torque law")
    for name in ("config_ok", "config_rejected", "watchdog_trips", "estops", "saturations"):
        if any(getattr(b.counters, name) for b in oracle.boards):
            event(name)
    for name in ("overcurrent_trips", "sensor_faults", "rejected_nan", "rejected_length"):
        if any(getattr(b.counters, name) for b in oracle.boards):
            event(name)


def _steady_host(law: str, fd: bool) -> BoardHostConfig:
    boards = tuple(
        BoardConfig(
            node_id=n,
            joint_index=n - 1,
            joint_name=f"j{n}",
            torque_law=TorqueLawConfig(law=law, kp_v_per_nm=0.6, ki_v_per_nm_s=20.0),  # type: ignore[arg-type]
        )
        for n in (1, 2, 3)
    )
    return BoardHostConfig(bus="steady", fd=fd, n_joints=3, boards=boards)


@settings(max_examples=40, deadline=None)
@given(
    st.sampled_from(["pi", "ff", "ffp", "le_tien"]),
    st.booleans(),
    st.lists(st.floats(-2, 2), min_size=30, max_size=30),
)
def test_long_torque_runs_are_bit_identical(law: str, fd: bool, refs: list[float]) -> None:
    """A torque loop in steady operation (every tick a valid TORQUE command, plausible
    sensors) for 300 ticks per law: the laws' states must never drift apart."""
    cfg = _steady_host(law, fd)
    native, oracle = BoardHost(cfg), ReferenceBoardHost(cfg)
    ms = 1_000_000
    pos = [0.0, 0.0, 0.0]
    for k in range(300):
        frames_k: tuple[CanFrame, ...] = ()
        if k == 1:
            frames_k = tuple(encode_enable(Enable(n, True)) for n in (1, 2, 3))
        elif k > 1:
            tau = refs[k % len(refs)]
            frames_k = tuple(
                encode_command(Command(n, Mode.TORQUE, k & 0xFF, tau * n / 3, 10.0 * tau))
                for n in (1, 2, 3)
            )
        sensors = None
        if k:
            pos = [p + 1e-3 * math.sin(0.05 * k + i) for i, p in enumerate(pos)]
            torque = tuple(0.3 * math.sin(0.1 * k + i) for i in range(3))
            sensors = PlantSensors((k - 1) * ms, k, tuple(pos), tuple(pos), torque, (0.5,) * 3)
        inputs = BoardHostInputs(sensors, frames_k)
        _assert_same(k, native.step(k * ms, inputs), oracle.step(k * ms, inputs))
        assert _bits(native.signal_values()) == _bits(oracle.signal_values()), k
    assert native.board(1).counters.commands_ok == 3 * 298 // 3
