"""The external PC (``pc: {controller: external}``): the emulator's end of the PC link,
carrying each CAN bus to and from programs outside the emulator.

The robot (plant, board hosts, buses) runs as always; in the PC's place the ``gateway``
node holds one PC-side :class:`~bus.can.endpoint.CanEndpoint` per bus on the emulator's
own bus, and one ``hil_zenoh`` bus (:class:`bus.zenoh.can_bus.ZenohCanBus`) per bus on a
Zenoh session of its own that outside programs connect to (``can.Bus(interface="hil_zenoh",
channel=<bus>, robot=<robot>, connect=<endpoint>)``; nothing else of the emulator is on
that session). Per tick ``k`` (``t = k·P``) and bus:

1. the frames of the board host usable at ``t`` — through the wire model and the PC link
   (``pc_link``: latency, jitter, loss, boards → PC), exactly as the project's PC would
   receive them — go out to the outside bus in one batch, stamped ``t`` (simulated time, s);
2. the frames the outside programs sent since the last tick are taken as sent by the PC
   **at tick k, the tick they arrive in**, and go onto the emulator's bus through the same
   endpoint: the wire model and the PC link (PC → boards) apply to them as to the project's
   PC's frames. A frame the bus cannot carry (extended id, remote or error frame, longer
   than the bus allows, FD on a classic bus) is dropped and counted in ``rejected``.

So an external controller sees the timing of the project's own: with ``pc_link``
``latency_ns: 0`` a command taken at tick ``k`` acts at the board's tick ``k + 1`` and the
STATUS of that tick goes out at tick ``k + 2``; ``latency_ns: 15000000`` adds the paper's
15 ms each way. Real time only: an outside program runs on the wall clock.
"""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import can

from bus.can.endpoint import CanEndpoint
from bus.can.timing import CLASSIC_MAX, FD_MAX
from bus.config import CanBusConfig
from bus.errors import ConfigError, PeerTimeoutError
from bus.messages import CanFrame
from bus.zenoh.can_bus import ZenohCanBus
from hil.runtime.nodes import Signals
from hil.runtime.outside_can import open_socketcan

GATEWAY_NODE = "emulator"
"""The gateway's sender name on every outside bus."""

COUNTERS = ("frames_in", "frames_out", "rejected", "send_failed")
"""Per bus: frames taken from outside, frames sent outside, outside frames dropped, frames
the outside bus could not send (a SocketCAN interface's full queue)."""


def open_outside(
    session: Any,
    robot: str,
    buses: Mapping[str, CanBusConfig],
    socketcan: Mapping[str, str] | None = None,
) -> dict[str, Any]:
    """One outside bus per emulator bus: on the SocketCAN interface ``socketcan[bus]`` where
    one is named (:func:`hil.runtime.outside_can.open_socketcan`), else a ``hil_zenoh`` bus on
    ``session`` (channel = bus name; the ``boards`` side; batched, polled by the gateway's
    tick, sender timestamps kept: every keyword is explicit, so the interface's defaults do
    not matter here). ConfigError for a SocketCAN interface the kernel does not have."""
    kernel = dict(socketcan or {})
    unknown = sorted(set(kernel) - set(buses))
    if unknown:
        raise ConfigError(f"pc.socketcan: no bus {unknown}; the buses: {sorted(buses)}")
    out: dict[str, Any] = {}
    try:
        for b, cfg in buses.items():
            out[b] = (
                open_socketcan(cfg, kernel[b])
                if b in kernel
                else ZenohCanBus(
                    b,
                    robot=robot,
                    node=GATEWAY_NODE,
                    side="boards",  # the robot's end: outside programs are the controllers
                    session=session,
                    fd=cfg.fd,
                    batch=True,
                    polled=True,
                    preserve_timestamps=True,
                    receive_own_messages=False,
                )
            )
    except BaseException:
        for bus in out.values():
            bus.shutdown()
        raise
    return out


def wait_for_controllers(outside: Mapping[str, Any], timeout_s: float) -> None:
    """Block until an outside program has joined every ``hil_zenoh`` bus (its liveliness
    token; a SocketCAN interface has no such token: nobody is waited for there);
    PeerTimeoutError naming the buses nobody joined. 0 s: no wait."""
    if timeout_s <= 0:
        return
    zenoh = {b: bus for b, bus in outside.items() if hasattr(bus, "peers")}
    deadline = time.monotonic() + timeout_s
    while True:
        empty = sorted(b for b, bus in zenoh.items() if not bus.peers)
        if not empty:
            return
        if time.monotonic() > deadline:
            raise PeerTimeoutError(
                f"no external controller joined CAN bus(es) {empty} within {timeout_s:g} s: "
                "open can.Bus(interface='hil_zenoh', channel=<bus>, robot=<robot>, "
                "connect=<endpoint>) as written in OUT/external.json"
            )
        time.sleep(0.01)


