"""The one scenario schema and its loader: YAML in ``configs/`` → pydantic → the plain
component configs handed to ``reset``.

Every robot is described the same way: its **files** (the CAN wiring: which joints on which
bus; the per-joint actuators and sensors; the MJCF, or none for the single-joint test rig,
whose MuJoCo model is built from ``plant.robots.rig``), then what the scenario sets: rates, seed and
duration, the PC link, the plant (initial state, pushes, supports, IMU, F/T, the rig's link
and hand), the boards' firmware (torque law, watchdog, gains) and the PC (``pc.controller:
joint`` — the single-joint outer loop, PC-side torque loop and voltage PD — or
``whole_body`` — estimators and QP inverse dynamics, with the ``bounds`` a run must meet —
or ``external`` — none of the project's: an outside program on the CAN buses), and the clock
(``lockstep`` or ``realtime``), and what its Rerun recording holds (``telemetry``: 3D and
plot rates, the ghost's estimator, the ports of ``serve``).

A file may start with ``extends: <file>`` (relative to itself): the named file is loaded
first and this one is deep-merged over it (mappings merge key by key, lists and scalars
replace). No component reads files; this module does, and turns every problem into a
:class:`bus.errors.ConfigError` naming the file, the field and what was expected.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import Field, ValidationError, field_validator, model_validator

from boards.config import BoardConfig, BoardHostConfig, MotorModel, TorqueLawConfig
from bus.config import CanBusConfig, Frozen, LinkConfig, ZenohConfig
from bus.errors import ConfigError
from hil.bus_layout import load_bus_layout
from hil.config_io import format_validation_error, read_with_extends, read_yaml
from hil.deploy_config import DeployConfig
from hil.telemetry.config import TelemetryConfig
from pc_controller.body_config import (
    BodyControllerConfig,
    BodyJointConfig,
    ContactEvent,
    PostureConfig,
    TaskMotion,
)
from pc_controller.config import (
    InjectionConfig,
    JointControlConfig,
    OuterPidConfig,
    PcControllerConfig,
    TrajectoryConfig,
    VoltagePdConfig,
)
from pc_controller.estimation.config import EstimatorConfig
from pc_controller.wbc.config import WbcConfig
from plant.as_built import AsBuiltConfig, AsBuiltTolerances
from plant.config import (
    ActuatorParams,
    ActuatorsConfig,
    ContactsConfig,
    FtParams,
    HandConfig,
    HandPhase,
    ImuParams,
    InitialState,
    PlantConfig,
    PushConfig,
    RigConfig,
    check_hand_phases,
)

CONFIG_DIR = Path(__file__).resolve().parent.parent / "configs"
STALE_MARGIN_MS = 5.0
"""A STATUS older than the PC link's delay plus this is stale (``pc/stale_ticks``)."""


class RatesConfig(Frozen):
    physics_hz: float = Field(2000.0, gt=0)
    control_hz: float = Field(1000.0, gt=0, description="boards, CAN cycle and PC rate")


class RobotFiles(Frozen):
    """The robot's files, relative to the scenario file that names them (absolute once
    loaded): ``buses`` (joints per CAN bus), ``actuators`` (per-joint actuator and sensor
    parameters), ``mjcf`` (the model; none for the single-joint rig) and ``as_built`` (the
    tolerances within which the robot as built differs from these, for ``plant.as_built``)."""

    buses: str
    actuators: str
    mjcf: str | None = None
    as_built: str | None = None


class SupportBox(Frozen):
    """A fixed support in the world a hand can lean on (``three_contacts``): a box, m."""

    name: str = Field(pattern=r"^[a-z][a-z0-9_]*$")
    position_m: tuple[float, float, float]
    half_size_m: tuple[float, float, float]
    friction: float = Field(0.8, gt=0)

    def mjcf(self) -> str:
        p, h = self.position_m, self.half_size_m
        # a static body of its own, not a world geom: the feet's contacts with the world body
        # are the MJCF's explicit sole-floor pairs (plant/robots/coman/model.py), and a foot must
        # still be able to stand on a support
        return (
            f'<body name="{self.name}" pos="{p[0]} {p[1]} {p[2]}">'
            f'<geom name="{self.name}" type="box" size="{h[0]} {h[1]} {h[2]}" '
            f'friction="{self.friction} 0.005 0.0001" contype="1" conaffinity="1" '
            'rgba="0.6 0.5 0.4 1"/></body>'
        )


class RigSection(RigConfig):
    """The test rig (robots without an MJCF): its link and load (:class:`RigConfig`) and the
    ``hand`` that holds its joint's link in phases (the plant's hand option, on the rig's
    one joint)."""

    hand: tuple[HandPhase, ...] = ()

    @model_validator(mode="after")
    def _phases_in_order(self) -> RigSection:
        check_hand_phases(self.hand)
        return self

    def model(self) -> RigConfig:
        """The rig's model parameters, without the hand."""
        return RigConfig.model_validate(self.model_dump(exclude={"hand"}))


