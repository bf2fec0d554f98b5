"""Board firmware through the host and real CAN frames: states, modes, validation, faults.

Every test runs on the production (native) host and on the Python oracle."""

from __future__ import annotations

import math

import pytest

from boards.config import BoardConfig, BoardHostConfig, TorqueLawConfig
from boards.host import BoardHost
from boards.params import PARAM_IDS
from boards.reference import ReferenceBoardHost
from boards.torque_laws import TorqueMeasurement, make_torque_law
from bus.can.codec import (
    CODECS,
    decode_frame,
    encode_command,
    encode_config,
    encode_enable,
    encode_estop,
    encode_sync,
    frame_id,
)
from bus.messages import (
    BoardHostInputs,
    BoardState,
    CanFrame,
    Command,
    ConfigParam,
    Enable,
    Fault,
    Mode,
    PlantSensors,
    Status,
)

MS = 1_000_000
HOSTS: dict[str, type[BoardHost] | type[ReferenceBoardHost]] = {
    "native": BoardHost,
    "reference": ReferenceBoardHost,
}
_host_cls: type[BoardHost] | type[ReferenceBoardHost] = BoardHost


@pytest.fixture(autouse=True, params=sorted(HOSTS))
def _host_kind(request: pytest.FixtureRequest) -> object:
    """Run each test on both hosts (``make_host`` builds the one of this run)."""
    global _host_cls
    _host_cls = HOSTS[request.param]
    yield
    _host_cls = BoardHost


def make_host(config: BoardHostConfig) -> BoardHost | ReferenceBoardHost:
    return _host_cls(config)


class Bench:
    """One board host on one joint, driven tick by tick; STATUS decoded with bus.can.codec."""

    def __init__(self, **board: object) -> None:
        self.host = make_host(BoardHostConfig(boards=(BoardConfig(node_id=1, **board),)))  # type: ignore[arg-type]
        self.k = 0
        self.pos = 0.0
        self.tau = 0.0
        self.cur = 0.0
        self.velocity = 0.0  # rad/s of the fake encoder
        self.sensors_on = True
        self.out = self.tick()  # BOOT

    @property
    def board(self):  # type: ignore[no-untyped-def]
        return self.host.board(1)

    def tick(self, *frames: CanFrame) -> Status:
        t = self.k * MS
        sensors = None
        if self.sensors_on and self.k > 0:
            self.pos += self.velocity * 1e-3
            sensors = PlantSensors(t - MS, self.k, (self.pos,), (0.0,), (self.tau,), (self.cur,))
        out = self.host.step(t, BoardHostInputs(sensors, tuple(frames)))
        self.k += 1
        self.voltage = out.voltages.voltage_v[0]
        assert len(out.frames) == 1  # the board keeps sending STATUS, whatever happened
        f = out.frames[0]
        st = decode_frame(f.arbitration_id, f.data)
        assert isinstance(st, Status)
        return st

    def enable(self) -> Status:
        return self.tick(encode_enable(Enable(1, True)))

    def cmd(self, mode: Mode, value: float = 0.0, accel: float = 0.0) -> CanFrame:
        return encode_command(Command(1, mode, self.k & 0xFF, value, accel))


def test_boot_lasts_one_tick_then_idle_and_enable_enters_mode_none() -> None:
    b = Bench()
    assert b.out.state == BoardState.BOOT and b.voltage == 0.0
    assert math.isnan(b.out.torque_nm)  # no sensor sample yet: INVALID on the wire
    st = b.tick()
    assert st.state == BoardState.IDLE and st.mode == Mode.NONE
    st = b.enable()
    assert (st.state, st.mode, b.voltage) == (BoardState.ENABLED, Mode.NONE, 0.0)
    st = b.tick(encode_enable(Enable(1, False)))
    assert st.state == BoardState.IDLE


def test_enable_during_boot_is_ignored() -> None:
    host = make_host(BoardHostConfig(boards=(BoardConfig(node_id=1),)))
    out = host.step(0, BoardHostInputs(None, (encode_enable(Enable(1, True)),)))
    st = decode_frame(out.frames[0].arbitration_id, out.frames[0].data)
    assert isinstance(st, Status) and st.state == BoardState.BOOT
    assert host.board(1).state == BoardState.IDLE


