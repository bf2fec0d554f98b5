"""The nodes of every robot: a component wrapped with its ports and CAN endpoints.

The same node code runs in the in-process runtime (memory ports, the ``memory`` or python-can
``virtual`` CAN bus) and in the multi-process runtime (Zenoh ports, the ``hil_zenoh`` CAN
interface): only the transports differ, which is what makes the traces of both bit-identical.
At tick ``k`` every node consumes what the others produced at tick ``k − 1``; ``tick(k)``
returns the node's logged signals as ``(names, values)``. The wiring is
:mod:`hil.runtime.topology`'s; which component a node runs is the scenario's
(:mod:`hil.runtime.components`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from boards import BoardHost
from boards.config import BoardHostConfig
from bus.can.endpoint import CanEndpoint
from bus.clock import TickClock
from bus.messages import (
    BoardHostInputs,
    CanFrame,
    ImuFtSample,
    MotorVoltages,
    PcInputs,
    PlantInputs,
    PlantSensors,
    Push,
)
from hil.can_log import CanCapture
from hil.runtime.faults import NO_FAULTS, PcFaults
from hil.runtime.fuzz import WireFuzzer
from hil.runtime.ports import Port

Signals = tuple[tuple[str, ...], tuple[float, ...]]
"""What a node logs per tick: signal names and values, in the node's declared order."""


class PlantNode:
    """The plant: voltages of tick k−1 from every board host in, sensors (and IMU/F/T) out."""

    name = "plant"

    def __init__(
        self,
        plant: Any,
        period_ns: int,
        sensors_out: Port[PlantSensors],
        voltages_in: Mapping[str, Port[MotorVoltages]],
        joint_indices: Mapping[str, tuple[int, ...]],
        imu_ft_out: Port[ImuFtSample] | None = None,
        pushes_in: Any = None,
    ) -> None:
        self.plant = plant
        self.period_ns = period_ns
        self.n = len(plant.joint_names)
        self.sensors_out, self.imu_ft_out = sensors_out, imu_ft_out
        self.voltages_in, self.joint_indices = voltages_in, joint_indices
        self.pushes_in = pushes_in  # an external source of Push messages (the `push` key)
        self._volts = [0.0] * self.n
        self._keys = plant.signal_names

    def _merge(self, k: int) -> MotorVoltages | None:
        """One joint-ordered MotorVoltages from the hosts' messages of tick ``k`` (None when
        none arrived: the plant holds the last ones)."""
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
        out = self.plant.step(k * self.period_ns, PlantInputs(v, tuple(pushes)))
        self.sensors_out.put(k, out.sensors)
        if self.imu_ft_out is not None:
            self.imu_ft_out.put(k, ImuFtSample(out.sensors.t_ns, k, out.imu, out.ft))
        return self._keys, self.plant.signal_values()


class BoardsNode:
    """The board host of one bus.

    ``dies_at_tick`` (the scenario's ``faults.board_host_dies_at_s``): from that tick on the
    host is dead: it reads and answers nothing (no STATUS; its signals are NaN) and its
    motor drivers output 0 V (no PWM). Its CAN batches stay empty rather than absent, so a
    lockstep peer waits on nothing: the PC sees a silent bus, the same in both runtimes."""

    def __init__(
        self,
        host_config: BoardHostConfig,
        sensors_in: Port[PlantSensors],
        voltages_out: Port[MotorVoltages],
        can: CanEndpoint,
        capture: CanCapture | None = None,
        dies_at_tick: int | None = None,
        fuzz: WireFuzzer | None = None,
    ) -> None:
        self.name = f"boards/{host_config.bus}"
        self.dies_at_tick = dies_at_tick
        self.fuzz = fuzz  # frames the PC must reject, after the host's (faults.fuzz)
        self._dead: tuple[float, ...] | None = None
        self._zero_volts = (0.0,) * host_config.n_joints  # a dead host's drivers: no PWM
        self.capture = capture  # the bus's traffic at this host (``can_log``), closed by close()
        self.host = BoardHost()
        self.host.reset(host_config)
        self.period_ns = TickClock(host_config.tick_hz).period_ns
        self.sensors_in, self.voltages_out, self.can = sensors_in, voltages_out, can
        self._keys = self.host.signal_names + (fuzz.signal_names() if fuzz else ())

    def tick(self, k: int) -> Signals:
        t = k * self.period_ns
        if self.dies_at_tick is not None and k >= self.dies_at_tick:
            return self._dead_tick(k, t)
        frames = self.can.receive(t)
        out = self.host.step(t, BoardHostInputs(self.sensors_in.get(k - 1), frames))
        self.voltages_out.put(k, out.voltages)
        sent = out.frames if self.fuzz is None else self.fuzz.frames(k, t, out.frames)
        self.can.send(sent, t)
        if self.capture is not None:
            self.capture.record(t, frames, sent)
        if self.fuzz is None:
            return self._keys, self.host.signal_values()
        return self._keys, self.host.signal_values() + self.fuzz.signal_values()

    def _dead_tick(self, k: int, t: int) -> Signals:
        if self._dead is None:
            self._dead = (float("nan"),) * len(self._keys)
        self.voltages_out.put(k, MotorVoltages(t, k, self._zero_volts))
        self.can.send((), t)
        return self._keys, self._dead

    def close(self) -> None:
        """Close the capture file, if any (idempotent)."""
        if self.capture is not None:
            self.capture.close()
            self.capture = None


class PcNode:
    """The PC: every CAN bus (and the plant's IMU/F/T where the robot has them); ``faults``
    rewrites the frames it sends (the scenario's injected faults, :mod:`hil.runtime.faults`)."""

    name = "pc"

    def __init__(
        self,
        controller: Any,
        period_ns: int,
        cans: Mapping[str, CanEndpoint],
        imu_ft_in: Port[ImuFtSample] | None = None,
        faults: PcFaults = NO_FAULTS,
    ) -> None:
        self.pc = controller
        self.faults = faults
        self.period_ns = period_ns
        self.imu_ft_in, self.cans = imu_ft_in, cans
        self.buses = tuple(sorted(cans))
        self.can_names = tuple(f"can/{b}/{n}" for b in self.buses for n in CanEndpoint.COUNTERS)
        self._keys: tuple[str, ...] | None = None

    def tick(self, k: int) -> Signals:
        t = k * self.period_ns
        frames = tuple((b, self.cans[b].receive(t)) for b in self.buses)
        s = self.imu_ft_in.get(k - 1) if self.imu_ft_in is not None else None
        inputs = PcInputs(frames, s.imu, s.ft) if s is not None else PcInputs(frames)
        out = self.pc.step(t, inputs)
        sent = dict(out.frames)
        faults = self.faults
        for b in self.buses:
            to_bus: Sequence[CanFrame] = sent.get(b, ())
            if faults.active:
                to_bus = faults.frames(k, t, b, to_bus)
            self.cans[b].send(to_bus, t)
        if self._keys is None:  # fixed after the first step
            self._keys = self.pc.signal_names + self.can_names + faults.signal_names
        values = self.pc.signal_values()
        for b in self.buses:
            values += self.cans[b].counter_values()
        if faults.fuzzers:
            values += faults.signal_values()
        return self._keys, values


__all__ = ["BoardsNode", "PcNode", "PlantNode", "Signals"]
