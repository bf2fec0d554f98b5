"""Whole-body scenarios (``configs/scenarios/*.yaml``): schema, inheritance and the component
configs built from them.

A scenario file may start with ``extends: <file>`` (relative to itself): the named file is
loaded first and this one is deep-merged over it (mappings merge key by key, lists and
scalars replace). ``configs/scenarios/defaults.yaml`` holds what every scenario shares: the
robot files, the standing pose, the boards' torque law, the estimators and the WBC weights.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, ClassVar, Literal

from pydantic import Field, ValidationError

from boards.config import BoardConfig, BoardHostConfig, TorqueLawConfig
from bus.config import CanBusConfig, Frozen, LinkConfig, ZenohConfig
from bus.errors import ConfigError
from hil.config import RatesConfig, format_validation_error, model_from_actuator, read_yaml
from pc_controller.body_config import (
    BodyControllerConfig,
    BodyJointConfig,
    ContactEvent,
    PostureConfig,
    TaskMotion,
)
from pc_controller.estimation.config import EstimatorConfig
from pc_controller.wbc.config import WbcConfig
from plant.body_config import (
    BodyActuatorsConfig,
    ComanPlantConfig,
    FtParams,
    InitialState,
    PushConfig,
)
from plant.config import ImuParams


class RobotFiles(Frozen):
    """The robot's files, relative to the scenario file (absolute once loaded)."""

    mjcf: str
    buses: str
    actuators: str


class BoardsSection(Frozen):
    """Firmware settings shared by every board (the model each law inverts is the joint's own
    data-sheet model, from the actuator file)."""

    torque_law: TorqueLawConfig = Field(default_factory=TorqueLawConfig)
    watchdog_timeout_ms: float = Field(20.0, gt=0)
    position_kp_v_per_rad: float = Field(400.0, ge=0)
    position_kd_v_s_per_rad: float = Field(4.0, ge=0)


class SupportBox(Frozen):
    """A fixed support in the world a hand can lean on (``three_contacts``): a box, m."""

    name: str = Field(pattern=r"^[a-z][a-z0-9_]*$")
    position_m: tuple[float, float, float]
    half_size_m: tuple[float, float, float]
    friction: float = Field(0.8, gt=0)

    def mjcf(self) -> str:
        p, h = self.position_m, self.half_size_m
        # a static body of its own, not a world geom: the feet's contacts with the world body
        # are the MJCF's explicit sole-floor pairs (plant/coman_model.py), and a foot must
        # still be able to stand on a support
        return (
            f'<body name="{self.name}" pos="{p[0]} {p[1]} {p[2]}">'
            f'<geom name="{self.name}" type="box" size="{h[0]} {h[1]} {h[2]}" '
            f'friction="{self.friction} 0.005 0.0001" contype="1" conaffinity="1" '
            'rgba="0.6 0.5 0.4 1"/></body>'
        )


class PlantSection(Frozen):
    """The whole-body plant's scenario settings (sensors per joint come with the actuators)."""

    supports: tuple[SupportBox, ...] = ()
    imu: ImuParams = Field(default_factory=ImuParams)
    ft: FtParams = Field(default_factory=FtParams)
    initial: InitialState = Field(default_factory=InitialState)
    pushes: tuple[PushConfig, ...] = ()


class PcSection(Frozen):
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


class Bounds(Frozen):
    """The tracking bounds a run must meet (stated per scenario, justified in the file)."""

    com_rms_error_m: float = Field(gt=0)
    torso_rms_error_rad: float = Field(gt=0)
    max_foot_slip_m: float = Field(gt=0)


class BodyScenario(Frozen):
    kind: Literal["whole_body"] = "whole_body"
    name: str = "scenario"
    description: str = ""
    robot: str = Field("coman", pattern=r"^[a-z][a-z0-9_]*$")
    seed: int = 1
    duration_s: float = Field(10.0, gt=0)
    rates: RatesConfig = Field(default_factory=RatesConfig)
    files: RobotFiles
    buses: dict[str, tuple[CanBusConfig, tuple[str, ...]]]
    pc_link: LinkConfig = Field(default_factory=LinkConfig)
    actuators: BodyActuatorsConfig
    joint_order: tuple[str, ...]
    plant: PlantSection = Field(default_factory=PlantSection)
    boards: BoardsSection = Field(default_factory=BoardsSection)
    pc: PcSection = Field(default_factory=PcSection)
    bounds: Bounds
    fell_base_height_m: float = Field(0.35, gt=0, description="base below this: fallen")
    zenoh: ZenohConfig = Field(default_factory=lambda: ZenohConfig(robot="coman"))

    plant_to_pc: ClassVar[bool] = True
    """IMU and F/T samples go from the plant to the PC (the ``imu`` key, not CAN)."""

    # ------------------------------------------------------------ derived

    def bus_configs(self) -> dict[str, CanBusConfig]:
        return {
            b: cfg.model_copy(update={"pc_link": self.pc_link})
            for b, (cfg, _) in self.buses.items()
        }

    def initial_joint_positions(self) -> tuple[float, ...]:
        pose = self.plant.initial.joint_positions_rad
        return tuple(float(pose.get(j, 0.0)) for j in self.joint_order)

    def plant_config(self) -> ComanPlantConfig:
        model: dict[str, str] = {"mjcf_path": self.files.mjcf}
        if self.plant.supports:  # world geometry only: the controller's model is unchanged
            xml = Path(self.files.mjcf).read_text()
            anchor = "<worldbody>"
            if anchor not in xml:
                raise ConfigError(f"{self.files.mjcf}: no <worldbody> to add supports to")
            geoms = "".join(b.mjcf() for b in self.plant.supports)
            model = {"mjcf_xml": xml.replace(anchor, anchor + geoms, 1)}
        return ComanPlantConfig(
            seed=self.seed,
            physics_hz=self.rates.physics_hz,
            tick_hz=self.rates.control_hz,
            **model,
            actuators=self.actuators,
            imu=self.plant.imu,
            ft=self.plant.ft,
            initial=self.plant.initial,
            pushes=self.plant.pushes,
        )

    def board_host_configs(self) -> list[BoardHostConfig]:
        out = []
        index = {j: i for i, j in enumerate(self.joint_order)}
        for bus, (cfg, joints) in self.buses.items():
            boards = []
            for node, j in enumerate(joints, start=1):
                a = self.actuators.actuator(j)
                law = self.boards.torque_law.model_copy(update={"model": model_from_actuator(a)})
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

    def pc_config(self) -> BodyControllerConfig:
        where = {j: (b, n) for b, (_, js) in self.buses.items() for n, j in enumerate(js, 1)}
        pos = set(self.pc.position_joints)
        joints = []
        for j in self.joint_order:
            a = self.actuators.actuator(j)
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
            estimator_in_loop=self.pc.estimator_in_loop,
            initial_contacts=self.pc.initial_contacts,
            contact_events=self.pc.contact_events,
            motions=self.pc.motions,
            posture=self.pc.posture,
            joint_velocity_filter_hz=self.pc.joint_velocity_filter_hz,
            kinematic_base_velocity_filter_hz=self.pc.kinematic_base_velocity_filter_hz,
            estimators=self.pc.estimators,
            wbc=self.pc.wbc.model_copy(
                update={
                    "joint_torque_limits_nm": {
                        j: self.actuators.actuator(j).torque_limit_nm for j in self.joint_order
                    },
                    "stiff_joints": tuple(self.pc.position_joints),
                }
            ),
        )