@pytest.mark.parametrize(
    ("mode", "value"),
    [(Mode.VOLTAGE, 3.5), (Mode.TORQUE, 1.0), (Mode.POSITION, 0.01), (Mode.DAMPING, 0.0)],
)
def test_each_command_frame_selects_its_mode(mode: Mode, value: float) -> None:
    b = Bench()
    b.enable()
    st = b.tick(b.cmd(mode, value))
    assert st.state == BoardState.ENABLED and st.mode == mode
    assert b.board.counters.commands_ok == 1


def test_commands_in_idle_are_counted_but_do_not_act() -> None:
    b = Bench()
    st = b.tick(b.cmd(Mode.VOLTAGE, 5.0))
    assert (st.state, st.mode, b.voltage) == (BoardState.IDLE, Mode.NONE, 0.0)
    assert b.board.counters.commands_ok == 1


def test_voltage_mode_applies_the_commanded_voltage() -> None:
    b = Bench()
    b.enable()
    st = b.tick(b.cmd(Mode.VOLTAGE, -7.25))
    assert b.voltage == pytest.approx(-7.25) and st.voltage_v == 0.0
    assert b.tick().voltage_v == 0.0
    # STATUS pairs its (one period old) sample with the voltage that produced it: the output
    # of two ticks before
    assert b.tick().voltage_v == pytest.approx(-7.25)


def test_each_sample_is_paired_with_the_voltage_that_produced_it() -> None:
    host = make_host(BoardHostConfig(boards=(BoardConfig(node_id=1),)))
    z = (0.0,)
    host.step(0, BoardHostInputs(None, (encode_enable(Enable(1, True)),)))
    host.step(MS, BoardHostInputs(None, (encode_enable(Enable(1, True)),)))
    statuses = []
    for k in range(2, 12):  # VOLTAGE k volts at tick k; the sensors arrive 2 ms old
        sensors = PlantSensors((k - 2) * MS, k, z, z, z, z)
        cmd = encode_command(Command(1, Mode.VOLTAGE, k, float(k)))
        out = host.step(k * MS, BoardHostInputs(sensors, (cmd,)))
        st = decode_frame(out.frames[0].arbitration_id, out.frames[0].data)
        assert isinstance(st, Status) and out.voltages.voltage_v == (float(k),)
        statuses.append(st.voltage_v)
    # the sample of t − 2 ms was produced under the output of t − 3 ms
    assert statuses[3:] == pytest.approx([float(k - 3) for k in range(5, 12)])


def test_position_mode_is_a_pd_on_the_motor_position() -> None:
    b = Bench(position_kp_v_per_rad=400.0, position_kd_v_s_per_rad=4.0)
    b.enable()
    b.velocity = 0.5
    for _ in range(50):
        b.tick(b.cmd(Mode.POSITION, 0.05))
    board = b.board
    expect = 400.0 * (0.05 - board.motor_position_rad) - 4.0 * board.velocity_rad_s
    assert board.velocity_rad_s == pytest.approx(0.5, rel=1e-3)
    assert b.voltage == pytest.approx(expect, abs=1e-9)


def test_damping_mode_opposes_the_motor_velocity() -> None:
    b = Bench(damping_v_s_per_rad=4.0)
    b.enable()
    b.velocity = 2.0
    for _ in range(50):
        b.tick(b.cmd(Mode.DAMPING))
    assert b.voltage == pytest.approx(-8.0, rel=1e-3)


