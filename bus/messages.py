"""Typed messages at every boundary, defined once.

All are ``msgspec.Struct`` (frozen): compact binary on Zenoh with ``encode``/``decode`` below,
float64 preserved bit for bit. Per-joint quantities are tuples in the joint order of the
robot configuration. Units are in the field names: ``_rad``, ``_rad_s``, ``_nm``, ``_a``, ``_v``.
"""

from __future__ import annotations

from enum import IntEnum, IntFlag
from typing import TypeVar

import msgspec


class BoardState(IntEnum):
    """Firmware state machine (ARCHITECTURE.md §7)."""

    BOOT = 0
    IDLE = 1
    ENABLED = 2
    FAULT = 3
    ESTOP = 4


class Mode(IntEnum):
    """Control mode of an enabled board."""

    NONE = 0
    VOLTAGE = 1  # the PC runs the torque loop and sends voltages
    TORQUE = 2  # the on-board torque loop tracks torque_ref (+ accel_ref feed-forward)
    POSITION = 3  # stiff on-board PD on the motor-side position
    DAMPING = 4  # safe: voltage opposes motor velocity


class Fault(IntFlag):
    """Fault bits carried in STATUS. All latch until an ENABLE frame with ClearFaults."""

    NONE = 0
    COMM_TIMEOUT = 1 << 0
    CMD_NAN = 1 << 1
    CMD_RANGE = 1 << 2
    CMD_LENGTH = 1 << 3
    UNKNOWN_ID = 1 << 4
    OVERCURRENT = 1 << 5
    ESTOP = 1 << 6
    SENSOR = 1 << 7
    BAD_CONFIG = 1 << 8


# ----------------------------------------------------------------- inside a board or the PC loop


class TorqueMeasurement(msgspec.Struct, frozen=True):
    """What a torque law sees at one step (output side of the gear).

    ``velocity_rad_s`` θ̇ and ``accel_rad_s2`` θ̈ come from :class:`JointFilter` on the motor
    encoder; ``torque_nm`` is the torque sensor (τ of eq. 1); ``voltage_prev_v`` is v⁻ of
    eq. 3, the voltage applied over the period that produced this sample (STATUS.voltage_v);
    ``voltage_age_steps`` says how many law steps ago that voltage was output (1: the last
    output; 2 on a board, whose samples are one period old). FF/FFP use it to take out the P
    term that was inside v⁻.

    ``velocity_at_output_rad_s``: θ̇ expected while the new voltage is applied, for eq. 2's
    back-EMF and viscous terms (None: ``velocity_rad_s``). A board applies its output at
    once; a loop behind a delayed link (the PC loop) applies it a round trip after its
    sample, when θ̇ has moved on (eq. 3 still uses the sample's own θ̇ with its own v⁻).
    """

    velocity_rad_s: float
    accel_rad_s2: float
    torque_nm: float
    voltage_prev_v: float
    voltage_age_steps: int = 1
    velocity_at_output_rad_s: float | None = None


class JointReference(msgspec.Struct, frozen=True):
    """Reference at one instant: position (rad), velocity (rad/s), acceleration (rad/s²).
    For ``torque_sine`` only ``torque_nm`` is meaningful. (A msgspec struct: one is built
    per tick; docs/design-notes.md.)"""

    position_rad: float = 0.0
    velocity_rad_s: float = 0.0
    accel_rad_s2: float = 0.0
    torque_nm: float = 0.0


# ----------------------------------------------------------------- CAN frames and decoded frames


class CanFrame(msgspec.Struct, frozen=True):
    """One CAN frame as a component sees it. ``t_ns``: simulated time it was queued for send."""

    arbitration_id: int
    data: bytes
    t_ns: int = 0
    is_fd: bool = False


class Command(msgspec.Struct, frozen=True):
    """PC → board. ``value`` is the mode's reference: V (VOLTAGE), N·m (TORQUE), rad (POSITION).

    ``accel_ref_rad_s2`` is θ̈_ref of eq. 2, used in TORQUE mode only.
    """

    node_id: int
    mode: Mode
    seq: int
    value: float = 0.0
    accel_ref_rad_s2: float = 0.0


class Status(msgspec.Struct, frozen=True):
    """Board → PC, once per CAN cycle. Positions and velocity are motor side after the gear
    (θ of eq. 1), link position after the spring; torque is the torque sensor reading.
    ``motor_velocity_rad_s`` is NaN on classic CAN (STATUS_A/B carry no velocity).
    ``voltage_v`` is the voltage applied over the interval that produced this sample, so
    voltage, current, position and torque of one STATUS belong together (eq. 3's v⁻);
    ``cmd_seq`` echoes the last accepted command's seq, so the PC knows how old v⁻ is."""

    node_id: int
    seq: int
    state: BoardState
    mode: Mode
    faults: Fault
    motor_position_rad: float
    link_position_rad: float
    motor_velocity_rad_s: float
    torque_nm: float
    current_a: float
    voltage_v: float
    rejected_count: int = 0
    cmd_seq: int = 0  # seq of the last accepted command (FD STATUS only; -1 on classic CAN)


