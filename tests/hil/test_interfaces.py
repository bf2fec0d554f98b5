"""A scenario asking for a CAN interface: honoured where the runtime can, else refused with
a ConfigError naming the field and what to do — never silently overwritten."""

from __future__ import annotations

import pytest

from bus.errors import ConfigError
from hil.config import CONFIG_DIR, load_scenario
from hil.runtime.inprocess import run_inprocess
from hil.runtime.interfaces import check_multiprocess, inprocess_interface
from hil.runtime.multiprocess import run_multiprocess
from hil.runtime.topology import topology

RIG = CONFIG_DIR / "single_joint.yaml"


def _rig(interface: str | None):  # type: ignore[no-untyped-def]
    over = {} if interface is None else {"bus_overrides": {"interface": interface}}
    return load_scenario(RIG, duration_s=0.05, **over)


def test_unset_lets_each_runtime_choose() -> None:
    buses = topology(_rig(None)).buses
    assert all(cfg.interface is None for cfg in buses.values())
    assert inprocess_interface(buses) == "memory"
    assert inprocess_interface(buses, "virtual") == "virtual"
    assert check_multiprocess(buses) == "hil_zenoh"


def test_socketcan_is_refused_by_every_runtime_with_what_to_do() -> None:
    s = _rig("socketcan")
    for run in (run_inprocess, run_multiprocess):
        with pytest.raises(ConfigError) as e:
            run(s)
        msg = str(e.value)
        assert "bus 'rig': interface 'socketcan'" in msg
        assert "bus_overrides" in msg and "Remove `interface`" in msg
        assert "controller: external" in msg


def test_inprocess_honours_virtual_and_memory_and_refuses_the_rest() -> None:
    virtual = run_inprocess(_rig("virtual"))
    assert virtual.trace.sha256 == run_inprocess(_rig(None)).trace.sha256
    with pytest.raises(ConfigError, match="drop one of them"):
        run_inprocess(_rig("virtual"), can_interface="memory")
    with pytest.raises(ConfigError, match="in-process runtime carries every CAN bus"):
        run_inprocess(_rig("hil_zenoh"))


def test_multiprocess_honours_hil_zenoh_and_refuses_the_rest() -> None:
    assert check_multiprocess(topology(_rig("hil_zenoh")).buses) == "hil_zenoh"
    for asked in ("memory", "virtual"):
        with pytest.raises(ConfigError, match="multi-process runtime carries every CAN bus"):
            run_multiprocess(_rig(asked))
