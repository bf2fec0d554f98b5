"""The ``telemetry:`` section of a scenario: what goes to Rerun, and how often."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from bus.config import Frozen

TIMELINE = "sim_time"
"""The timeline of every entity of a recording: simulated time (a duration, s)."""

RerunMode = Literal["none", "save", "spawn", "serve"]
"""``none``; ``save`` (an ``.rrd`` file, headless/CI); ``spawn`` (a native viewer);
``serve`` (a gRPC server and the web viewer, for docker or a remote browser)."""


class TelemetryConfig(Frozen):
    """What a Rerun recording of a run holds, in simulated time.

    * ``rate_3d_hz``: 3D frames (link poses, ghost, CoM/CoP/forces) per simulated second; a
      frame is the first tick at or after each ``1 / rate_3d_hz`` boundary, so the count over
      ``n`` ticks is ``floor((n - 1) · rate / control_hz) + 1``.
    * ``plot_hz``: the same for the time series; ``None`` logs every tick.
    * ``ghost``: whose base estimate places the translucent ghost (with the measured joint
      angles): the staged estimator or the kinematic one.
    * ``grpc_port`` / ``web_port``: ``serve``'s ports (a taken one: a free port is used
      instead, and printed); ``spawn`` starts or reuses the viewer on ``grpc_port``.
    """

    rate_3d_hz: float = Field(60.0, gt=0)
    plot_hz: float | None = Field(None, gt=0)
    ghost: Literal["staged", "kinematic"] = "staged"
    grpc_port: int = Field(9876, ge=1, le=65535)
    web_port: int = Field(9090, ge=1, le=65535)
