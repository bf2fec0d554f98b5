"""Open the python-can bus a :class:`~bus.config.CanBusConfig` asks for.

``virtual`` (also ``interface: None``, the config's default)
    python-can's in-process bus (one process only), with ``preserve_timestamps=True`` so the
    simulated send time travels in ``msg.timestamp``. Channels are process-global: shut a
    bus down before a second run in the same process opens the same channel, or give each
    run its own ``namespace``.
``memory``
    :class:`bus.can.memory.MemoryCanBus`, registered with python-can as the interface
    ``hil_memory`` (``can.Bus(interface="hil_memory", channel=...)``): like ``virtual``
    (in-process, channels process-global, ``namespace`` applies) but without a deep copy per
    frame and receiver; the in-process runtime's default.
``hil_zenoh``
    this project's Zenoh interface (:class:`bus.zenoh.can_bus.ZenohCanBus`) through python-can's
    ``can.interface`` entry point. Pass an open Zenoh session to share it (one per process
    is plenty) or a ZenohConfig to give the bus a session of its own. The emulator's buses
    are batched (one Zenoh sample per tick: ``flush_batch``) and carry simulated time
    (``preserve_timestamps``), both asked for explicitly here: the interface's defaults are
    python-can's (every ``send`` delivers, frames stamped with their reception time). The
    bus's ``side`` (``pc`` or ``boards``: the Zenoh key it publishes on) is the caller's.
``socketcan``
    a kernel CAN interface (``vcan0`` or hardware). Raises TransportError where the kernel
    has no SocketCAN (no ``AF_CAN``, as on these machines). SocketCAN stamps received frames
    with the receive time, so :class:`~bus.can.endpoint.CanEndpoint` assumes frames were sent
    on the previous tick there.

python-can's configuration files are ignored (``ignore_config=True``): the project's YAML is
the only source of configuration.
"""

from __future__ import annotations

import socket
from typing import Any, Literal

import can

from bus.config import CanBusConfig, ZenohConfig
from bus.errors import TransportError


def socketcan_status(channel: str = "vcan0") -> tuple[bool, str]:
    """(available, reason): whether a raw CAN socket can be bound to ``channel``."""
    family = getattr(socket, "AF_CAN", None)
    if family is None:
        return False, "no AF_CAN in this Python build"
    try:
        s = socket.socket(family, socket.SOCK_RAW, socket.CAN_RAW)
    except OSError as e:
        return False, f"no AF_CAN in this kernel ({e.strerror or e})"
    try:
        s.bind((channel,))
    except OSError as e:
        return False, f"SocketCAN interface {channel!r} unusable ({e.strerror or e})"
    finally:
        s.close()
    return True, "ok"


def socketcan_available(channel: str = "vcan0") -> bool:
    """True if a raw CAN socket can be opened and bound to ``channel``."""
    return socketcan_status(channel)[0]


def _registered(cfg: CanBusConfig, interface: str, **kwargs: Any) -> can.BusABC:
    """A bus of one of the project's python-can interfaces, through its entry point."""
    try:
        return can.Bus(interface=interface, ignore_config=True, **kwargs)
    except can.CanInterfaceNotImplementedError as e:
        raise TransportError(
            f"CAN bus '{cfg.name}': the {interface} interface is not registered ({e}); "
            "reinstall the project (make setup) so its can.interface entry point exists"
        ) from e


