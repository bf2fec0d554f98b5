"""The one configuration loader: YAML in ``configs/`` → pydantic → plain config objects.

No component reads files; this module does, and turns every problem into a
:class:`bus.errors.ConfigError` naming the file, the field and what was expected.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, ClassVar, Literal

import yaml
from pydantic import Field, ValidationError

from boards.config import BoardConfig, BoardHostConfig, MotorModel
from bus.config import CanBusConfig, Frozen, ZenohConfig
from bus.errors import ConfigError
from pc_controller.config import (
    InjectionConfig,
    JointControlConfig,
    OuterPidConfig,
    PcControllerConfig,
    TrajectoryConfig,
    VoltagePdConfig,
)
from plant.config import ActuatorParams, PlantConfig, RigConfig, SensorParams

CONFIG_DIR = Path(__file__).resolve().parent.parent / "configs"


class RatesConfig(Frozen):
    physics_hz: float = Field(2000.0, gt=0)
    control_hz: float = Field(1000.0, gt=0, description="boards, CAN cycle and PC rate")


class PcSection(Frozen):
    mode: Literal["onboard", "pc_loop", "voltage_pd"] = "onboard"
    accel_feedforward: bool = True
    pc_loop_velocity_prediction: bool = True
    trajectory: TrajectoryConfig = Field(default_factory=TrajectoryConfig)
    outer_pid: OuterPidConfig = Field(default_factory=OuterPidConfig)
    voltage_pd: VoltagePdConfig = Field(default_factory=VoltagePdConfig)
    injections: tuple[InjectionConfig, ...] = ()


class ActuatorsFile(Frozen):
    """``configs/actuators.yaml``: the COMAN-like actuator and sensor parameters."""

    actuator: ActuatorParams = Field(default_factory=ActuatorParams)
    sensors: SensorParams = Field(default_factory=SensorParams)


class SingleJointScenario(Frozen):
    """A single-joint bench scenario (``configs/single_joint.yaml``)."""

    kind: Literal["single_joint"] = "single_joint"
    robot: str = Field("rig", pattern=r"^[a-z][a-z0-9_]*$")
    seed: int = 1
    duration_s: float = Field(5.0, gt=0)
    rates: RatesConfig = Field(default_factory=RatesConfig)
    actuators: ActuatorsFile = Field(default_factory=ActuatorsFile)
    rig: RigConfig = Field(default_factory=RigConfig)
    initial_position_rad: float = 0.0
    bus: CanBusConfig = Field(default_factory=lambda: CanBusConfig(name="rig"))
    board: BoardConfig = Field(default_factory=lambda: BoardConfig(node_id=1))
    pc: PcSection = Field(default_factory=PcSection)
    zenoh: ZenohConfig = Field(default_factory=ZenohConfig)

    plant_to_pc: ClassVar[bool] = False
    """The rig has no IMU or F/T sensors: nothing goes from the plant to the PC but CAN."""

    # ------------------------------------------------------------ component configs

    def bus_configs(self) -> dict[str, CanBusConfig]:
        return {self.bus.name: self.bus}

    def board_host_configs(self) -> list[BoardHostConfig]:
        return [self.board_host_config()]

    def plant_config(self) -> PlantConfig:
        return PlantConfig(
            seed=self.seed,
            physics_hz=self.rates.physics_hz,
            tick_hz=self.rates.control_hz,
            joint_names=(self.board.joint_name,),
            actuator=self.actuators.actuator,
            sensors=self.actuators.sensors,
            rig=self.rig,
            initial_position_rad=self.initial_position_rad,
        )

    def board_host_config(self) -> BoardHostConfig:
        return BoardHostConfig(
            seed=self.seed,
            bus=self.bus.name,
            fd=self.bus.fd,
            tick_hz=self.rates.control_hz,
            n_joints=1,
            boards=(self.board,),
        )

    def pc_config(self) -> PcControllerConfig:
        return PcControllerConfig(
            seed=self.seed,
            tick_hz=self.rates.control_hz,
            bus=self.bus.name,
            bus_fd=self.bus.fd,
            mode=self.pc.mode,
            joints=(
                JointControlConfig(node_id=self.board.node_id, joint_name=self.board.joint_name),
            ),
            trajectory=self.pc.trajectory,
            outer_pid=self.pc.outer_pid,
            voltage_pd=self.pc.voltage_pd,
            torque_law=self.board.torque_law,
            voltage_limit_v=self.board.voltage_limit_v,
            accel_feedforward=self.pc.accel_feedforward,
            pc_loop_velocity_prediction=self.pc.pc_loop_velocity_prediction,
            injections=self.pc.injections,
        )


def model_from_actuator(a: ActuatorParams) -> MotorModel:
    """Data-sheet motor model matching the plant's actuator (what eq. 1 can represent)."""
    return MotorModel(
        gear_ratio=a.gear_ratio,
        torque_constant_nm_a=a.torque_constant_nm_a,
        back_emf_v_s_rad=a.back_emf_v_s_rad,
        resistance_ohm=a.resistance_ohm,
        rotor_inertia_kg_m2=a.rotor_inertia_kg_m2,
        coulomb_friction_nm=a.coulomb_friction_nm,
        viscous_friction_nm_s_rad=a.viscous_friction_nm_s_rad,
    )


def read_yaml(path: Path) -> dict[str, Any]:
    try:
        text = path.read_text()
    except OSError as e:
        raise ConfigError(f"{path}: cannot read ({e.strerror}); check the path") from e
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as e:
        raise ConfigError(f"{path}: not valid YAML: {e}") from e
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping at the top level, got {type(data).__name__}")
    return data


def format_validation_error(path: Path | str, err: ValidationError) -> str:
    lines = [f"{path}: {err.error_count()} invalid field(s)"]
    for e in err.errors():
        loc = ".".join(str(p) for p in e["loc"]) or "<root>"
        got = e.get("input")
        got_s = repr(got) if not isinstance(got, dict) else "a mapping"
        lines.append(f"  {loc}: {e['msg']} (got {got_s[:80]})")
    return "\n".join(lines)


def load_scenario(path: str | Path, **overrides: Any) -> SingleJointScenario:
    """Load a scenario file. ``actuators:`` may name another YAML file (relative to this one).
    A board torque law without ``model:`` gets the data-sheet model of the actuator."""
    p = Path(path)
    data = read_yaml(p)
    act = data.get("actuators", "actuators.yaml")
    if isinstance(act, str):
        act_path = (p.parent / act) if not Path(act).is_absolute() else Path(act)
        act_data = read_yaml(act_path)
        try:
            actuators = ActuatorsFile.model_validate(act_data)
        except ValidationError as e:
            raise ConfigError(format_validation_error(act_path, e)) from e
        data["actuators"] = actuators.model_dump()
    data.update(overrides)
    try:
        scenario = SingleJointScenario.model_validate(data)
    except ValidationError as e:
        raise ConfigError(format_validation_error(p, e)) from e
    law_data = ((data.get("board") or {}).get("torque_law")) or {}
    if "model" not in law_data:
        law = scenario.board.torque_law.model_copy(
            update={"model": model_from_actuator(scenario.actuators.actuator)}
        )
        scenario = scenario.model_copy(
            update={"board": scenario.board.model_copy(update={"torque_law": law})}
        )
    return scenario
