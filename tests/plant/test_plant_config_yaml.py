"""The rig's actuator file validates, documents every value and matches the code's defaults."""

from __future__ import annotations

from pathlib import Path

import yaml

from plant import ActuatorParams, SensorParams

YAML = Path(__file__).resolve().parents[2] / "configs" / "robots" / "rig" / "actuators.yaml"


def test_actuators_yaml_validates_and_equals_the_defaults() -> None:
    data = yaml.safe_load(YAML.read_text())["groups"]["rig"]
    assert set(data) == {"actuator", "sensors"}
    assert ActuatorParams.model_validate(data["actuator"]) == ActuatorParams()
    assert SensorParams.model_validate(data["sensors"]) == SensorParams()
    # every field is given explicitly, so the file documents all of them
    assert set(data["actuator"]) == set(ActuatorParams.model_fields)
    assert set(data["sensors"]) == set(SensorParams.model_fields)


def test_every_value_says_where_it_comes_from() -> None:
    for line in YAML.read_text().splitlines():
        stripped = line.strip()
        if not stripped or stripped.startswith("#") or stripped.endswith(":"):
            continue
        assert "#" in stripped and len(stripped.split("#", 1)[1].strip()) > 5, line
