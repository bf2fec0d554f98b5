"""Which component a node runs: chosen by the type of the config the scenario builds for it.

A registry, not a dispatch on the scenario's kind: a new plant or controller registers its
config type here once, and every runtime runs it.
"""

from __future__ import annotations

from typing import Any

from bus.errors import ConfigError
from pc_controller import SingleJointController
from pc_controller.body_config import BodyControllerConfig
from pc_controller.config import PcControllerConfig
from pc_controller.whole_body import WholeBodyController
from plant import Plant, PlantConfig

PLANTS: dict[type, type] = {PlantConfig: Plant}
"""Plant component by plant config type: one plant runs every robot."""

CONTROLLERS: dict[type, type] = {
    PcControllerConfig: SingleJointController,  # pc.controller: joint
    BodyControllerConfig: WholeBodyController,  # pc.controller: whole_body
}
"""PC controller component by controller config type."""


def _make(registry: dict[type, type], config: Any, what: str) -> Any:
    cls = registry.get(type(config))
    if cls is None:
        raise ConfigError(
            f"no {what} for a {type(config).__name__}; known: {[t.__name__ for t in registry]}"
        )
    component = cls()
    component.reset(config)
    return component


def make_plant(scenario: Any) -> Any:
    """The scenario's plant, reset to its config."""
    return _make(PLANTS, scenario.plant_config(), "plant")


def make_controller(scenario: Any) -> Any:
    """The scenario's PC controller, reset to its config."""
    return _make(CONTROLLERS, scenario.pc_config(), "PC controller")