def announce(
    robot: str,
    endpoints: Sequence[str],
    buses: Mapping[str, CanBusConfig],
    out_dir: Path | None,
    socketcan: Mapping[str, str] | None = None,
) -> dict[str, Any]:
    """Tell the user where to connect: ``out_dir/external.json`` and a line on stderr.
    ``channels``: the buses on ``hil_zenoh``; ``socketcan``: bus → kernel interface."""
    kernel = dict(socketcan or {})
    info = {
        "interface": "hil_zenoh",
        "robot": robot,
        "connect": list(endpoints),
        "channels": [b for b in buses if b not in kernel],
        "socketcan": kernel,
        "fd": {b: cfg.fd for b, cfg in buses.items()},
    }
    zenoh = [b for b in buses if b not in kernel]
    if zenoh:
        info["example"] = (
            f"can.Bus(interface='hil_zenoh', channel='{zenoh[0]}', robot='{robot}', "
            f"connect='{endpoints[0]}', fd={buses[zenoh[0]].fd}, batch=False)"
        )
    if out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
        tmp = out_dir / "external.json.tmp"
        tmp.write_text(json.dumps(info, indent=2))
        tmp.replace(out_dir / "external.json")  # readers never see half a file
    print(
        f"hil: external controller: connect hil_zenoh to {', '.join(endpoints)} "
        f"(robot {robot!r}, channels {info['channels']})"
        + "".join(f"; bus {b} on SocketCAN {ch}" for b, ch in kernel.items()),
        file=sys.stderr,
        flush=True,
    )
    return info


class GatewayNode:
    """The ``gateway`` trace node (see the module doc): per bus the endpoint on the
    emulator's bus (``cans``) and the outside bus (``outside``: a ``ZenohCanBus``, or any
    bus with ``send_frames`` and ``drain_frames``, e.g. ``memory``)."""

    name = "gateway"

    def __init__(
        self,
        period_ns: int,
        cans: Mapping[str, CanEndpoint],
        outside: Mapping[str, Any],
    ) -> None:
        self.period_ns = period_ns
        self.buses = tuple(sorted(cans))
        self.cans, self.outside = cans, outside
        # hil_zenoh publishes a batch on flush; a bus without batches (memory) sends at once
        self._flush = {b: getattr(outside[b], "flush_batch", None) for b in self.buses}
        self._max = {b: FD_MAX if cans[b].cfg.fd else CLASSIC_MAX for b in self.buses}
        self.counts = {b: dict.fromkeys(COUNTERS, 0) for b in self.buses}
        self._keys = tuple(f"gateway/{b}/{n}" for b in self.buses for n in COUNTERS) + tuple(
            f"can/{b}/{n}" for b in self.buses for n in CanEndpoint.COUNTERS
        )

    def _admit(self, bus: str, msgs: Sequence[Any], t_ns: int) -> list[CanFrame]:
        """The outside frames the bus can carry, as sent at ``t_ns``; the rest counted."""
        fd_bus, limit, out = self.cans[bus].cfg.fd, self._max[bus], []
        for m in msgs:
            if isinstance(m, tuple):  # a plain 11-bit data frame record
                _, aid, data, fd = m
            elif isinstance(m, can.Message) and not (
                m.is_extended_id or m.is_remote_frame or m.is_error_frame
            ):
                aid, data, fd = m.arbitration_id, bytes(m.data), m.is_fd
            else:
                self.counts[bus]["rejected"] += 1
                continue
            if len(data) > limit or (fd and not fd_bus) or not 0 <= aid <= 0x7FF:
                self.counts[bus]["rejected"] += 1
                continue
            out.append(CanFrame(aid, bytes(data), t_ns, fd_bus))
        self.counts[bus]["frames_in"] += len(out)
        return out

    def tick(self, k: int) -> Signals:
        t = k * self.period_ns
        ts = t / 1e9
        values: list[float] = []
        for b in self.buses:
            ep, out = self.cans[b], self.outside[b]
            frames = ep.receive(t)
            if frames:
                out.send_frames([(ts, f.arbitration_id, f.data, f.is_fd) for f in frames])
                flush = self._flush[b]
                if flush is not None:
                    flush()
                self.counts[b]["frames_out"] += len(frames)
            ep.send(self._admit(b, out.drain_frames(), t), t)
        for b in self.buses:
            self.counts[b]["send_failed"] = getattr(self.outside[b], "send_failed", 0)
            values += self.counts[b].values()
        for b in self.buses:
            values += self.cans[b].counter_values()
        return self._keys, tuple(values)


__all__ = [
    "COUNTERS",
    "GATEWAY_NODE",
    "GatewayNode",
    "announce",
    "open_outside",
    "wait_for_controllers",
]
