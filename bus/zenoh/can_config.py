"""The settings of a ``hil_zenoh`` bus, as python-can hands them over.

python-can merges a bus's settings from keyword arguments, ``CAN_CONFIG`` (JSON) and
``CAN_INTERFACE``/``CAN_CHANNEL`` in the environment and the ``[default]`` (or
``config_context``) section of its config files (``~/.canrc``, ``~/can.conf``,
``/etc/can.conf``, ``~/.can``), in that order of precedence, and passes them to the bus as
keyword arguments. Values from files arrive as strings (python-can turns ``true``/``false``
and digits into bool and int first), so every value is parsed here: booleans from
``true/false``, ``1/0``, ``yes/no``, ``on/off``; endpoint lists from comma-separated
strings. A bad value is a :class:`HilZenohConfigError` (a :class:`~bus.errors.ConfigError`
and a :class:`can.CanInitializationError`) naming the key; an unknown key is ignored with a
warning (python-can adds keys of other interfaces from a shared config file, e.g.
``bitrate``, which are ignored silently).

Where none of those sets ``endpoint``, ``listen``, ``connect``, ``mode`` or ``side``, the
environment variables ``HIL_ZENOH_ENDPOINT``, ``HIL_ZENOH_LISTEN``, ``HIL_ZENOH_CONNECT``,
``HIL_ZENOH_MODE`` and ``HIL_ZENOH_SIDE`` do (only for a bus that opens its own session).
"""

from __future__ import annotations

import os
import re
import warnings
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import can

from bus.errors import ConfigError, TransportError
from bus.keys import CAN_SIDES

DEFAULT_PORT = 7447
"""Zenoh's standard port: a local ``zenohd`` (or the docker compose router) there is used."""
DEFAULT_ENDPOINT = f"tcp/127.0.0.1:{DEFAULT_PORT}"
"""Where buses with no endpoint settings meet (see :mod:`bus.zenoh.rendezvous`)."""
ENV = {k: f"HIL_ZENOH_{k.upper()}" for k in ("endpoint", "listen", "connect", "mode", "side")}

_TRUE, _FALSE = {"true", "1", "yes", "on"}, {"false", "0", "no", "off"}
_NONE = {"", "none", "off", "false", "no"}
_ENDPOINT = re.compile(r"^[a-z0-9]+/\S+$")
_GENERIC = frozenset(
    ("bitrate", "data_bitrate", "timing", "state", "f_clock", "brp", "tseg1", "tseg2",
     "sjw", "nof_samples", "nom_brp", "nom_tseg1", "nom_tseg2", "nom_sjw", "data_brp",
     "data_tseg1", "data_tseg2", "data_sjw", "app_name", "auto_reset", "can_filters")
)  # fmt: skip
"""python-can's generic settings: meaningless over Zenoh, ignored without a warning."""


class HilZenohConfigError(ConfigError, can.CanInitializationError):
    """A ``hil_zenoh`` setting has a bad value (the message names the key)."""


class HilZenohOpenError(TransportError, can.CanInitializationError):
    """A ``hil_zenoh`` bus could not open or join its Zenoh session."""


@dataclass(frozen=True)
class BusSettings:
    """Every setting of a ``hil_zenoh`` bus but its channel, session and filters.

    ``endpoint`` None: no rendezvous (a private session, or ``listen``/``connect``).
    """

    robot: str = "rig"
    node: str | None = None
    side: str = "pc"
    mode: str = "peer"
    endpoint: str | None = DEFAULT_ENDPOINT
    listen: tuple[str, ...] = ()
    connect: tuple[str, ...] = ()
    fd: bool = True
    batch: bool = False
    receive_own_messages: bool = False
    preserve_timestamps: bool = False
    max_queue: int | None = None
    express: bool = False
    polled: bool = False


def _bool(key: str, v: Any) -> bool:
    if isinstance(v, bool):
        return v
    if isinstance(v, int) and v in (0, 1):
        return bool(v)
    if isinstance(v, str) and v.strip().lower() in _TRUE | _FALSE:
        return v.strip().lower() in _TRUE
    raise HilZenohConfigError(
        f"hil_zenoh: {key}={v!r} is not a boolean (true/false, 1/0, yes/no, on/off)"
    )