class PlantSection(Frozen):
    """The plant's scenario settings (sensors per joint come with the actuators). ``rig``:
    the single-joint rig's link, load and hand (robots without an MJCF only); ``imu``, ``ft``
    (and the floor contact report): robots with an MJCF only."""

    rig: RigSection | None = None
    supports: tuple[SupportBox, ...] = ()
    imu: ImuParams = Field(default_factory=ImuParams)
    ft: FtParams = Field(default_factory=FtParams)
    initial: InitialState = Field(default_factory=InitialState)
    pushes: tuple[PushConfig, ...] = ()
    as_built: AsBuiltConfig | None = Field(
        None,
        description="the plant runs a robot built within the robot file's tolerances "
        "(files.as_built, merged under any given here); `off` or absent: the nominal robot",
    )

    @field_validator("as_built", mode="before")
    @classmethod
    def _off(cls, v: Any) -> Any:
        return None if v is False or v == "off" else v


class BoardsSection(Frozen):
    """Firmware settings shared by every board. The model each law inverts (eq. 1) is
    ``model`` when given — one for every joint, or per joint (the file ``hil identify``
    writes, named by its path relative to the scenario file) — else each joint's own
    data-sheet model from the actuator file; ``torque_law.model`` is always replaced by it."""

    torque_law: TorqueLawConfig = Field(default_factory=TorqueLawConfig)
    model: MotorModel | dict[str, MotorModel] | None = None
    watchdog_timeout_ms: float = Field(20.0, gt=0)
    position_kp_v_per_rad: float = Field(400.0, ge=0)
    position_kd_v_s_per_rad: float = Field(4.0, ge=0)


class JointPcSection(Frozen):
    """``pc.controller: joint``: per joint an outer position PID (or a torque sine) giving
    τ_ref and θ̈_ref to the board's torque loop (``onboard``), the same torque law on the PC
    behind the link (``pc_loop``), or a voltage PD (``voltage_pd``, identification)."""

    controller: Literal["joint"] = "joint"
    mode: Literal["onboard", "pc_loop", "voltage_pd"] = "onboard"
    accel_feedforward: bool = True
    pc_loop_velocity_prediction: bool = True
    trajectory: TrajectoryConfig = Field(default_factory=TrajectoryConfig)
    outer_pid: OuterPidConfig = Field(default_factory=OuterPidConfig)
    voltage_pd: VoltagePdConfig = Field(default_factory=VoltagePdConfig)
    injections: tuple[InjectionConfig, ...] = ()


class WholeBodyPcSection(Frozen):
    """``pc.controller: whole_body``: both estimators and the QP inverse dynamics (eq. 13)."""

    controller: Literal["whole_body"] = "whole_body"
    estimator_in_loop: Literal["staged", "kinematic"] = "staged"
    position_joints: tuple[str, ...] = ()
    initial_contacts: tuple[str, ...] = ("l_foot", "r_foot")
    contact_events: tuple[ContactEvent, ...] = ()
    motions: tuple[TaskMotion, ...] = ()
    posture: PostureConfig = Field(default_factory=PostureConfig)
    joint_velocity_filter_hz: float = Field(0.0, ge=0)
    kinematic_base_velocity_filter_hz: float = Field(0.0, ge=0)
    estimators: EstimatorConfig = Field(default_factory=EstimatorConfig)
    wbc: WbcConfig = Field(default_factory=WbcConfig)
    board_lost_after_ms: float = Field(
        20.0,
        gt=0,
        description="a board silent this long (beyond the PC link's delay) is lost: the PC "
        "damps the others",
    )
    joint_damping_nm_s_per_rad: float = Field(
        0.0,
        ge=0,
        description="joint damping added at the torque-tracking level, tau_ref -= d qdot (paper "
        "§V.B scenario 4, Fig. 4f: 'unwanted damping improves stability but spoils tracking'); "
        "0: none, the paper's pure torque control",
    )
    torque_loop: Literal["onboard", "pc"] = Field(
        "onboard",
        description="where the joint torque loops run: on the boards, or on the PC behind the "
        "link (the paper's alternative; VOLTAGE commands)",
    )
    pc_torque_law: TorqueLawConfig | None = Field(
        None,
        description="torque_loop pc: the law the PC runs (default: the boards' torque_law), "
        "inverting the boards' model of each joint",
    )