def test_torque_mode_runs_the_same_law_as_a_standalone_object() -> None:
    law_cfg = TorqueLawConfig(law="ffp", kp_v_per_nm=0.7)
    b = Bench(torque_law=law_cfg)
    b.enable()
    twin = make_torque_law(law_cfg, 1e-3)  # what the PC would run on the same measurements
    b.velocity, b.tau = 0.3, 0.4
    outputs = [b.voltage, b.voltage]
    for _ in range(30):
        st = b.tick(b.cmd(Mode.TORQUE, 1.2, 2.0))
        assert st.voltage_v == pytest.approx(outputs[-2], abs=1e-3)  # v⁻: 2 ticks back
        brd = b.board
        meas = TorqueMeasurement(
            brd.velocity_rad_s, brd.accel_rad_s2, 0.4, brd.sample_voltage_v, voltage_age_steps=2
        )
        assert b.voltage == pytest.approx(twin.update(1.2, 2.0, meas), abs=1e-12)
        outputs.append(b.voltage)
    assert b.board.tau_ref_nm == pytest.approx(1.2)
    assert len(set(outputs[2:])) > 5  # the law really ran


# ----------------------------------------------------------------- validation


def _enabled_in_voltage_mode() -> Bench:
    b = Bench()
    b.enable()
    b.tick(b.cmd(Mode.VOLTAGE, 2.0))
    assert b.voltage == pytest.approx(2.0)
    return b


def test_nan_command_is_rejected_counted_flagged_and_the_old_command_stays() -> None:
    b = _enabled_in_voltage_mode()
    st = b.tick(b.cmd(Mode.TORQUE, math.nan))
    assert st.faults & Fault.CMD_NAN and st.state == BoardState.ENABLED
    assert st.mode == Mode.VOLTAGE and b.voltage == pytest.approx(2.0)
    assert b.board.counters.rejected_nan == 1 and st.rejected_count == 1
    st = b.tick(b.cmd(Mode.TORQUE, 1.0, math.nan))  # NaN acceleration too
    assert b.board.counters.rejected_nan == 2
    st = b.tick()  # still running, still flagged (latched)
    assert st.faults & Fault.CMD_NAN and st.seq == 5


@pytest.mark.parametrize(
    ("mode", "value", "accel"),
    [
        (Mode.TORQUE, 31.0, 0.0),
        (Mode.TORQUE, 60.0, 0.0),  # beyond the wire range: saturates there, still rejected
        (Mode.TORQUE, 1.0, 3100.0),
        (Mode.VOLTAGE, -24.5, 0.0),
        (Mode.POSITION, 3.2, 0.0),
    ],
)
def test_out_of_range_command_is_rejected(mode: Mode, value: float, accel: float) -> None:
    b = _enabled_in_voltage_mode()
    st = b.tick(b.cmd(mode, value, accel))
    assert st.faults & Fault.CMD_RANGE and st.faults & ~Fault.CMD_RANGE == 0
    assert st.mode == Mode.VOLTAGE and b.voltage == pytest.approx(2.0)
    assert b.board.counters.rejected_range == 1
    assert b.tick().state == BoardState.ENABLED


def test_wrong_length_frame_is_rejected_and_flagged_on_its_board() -> None:
    b = _enabled_in_voltage_mode()
    good = b.cmd(Mode.TORQUE, 1.0)
    st = b.tick(CanFrame(good.arbitration_id, good.data[:7]))
    assert st.faults & Fault.CMD_LENGTH and st.mode == Mode.VOLTAGE
    assert b.board.counters.rejected_length == 1
    st = b.tick(CanFrame(frame_id(0, 0), b"\xe5\x00"))  # a 2-byte ESTOP: broadcast, bad length
    assert st.state == BoardState.ENABLED and b.board.counters.rejected_length == 2


def test_unknown_ids_are_counted_and_flagged_on_every_board() -> None:
    b = _enabled_in_voltage_mode()
    assert 0x7FF not in CODECS
    st = b.tick(CanFrame(0x7FF, b"\x00" * 8))  # no such id in the protocol
    assert st.faults & Fault.UNKNOWN_ID and st.state == BoardState.ENABLED
    st = b.tick(encode_command(Command(5, Mode.TORQUE, 0, 1.0)))  # node 5 is not on this bus
    assert b.board.counters.rejected_unknown == 2
    assert b.host.counters.unknown_frames == 2
    assert b.voltage == pytest.approx(2.0)


