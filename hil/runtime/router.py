"""A Zenoh router of the project's own (``hil router``): a session in router mode that
listens on the given endpoints, multicast scouting off, and relays for the nodes that
connect to it as clients, until SIGINT or SIGTERM. What docker compose runs as the
``router`` service and ``hil up`` starts when the scenario names one (``deploy.router``).
Given the scenario's ``zenoh`` section it enforces its access control and serves its TLS
(:mod:`bus.zenoh.security`)."""

from __future__ import annotations

import argparse
import signal
import threading
from collections.abc import Sequence
from types import FrameType

from bus.config import ZenohConfig
from bus.zenoh.security import CLOSED, GRANTS
from bus.zenoh.session import close_session, open_session

DEFAULT_ROUTER = "tcp/127.0.0.1:7447"
"""Zenoh's usual router port, on loopback (a host reachable by others names its address)."""


def run_router(
    listen: Sequence[str],
    *,
    connect: Sequence[str] = (),
    stop: threading.Event | None = None,
    zenoh: ZenohConfig | None = None,
) -> None:
    """Open the router session and block until SIGINT/SIGTERM (or ``stop`` is set).
    ``zenoh``: the scenario's section (its robot, access control and TLS settings)."""
    stop = stop or threading.Event()
    cfg = (zenoh or ZenohConfig()).model_copy(
        update={"mode": "router", "listen": tuple(listen), "connect": tuple(connect), "role": None}
    )

    def on_signal(signum: int, frame: FrameType | None) -> None:
        stop.set()

    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, on_signal)
        signal.signal(signal.SIGTERM, on_signal)
    session = open_session(cfg)
    print(f"router {session.info.zid()} listening on {', '.join(listen)}", flush=True)
    for line in security_summary(cfg):
        print(line, flush=True)
    try:
        while not stop.wait(0.5):
            pass
    finally:
        close_session(session)
    print("router stopped", flush=True)


def security_summary(cfg: ZenohConfig) -> list[str]:
    """What the router enforces, one line each (printed at start)."""
    lines = []
    ac = cfg.access_control
    if ac.enabled:
        lines.append(f"router: access control on: logins from {ac.users_file}")
        for name, suffixes, roles in GRANTS:
            users = ", ".join(ac.users[r] for r in roles)
            lines.append(f"router:   {name} ({', '.join(suffixes)}): only {users}")
        lines.append(f"router:   every other key of {', '.join(CLOSED)}: no one")
    if cfg.tls is not None:
        mtls = "mutual TLS" if cfg.tls.enable_mtls else "TLS"
        lines.append(f"router: {mtls} on tls/ endpoints, CA {cfg.tls.root_ca_certificate}")
    return lines


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="hil-router", description=__doc__)
    ap.add_argument("--listen", action="append", default=[])
    ap.add_argument("--connect", action="append", default=[])
    ap.add_argument("--scenario", help="scenario JSON (model_dump_json): its zenoh section")
    a = ap.parse_args(argv)
    zcfg = None
    if a.scenario:
        from hil.runtime.node_main import load_scenario_json

        with open(a.scenario) as f:
            zcfg = load_scenario_json(f.read()).zenoh
    run_router(a.listen or [DEFAULT_ROUTER], connect=a.connect, zenoh=zcfg)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
