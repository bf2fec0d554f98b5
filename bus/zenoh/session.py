"""Open Zenoh sessions the way this project wants them (ARCHITECTURE.md §5, §10).

* Multicast scouting is **always off** (it is Zenoh's default and it reaches the LAN).
* With no endpoints the session listens on an OS-chosen port of the **loopback** interface
  only (``tcp/127.0.0.1:0``): private to the process, reachable by no one. Peers that should
  meet are given explicit endpoints, e.g. the clock master listens on
  ``tcp/127.0.0.1:7447`` (see :func:`free_tcp_port` / :func:`loopback_endpoint`) and every
  other node connects to it and listens on its own loopback port.
* Gossip scouting is on exactly when endpoints are given. Zenoh peers do not relay for each
  other: in a star (everyone connects to the plant) two leaves only exchange data over a
  direct link, which gossip creates (measured here: without gossip nothing arrives). Every
  node of such a mesh, the hub included, must run with gossip on.
* No Zenoh timestamps (simulated time travels in the payloads).

Sessions opened here are closed at interpreter exit if the caller forgot: an open session
with a Python callback subscriber made a process hang at exit on this machine (see below).
"""

from __future__ import annotations

import atexit
import json
import socket
import threading
import time
from typing import Any

import zenoh

from bus import keys
from bus.config import ZenohConfig
from bus.errors import ConfigError, PeerTimeoutError, TransportError
from bus.zenoh.security import apply_security

LOOPBACK = "127.0.0.1"
PRIVATE_LISTEN = f"tcp/{LOOPBACK}:0"

__all__ = [
    "LOOPBACK",
    "PRIVATE_LISTEN",
    "build_config",
    "close_session",
    "free_loopback_port",
    "free_tcp_port",
    "keys",
    "loopback_endpoint",
    "open_session",
    "wait_for_peers",
    "wait_until_matched",
]

RECONNECT_INIT_MS = 250
RECONNECT_MAX_MS = 1000
"""A session that lost a ``connect`` endpoint (a router restarted, a link cut and restored)
retries it after 250 ms, doubling up to every 1 s (Zenoh's default backs off to 4 s); its
declarations (subscribers, publishers, liveliness) are redeclared when it is back."""

_open_sessions: list[Any] = []  # Session objects are not weak-referenceable
_lock = threading.Lock()


def free_tcp_port(host: str = LOOPBACK) -> int:
    """A TCP port that was free on ``host`` a moment ago (bind to port 0, read, release).

    Racy by nature (another process could take it); good enough for tests and local runs.
    """
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


free_loopback_port = free_tcp_port


def loopback_endpoint(port: int | None = None) -> str:
    """``tcp/127.0.0.1:<port>``; a free port is picked when ``port`` is None."""
    return f"tcp/{LOOPBACK}:{free_tcp_port() if port is None else int(port)}"


def build_config(
    cfg: ZenohConfig | None = None, *, connect_timeout_s: float | None = None
) -> zenoh.Config:
    """The ``zenoh.Config`` for ``cfg`` (defaults: peer, loopback-private, nothing to connect;
    access control and TLS: :mod:`bus.zenoh.security`).

    ``connect_timeout_s``: opening fails unless a ``connect`` endpoint answers within it
    (by default a peer opens anyway and keeps trying in the background).
    """
    cfg = cfg or ZenohConfig()
    if cfg.mode == "client" and not cfg.connect:
        raise ConfigError(
            "zenoh.mode 'client' needs at least one zenoh.connect endpoint "
            "(e.g. tcp/127.0.0.1:7447 of a router or peer)"
        )
    if cfg.mode == "router" and not cfg.listen:
        raise ConfigError(
            "zenoh.mode 'router' needs at least one zenoh.listen endpoint (e.g. tcp/127.0.0.1:7447)"
        )
    for ep in (*cfg.listen, *cfg.connect):
        if "/" not in ep:
            raise ConfigError(f"zenoh endpoint {ep!r} must look like tcp/<host>:<port>")
    listen = list(cfg.listen) or ([PRIVATE_LISTEN] if cfg.mode == "peer" else [])
    explicit = bool(cfg.listen or cfg.connect)
    z = zenoh.Config()
    _insert(z, "mode", cfg.mode)
    _insert(z, "scouting/multicast/enabled", False)
    _insert(z, "scouting/gossip/enabled", explicit)
    _insert(z, "listen/endpoints", listen)
    _insert(z, "connect/endpoints", list(cfg.connect))
    _insert(z, "timestamping/enabled", False)
    apply_security(cfg, lambda key, value: _insert(z, key, value))
    if connect_timeout_s is not None and cfg.connect:
        _insert(z, "connect/timeout_ms", round(connect_timeout_s * 1000))
        _insert(z, "connect/exit_on_failure", True)
    if cfg.connect:  # a lost router or peer is tried again soon, and at least every second
        retry = {"period_init_ms": RECONNECT_INIT_MS, "period_max_ms": RECONNECT_MAX_MS}
        _insert(z, "connect/retry", {**retry, "period_increase_factor": 2})
    return z


