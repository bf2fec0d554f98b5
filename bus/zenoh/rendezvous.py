"""Where ``hil_zenoh`` buses meet when given no endpoints, and the sessions they share.

**The rendezvous endpoint** ``E`` (default :data:`~bus.zenoh.can_config.DEFAULT_ENDPOINT`,
``tcp/127.0.0.1:7447``; setting ``endpoint=`` or ``HIL_ZENOH_ENDPOINT``):

* the first session that can listen on ``E`` listens there (peer, gossip on);
* every later one connects to ``E`` (opening fails if nothing answers there within
  :data:`CONNECT_TIMEOUT_S`) and listens on an OS-chosen port of the interface that reaches
  ``E``'s host (loopback for a loopback ``E``). Gossip is on: Zenoh peers relay nothing for
  each other, gossip gives every pair of sessions its own link. Opening waits until those
  links have settled (:func:`settle_peers`), so a frame sent at once reaches every bus that
  was already there;
* when the listener goes away, the others keep their direct links and reconnect to ``E``
  as soon as a new session listens there (Zenoh retries configured connect endpoints).
  A Zenoh router on ``E`` (``zenohd``, the docker compose router) is connected to like a peer.

Multicast scouting stays off (:mod:`bus.zenoh.session`). Across hosts, give every host the
same ``E = tcp/<address of one host>:7447``: on that host the first bus binds it, every
other bus (there or elsewhere) connects.

**Shared sessions**: a process opens one session per distinct setting and its buses share
it (reference-counted, closed with the last bus): buses of one process always hear each
other, and two buses listening on the same endpoint do not collide.
"""

from __future__ import annotations

import socket
import threading
import time
from collections.abc import Callable, Hashable
from typing import Any

from bus.config import ZenohConfig
from bus.errors import TransportError
from bus.zenoh.session import close_session, open_session

CONNECT_TIMEOUT_S = 2.0
SETTLE_QUIET_S = 0.02
SETTLE_MAX_S = 0.5
_ATTEMPTS = 3

_lock = threading.Lock()
_shared: dict[Hashable, list[Any]] = {}  # key -> [session, users]


def acquire(key: Hashable, opener: Callable[[], Any]) -> Any:
    """The session of this process for ``key``, opened by ``opener`` if there is none."""
    with _lock:
        entry = _shared.get(key)
        if entry is None or entry[0].is_closed():
            entry = _shared[key] = [opener(), 0]
        entry[1] += 1
        return entry[0]


def release(session: Any) -> None:
    """One user less of a session from :func:`acquire`; closed with its last user."""
    with _lock:
        for key, entry in list(_shared.items()):
            if entry[0] is session:
                entry[1] -= 1
                if entry[1] > 0:
                    return
                del _shared[key]
                break
    close_session(session)


def listen_towards(endpoint: str) -> str:
    """A listen endpoint (OS-chosen port) on the local interface that reaches ``endpoint``'s
    host: loopback for a loopback host, else the source address of the route there."""
    host, _, port = endpoint.split("/", 1)[1].rpartition(":")
    host = host.strip("[]")
    if host in ("localhost", "") or host.startswith("127.") or host == "::1":
        return "tcp/127.0.0.1:0"
    try:
        family, _, _, _, addr = socket.getaddrinfo(host, int(port), type=socket.SOCK_DGRAM)[0]
        with socket.socket(family, socket.SOCK_DGRAM) as s:
            s.connect(addr)  # UDP: sends nothing, picks the route
            local = s.getsockname()[0]
    except (OSError, ValueError):
        return "tcp/0.0.0.0:0"
    return f"tcp/[{local}]:0" if ":" in local else f"tcp/{local}:0"


def settle_peers(
    session: Any, quiet_s: float = SETTLE_QUIET_S, max_s: float = SETTLE_MAX_S
) -> None:
    """Return when ``session``'s set of peers has not changed for ``quiet_s`` (at most
    ``max_s``): the gossip links to the sessions already there are up."""
    deadline = time.monotonic() + max_s
    last, since = None, time.monotonic()
    while (now := time.monotonic()) < deadline:
        peers = frozenset(str(z) for z in session.info.peers_zid())
        if peers != last:
            last, since = peers, now
        elif now - since >= quiet_s:
            return
        time.sleep(0.002)


def open_rendezvous(endpoint: str, mode: str = "peer") -> Any:
    """A session that listens on ``endpoint`` or, where another holds it, connects to it
    (see the module doc). Raises TransportError naming both failures."""
    errors: list[str] = []
    for _ in range(_ATTEMPTS):  # the holder may leave between our listen and our connect
        if mode == "peer":
            try:
                return open_session(ZenohConfig(listen=(endpoint,)))
            except TransportError as e:
                errors.append(f"listen: {e}")
        listen = (listen_towards(endpoint),) if mode == "peer" else ()
        cfg = ZenohConfig(mode=mode, listen=listen, connect=(endpoint,))  # type: ignore[arg-type]
        try:
            session = open_session(cfg, connect_timeout_s=CONNECT_TIMEOUT_S)
        except TransportError as e:
            errors.append(f"connect: {e}")
            continue
        if mode == "peer":
            settle_peers(session)
        return session
    raise TransportError(
        f"hil_zenoh: cannot listen on nor connect to the rendezvous endpoint {endpoint} "
        f"({'; '.join(errors[-2:])}). Is the port taken by a program that is not Zenoh? "
        "Set endpoint= (HIL_ZENOH_ENDPOINT) to another one, or connect=/listen= explicitly"
    )
