"""The nodes of the whole-body robot: the plant, one board host per CAN bus, the PC.

The same node code runs in-process (memory ports and CAN) and multi-process (Zenoh ports and
``hil_zenoh`` CAN), as for the single-joint bench (:mod:`hil.runtime.nodes`): at tick ``k``
every node consumes what the others produced at tick ``k−1``.

Wiring (ARCHITECTURE.md §5): plant → every board host: ``plant/sensors`` (the joint sensors of
all 23 joints; each host reads its own); each board host → plant: ``plant/voltages/<bus>``
(its joints' voltages); plant → PC: ``imu`` and ``ft/all`` (IMU and F/T, as Zenoh topics, not
CAN); boards ↔ PC: the five CAN buses.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from boards import BoardHost
from bus.can_endpoint import CanEndpoint
from bus.clock import TickClock
from bus.messages import (
    BoardHostInputs,
    BodyPcInputs,
    BodyPlantInputs,
    ImuFtSample,
    MotorVoltages,
    PlantSensors,
    Push,
)
from hil.runtime.ports import Port
from pc_controller.whole_body import WholeBodyController
from plant.coman_plant import ComanPlant

Signals = tuple[tuple[str, ...], tuple[float, ...]]


class BodyPlantNode:
    name = "plant"

    def __init__(
        self,
        scenario: Any,
        sensors_out: Port[PlantSensors],
        imu_ft_out: Port[ImuFtSample],
        voltages_in: Mapping[str, Port[MotorVoltages]],
        joint_indices: Mapping[str, tuple[int, ...]],
        pushes_in: Any = None,
    ) -> None:
        self.plant = ComanPlant()
        self.plant.reset(scenario.plant_config())
        self.period_ns = TickClock(scenario.rates.control_hz).period_ns
        self.n = len(self.plant.joint_names)
        self.sensors_out, self.imu_ft_out = sensors_out, imu_ft_out
        self.voltages_in, self.joint_indices = voltages_in, joint_indices
        self.pushes_in = pushes_in  # an external source of Push messages (the `push` key)
        self._volts = [0.0] * self.n
        self._keys = tuple(self.plant.signals())

    def _merge(self, k: int) -> MotorVoltages | None:
        got = False
        volts = self._volts
        for bus, port in self.voltages_in.items():
            msg = port.get(k)
            if msg is None:
                continue
            got = True
            for j in self.joint_indices[bus]:
                volts[j] = msg.voltage_v[j]
        return MotorVoltages(k * self.period_ns, k, tuple(volts)) if got else None

    def tick(self, k: int) -> Signals:
        v = self._merge(k - 1)
        pushes: Sequence[Push] = self.pushes_in.take() if self.pushes_in is not None else ()
        out = self.plant.step(k * self.period_ns, BodyPlantInputs(v, tuple(pushes)))
        self.sensors_out.put(k, out.sensors)
        self.imu_ft_out.put(k, ImuFtSample(out.sensors.t_ns, k, out.imu, out.ft))
        return self._keys, self.plant.signal_values()


class BodyBoardsNode:
    """The board host of one bus."""

    def __init__(
        self,
        host_config: Any,
        sensors_in: Port[PlantSensors],
        voltages_out: Port[MotorVoltages],
        can: CanEndpoint,
    ) -> None:
        self.name = f"boards/{host_config.bus}"
        self.host = BoardHost()
        self.host.reset(host_config)
        self.period_ns = TickClock(host_config.tick_hz).period_ns
        self.sensors_in, self.voltages_out, self.can = sensors_in, voltages_out, can
        self._keys = self.host.signal_names

    def tick(self, k: int) -> Signals:
        t = k * self.period_ns
        frames = self.can.receive(t)
        out = self.host.step(t, BoardHostInputs(self.sensors_in.get(k - 1), frames))
        self.voltages_out.put(k, out.voltages)
        self.can.send(out.frames, t)
        return self._keys, self.host.signal_values()


class BodyPcNode:
    name = "pc"

    def __init__(
        self, scenario: Any, imu_ft_in: Port[ImuFtSample], cans: dict[str, CanEndpoint]
    ) -> None:
        self.pc = WholeBodyController()
        self.pc.reset(scenario.pc_config())
        self.period_ns = TickClock(scenario.rates.control_hz).period_ns
        self.imu_ft_in, self.cans = imu_ft_in, cans
        self.buses = tuple(sorted(cans))
        self.can_names = tuple(f"can/{b}/{n}" for b in self.buses for n in CanEndpoint.COUNTERS)
        self._keys: tuple[str, ...] | None = None

    def tick(self, k: int) -> Signals:
        t = k * self.period_ns
        frames = tuple((b, self.cans[b].receive(t)) for b in self.buses)
        s = self.imu_ft_in.get(k - 1)
        imu = s.imu if s is not None else None
        ft = s.ft if s is not None else ()
        out = self.pc.step(t, BodyPcInputs(frames, imu, ft))
        sent = dict(out.frames)
        for b in self.buses:
            self.cans[b].send(sent.get(b, ()), t)
        sig = self.pc.signals()
        if self._keys is None:
            self._keys = tuple(sig) + self.can_names
        values = tuple(sig.values())
        for b in self.buses:
            values += self.cans[b].counter_values()
        return self._keys, values
