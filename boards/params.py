"""Firmware parameters settable by a CONFIG frame: id → field of :class:`BoardConfig`.

A CONFIG frame carries ``(ParamId, float32 Value)``. :func:`apply_param` returns the new,
validated board configuration, or raises :class:`bus.errors.ConfigError` for an unknown id,
a non-finite value or a value the configuration model rejects (the board then flags
BAD_CONFIG and counts it). ``torque_law`` takes a code from :data:`LAW_CODES`.
"""

from __future__ import annotations

import math
from typing import Any, get_args

from pydantic import ValidationError

from boards.config import BoardConfig, TorqueLawName
from bus.errors import ConfigError

LAW_CODES: tuple[str, ...] = get_args(TorqueLawName)
"""Torque law names by code (CONFIG ``torque_law`` value 0, 1, 2, …)."""

# id: (name, path into BoardConfig)
_TABLE: dict[int, tuple[str, tuple[str, ...]]] = {
    1: ("kp", ("torque_law", "kp_v_per_nm")),
    2: ("ki", ("torque_law", "ki_v_per_nm_s")),
    3: ("coulomb_factor", ("torque_law", "coulomb_factor")),
    4: ("observer_gain", ("torque_law", "observer_gain_rad_s")),
    5: ("watchdog_timeout_ms", ("watchdog_timeout_ms",)),
    6: ("torque_law", ("torque_law", "law")),
    7: ("velocity_filter_hz", ("torque_law", "velocity_filter_hz")),
    8: ("position_kp", ("position_kp_v_per_rad",)),
    9: ("position_kd", ("position_kd_v_s_per_rad",)),
    10: ("damping_kd", ("damping_v_s_per_rad",)),
    11: ("torque_limit_nm", ("torque_limit_nm",)),
    12: ("voltage_limit_v", ("voltage_limit_v",)),
    13: ("accel_limit_rad_s2", ("accel_limit_rad_s2",)),
    14: ("current_limit_a", ("current_limit_a",)),
    15: ("position_min_rad", ("position_min_rad",)),
    16: ("position_max_rad", ("position_max_rad",)),
    20: ("model_gear_ratio", ("torque_law", "model", "gear_ratio")),
    21: ("model_torque_constant", ("torque_law", "model", "torque_constant_nm_a")),
    22: ("model_back_emf", ("torque_law", "model", "back_emf_v_s_rad")),
    23: ("model_resistance", ("torque_law", "model", "resistance_ohm")),
    24: ("model_rotor_inertia", ("torque_law", "model", "rotor_inertia_kg_m2")),
    25: ("model_coulomb_friction", ("torque_law", "model", "coulomb_friction_nm")),
    26: ("model_viscous_friction", ("torque_law", "model", "viscous_friction_nm_s_rad")),
}

PARAM_IDS: dict[str, int] = {name: pid for pid, (name, _) in _TABLE.items()}
PARAM_PATHS: dict[int, tuple[str, ...]] = {pid: path for pid, (_, path) in _TABLE.items()}


def param_value(config: BoardConfig, param_id: int) -> float:
    """The current value of a parameter (torque_law as its code)."""
    obj: Any = config
    for key in PARAM_PATHS[param_id]:
        obj = getattr(obj, key)
    return float(LAW_CODES.index(obj)) if isinstance(obj, str) else float(obj)


def apply_param(config: BoardConfig, param_id: int, value: float) -> BoardConfig:
    """A copy of ``config`` with parameter ``param_id`` set to ``value``, validated."""
    path = PARAM_PATHS.get(param_id)
    if path is None:
        raise ConfigError(f"CONFIG: unknown parameter id {param_id}; known: {sorted(_TABLE)}")
    if not math.isfinite(value):
        raise ConfigError(f"CONFIG: parameter {_TABLE[param_id][0]} got non-finite {value}")
    new: Any = value
    if path[-1] == "law":
        code = round(value)
        if code != value or not 0 <= code < len(LAW_CODES):
            raise ConfigError(
                f"CONFIG: torque_law code must be 0..{len(LAW_CODES) - 1}, got {value}"
            )
        new = LAW_CODES[code]
    data = config.model_dump()
    node = data
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = new
    try:
        out = BoardConfig.model_validate(data)
    except ValidationError as e:
        raise ConfigError(
            f"CONFIG: {_TABLE[param_id][0]} = {value} rejected: {e.errors()[0]['msg']}"
        ) from e
    if out.position_min_rad >= out.position_max_rad:
        raise ConfigError("CONFIG: position_min_rad must stay below position_max_rad")
    return out
