"""Shared helpers of the plant tests: build rig configs and drive a plant tick by tick."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pytest

from bus.messages import MotorVoltages, PlantInputs, PlantOutputs
from plant import (
    ActuatorGroup,
    ActuatorParams,
    ActuatorsConfig,
    HandConfig,
    Plant,
    PlantConfig,
    RigConfig,
    SensorParams,
)

Run = Callable[..., list[PlantOutputs]]


def make_config(
    *,
    actuator: dict[str, Any] | None = None,
    rig: dict[str, Any] | None = None,
    sensors: dict[str, Any] | None = None,
    joint_names: tuple[str, ...] = ("joint",),
    initial_position_rad: float = 0.0,
    **plant: Any,
) -> PlantConfig:
    """The test rig's PlantConfig as a scenario builds it (``hil.config.Scenario``: the hand
    on its joint, detailed signals), from the defaults with some fields overridden; ``rig``
    may hold the hand's ``phases`` as ``hand``."""
    rig = dict(rig or {})
    phases = rig.pop("hand", ())
    group = ActuatorGroup(
        actuator=ActuatorParams(**(actuator or {})), sensors=SensorParams(**(sensors or {}))
    )
    return PlantConfig(
        rig=RigConfig(**rig),
        actuators=ActuatorsConfig(groups={"rig": group}, joints=dict.fromkeys(joint_names, "rig")),
        initial={"joint_positions_rad": {joint_names[0]: initial_position_rad}},
        hand=HandConfig(joint=joint_names[0], phases=phases),
        detailed_signals=True,
        **plant,
    )


def run_plant(
    plant: Plant,
    seconds: float,
    voltage: float | Callable[[float], float] = 0.0,
) -> list[PlantOutputs]:
    """Step a freshly reset plant from t = 0 for ``seconds`` with a constant voltage or one
    given as a function of the tick's time (sent every tick); returns every tick's outputs."""
    period = plant.tick_period_ns
    n_ticks = round(seconds * 1e9) // period
    out = []
    for k in range(n_ticks + 1):
        t_ns = k * period
        v = voltage(t_ns * 1e-9) if callable(voltage) else voltage
        out.append(plant.step(t_ns, PlantInputs(MotorVoltages(t_ns, k, (v,)))))
    return out


@pytest.fixture
def run() -> Run:
    """``run(config_or_plant, seconds, voltage)``: drive a new plant built from a config, or a
    plant just reset, for ``seconds`` from t = 0; returns every tick's outputs."""

    def _run(
        target: PlantConfig | Plant,
        seconds: float,
        voltage: float | Callable[[float], float] = 0.0,
    ) -> list[PlantOutputs]:
        plant = target if isinstance(target, Plant) else Plant(target)
        return run_plant(plant, seconds, voltage)

    return _run


@pytest.fixture
def cfg() -> Callable[..., PlantConfig]:
    """``cfg(actuator={...}, rig={...}, sensors={...}, **plant_fields)``."""
    return make_config
