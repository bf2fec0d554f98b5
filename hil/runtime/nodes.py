"""The nodes of the single-joint bench: a component wrapped with its ports and CAN endpoint.

The same node code runs in the in-process runtime (memory ports, the ``memory`` or python-can
``virtual`` CAN bus) and in the multi-process runtime (Zenoh ports, the ``hil_zenoh`` CAN
interface): only the transports differ, which is what makes the traces of both bit-identical.
At tick ``k`` every node consumes what the others produced at tick ``k−1``; ``tick(k)``
returns the node's logged signals as ``(names, values)``.
"""

from __future__ import annotations

from typing import Any, Final

from boards import BoardHost
from bus.can_endpoint import CanEndpoint
from bus.clock import TickClock
from bus.messages import BoardHostInputs, MotorVoltages, PcInputs, PlantInputs, PlantSensors
from hil.runtime.ports import Port
from pc_controller import SingleJointController
from plant import SingleJointPlant

# compiled, a Final module name is a C static; any other global is a dict lookup per use
_PlantInputs: Final = PlantInputs
_BoardHostInputs: Final = BoardHostInputs
_PcInputs: Final = PcInputs

Signals = tuple[tuple[str, ...], tuple[float, ...]]
"""What a node logs per tick: signal names and values, in the node's declared order."""


class PlantNode:
    name = "plant"

    def __init__(
        self, scenario: Any, sensors_out: Port[PlantSensors], voltages_in: Port[MotorVoltages]
    ):
        self.plant = SingleJointPlant()
        self.plant.reset(scenario.plant_config())
        self.period_ns = TickClock(scenario.rates.control_hz).period_ns
        self.sensors_out, self.voltages_in = sensors_out, voltages_in

    def tick(self, k: int) -> Signals:
        v = self.voltages_in.get(k - 1)
        out = self.plant.step(k * self.period_ns, _PlantInputs(v))
        self.sensors_out.put(k, out.sensors)
        return self.plant.signal_names, self.plant.signal_values()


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
        self.period_ns = TickClock(cfg.tick_hz).period_ns
        self.sensors_in, self.voltages_out, self.can = sensors_in, voltages_out, can

    def tick(self, k: int) -> Signals:
        t = k * self.period_ns
        sensors = self.sensors_in.get(k - 1)
        frames = self.can.receive(t)
        out = self.host.step(t, _BoardHostInputs(sensors, frames))
        self.voltages_out.put(k, out.voltages)
        self.can.send(out.frames, t)
        return self.host.signal_names, self.host.signal_values()


class PcNode:
    name = "pc"

    def __init__(self, scenario: Any, can: CanEndpoint):
        self.pc = SingleJointController()
        self.pc.reset(scenario.pc_config())
        self.period_ns = TickClock(scenario.rates.control_hz).period_ns
        self.can = can
        prefix = f"can/{scenario.bus.name}/"
        self.can_names = tuple(prefix + n for n in can.COUNTERS)
        self._pc_names: tuple[str, ...] | None = None
        self._names = self.can_names

    def tick(self, k: int) -> Signals:
        t = k * self.period_ns
        frames = self.can.receive(t)
        out = self.pc.step(t, _PcInputs(frames))
        self.can.send(out.frames, t)
        names = self.pc.signal_names
        if names is not self._pc_names:  # fixed after the first step: joined once
            self._pc_names, self._names = names, names + self.can_names
        return self._names, self.pc.signal_values() + self.can.counter_values()