def _endpoint(key: str, v: str) -> str:
    ep = v.strip()
    if not _ENDPOINT.match(ep):
        raise HilZenohConfigError(
            f"hil_zenoh: {key}: {v!r} is not a Zenoh endpoint (like tcp/192.168.1.5:7447)"
        )
    return ep


def _endpoints(key: str, v: Any) -> tuple[str, ...]:
    if v is None:
        return ()
    if isinstance(v, str):
        return tuple(_endpoint(key, e) for e in v.split(",") if e.strip())
    if isinstance(v, Iterable) and all(isinstance(e, str) for e in v):
        return tuple(_endpoint(key, e) for e in v)
    raise HilZenohConfigError(f"hil_zenoh: {key}={v!r} is not a (comma-separated) endpoint list")


def _rendezvous(key: str, v: Any) -> str | None:
    if v is None or v is False or (isinstance(v, str) and v.strip().lower() in _NONE):
        return None
    if isinstance(v, str):
        return _endpoint(key, v)
    raise HilZenohConfigError(f"hil_zenoh: {key}={v!r} is not an endpoint (or 'none')")


def _max_queue(key: str, v: Any) -> int | None:
    if v is None or (isinstance(v, str) and v.strip().lower() in ("", "none")):
        return None
    n = v
    if isinstance(v, str) and v.strip().isdigit():
        n = int(v)
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise HilZenohConfigError(f"hil_zenoh: {key}={v!r} is not a positive integer (or none)")
    return n


def _mode(key: str, v: Any) -> str:
    if isinstance(v, str) and v.strip().lower() in ("peer", "client"):
        return v.strip().lower()
    raise HilZenohConfigError(f"hil_zenoh: {key}={v!r} is not 'peer' or 'client'")


def _side(key: str, v: Any) -> str:
    if isinstance(v, str) and v.strip().lower() in CAN_SIDES:
        return v.strip().lower()
    raise HilZenohConfigError(
        f"hil_zenoh: {key}={v!r} is not a side of the bus: 'pc' (a controller, the default) "
        "or 'boards' (a board host)"
    )


def _name(key: str, v: Any) -> str | None:
    if v is None:
        return None
    if isinstance(v, (str, int)) and not isinstance(v, bool):
        return str(v)
    raise HilZenohConfigError(f"hil_zenoh: {key}={v!r} is not a name")


_PARSE: dict[str, Any] = {
    "robot": _name,
    "node": _name,
    "side": _side,
    "mode": _mode,
    "endpoint": _rendezvous,
    "listen": _endpoints,
    "connect": _endpoints,
    "fd": _bool,
    "batch": _bool,
    "receive_own_messages": _bool,
    "preserve_timestamps": _bool,
    "max_queue": _max_queue,
    "express": _bool,
    "polled": _bool,
}
KEYS = frozenset(_PARSE)


def parse_settings(
    kwargs: Mapping[str, Any], environ: Mapping[str, str] | None = None
) -> BusSettings:
    """The settings of ``kwargs`` (as python-can passes them), parsed and checked;
    ``environ`` (``os.environ`` if None) fills the session keys and ``side`` where ``kwargs``
    leaves them unset (pass ``{}`` for a bus given a session or a ``ZenohConfig``)."""
    env = os.environ if environ is None else environ
    unknown = sorted(set(kwargs) - KEYS - _GENERIC)
    if unknown:
        warnings.warn(
            f"hil_zenoh ignores the setting(s) {', '.join(unknown)} "
            f"(known: {', '.join(sorted(KEYS))})",
            stacklevel=3,
        )
    values: dict[str, Any] = {}
    for key, parse in _PARSE.items():
        if key in kwargs:
            values[key] = parse(key, kwargs[key])
    if not {"endpoint", "listen", "connect"} & set(kwargs):
        for key in ("endpoint", "listen", "connect"):
            if env.get(ENV[key]) is not None:
                values[key] = _PARSE[key](ENV[key], env[ENV[key]])
    for key in ("mode", "side"):
        if key not in kwargs and env.get(ENV[key]) is not None:
            values[key] = _PARSE[key](ENV[key], env[ENV[key]])
    if values.get("listen") or values.get("connect"):
        values["endpoint"] = None  # explicit endpoints: no rendezvous
    if values.get("mode") == "client" and values.get("listen"):
        raise HilZenohConfigError("hil_zenoh: mode=client cannot listen (drop listen=)")
    return BusSettings(**values)