class Bounds(Frozen):
    """The tracking bounds a whole-body run must meet (stated per scenario, justified there)."""

    com_rms_error_m: float = Field(gt=0)
    torso_rms_error_rad: float = Field(gt=0)
    max_foot_slip_m: float = Field(gt=0)


class ExternalPcSection(Frozen):
    """``pc.controller: external``: no PC of the project's; the emulated robot (plant, boards,
    buses) runs alone and each CAN bus is open to outside programs through python-can's
    ``hil_zenoh`` interface (channel = the bus name, ``robot`` = the scenario's robot), on a
    Zenoh session listening on ``listen`` (default: a free loopback port, announced at start
    in ``OUT/external.json``), or, for the buses named in ``socketcan``, on a kernel CAN
    interface (:mod:`hil.runtime.outside_can`). The PC link (``pc_link``) applies to their
    frames both ways. Real time only (``clock: realtime``). The run starts once a program has
    joined every ``hil_zenoh`` bus, or fails after ``wait_for_controller_s`` (0: start at
    once)."""

    controller: Literal["external"] = "external"
    listen: tuple[str, ...] = ()
    wait_for_controller_s: float = Field(60.0, ge=0)
    socketcan: dict[str, str] = Field(
        default_factory=dict,
        description="bus -> SocketCAN interface (vcan0, can0): that bus goes to the kernel's "
        "CAN interface instead of hil_zenoh (needs AF_CAN; refused with the reason otherwise)",
    )


PcSection = Annotated[
    JointPcSection | WholeBodyPcSection | ExternalPcSection, Field(discriminator="controller")
]
ClockMode = Literal["lockstep", "realtime"]
CLOCKS: tuple[ClockMode, ...] = ("lockstep", "realtime")


class CanLogSection(Frozen):
    """``can_log``: capture every bus's traffic at its board host (:mod:`hil.can_log`), one
    file per bus, ``folder/<bus>.<format>``, with simulated timestamps in lockstep and the
    wall clock in real time. ``hil run --can-log DIR`` sets it."""

    folder: Path
    format: Literal["log", "asc", "blf"] = "log"


class FuzzSection(Frozen):
    """``faults.fuzz``: frames every receiver must reject, added on every bus both ways
    (:mod:`hil.runtime.fuzz`), ``frames_per_tick`` per bus and direction over
    ``[from_s, until_s)`` (s of simulated time; no ``until_s``: to the end)."""

    frames_per_tick: int = Field(1, ge=1, le=16)
    from_s: float = Field(0.0, ge=0)
    until_s: float | None = Field(None, gt=0)


class FaultsSection(Frozen):
    """``faults``: faults the project's PC injects on every CAN bus (:mod:`hil.runtime.faults`;
    an external PC injects its own). ``estop_at_s``: one ESTOP frame on every bus;
    ``pc_silent_from_s`` .. ``pc_silent_until_s``: the PC sends nothing (the boards' watchdogs
    must trip), then re-enables every board with ENABLE(1, clear_faults=1); no ``until``:
    silent to the end; ``board_host_dies_at_s`` with ``board_host`` (a bus): that bus's
    board host dies (:class:`hil.runtime.nodes.BoardsNode`). Times in s of simulated time."""

    estop_at_s: float | None = Field(None, ge=0)
    pc_silent_from_s: float | None = Field(None, ge=0)
    pc_silent_until_s: float | None = Field(None, gt=0)
    board_host_dies_at_s: float | None = Field(
        None, gt=0, description="the board host of `board_host` dies (silent, 0 V) at this time"
    )
    board_host: str | None = Field(None, description="the bus whose board host dies")
    fuzz: FuzzSection | None = None

    @model_validator(mode="after")
    def _window(self) -> FaultsSection:
        until, start = self.pc_silent_until_s, self.pc_silent_from_s
        if until is not None and (start is None or until <= start):
            raise ValueError("pc_silent_until_s: needs pc_silent_from_s before it")
        if (self.board_host_dies_at_s is None) != (self.board_host is None):
            raise ValueError("board_host_dies_at_s and board_host: give both or neither")
        return self

    def host_death_tick(self, bus: str, period_ns: int) -> int | None:
        """The tick the board host of ``bus`` dies at (at least 1), or None."""
        if self.board_host != bus or self.board_host_dies_at_s is None:
            return None
        return max(1, round(self.board_host_dies_at_s * 1e9 / period_ns))


