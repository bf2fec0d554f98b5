"""The wires: messages, the CAN protocol, transports, link and bus models, the clock.

Light names are imported here; the ones needing python-can, cantools or zenoh (slow to
import) load on first access: ``bus.CanEndpoint``, ``bus.open_can_bus``, ``bus.ZenohCanBus``,
``bus.open_session``. ``bus`` imports nothing of ``plant``, ``boards``, ``pc_controller``,
``hil``.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from bus import keys
from bus.can.bus_model import CanBusModel, CycleReport, Delivery, cycle_capacity_check
from bus.can.timing import fd_padded_length, frame_bits, frame_time_ns
from bus.clock import NS_PER_S, TickClock, substeps
from bus.config import CanBusConfig, LinkConfig, ZenohConfig
from bus.errors import (
    BusCapacityError,
    ConfigError,
    FrameLengthError,
    HilError,
    PeerTimeoutError,
    ProtocolError,
    TransportError,
    UnknownIdError,
)
from bus.link import LinkModel
from bus.messages import CanFrame
from bus.seeds import derive_seed, rng_for

if TYPE_CHECKING:
    from bus.can.endpoint import CanEndpoint
    from bus.can.transports import open_can_bus, socketcan_available
    from bus.zenoh.can_bus import ZenohCanBus
    from bus.zenoh.session import free_tcp_port, loopback_endpoint, open_session

_LAZY = {
    "CanEndpoint": "bus.can.endpoint",
    "open_can_bus": "bus.can.transports",
    "socketcan_available": "bus.can.transports",
    "ZenohCanBus": "bus.zenoh.can_bus",
    "open_session": "bus.zenoh.session",
    "free_tcp_port": "bus.zenoh.session",
    "loopback_endpoint": "bus.zenoh.session",
}

__all__ = [
    "NS_PER_S",
    "BusCapacityError",
    "CanBusConfig",
    "CanBusModel",
    "CanEndpoint",
    "CanFrame",
    "ConfigError",
    "CycleReport",
    "Delivery",
    "FrameLengthError",
    "HilError",
    "LinkConfig",
    "LinkModel",
    "PeerTimeoutError",
    "ProtocolError",
    "TickClock",
    "TransportError",
    "UnknownIdError",
    "ZenohCanBus",
    "ZenohConfig",
    "cycle_capacity_check",
    "derive_seed",
    "fd_padded_length",
    "frame_bits",
    "frame_time_ns",
    "free_tcp_port",
    "keys",
    "loopback_endpoint",
    "open_can_bus",
    "open_session",
    "rng_for",
    "socketcan_available",
    "substeps",
]


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'bus' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value
