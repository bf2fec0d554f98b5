"""A scenario's ``deploy`` section: how ``hil up`` (and the compose files) lay the node graph
out in OS processes. It never changes what is computed, so never the trace."""

from __future__ import annotations

from typing import Literal

from pydantic import Field, field_validator

from bus.config import Frozen

PEER_TIMEOUT_S = 20.0
"""The default ``peer_timeout_s`` (:data:`hil.runtime.timing.TICK_TIMEOUT_S`)."""

BoardProcesses = Literal["per_bus", "grouped"]


class DeployConfig(Frozen):
    """``router``: the endpoint of a Zenoh router (``hil router``) that ``hil up`` starts and
    every node joins as a client, talking only through it (None: the nodes form a loopback
    mesh). ``boards``: one board-host process per CAN bus, or every board host in one.
    ``peer_timeout_s``: wall seconds a node waits for a peer's message of the next tick
    before it fails naming that peer (lockstep: every tick; real time: the clock master's
    tick, and the plant for the supervisor); the supervisor waits this long plus
    ``SUPERVISOR_MARGIN_S`` for the next trace chunk, so that the nodes name the silent peer
    first. A cut shorter than this can heal (real time); one longer fails the run."""

    router: str | None = Field(None, description="e.g. tcp/127.0.0.1:7447, tls/router:7447")
    boards: BoardProcesses = "per_bus"
    peer_timeout_s: float = Field(
        PEER_TIMEOUT_S, gt=0, le=3600, description="a node silent this long fails the run"
    )

    @field_validator("router")
    @classmethod
    def _endpoint(cls, v: str | None) -> str | None:
        if v is not None and not v.startswith(("tcp/", "tls/")):
            raise ValueError(
                f"deploy.router {v!r} must look like tcp/<host>:<port> (or tls/<host>:<port> "
                "with zenoh.tls)"
            )
        return v