class Scenario(Frozen):
    """One run of one robot (see the module doc). ``buses``, ``actuators`` and ``joint_order``
    are filled by :func:`load_scenario` from the robot files."""

    name: str = "scenario"
    description: str = ""
    robot: str = Field(pattern=r"^[a-z][a-z0-9_]*$")
    seed: int = 1
    duration_s: float = Field(10.0, gt=0)
    clock: ClockMode = Field(
        "lockstep",
        description="lockstep (deterministic, as fast as possible) or realtime (paced to the "
        "wall clock, not deterministic; hil.runtime.realtime)",
    )
    rates: RatesConfig = Field(default_factory=RatesConfig)
    files: RobotFiles
    buses: dict[str, tuple[CanBusConfig, tuple[str, ...]]]
    pc_link: LinkConfig = Field(default_factory=LinkConfig)
    actuators: ActuatorsConfig
    joint_order: tuple[str, ...] = Field(min_length=1)
    plant: PlantSection = Field(default_factory=PlantSection)
    boards: BoardsSection = Field(default_factory=BoardsSection)
    pc: PcSection = Field(default_factory=JointPcSection)
    bounds: Bounds | None = None
    fell_base_height_m: float = Field(0.35, gt=0, description="base below this: fallen")
    zenoh: ZenohConfig = Field(default_factory=ZenohConfig)
    can_log: CanLogSection | None = None
    telemetry: TelemetryConfig = Field(default_factory=TelemetryConfig)
    faults: FaultsSection | None = None
    deploy: DeployConfig = Field(default_factory=DeployConfig)

    @model_validator(mode="after")
    def _consistent(self) -> Scenario:
        router = self.deploy.router
        if self.zenoh.tls is not None and router is not None and not router.startswith("tls/"):
            raise ValueError(
                f"deploy.router: {router} is a plain tcp/ endpoint but zenoh.tls is set: "
                f"use tls/{router.split('/', 1)[1]}"
            )
        if self.files.mjcf is None and self.plant.rig is None:
            raise ValueError("plant.rig: a robot without an MJCF is the single-joint rig: give it")
        if self.pc.controller == "whole_body" and self.bounds is None:
            raise ValueError("bounds: a whole-body scenario states the bounds its runs must meet")
        if self.pc.controller == "joint" and len(self.buses) != 1:
            raise ValueError(f"pc.controller joint drives one CAN bus, got {sorted(self.buses)}")
        if self.faults is not None and self.pc.controller == "external":
            raise ValueError("faults: the project's PC injects them; an external PC sends its own")
        host = self.faults.board_host if self.faults is not None else None
        if host is not None and self.buses and host not in self.buses:
            raise ValueError(f"faults.board_host: no bus {host!r}; the buses: {sorted(self.buses)}")
        problem = clock_problem(self.pc.controller, self.clock)
        if problem:
            raise ValueError(problem)
        _check_telemetry(self.telemetry, self.rates.control_hz)
        return self

    def with_telemetry(self, **changes: Any) -> Scenario:
        """This scenario with ``telemetry`` fields replaced (validated; ConfigError)."""
        try:
            tel = TelemetryConfig.model_validate({**self.telemetry.model_dump(), **changes})
        except ValidationError as e:
            raise ConfigError(f"scenario {self.name!r}: telemetry: {e}") from e
        try:
            _check_telemetry(tel, self.rates.control_hz)
        except ValueError as e:
            raise ConfigError(f"scenario {self.name!r}: {e}") from e
        return self.model_copy(update={"telemetry": tel})

    # ------------------------------------------------------------ derived

    @property
    def joint_pc(self) -> JointPcSection:
        """``pc`` of a ``controller: joint`` scenario (ConfigError for another)."""
        if not isinstance(self.pc, JointPcSection):
            raise ConfigError(f"scenario {self.name!r}: needs pc.controller joint")
        return self.pc

    @property
    def whole_body_pc(self) -> WholeBodyPcSection:
        """``pc`` of a ``controller: whole_body`` scenario (ConfigError for another)."""
        if not isinstance(self.pc, WholeBodyPcSection):
            raise ConfigError(f"scenario {self.name!r}: needs pc.controller whole_body")
        return self.pc

    @property
    def mjcf(self) -> str:
        """The robot's MJCF file (ConfigError for the rig, which has none)."""
        if self.files.mjcf is None:
            raise ConfigError(f"scenario {self.name!r}: robot {self.robot!r} has no MJCF")
        return self.files.mjcf

    @property
    def rig(self) -> RigSection:
        """The single-joint rig's link and hand (ConfigError for a robot with an MJCF)."""
        if self.plant.rig is None:
            raise ConfigError(f"scenario {self.name!r}: robot {self.robot!r} is not the rig")
        return self.plant.rig

    @property
    def external_pc(self) -> bool:
        """Whether the PC is an outside program (``pc.controller: external``)."""
        return isinstance(self.pc, ExternalPcSection)

    @property
    def external(self) -> ExternalPcSection:
        """``pc`` of a ``controller: external`` scenario (ConfigError for another)."""
        if not isinstance(self.pc, ExternalPcSection):
            raise ConfigError(f"scenario {self.name!r}: needs pc.controller external")
        return self.pc

    @property
    def plant_to_pc(self) -> bool:
        """Whether IMU and F/T samples go from the plant to the project's PC (the ``imu`` key,
        not CAN): robots with an MJCF have them, the rig has none; an external PC sees the
        robot through its CAN buses only."""
        return self.files.mjcf is not None and not self.external_pc

    @property
    def link_delay_ms(self) -> float:
        """The PC link's longest one-way delay, ms: latency, jitter and a reordered frame's
        hold-back. The PC's STATUS ages and its lost-board timer start from it."""
        link = self.pc_link
        extra = link.reorder_delay_ns if link.reorder_probability > 0 else 0
        return (link.latency_ns + link.jitter_ns + extra) * 1e-6

    def bus_configs(self) -> dict[str, CanBusConfig]:
        return {
            b: cfg.model_copy(update={"pc_link": self.pc_link})
            for b, (cfg, _) in self.buses.items()
        }

    def initial_joint_positions(self) -> tuple[float, ...]:
        pose = self.plant.initial.joint_positions_rad
        return tuple(float(pose.get(j, 0.0)) for j in self.joint_order)

    def actuator(self, joint: str) -> ActuatorParams:
        return self.actuators.actuator(joint)

    def motor_model(self, joint: str) -> MotorModel:
        """The model the boards (and the PC-side loop) invert for ``joint``."""
        model = self.boards.model
        if isinstance(model, dict):
            return model[joint]  # the loader checked that every joint has one
        if model is not None:
            return model
        return model_from_actuator(self.actuator(joint))

    def plant_config(self) -> PlantConfig:
        """The plant of this robot: the rig's generated model (its hand on its one joint) or
        the MJCF with the scenario's supports, IMU, F/T sensors and floor contact report."""
        robot: dict[str, Any]
        if self.files.mjcf is None:
            rig = self.plant.rig
            assert rig is not None  # the validator's
            (joint,) = self.joint_order
            robot = {
                "rig": rig.model(),
                "hand": HandConfig(joint=joint, phases=rig.hand),
                "detailed_signals": True,
            }
        else:
            robot = {
                "mjcf_path": self.files.mjcf,
                "imu": self.plant.imu,
                "ft": self.plant.ft,
                "contacts": ContactsConfig(),
            }
            if self.plant.supports:  # world geometry only: the controller's model is unchanged
                xml = Path(self.files.mjcf).read_text()
                anchor = "<worldbody>"
                if anchor not in xml:
                    raise ConfigError(f"{self.files.mjcf}: no <worldbody> to add supports to")
                geoms = "".join(b.mjcf() for b in self.plant.supports)
                robot["mjcf_path"] = None
                robot["mjcf_xml"] = xml.replace(anchor, anchor + geoms, 1)
        return PlantConfig(
            seed=self.seed,
            physics_hz=self.rates.physics_hz,
            tick_hz=self.rates.control_hz,
            actuators=self.actuators,
            initial=self.plant.initial,
            pushes=self.plant.pushes,
            as_built=self.plant.as_built,
            **robot,
        )

    def board_host_configs(self) -> list[BoardHostConfig]:
        """One board host per bus; node ids 1… in the bus's joint order."""
        out = []
        index = {j: i for i, j in enumerate(self.joint_order)}
        for bus, (cfg, joints) in self.buses.items():
            boards = []
            for node, j in enumerate(joints, start=1):
                a = self.actuator(j)
                law = self.boards.torque_law.model_copy(update={"model": self.motor_model(j)})
                boards.append(
                    BoardConfig(
                        node_id=node,
                        joint_index=index[j],
                        joint_name=j,
                        torque_law=law,
                        watchdog_timeout_ms=self.boards.watchdog_timeout_ms,
                        torque_limit_nm=a.torque_limit_nm,
                        voltage_limit_v=a.supply_voltage_v,
                        # trips on a current the driver failed to limit (limit + sense noise)
                        current_limit_a=a.current_limit_a + 1.0,
                        position_kp_v_per_rad=self.boards.position_kp_v_per_rad,
                        position_kd_v_s_per_rad=self.boards.position_kd_v_s_per_rad,
                    )
                )
            out.append(
                BoardHostConfig(
                    seed=self.seed,
                    bus=bus,
                    fd=cfg.fd,
                    tick_hz=self.rates.control_hz,
                    n_joints=len(self.joint_order),
                    boards=tuple(boards),
                )
            )
        return out

    def pc_config(self) -> PcControllerConfig | BodyControllerConfig:
        if isinstance(self.pc, JointPcSection):
            return self._joint_pc_config(self.pc)
        if isinstance(self.pc, ExternalPcSection):
            raise ConfigError(
                f"scenario {self.name!r}: pc.controller external runs no PC of the project's"
            )
        return self._whole_body_pc_config(self.pc)

    def _joint_pc_config(self, pc: JointPcSection) -> PcControllerConfig:
        ((bus, (cfg, joints)),) = self.buses.items()
        first = joints[0]  # the PC-side torque law: the first joint's model and limit
        law = self.boards.torque_law.model_copy(update={"model": self.motor_model(first)})
        return PcControllerConfig(
            seed=self.seed,
            tick_hz=self.rates.control_hz,
            bus=bus,
            bus_fd=cfg.fd,
            mode=pc.mode,
            joints=tuple(
                JointControlConfig(node_id=n, joint_name=j) for n, j in enumerate(joints, 1)
            ),
            trajectory=pc.trajectory,
            outer_pid=pc.outer_pid,
            voltage_pd=pc.voltage_pd,
            torque_law=law,
            voltage_limit_v=self.actuator(first).supply_voltage_v,
            accel_feedforward=pc.accel_feedforward,
            pc_loop_velocity_prediction=pc.pc_loop_velocity_prediction,
            injections=pc.injections,
            stale_after_ms=STALE_MARGIN_MS + self.link_delay_ms,
        )

    def _pc_torque_loop(self, pc: WholeBodyPcSection) -> dict[str, Any]:
        """``pc_torque_laws`` and ``voltage_limits_v`` of ``torque_loop: pc`` (empty else)."""
        if pc.torque_loop != "pc":
            return {}
        law = pc.pc_torque_law or self.boards.torque_law
        return {
            "pc_torque_laws": tuple(
                law.model_copy(update={"model": self.motor_model(j)}) for j in self.joint_order
            ),
            "voltage_limits_v": tuple(self.actuator(j).supply_voltage_v for j in self.joint_order),
        }

    def _whole_body_pc_config(self, pc: WholeBodyPcSection) -> BodyControllerConfig:
        if self.files.mjcf is None:
            raise ConfigError("pc.controller whole_body needs the robot's MJCF (files.mjcf)")
        where = {j: (b, n) for b, (_, js) in self.buses.items() for n, j in enumerate(js, 1)}
        pos = set(pc.position_joints)
        joints = []
        for j in self.joint_order:
            a = self.actuator(j)
            b, n = where[j]
            joints.append(
                BodyJointConfig(
                    name=j,
                    bus=b,
                    node_id=n,
                    spring_stiffness_nm_rad=a.spring_stiffness_nm_rad,
                    torque_limit_nm=a.torque_limit_nm,
                    position_joint=j in pos,
                )
            )
        return BodyControllerConfig(
            seed=self.seed,
            tick_hz=self.rates.control_hz,
            robot_mjcf=self.files.mjcf,
            joints=tuple(joints),
            bus_fd={b: cfg.fd for b, (cfg, _) in self.buses.items()},
            initial_joint_positions_rad=self.initial_joint_positions(),
            estimator_in_loop=pc.estimator_in_loop,
            initial_contacts=pc.initial_contacts,
            contact_events=pc.contact_events,
            motions=pc.motions,
            posture=pc.posture,
            joint_velocity_filter_hz=pc.joint_velocity_filter_hz,
            kinematic_base_velocity_filter_hz=pc.kinematic_base_velocity_filter_hz,
            estimators=pc.estimators,
            stale_after_ms=STALE_MARGIN_MS + self.link_delay_ms,
            board_lost_after_ms=pc.board_lost_after_ms + self.link_delay_ms,
            joint_damping_nm_s_per_rad=pc.joint_damping_nm_s_per_rad,
            torque_loop=pc.torque_loop,
            **self._pc_torque_loop(pc),
            wbc=pc.wbc.model_copy(
                update={
                    "joint_torque_limits_nm": {
                        j: self.actuator(j).torque_limit_nm for j in self.joint_order
                    },
                    "stiff_joints": tuple(pc.position_joints),
                }
            ),
        )


