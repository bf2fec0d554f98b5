"""Which python-can transport each runtime carries the CAN buses on, and refusing a scenario
that asks for another.

A scenario may name a bus's ``interface`` (the robot's bus file ``defaults``, or the
scenario's ``bus_overrides``). A runtime honours it where it can and otherwise refuses the
run with a :class:`~bus.errors.ConfigError` naming the field and what to do — it never
silently carries the bus on something else:

* in-process: ``memory`` (the default) or ``virtual`` — the scenario's, or ``--can``'s (the
  two must agree);
* multi-process: ``hil_zenoh``;
* ``socketcan``: no runtime (the buses of an emulated robot live inside the emulator); the
  external PC's gateway carries a bus to a kernel CAN interface instead (``pc: {controller:
  external, socketcan: {bus: vcan0}}``, :mod:`hil.runtime.outside_can`).

``interface: None`` (unset) lets the runtime choose.
"""

from __future__ import annotations

from collections.abc import Mapping

from bus.can.transports import socketcan_status
from bus.config import CanBusConfig
from bus.errors import ConfigError

INPROCESS = ("memory", "virtual")
MULTIPROCESS = "hil_zenoh"


def _refusal(bus: str, interface: str, runtime: str, carried: str) -> str:
    msg = (
        f"bus '{bus}': interface {interface!r} (set by the robot's bus file `defaults` or the "
        f"scenario's `bus_overrides`) cannot be honoured: the {runtime} runtime carries every "
        f"CAN bus on {carried}. Remove `interface` to let each runtime choose its own, or set "
        f"it to {carried}"
    )
    if interface == "socketcan":
        msg += (
            f". No runtime carries an emulated bus on SocketCAN (here: {socketcan_status()[1]}); "
            "for your own program on the buses use `pc: {controller: external}` with "
            "`--clock realtime` (python-can's hil_zenoh interface), and "
            "`pc.socketcan: {<bus>: vcan0}` to carry a bus to a kernel CAN interface"
        )
    return msg


def inprocess_interface(buses: Mapping[str, CanBusConfig], chosen: str | None = None) -> str:
    """The in-process runtime's CAN transport: ``chosen`` (e.g. ``hil run --can``) or the
    scenario's, which must agree, else ``memory``. ConfigError for anything else."""
    if chosen is not None and chosen not in INPROCESS:
        raise ConfigError(f"in-process CAN must be 'memory' or 'virtual', got {chosen!r}")
    for name, cfg in buses.items():
        asked = cfg.interface
        if asked is None:
            continue
        if asked not in INPROCESS:
            raise ConfigError(_refusal(name, asked, "in-process", "'memory' or 'virtual'"))
        if chosen is not None and asked != chosen:
            raise ConfigError(
                f"bus '{name}': the scenario asks for interface {asked!r} but the run for "
                f"{chosen!r} (hil run --can): drop one of them"
            )
        chosen = asked
    return chosen or "memory"


def check_multiprocess(buses: Mapping[str, CanBusConfig]) -> str:
    """The multi-process runtime's CAN transport (``hil_zenoh``); ConfigError if the
    scenario asks for another."""
    for name, cfg in buses.items():
        if cfg.interface not in (None, MULTIPROCESS):
            raise ConfigError(_refusal(name, cfg.interface, "multi-process", f"'{MULTIPROCESS}'"))
    return MULTIPROCESS


__all__ = ["INPROCESS", "MULTIPROCESS", "check_multiprocess", "inprocess_interface"]