class Enable(msgspec.Struct, frozen=True):
    node_id: int
    enable: bool
    clear_faults: bool = False


class ConfigParam(msgspec.Struct, frozen=True):
    """Set one firmware parameter (see ``boards.params.PARAM_IDS``)."""

    node_id: int
    param_id: int
    value: float
    seq: int = 0


class Estop(msgspec.Struct, frozen=True):
    magic: int = 0xE5


class Sync(msgspec.Struct, frozen=True):
    counter: int


# ----------------------------------------------------------------- plant <-> boards (the wiring)


class PlantSensors(msgspec.Struct, frozen=True):
    """Raw sensor readings at ``t_ns`` (what the board's ADCs and encoders see).

    Encoders are already quantised; the torque sensor quantised and noisy;
    ``motor_current_a`` is the board's current sense.
    """

    t_ns: int
    seq: int
    motor_position_rad: tuple[float, ...]
    link_position_rad: tuple[float, ...]
    torque_nm: tuple[float, ...]
    motor_current_a: tuple[float, ...]


class MotorVoltages(msgspec.Struct, frozen=True):
    """PWM voltage commanded by each board, held until the next message (V)."""

    t_ns: int
    seq: int
    voltage_v: tuple[float, ...]


class ImuReading(msgspec.Struct, frozen=True):
    """One IMU sample (``hil/<robot>/imu``), sensor frame = base frame.

    ``orientation_wxyz``: the IMU's fused attitude — roll and pitch good, yaw drifting and
    disturbed by magnetic fields; ``gyro_rad_s``: angular rate with bias and noise;
    ``accel_m_s2``: specific force with noise. ``t_ns``: the sample time.
    """

    t_ns: int
    seq: int
    orientation_wxyz: tuple[float, float, float, float]
    gyro_rad_s: tuple[float, float, float]
    accel_m_s2: tuple[float, float, float]


class Push(msgspec.Struct, frozen=True):
    """An external push (``hil/<robot>/push``, or scripted): a force on ``body`` at ``point``
    (body frame, m) in world ``direction``, ``force_n`` for ``duration_s`` from ``at_s``."""

    at_s: float
    duration_s: float
    force_n: float
    direction: tuple[float, float, float] = (1.0, 0.0, 0.0)
    body: str = "Waist"
    point_m: tuple[float, float, float] = (0.0, 0.0, 0.0)


class JointTruth(msgspec.Struct, frozen=True):
    """Ground truth for telemetry and scoring only (``hil/<robot>/truth/**``)."""

    t_ns: int
    motor_position_rad: tuple[float, ...]
    motor_velocity_rad_s: tuple[float, ...]
    link_position_rad: tuple[float, ...]
    link_velocity_rad_s: tuple[float, ...]
    spring_torque_nm: tuple[float, ...]
    motor_current_a: tuple[float, ...]
    applied_voltage_v: tuple[float, ...]
    friction_torque_nm: tuple[float, ...]
    hand_force_active: bool = False


# ----------------------------------------------------------------- component input/output bundles


class BoardHostInputs(msgspec.Struct, frozen=True):
    sensors: PlantSensors | None
    frames: tuple[CanFrame, ...] = ()


class BoardHostOutputs(msgspec.Struct, frozen=True):
    voltages: MotorVoltages
    frames: tuple[CanFrame, ...] = ()


# ----------------------------------------------------------------- runtime bookkeeping


class TraceChunk(msgspec.Struct, frozen=True, tag=True):
    """The signals one node logged over ticks ``[tick, tick + count)`` (trace and telemetry).

    ``values``: ``count × len(names)`` little-endian float64, tick by tick. ``schema``
    numbers the node's successive lists of signal names; ``names`` travels with the first
    chunk of each schema only (None otherwise), so names are not resent every tick.
    """

    node: str
    tick: int
    count: int
    schema: int
    names: tuple[str, ...] | None
    values: bytes


class Ack(msgspec.Struct, frozen=True, tag=True):
    """``node`` has finished every tick ``< tick``; ``tick = -1``: ready to start."""

    node: str
    tick: int


class NodeFailed(msgspec.Struct, frozen=True, tag=True):
    """``node`` stopped at ``tick`` with ``error`` (e.g. a peer it waited for went silent),
    sent on its ``ack`` key as its last word, so that a supervisor on another host can say
    which node failed and why."""

    node: str
    tick: int
    error: str