def clock_problem(controller: str, clock: str) -> str | None:
    """Why the PC ``controller`` cannot run on ``clock``, or None if it can."""
    if clock not in CLOCKS:
        return f"clock must be one of {list(CLOCKS)}, got {clock!r}"
    if controller == "external" and clock != "realtime":
        return (
            "pc.controller external needs clock: realtime (an outside program runs on the wall "
            "clock and cannot be held in lockstep): run `hil run CONFIG --clock realtime` or set "
            "`clock: realtime` in the scenario"
        )
    return None


def _check_telemetry(tel: TelemetryConfig, control_hz: float) -> None:
    for name, rate in (("rate_3d_hz", tel.rate_3d_hz), ("plot_hz", tel.plot_hz)):
        if rate is not None and rate > control_hz:
            raise ValueError(
                f"telemetry.{name}: {rate:g} Hz is above the control rate {control_hz:g} Hz "
                "(the trace has one row per control tick)"
            )


def model_from_actuator(a: ActuatorParams) -> MotorModel:
    """Data-sheet motor model matching the actuator (what eq. 1 can represent)."""
    return MotorModel(
        gear_ratio=a.gear_ratio,
        torque_constant_nm_a=a.torque_constant_nm_a,
        back_emf_v_s_rad=a.back_emf_v_s_rad,
        resistance_ohm=a.resistance_ohm,
        rotor_inertia_kg_m2=a.rotor_inertia_kg_m2,
        coulomb_friction_nm=a.coulomb_friction_nm,
        viscous_friction_nm_s_rad=a.viscous_friction_nm_s_rad,
    )


