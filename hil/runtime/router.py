"""A Zenoh router of the project's own (``hil router``): a session in router mode that
listens on the given endpoints, multicast scouting off, and relays for the nodes that
connect to it as clients, until SIGINT or SIGTERM. What docker compose runs as the
``router`` service and ``hil up`` starts when the scenario names one (``deploy.router``)."""

from __future__ import annotations

import argparse
import signal
import threading
from collections.abc import Sequence
from types import FrameType

from bus.config import ZenohConfig
from bus.zenoh.session import close_session, open_session

DEFAULT_ROUTER = "tcp/127.0.0.1:7447"
"""Zenoh's usual router port, on loopback (a host reachable by others names its address)."""


def run_router(
    listen: Sequence[str], *, connect: Sequence[str] = (), stop: threading.Event | None = None
) -> None:
    """Open the router session and block until SIGINT/SIGTERM (or ``stop`` is set)."""
    stop = stop or threading.Event()

    def on_signal(signum: int, frame: FrameType | None) -> None:
        stop.set()

    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, on_signal)
        signal.signal(signal.SIGTERM, on_signal)
    session = open_session(ZenohConfig(mode="router", listen=tuple(listen), connect=tuple(connect)))
    print(f"router {session.info.zid()} listening on {', '.join(listen)}", flush=True)
    try:
        while not stop.wait(0.5):
            pass
    finally:
        close_session(session)
    print("router stopped", flush=True)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="hil-router", description=__doc__)
    ap.add_argument("--listen", action="append", default=[])
    ap.add_argument("--connect", action="append", default=[])
    a = ap.parse_args(argv)
    run_router(a.listen or [DEFAULT_ROUTER], connect=a.connect)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
