"""The nodes of the single-joint bench: a component wrapped with its ports and CAN endpoint.

The same node code runs in the in-process runtime (memory ports, python-can ``virtual``)
and in the multi-process runtime (Zenoh ports, the ``hil_zenoh`` CAN interface): only the
transports differ, which is what makes the traces of both bit-identical.
At tick ``k`` every node consumes what the others produced at tick ``k−1``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from boards import BoardHost
from bus.can_endpoint import CanEndpoint
from bus.clock import TickClock
from bus.messages import BoardHostInputs, MotorVoltages, PcInputs, PlantInputs, PlantSensors
from hil.runtime.ports import Port
from pc_controller import SingleJointController
from plant import SingleJointPlant


def _endpoint_signals(prefix: str, ep: CanEndpoint) -> dict[str, float]:
    return {f"{prefix}{k}": float(v) for k, v in ep.counters.items()}


class PlantNode:
    name = "plant"

    def __init__(self, scenario: Any, sensors_out: Port[PlantSensors], voltages_in: Port[MotorVoltages]):
        self.plant = SingleJointPlant()
        self.plant.reset(scenario.plant_config())
        self.clock = TickClock(scenario.rates.control_hz)
        self.sensors_out, self.voltages_in = sensors_out, voltages_in

    def tick(self, k: int) -> Mapping[str, float]:
        v = self.voltages_in.get(k - 1)
        out = self.plant.step(self.clock.t_ns(k), PlantInputs(v))
        self.sensors_out.put(k, out.sensors)
        return self.plant.signals()


class BoardsNode:
    def __init__(
        self,
        scenario: Any,
        sensors_in: Port[PlantSensors],
        voltages_out: Port[MotorVoltages],
        can: CanEndpoint,
    ):
        cfg = scenario.board_host_config()
        self.name = f"boards/{cfg.bus}"
        self.host = BoardHost()
        self.host.reset(cfg)
        self.clock = TickClock(cfg.tick_hz)
        self.sensors_in, self.voltages_out, self.can = sensors_in, voltages_out, can

    def tick(self, k: int) -> Mapping[str, float]:
        t = self.clock.t_ns(k)
        sensors = self.sensors_in.get(k - 1)
        frames = self.can.receive(t)
        out = self.host.step(t, BoardHostInputs(sensors, frames))
        self.voltages_out.put(k, out.voltages)
        self.can.send(out.frames, t)
        return self.host.signals()


class PcNode:
    name = "pc"

    def __init__(self, scenario: Any, can: CanEndpoint):
        self.pc = SingleJointController()
        self.pc.reset(scenario.pc_config())
        self.clock = TickClock(scenario.rates.control_hz)
        self.can = can
        self.bus_prefix = f"can/{scenario.bus.name}/"

    def tick(self, k: int) -> Mapping[str, float]:
        t = self.clock.t_ns(k)
        frames = self.can.receive(t)
        out = self.pc.step(t, PcInputs(frames))
        self.can.send(out.frames, t)
        sig = dict(self.pc.signals())
        sig.update(_endpoint_signals(self.bus_prefix, self.can))
        return sig