T = TypeVar("T")
_encoder = msgspec.msgpack.Encoder()


def encode(msg: msgspec.Struct) -> bytes:
    """Compact binary (MessagePack) for Zenoh payloads; never pickle."""
    return _encoder.encode(msg)


def decode(data: bytes, type_: type[T]) -> T:
    """Decode and validate a payload written by :func:`encode`."""
    return msgspec.msgpack.decode(data, type=type_)


# ----------------------------------------------------------- plant and PC tick bundles, IMU and F/T


class FtReading(msgspec.Struct, frozen=True):
    """One 6-axis force/torque sensor sample in the sensor SITE frame (noisy).

    Convention (MuJoCo's ``force``/``torque`` sensors): the wrench that the body carrying the
    site (the foot at an ankle, the forearm side at a wrist) receives from its parent side,
    about the site origin. Standing still, an ankle's ``force_n`` z is the weight carried by
    that leg minus the foot's own weight, negative up (the leg pushes the foot down).
    """

    t_ns: int
    name: str
    force_n: tuple[float, float, float]
    torque_nm: tuple[float, float, float]


class BodyTruth(msgspec.Struct, frozen=True):
    """Whole-body ground truth for telemetry and scoring only (``hil/<robot>/truth/**``).

    Joint tuples in the robot's actuated joint order (the MJCF's, = Pinocchio's). Base = the
    free-floating ``Waist`` body frame; velocities in the WORLD frame (MuJoCo's free joint gives
    the angular one in the body frame: converted). ``floor_contact_bodies``: the bodies with a
    geom touching the floor, in body order. ``cop_in_world_m``: per foot (``foot_bodies``
    order) the centre of pressure of its floor contacts (NaN when the foot carries nothing).
    """

    t_ns: int
    base_position_in_world_m: tuple[float, float, float]
    base_orientation_wxyz: tuple[float, float, float, float]
    base_linear_velocity_in_world_m_s: tuple[float, float, float]
    base_angular_velocity_in_world_rad_s: tuple[float, float, float]
    com_position_in_world_m: tuple[float, float, float]
    com_velocity_in_world_m_s: tuple[float, float, float]
    joint_position_rad: tuple[float, ...]
    joint_velocity_rad_s: tuple[float, ...]
    motor_position_rad: tuple[float, ...]
    motor_velocity_rad_s: tuple[float, ...]
    spring_torque_nm: tuple[float, ...]
    motor_current_a: tuple[float, ...]
    applied_voltage_v: tuple[float, ...]
    sole_position_in_world_m: tuple[tuple[float, float, float], ...]
    sole_orientation_wxyz: tuple[tuple[float, float, float, float], ...]
    floor_contact_bodies: tuple[str, ...]
    cop_in_world_m: tuple[tuple[float, float, float], ...]
    push_active: bool = False


class PlantInputs(msgspec.Struct, frozen=True):
    """One plant tick: the boards' voltages (held when None) and live pushes
    (``hil/<robot>/push``; ``at_s`` in simulated time; a plant without pushes refuses them)."""

    voltages: MotorVoltages | None = None
    pushes: tuple[Push, ...] = ()


class PlantOutputs(msgspec.Struct, frozen=True):
    """Raw joint sensors (every joint), the IMU reading when the IMU ticked (None otherwise, and
    always on a robot without an IMU), F/T samples (one per sensor, in the config's order) and
    ground truth (telemetry and scoring only)."""

    sensors: PlantSensors
    truth: JointTruth | BodyTruth
    imu: ImuReading | None = None
    ft: tuple[FtReading, ...] = ()


# ----------------------------------------------------------------- plant -> PC (not CAN)


class ImuFtSample(msgspec.Struct, frozen=True):
    """The plant's IMU and F/T output of one tick, plant → PC (``hil/<robot>/imu``): ``imu``
    is None on ticks where the IMU produced no sample (it runs slower than the tick)."""

    t_ns: int
    seq: int
    imu: ImuReading | None
    ft: tuple[FtReading, ...]


class PcInputs(msgspec.Struct, frozen=True):
    """One PC tick: per bus (sorted by name) the CAN frames usable now, the IMU sample if a
    new one arrived, and the latest F/T samples (none on a robot without them)."""

    frames: tuple[tuple[str, tuple[CanFrame, ...]], ...] = ()
    imu: ImuReading | None = None
    ft: tuple[FtReading, ...] = ()


class PcOutputs(msgspec.Struct, frozen=True):
    """Per bus (sorted by name) the frames the PC sends this tick."""

    frames: tuple[tuple[str, tuple[CanFrame, ...]], ...] = ()
