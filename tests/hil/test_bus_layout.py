"""COMAN's five CAN buses: every joint once, and a cycle that must fit on the wire."""

from __future__ import annotations

from pathlib import Path

import pytest

from bus.errors import BusCapacityError, ConfigError
from hil.bus_layout import load_bus_layout
from hil.config import CONFIG_DIR

LAYOUT = CONFIG_DIR / "robots" / "coman" / "buses.yaml"


def test_coman_fits_on_five_can_fd_buses() -> None:
    buses = load_bus_layout(LAYOUT)
    assert set(buses) == {"left_leg", "right_leg", "waist", "left_arm", "right_arm"}
    assert sum(len(j) for _, j in buses.values()) == 23
    assert all(cfg.fd and cfg.data_bitrate == 5_000_000 for cfg, _ in buses.values())


def test_classic_can_is_rejected_naming_the_bus() -> None:
    with pytest.raises(BusCapacityError) as e:
        load_bus_layout(LAYOUT, fd=False)
    msg = str(e.value)
    assert str(LAYOUT) in msg and "left_leg" in msg and "use CAN FD" in msg


def test_a_joint_missing_or_doubled_is_rejected(tmp_path: Path) -> None:
    (tmp_path / "parameters.yaml").write_text(
        (CONFIG_DIR / "robots" / "coman" / "parameters.yaml").read_text()
    )
    text = LAYOUT.read_text().replace(
        "waist: [WaistSag, WaistLat, WaistYaw]", "waist: [WaistSag, WaistLat, LElbj]"
    )
    bad = tmp_path / "b.yaml"
    bad.write_text(text)
    with pytest.raises(ConfigError, match=r"missing \['WaistYaw'\].*on two buses \['LElbj'\]"):
        load_bus_layout(bad)