def open_can_bus(
    cfg: CanBusConfig,
    node: str,
    zenoh: ZenohConfig | object | None = None,
    robot: str | None = None,
    *,
    namespace: str = "",
    polled: bool = False,
    side: Literal["pc", "boards"] = "pc",
) -> can.BusABC:
    """A python-can bus for ``cfg`` as seen by ``node`` (its sender name on ``hil_zenoh``).

    ``zenoh``: an open ``zenoh.Session`` (shared, not closed with the bus), a ZenohConfig
    (the bus opens a session, shared with this process's other buses of that config) or
    None (a loopback-private session: only buses of this process can meet). ``robot``: the
    key space; default ``zenoh.robot`` or "rig".
    ``namespace``: prefixes the channel of ``virtual`` and ``memory`` buses so that concurrent
    runs in one process do not share wires. ``polled`` (``hil_zenoh`` only): decode received batches
    in the thread that reads the bus, with no receive thread (see :mod:`bus.zenoh.can_rx`).
    ``side`` (``hil_zenoh`` only): ``boards`` for a board host's bus, ``pc`` for the
    controller's (:mod:`bus.zenoh.can_bus`).
    """
    channel = cfg.channel or cfg.name
    if cfg.interface in ("virtual", None):
        return can.Bus(
            interface="virtual",
            channel=f"{namespace}/{channel}" if namespace else channel,
            preserve_timestamps=True,
            receive_own_messages=False,
            protocol=can.CanProtocol.CAN_FD if cfg.fd else can.CanProtocol.CAN_20,
            ignore_config=True,
        )
    if cfg.interface == "memory":
        return _registered(
            cfg,
            "hil_memory",
            channel=f"{namespace}/{channel}" if namespace else channel,
            fd=cfg.fd,
        )
    if cfg.interface == "hil_zenoh":
        kwargs: dict[str, Any] = {
            "node": node,
            "side": side,
            "fd": cfg.fd,
            "polled": polled,
            "batch": True,  # one sample per tick, flushed by the CanEndpoint
            "preserve_timestamps": True,  # simulated time travels in msg.timestamp
        }
        if isinstance(zenoh, ZenohConfig):
            kwargs["zenoh_config"] = zenoh
            kwargs["robot"] = robot or zenoh.robot
        elif zenoh is not None:  # a zenoh.Session (not imported here: importing is slow)
            if not hasattr(zenoh, "declare_publisher"):
                raise TypeError(f"zenoh must be a ZenohConfig or a zenoh.Session, got {zenoh!r}")
            kwargs["session"] = zenoh
            kwargs["robot"] = robot or "rig"
        else:
            kwargs["zenoh_config"] = ZenohConfig()
            kwargs["robot"] = robot or "rig"
        return _registered(cfg, "hil_zenoh", channel=channel, **kwargs)
    # socketcan
    sc_channel = cfg.channel or "vcan0"
    ok, reason = socketcan_status(sc_channel)
    if not ok:
        raise TransportError(
            f"CAN bus '{cfg.name}': interface socketcan on {sc_channel!r} is unavailable: "
            f"{reason}. Use interface 'hil_zenoh' (or 'virtual' in one process) here, or run "
            "where the kernel has SocketCAN (modprobe vcan; ip link add vcan0 type vcan)"
        )
    try:
        bus = can.Bus(
            interface="socketcan",
            channel=sc_channel,
            fd=cfg.fd,
            receive_own_messages=False,
            ignore_config=True,
        )
    except (OSError, can.CanError) as e:
        raise TransportError(
            f"CAN bus '{cfg.name}': cannot open socketcan {sc_channel}: {e}"
        ) from e
    enlarge_receive_buffer(bus)
    return bus


SOCKETCAN_RCVBUF = 4 << 20
"""Receive buffer asked for on a SocketCAN socket, bytes: the kernel's default (~200 kB, each
frame taking ~1 kB of it) overruns — and drops frames, counted only by the kernel — when a
burst of a few hundred frames arrives between two reads."""


def enlarge_receive_buffer(bus: can.BusABC, size: int = SOCKETCAN_RCVBUF) -> int:
    """Ask for ``size`` bytes of receive buffer on a python-can SocketCAN bus's socket
    (``SO_RCVBUFFORCE`` where permitted, else ``SO_RCVBUF``, which ``net.core.rmem_max``
    caps); returns what the kernel granted (0 for a bus without a socket)."""
    sock = getattr(bus, "socket", None)
    if sock is None:
        return 0
    force = getattr(socket, "SO_RCVBUFFORCE", None)
    try:
        if force is None:
            raise PermissionError
        sock.setsockopt(socket.SOL_SOCKET, force, size)
    except OSError:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, size)
    return int(sock.getsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF))
