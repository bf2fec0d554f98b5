"""The robot's CAN wiring (``configs/robots/<robot>/buses.yaml``): which joints sit on which
bus, checked against the robot's joint list (its model's, or the parameters file the wiring
names; a robot with neither, the single-joint rig, is defined by its wiring) and against each
bus's capacity for one cycle."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml
from pydantic import Field, ValidationError

from bus.can.timing import cycle_capacity_check
from bus.config import CanBusConfig, Frozen
from bus.errors import BusCapacityError, ConfigError
from hil.config_io import format_validation_error, read_yaml

COMMAND_BYTES, STATUS_FD_BYTES, STATUS_CLASSIC_BYTES = 8, 20, 8


class BusLayoutFile(Frozen):
    robot_parameters: str | None = None
    defaults: dict[str, Any] = Field(default_factory=dict)
    buses: dict[str, tuple[str, ...]]


def frames_per_cycle(n_joints: int, fd: bool) -> list[tuple[int, int]]:
    """(bytes, count) on the wire per cycle: a command and a status per joint (two classic
    frames of status on classic CAN)."""
    if fd:
        return [(COMMAND_BYTES, n_joints), (STATUS_FD_BYTES, n_joints)]
    return [(COMMAND_BYTES, n_joints), (STATUS_CLASSIC_BYTES, 2 * n_joints)]


def load_bus_layout(
    path: str | Path, joints: tuple[str, ...] | None = None, **default_overrides: Any
) -> dict[str, tuple[CanBusConfig, tuple[str, ...]]]:
    """Bus name → (bus config, joints). ``joints``: the robot's actuated joints (from its
    model), which the wiring must place exactly once each. Raises ConfigError
    (BusCapacityError for a bus whose cycle does not fit), naming the file."""
    p = Path(path)
    try:
        layout = BusLayoutFile.model_validate(read_yaml(p))
    except ValidationError as e:
        raise ConfigError(format_validation_error(p, e)) from e
    placed = [j for js in layout.buses.values() for j in js]
    if joints is not None:
        wanted = list(joints)
    elif layout.robot_parameters is not None:
        robot = yaml.safe_load((p.parent / layout.robot_parameters).read_text())
        wanted = list(robot["actuated_joints"])
    else:
        wanted = placed
    missing = sorted(set(wanted) - set(placed))
    unknown = sorted(set(placed) - set(wanted))
    twice = sorted({j for j in placed if placed.count(j) > 1})
    if missing or unknown or twice:
        raise ConfigError(
            f"{p}: buses must place every actuated joint exactly once; "
            f"missing {missing}, not joints of the robot {unknown}, on two buses {twice}"
        )
    out: dict[str, tuple[CanBusConfig, tuple[str, ...]]] = {}
    for name, bus_joints in layout.buses.items():
        try:
            cfg = CanBusConfig(name=name, **{**layout.defaults, **default_overrides})
        except ValidationError as e:
            raise ConfigError(format_validation_error(f"{p} (bus {name})", e)) from e
        if len(bus_joints) > 8:
            raise ConfigError(f"{p}: bus {name} has {len(bus_joints)} joints; node ids allow 8")
        try:
            cycle_capacity_check(frames_per_cycle(len(bus_joints), cfg.fd), cfg)
        except BusCapacityError as e:
            raise BusCapacityError(f"{p}: {e}") from e
        out[name] = (cfg, tuple(bus_joints))
    return out