# ---------------------------------------------------------------- loading


def load_scenario(path: str | Path, **overrides: Any) -> Scenario:
    """Load a scenario file: resolve ``extends`` and the robot files. ``overrides`` (e.g.
    ``duration_s``, ``seed``) replace top-level fields before validation; ``as_built`` (a
    seed, or ``"off"``) sets ``plant.as_built``'s seed or turns it off. Every problem is a
    ConfigError naming the file and field."""
    p = Path(path)
    data = read_with_extends(p)
    as_built = overrides.pop("as_built", None)
    data.update(overrides)
    if as_built is not None:
        _override_as_built(data, as_built)
    zenoh = data.get("zenoh")
    if zenoh is None or isinstance(zenoh, dict):  # the key space follows the robot's name
        data["zenoh"] = _security_files(p, {"robot": data.get("robot"), **(zenoh or {})})
    files = data.get("files")
    if not isinstance(files, dict):
        raise ConfigError(f"{p}: files: expected a mapping with buses, actuators (and mjcf)")
    try:
        rf = RobotFiles.model_validate(files)
    except ValidationError as e:
        raise ConfigError(format_validation_error(p, e)) from e
    # read_with_extends made the paths absolute, relative to the file that declared them
    resolved = {k: str((p.parent / v).resolve()) for k, v in rf.model_dump().items() if v}
    for k, v in resolved.items():
        if not Path(v).is_file():
            raise ConfigError(f"{p}: files.{k}: {v} does not exist")
    joint_order = _joint_order(resolved["mjcf"]) if "mjcf" in resolved else None
    layout = load_bus_layout(
        resolved["buses"], joint_order, **(data.pop("bus_overrides", None) or {})
    )
    if joint_order is None:  # the rig: the joints are the wiring's
        joint_order = tuple(j for _, joints in layout.values() for j in joints)
    act_path = Path(resolved["actuators"])
    try:
        actuators = ActuatorsConfig.model_validate(read_yaml(act_path))
    except ValidationError as e:
        raise ConfigError(format_validation_error(act_path, e)) from e
    _merge_tolerances(p, data, resolved.get("as_built"))
    _read_board_models(p, data, joint_order)
    law = ((data.get("boards") or {}).get("torque_law")) or {}
    if isinstance(law, dict) and "model" in law:
        raise ConfigError(
            f"{p}: boards.torque_law.model: give the model the boards invert as boards.model "
            "(default: each joint's data-sheet model from the actuator file)"
        )
    data = {
        **data,
        "files": resolved,
        "buses": {b: (cfg.model_dump(), js) for b, (cfg, js) in layout.items()},
        "actuators": actuators.model_dump(),
        "joint_order": joint_order,
    }
    try:
        sc = Scenario.model_validate(data)
    except ValidationError as e:
        raise ConfigError(format_validation_error(p, e)) from e
    unknown = sorted(set(sc.plant.initial.joint_positions_rad) - set(joint_order))
    if isinstance(sc.pc, WholeBodyPcSection):
        unknown += sorted(set(sc.pc.position_joints) - set(joint_order))
    unknown += sorted(set(actuators.joints) ^ set(joint_order))
    if unknown:
        raise ConfigError(
            f"{p}: not joints of the robot, or joints without an actuator: {unknown}; "
            f"joints: {list(joint_order)}"
        )
    builds: list[tuple[str, Any]] = [] if sc.external_pc else [("pc", sc.pc_config)]
    builds += [("plant", sc.plant_config), ("boards", sc.board_host_configs)]
    for part, build in builds:
        try:
            build()  # cross-field checks of the component configs, reported against the file
        except ValidationError as e:
            raise ConfigError(format_validation_error(f"{p} ({part})", e)) from e
    return sc