def test_foreign_traffic_is_ignored() -> None:
    host = make_host(BoardHostConfig(boards=(BoardConfig(node_id=1),), foreign_node_ids=(2,)))
    host.step(0, BoardHostInputs(None))
    other = make_host(BoardHostConfig(boards=(BoardConfig(node_id=3),)))
    status3 = other.step(0, BoardHostInputs(None)).frames
    frames = (*status3, encode_command(Command(2, Mode.TORQUE, 0, 1.0)))
    host.step(MS, BoardHostInputs(None, frames))
    assert host.counters.foreign_frames == 2 and host.board(1).faults == Fault.NONE


def test_watchdog_trips_to_damping_and_latches_comm_timeout() -> None:
    b = Bench(watchdog_timeout_ms=5.0, damping_v_s_per_rad=4.0)
    b.enable()
    b.velocity = 1.0
    for _ in range(10):
        b.tick(b.cmd(Mode.VOLTAGE, 1.0))
    last_cmd_tick = b.k - 1
    for _ in range(4):
        assert b.tick().state == BoardState.ENABLED
    st = b.tick()  # 5 ms without a valid command
    assert b.k - 1 - last_cmd_tick == 5
    assert (st.state, st.mode) == (BoardState.FAULT, Mode.DAMPING)
    assert st.faults & Fault.COMM_TIMEOUT and b.board.counters.watchdog_trips == 1
    assert b.voltage == pytest.approx(-4.0, rel=1e-3)
    st = b.tick(b.cmd(Mode.VOLTAGE, 1.0))  # commands resume: still latched in DAMPING
    assert st.state == BoardState.FAULT and b.voltage < 0
    st = b.tick(encode_enable(Enable(1, False, clear_faults=True)))
    assert (st.state, st.faults) == (BoardState.IDLE, Fault.NONE)
    st = b.tick(encode_enable(Enable(1, True)), b.cmd(Mode.VOLTAGE, 1.0))
    assert st.state == BoardState.ENABLED and b.voltage == pytest.approx(1.0)


def test_rejected_commands_do_not_feed_the_watchdog() -> None:
    b = Bench(watchdog_timeout_ms=3.0)
    b.enable()
    b.tick(b.cmd(Mode.VOLTAGE, 1.0))
    for _ in range(3):
        st = b.tick(b.cmd(Mode.VOLTAGE, math.nan))
    assert st.faults & Fault.COMM_TIMEOUT and st.state == BoardState.FAULT


def test_validation_faults_latch_until_cleared_while_enabled() -> None:
    b = _enabled_in_voltage_mode()
    b.tick(b.cmd(Mode.VOLTAGE, 99.0))
    for _ in range(3):
        st = b.tick(b.cmd(Mode.VOLTAGE, 1.0))
    assert st.faults == Fault.CMD_RANGE and b.voltage == pytest.approx(1.0)
    st = b.tick(encode_enable(Enable(1, True, clear_faults=True)), b.cmd(Mode.VOLTAGE, 1.5))
    assert (st.state, st.mode, st.faults) == (BoardState.ENABLED, Mode.VOLTAGE, Fault.NONE)
    assert b.board.counters.rejected_range == 1  # counters are never cleared


def test_overcurrent_latches_and_damps() -> None:
    b = _enabled_in_voltage_mode()
    b.cur = 9.5
    st = b.tick(b.cmd(Mode.VOLTAGE, 2.0))
    assert st.faults & Fault.OVERCURRENT
    assert (st.state, st.mode) == (BoardState.FAULT, Mode.DAMPING)
    assert st.current_a == pytest.approx(9.5)
    b.cur = 0.0
    assert b.tick().faults & Fault.OVERCURRENT  # latched
    assert b.board.counters.overcurrent_trips == 1


def test_non_finite_sensor_latches_sensor_fault_with_zero_volts() -> None:
    b = _enabled_in_voltage_mode()
    b.tau = math.nan
    st = b.tick(b.cmd(Mode.VOLTAGE, 2.0))
    assert st.faults & Fault.SENSOR and st.state == BoardState.FAULT and b.voltage == 0.0