# ---------------------------------------------------------------- loading


def _deep_merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = _deep_merge(out[k], v)
        else:
            out[k] = v
    return out


def read_with_extends(path: Path, _seen: tuple[Path, ...] = ()) -> dict[str, Any]:
    """The file's mapping, merged over the file it ``extends`` (recursively)."""
    p = path.resolve()
    if p in _seen:
        raise ConfigError(f"{path}: 'extends' loops back to itself via {[str(s) for s in _seen]}")
    data = read_yaml(path)
    files = data.get("files")
    if isinstance(files, dict):  # robot files are relative to the file that names them
        data["files"] = {
            k: str((path.parent / v).resolve()) if isinstance(v, str) else v
            for k, v in files.items()
        }
    parent = data.pop("extends", None)
    if parent is None:
        return data
    if not isinstance(parent, str):
        raise ConfigError(f"{path}: extends: expected a file name, got {parent!r}")
    base = read_with_extends(path.parent / parent, (*_seen, p))
    return _deep_merge(base, data)


def load_body_scenario(path: str | Path, data: dict[str, Any] | None = None) -> BodyScenario:
    """Load a whole-body scenario: resolve ``extends`` and the robot files; every problem is a
    ConfigError naming the file and field."""
    from hil.bus_layout import load_bus_layout

    p = Path(path)
    data = read_with_extends(p) if data is None else data
    files = data.get("files")
    if not isinstance(files, dict):
        raise ConfigError(f"{p}: files: expected a mapping with mjcf, buses and actuators")
    try:
        rf = RobotFiles.model_validate(files)
    except ValidationError as e:
        raise ConfigError(format_validation_error(p, e)) from e
    # read_with_extends made the paths absolute, relative to the file that declared them
    resolved = {k: str((p.parent / v).resolve()) for k, v in rf.model_dump().items()}
    for k, v in resolved.items():
        if not Path(v).is_file():
            raise ConfigError(f"{p}: files.{k}: {v} does not exist")
    layout = load_bus_layout(resolved["buses"], **(data.pop("bus_overrides", None) or {}))
    act_path = Path(resolved["actuators"])
    try:
        actuators = BodyActuatorsConfig.model_validate(read_yaml(act_path))
    except ValidationError as e:
        raise ConfigError(format_validation_error(act_path, e)) from e
    joint_order = _joint_order(resolved["mjcf"])
    data = {
        **data,
        "files": resolved,
        "buses": {b: (cfg.model_dump(), js) for b, (cfg, js) in layout.items()},
        "actuators": actuators.model_dump(),
        "joint_order": joint_order,
    }
    try:
        sc = BodyScenario.model_validate(data)
    except ValidationError as e:
        raise ConfigError(format_validation_error(p, e)) from e
    unknown = sorted(set(sc.plant.initial.joint_positions_rad) - set(joint_order))
    unknown += sorted(set(sc.pc.position_joints) - set(joint_order))
    if unknown:
        raise ConfigError(f"{p}: not joints of the robot: {unknown}; joints: {list(joint_order)}")
    for part, build in (
        ("pc", sc.pc_config),
        ("plant", sc.plant_config),
        ("boards", sc.board_host_configs),
    ):
        try:
            build()  # cross-field checks of the component configs, reported against the file
        except ValidationError as e:
            raise ConfigError(format_validation_error(f"{p} ({part})", e)) from e
    return sc


def _joint_order(mjcf: str) -> tuple[str, ...]:
    """Actuated joints in the MJCF's depth-first order (the plant's and Pinocchio's order)."""
    import xml.etree.ElementTree as ET

    root = ET.parse(mjcf).getroot()
    names = [
        j.get("name", "")
        for j in root.iter("joint")
        if j.get("type", "hinge") in ("hinge", "slide")
    ]
    return tuple(names)