def _insert(z: zenoh.Config, key: str, value: object) -> None:
    try:
        z.insert_json5(key, json.dumps(value))
    except Exception as e:  # zenoh raises ZError; keep the key in the message
        shown = "<hidden>" if "password" in key else repr(value)
        raise ConfigError(f"zenoh config {key} = {shown} rejected: {e}") from e


def open_session(
    cfg: ZenohConfig | None = None, *, connect_timeout_s: float | None = None
) -> zenoh.Session:
    """Open a session from ``cfg`` (``connect_timeout_s``: see :func:`build_config`). Raises
    TransportError (e.g. a listen port already in use, or no answer within the timeout).

    Never ``fork`` after this: start other nodes with ``subprocess`` or ``spawn``.
    """
    z = build_config(cfg, connect_timeout_s=connect_timeout_s)
    try:
        session = zenoh.open(z)
    except Exception as e:
        raise TransportError(
            f"cannot open a Zenoh session (listen={list((cfg or ZenohConfig()).listen)}, "
            f"connect={list((cfg or ZenohConfig()).connect)}): {e}"
        ) from e
    with _lock:
        _open_sessions.append(session)
    return session


def close_session(session: zenoh.Session | None) -> None:
    """Close ``session`` if it is open; never raises."""
    if session is None:
        return
    with _lock:
        if session in _open_sessions:
            _open_sessions.remove(session)
    try:
        if not session.is_closed():
            session.close()
    except Exception:  # closing during interpreter teardown may fail; nothing to do
        pass


def _close_all() -> None:
    with _lock:
        sessions = list(_open_sessions)
    for s in reversed(sessions):
        close_session(s)


# A subscriber with a Python callback runs in a non-daemon thread that lives until the
# session closes, and the interpreter joins non-daemon threads *before* ``atexit`` handlers
# run: a forgotten session hung the process at exit. ``threading._register_atexit`` runs
# before that join (the hook concurrent.futures uses); plain ``atexit`` is the fallback.
_register = getattr(threading, "_register_atexit", None)
if _register is not None:
    _register(_close_all)
else:  # pragma: no cover
    atexit.register(_close_all)


def wait_for_peers(session: zenoh.Session, count: int = 1, timeout_s: float = 10.0) -> None:
    """Block until ``session`` has at least ``count`` connected peers (or routers).

    Raises PeerTimeoutError naming how many are connected.
    """
    deadline = time.monotonic() + timeout_s
    while True:
        n = len(session.info.peers_zid()) + len(session.info.routers_zid())
        if n >= count:
            return
        if time.monotonic() >= deadline:
            raise PeerTimeoutError(
                f"Zenoh session {session.info.zid()} has {n} of {count} peers after "
                f"{timeout_s:g} s: check that the other nodes run and the endpoints match"
            )
        time.sleep(0.002)


def wait_until_matched(publisher: zenoh.Publisher, timeout_s: float = 10.0) -> None:
    """Block until ``publisher`` has at least one matching subscriber (declarations travel
    asynchronously: a sample put before that is silently not delivered). A subscriber of the
    same session counts too; to wait for named peers use ``ZenohCanBus.wait_for_nodes``."""
    deadline = time.monotonic() + timeout_s
    while not bool(getattr(publisher.matching_status, "matching", publisher.matching_status)):
        if time.monotonic() >= deadline:
            raise PeerTimeoutError(
                f"no subscriber for {publisher.key_expr} after {timeout_s:g} s: check that "
                "the receiving node runs and is connected"
            )
        time.sleep(0.001)