def _read_board_models(path: Path, data: dict[str, Any], joints: tuple[str, ...]) -> None:
    """Replace a ``boards.model`` file name by the per-joint models it holds (in place)."""
    boards = data.get("boards")
    name = boards.get("model") if isinstance(boards, dict) else None
    if not isinstance(name, str):
        return
    f = (path.parent / name).resolve()
    if not f.is_file():
        raise ConfigError(f"{path}: boards.model: {f} does not exist (write one: hil identify)")
    raw = read_yaml(f).get("joints")
    if not isinstance(raw, dict):
        raise ConfigError(f"{f}: joints: expected a mapping joint -> motor model")
    try:
        models = {j: MotorModel.model_validate(m) for j, m in raw.items()}
    except ValidationError as e:
        raise ConfigError(format_validation_error(f, e)) from e
    missing, extra = sorted(set(joints) - set(models)), sorted(set(models) - set(joints))
    if missing or extra:
        raise ConfigError(
            f"{f}: joints: a model for every joint of the robot and no other: missing "
            f"{missing}, not joints of the robot {extra}"
        )
    assert isinstance(boards, dict)
    boards["model"] = {j: m.model_dump() for j, m in models.items()}


def _override_as_built(data: dict[str, Any], as_built: int | str) -> None:
    """``plant.as_built`` of ``data`` off (``"off"``) or drawn from seed ``as_built``."""
    plant = data.setdefault("plant", {})
    if not isinstance(plant, dict):
        return  # the validator names it
    if as_built == "off":
        plant["as_built"] = None
        return
    built = plant.get("as_built")
    plant["as_built"] = {**(built if isinstance(built, dict) else {}), "seed": int(as_built)}


