"""The external PC on a kernel CAN interface: one bus of the emulated robot carried to a
SocketCAN interface (``vcanN``, or a real ``canN`` with a USB adapter on it), so that any
program of the machine — ``candump``, a ROS driver, the user's own controller on python-can's
``socketcan`` interface — talks to the emulated boards as it would to the robot's.

:class:`PythonCanOutside` is the gateway's outside bus (``send_frames`` / ``drain_frames``,
as :class:`bus.zenoh.can_bus.ZenohCanBus` has them) on any python-can bus; the gateway opens
it on ``socketcan`` for the buses named in ``pc.socketcan`` (:func:`open_socketcan`). Frames
the kernel refuses to queue (``ENOBUFS`` when the interface's queue is full, an interface
gone down) are counted in ``send_failed``, never raised into the tick.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import can

from bus.can.message import RawFrame, data_message
from bus.can.transports import enlarge_receive_buffer, socketcan_status
from bus.config import CanBusConfig
from bus.errors import ConfigError


class PythonCanOutside:
    """A python-can bus as the gateway's outside bus."""

    def __init__(self, bus: can.BusABC) -> None:
        self.bus = bus
        self.send_failed = 0

    def send_frames(self, records: Sequence[RawFrame]) -> None:
        """Send ``(timestamp s, id, data, fd)`` records as 11-bit data frames (BRS = FD); the
        kernel stamps them."""
        for ts, aid, data, fd in records:
            try:
                self.bus.send(data_message(aid, data, fd, ts), timeout=0)
            except can.CanError:
                self.send_failed += 1

    def drain_frames(self) -> list[Any]:
        """Every message received since the last call (``can.Message``; the gateway admits or
        counts each)."""
        out = []
        recv = self.bus.recv
        while (m := recv(timeout=0)) is not None:
            out.append(m)
        return out

    def shutdown(self) -> None:
        self.bus.shutdown()


def open_socketcan(cfg: CanBusConfig, channel: str) -> PythonCanOutside:
    """The outside bus of ``cfg`` on the SocketCAN interface ``channel``; ConfigError saying
    why where the kernel cannot (no ``AF_CAN``, no such interface, interface down)."""
    ok, reason = socketcan_status(channel)
    if not ok:
        raise ConfigError(
            f"pc.socketcan: bus '{cfg.name}' on SocketCAN interface {channel!r}: {reason}. "
            f"Create it first (sudo ip link add dev {channel} type vcan && sudo ip link set up "
            f"{channel}), or remove the bus from pc.socketcan to reach it over hil_zenoh"
        )
    bus = can.Bus(interface="socketcan", channel=channel, fd=cfg.fd)
    enlarge_receive_buffer(bus)
    return PythonCanOutside(bus)


__all__ = ["PythonCanOutside", "open_socketcan"]
