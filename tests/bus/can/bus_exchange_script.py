"""A scripted PC <-> boards exchange through two CanEndpoints, shared by the transport tests.

Also a program: ``python bus_exchange_script.py --role boards --cfg fd --channel C
--connect tcp/127.0.0.1:P`` runs one side over ``hil_zenoh`` in its own OS process and
prints its log and counters as JSON (the cross-process determinism test).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import deque
from collections.abc import Callable
from typing import Any

import can

from bus.can import codec
from bus.can.endpoint import CanEndpoint
from bus.config import CanBusConfig, LinkConfig, ZenohConfig
from bus.messages import BoardState, CanFrame, Command, Fault, Mode, Status

SEED = 1234
PERIOD_NS = 1_000_000
TICKS = 120
NODES = (1, 2, 3)
CFGS = {
    # FD bus behind a jittery, lossy PC link
    "fd": CanBusConfig(
        name="rig_bus",
        fd=True,
        pc_link=LinkConfig(latency_ns=1_500_000, jitter_ns=400_000, loss_probability=0.05),
    ),
    # classic bus, over-full (3 x 3 frames x 135 µs > 1 ms): backlog and late frames
    "classic": CanBusConfig(name="rig_bus", fd=False, pc_link=LinkConfig(latency_ns=0)),
}
PEER = {"pc": "boards", "boards": "pc"}


def outputs(role: str, k: int, seen: int, fd: bool) -> list[CanFrame]:
    """This tick's frames; they depend on what was received so far (closing the loop)."""
    if role == "pc":
        return [
            codec.encode_command(Command(n, Mode.TORQUE, k, 0.01 * k + n + 0.002 * seen, 0.5))
            for n in NODES
        ]
    frames: list[CanFrame] = []
    for n in NODES:
        st = Status(
            n, k, BoardState.ENABLED, Mode.TORQUE, Fault.NONE, 0.001 * seen, 0.1 * n, 0.0,
            0.004 * k, 0.5, 1.0,
        )  # fmt: skip
        frames += codec.encode_status(st, fd=fd)
    return frames


class Side:
    """One role's endpoint plus its log."""

    def __init__(self, bus: can.BusABC, cfg: CanBusConfig, role: str) -> None:
        self.role = role
        self.cfg = cfg
        self.ep = CanEndpoint(bus, cfg, role, SEED, PERIOD_NS)  # type: ignore[arg-type]
        self.seen = 0
        self.log: list[list[Any]] = []

    def tick(self, k: int) -> None:
        t = k * PERIOD_NS
        got = self.ep.receive(t)
        self.seen += len(got)
        self.log.append([k, [[f.arbitration_id, f.data.hex(), f.t_ns, f.is_fd] for f in got]])
        self.ep.send(outputs(self.role, k, self.seen, self.cfg.fd), t)

    def result(self) -> dict[str, Any]:
        return {"log": self.log, "counters": self.ep.counters}


def run_pair(
    bus_pc: can.BusABC,
    bus_boards: can.BusABC,
    cfg: CanBusConfig,
    wait: bool = False,
    order: tuple[str, str] = ("pc", "boards"),
) -> dict[str, dict[str, Any]]:
    """Both sides stepped in one thread, tick by tick (the in-process runtime's loop)."""
    sides = {"pc": Side(bus_pc, cfg, "pc"), "boards": Side(bus_boards, cfg, "boards")}
    for k in range(TICKS):
        for role in order:
            if wait and k > 0:
                sides[role].ep.wait_for([PEER[role]], k - 1, 5.0)
            sides[role].tick(k)
    return {r: s.result() for r, s in sides.items()}


def run_side(bus: can.BusABC, cfg: CanBusConfig, role: str) -> dict[str, Any]:
    """One side in its own process: wait for the peer's previous batch before each tick."""
    side = Side(bus, cfg, role)
    for k in range(TICKS):
        if k > 0:
            side.ep.wait_for([PEER[role]], k - 1, 10.0)
        side.tick(k)
    return side.result()


class MemoryBus(can.BusABC):
    """The simplest possible wire (no transport at all): the reference for the others."""

    def __init__(self, channel: Any = "mem", peer: MemoryBus | None = None, **kw: Any) -> None:
        self.rx: deque[can.Message] = deque()
        self.peer = peer
        self.channel_info = "memory"
        super().__init__(channel, **kw)

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        assert self.peer is not None
        self.peer.rx.append(msg)

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        return (self.rx.popleft() if self.rx else None), False


def memory_pair() -> tuple[MemoryBus, MemoryBus]:
    a, b = MemoryBus(), MemoryBus()
    a.peer, b.peer = b, a
    return a, b


def reference(cfg_name: str) -> dict[str, dict[str, Any]]:
    a, b = memory_pair()
    try:
        return run_pair(a, b, CFGS[cfg_name])
    finally:
        a.shutdown()
        b.shutdown()


def main(argv: list[str] | None = None, out: Callable[[str], Any] = print) -> int:
    from bus.can.transports import open_can_bus

    p = argparse.ArgumentParser()
    p.add_argument("--role", choices=["pc", "boards"], required=True)
    p.add_argument("--cfg", choices=sorted(CFGS), required=True)
    p.add_argument("--channel", required=True)
    p.add_argument("--listen", action="append", default=[])
    p.add_argument("--connect", action="append", default=[])
    a = p.parse_args(argv)
    cfg = CFGS[a.cfg].model_copy(update={"interface": "hil_zenoh", "channel": a.channel})
    zcfg = ZenohConfig(listen=tuple(a.listen), connect=tuple(a.connect))
    bus = open_can_bus(cfg, node=a.role, zenoh=zcfg, robot="rig")
    try:
        bus.wait_for_nodes([PEER[a.role]], 20.0)  # type: ignore[attr-defined]
        out(json.dumps(run_side(bus, cfg, a.role)))
    finally:
        bus.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