def _merge_tolerances(path: Path, data: dict[str, Any], tolerances_file: str | None) -> None:
    """Fill ``plant.as_built.tolerances`` from the robot's tolerance file, under the keys the
    scenario gives itself (in place)."""
    plant = data.get("plant")
    built = plant.get("as_built") if isinstance(plant, dict) else None
    if not isinstance(built, dict):
        return  # off, absent, or malformed (the validator names it)
    if tolerances_file is None:
        raise ConfigError(
            f"{path}: plant.as_built: the robot has no tolerance file; name one as "
            "files.as_built (e.g. ../robots/coman/as_built.yaml) or set plant.as_built: off"
        )
    tf = Path(tolerances_file)
    raw = read_yaml(tf)
    try:
        base = AsBuiltTolerances.model_validate(raw.get("tolerances"))
    except ValidationError as e:
        raise ConfigError(format_validation_error(tf, e)) from e
    given = built.get("tolerances") or {}
    if not isinstance(given, dict):
        raise ConfigError(f"{path}: plant.as_built.tolerances: expected a mapping, got {given!r}")
    assert isinstance(plant, dict)
    plant["as_built"] = {**built, "tolerances": {**base.model_dump(), **given}}


TLS_FILES = (
    "root_ca_certificate",
    "listen_certificate",
    "listen_private_key",
    "connect_certificate",
    "connect_private_key",
)


def _security_files(p: Path, zenoh: dict[str, Any]) -> dict[str, Any]:
    """``zenoh`` with the files of ``access_control.users_file`` and ``tls.*`` made absolute
    (relative to the scenario file ``p``); ConfigError naming the field and the file when
    one does not exist (a node would otherwise fail only when its session opens)."""
    out = dict(zenoh)
    for section, fields in (("access_control", ("users_file",)), ("tls", TLS_FILES)):
        sub = out.get(section)
        if not isinstance(sub, dict):
            continue
        sub = dict(sub)
        for f in fields:
            v = sub.get(f)
            if not isinstance(v, str):
                continue  # absent, or not a path: the model says what it expects
            path = (p.parent / v).resolve()
            if not path.is_file():
                hint = (
                    "`hil certs --out DIR` makes a CA and certificates"
                    if section == "tls"
                    else "one 'user:password' line per role"
                )
                raise ConfigError(
                    f"{p}: zenoh.{section}.{f}: {path} does not exist (paths are relative to "
                    f"the scenario file; {hint})"
                )
            sub[f] = str(path)
        out[section] = sub
    return out


def _joint_order(mjcf: str) -> tuple[str, ...]:
    """Actuated joints in the MJCF's depth-first order (the plant's and Pinocchio's order)."""
    root = ET.parse(mjcf).getroot()
    names = [
        j.get("name", "")
        for j in root.iter("joint")
        if j.get("type", "hinge") in ("hinge", "slide")
    ]
    return tuple(names)


__all__ = [
    "CLOCKS",
    "CONFIG_DIR",
    "ClockMode",
    "ExternalPcSection",
    "FaultsSection",
    "Scenario",
    "clock_problem",
    "load_scenario",
    "model_from_actuator",
]