def test_estop_stops_every_board_until_cleared() -> None:
    cfgs = (BoardConfig(node_id=2, joint_index=1), BoardConfig(node_id=1, joint_index=0))
    host = make_host(BoardHostConfig(n_joints=2, boards=cfgs))
    host.step(0, BoardHostInputs(None))
    en = tuple(encode_enable(Enable(n, True)) for n in (1, 2))
    volts = tuple(encode_command(Command(n, Mode.VOLTAGE, 0, 3.0)) for n in (1, 2))
    sensors = PlantSensors(0, 0, (0.0, 0.0), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0))
    host.step(MS, BoardHostInputs(sensors, en))
    out = host.step(2 * MS, BoardHostInputs(sensors, volts))
    assert out.voltages.voltage_v == (3.0, 3.0)
    out = host.step(3 * MS, BoardHostInputs(sensors, (encode_estop(), *en, *volts)))
    sts = [decode_frame(f.arbitration_id, f.data) for f in out.frames]
    assert [s.node_id for s in sts] == [1, 2]  # type: ignore[union-attr]
    for s in sts:
        assert isinstance(s, Status) and s.state == BoardState.ESTOP and s.faults & Fault.ESTOP
        assert s.mode == Mode.DAMPING
    assert out.voltages.voltage_v == (0.0, 0.0)  # damping a joint at rest
    out = host.step(4 * MS, BoardHostInputs(sensors, en))  # enable without clear: ignored
    assert all(b.state == BoardState.ESTOP for b in host.boards)
    clear = tuple(encode_enable(Enable(n, True, clear_faults=True)) for n in (1, 2))
    host.step(5 * MS, BoardHostInputs(sensors, clear))
    assert all(b.state == BoardState.ENABLED and b.faults == Fault.NONE for b in host.boards)


def test_estop_with_the_wrong_magic_is_rejected() -> None:
    b = _enabled_in_voltage_mode()
    good = encode_estop()
    st = b.tick(CanFrame(good.arbitration_id, b"\x01"))
    assert st.state == BoardState.ENABLED and st.faults & Fault.CMD_RANGE


def test_config_sets_parameters_by_id() -> None:
    b = Bench(torque_law=TorqueLawConfig(law="ffp", kp_v_per_nm=0.5))
    b.tick(encode_config(ConfigParam(1, PARAM_IDS["kp"], 1.25)))
    assert b.board.law_kp == pytest.approx(1.25) and b.board.counters.config_ok == 1
    b.tick(encode_config(ConfigParam(1, PARAM_IDS["torque_law"], 3.0)))
    assert b.board.law_name == "le_tien" and b.board.law_kp == pytest.approx(1.25)
    b.tick(encode_config(ConfigParam(1, PARAM_IDS["watchdog_timeout_ms"], 7.0)))
    assert b.board.config.watchdog_timeout_ms == pytest.approx(7.0)
    assert b.tick().faults == Fault.NONE


@pytest.mark.parametrize(("pid", "value"), [(99, 1.0), (1, math.nan), (1, -1.0), (6, 7.0)])
def test_bad_config_is_rejected_counted_and_flagged(pid: int, value: float) -> None:
    b = Bench()
    before = b.board.config
    st = b.tick(encode_config(ConfigParam(1, pid, value)))
    assert st.faults & Fault.BAD_CONFIG and st.state == BoardState.IDLE
    assert b.board.counters.config_rejected == 1 and b.board.config == before
    assert st.rejected_count == 1


def test_sync_is_accepted_and_counted() -> None:
    b = Bench()
    st = b.tick(encode_sync(7), encode_sync(8))
    assert b.board.counters.sync_frames == 2 and st.faults == Fault.NONE


def test_counter_floats_follow_the_field_order() -> None:
    from dataclasses import astuple, fields

    from boards.firmware import COUNTER_NAMES, BoardCounters

    c = BoardCounters(*range(1, len(fields(BoardCounters)) + 1))
    assert c.as_floats() == tuple(float(v) for v in astuple(c))
    assert all(type(v) is float for v in c.as_floats())
    assert tuple(f.name for f in fields(BoardCounters)) == COUNTER_NAMES
