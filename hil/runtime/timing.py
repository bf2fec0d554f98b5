"""The runtimes' timing constants, in one place: chunking, pacing and timeouts.

Simulated-time rates (physics, control, IMU) are configuration (``rates:`` in a scenario);
these are properties of the runtimes themselves.
"""

from __future__ import annotations

from hil.deploy_config import PEER_TIMEOUT_S

TRACE_CHUNK_TICKS = 100
"""Ticks of signals a node process sends in one trace chunk (``ack/<node>``)."""

SINK_FLUSH_TICKS = 500
"""Ticks between two flushes of the trace to the telemetry sink (Rerun)."""

SUPERVISOR_LAG_TICKS = 1000
"""The plant may run this many ticks ahead of the trace the supervisor has hashed."""

START_TIMEOUT_S = 60.0
"""Every node must report ready within this (imports, model loading, Zenoh discovery)."""

TICK_TIMEOUT_S = PEER_TIMEOUT_S
"""A node waiting this long for a peer's tick fails, naming the peer: the default of the
scenario's ``deploy.peer_timeout_s`` (:class:`hil.deploy_config.DeployConfig`)."""

SUPERVISOR_MARGIN_S = 10.0
"""The supervisor waits the peer timeout plus this for the next trace chunk: longer than a
node's, so that a stalled node's peers report it first."""

SUPERVISOR_TIMEOUT_S = TICK_TIMEOUT_S + SUPERVISOR_MARGIN_S
"""The supervisor's patience with the default peer timeout."""


def supervisor_timeout_s(peer_timeout_s: float) -> float:
    """The supervisor's patience for the next trace chunk with this peer timeout."""
    return peer_timeout_s + SUPERVISOR_MARGIN_S


EXIT_GRACE_S = 1.0
"""After a node exits, how long the supervisor waits for its peers' errors before reporting."""

MARK_PERIOD_S = 0.5
"""While a node waits for a peer, how often it sends a progress mark (``Ack(node, tick)``:
every chunk of the ticks before it has been sent), so that in real time the supervisor fills
in the chunks lost on the way (:mod:`hil.runtime.trace_link`)."""
