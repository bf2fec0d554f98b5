"""Telemetry to Rerun: the robot in 3D, what the controller works with, the time series that
explain it, events and a blueprint, from the trace rows a run records (see
:mod:`hil.telemetry.sink`). Rerun itself is imported only when a sink records."""

from hil.telemetry.config import RerunMode, TelemetryConfig
from hil.telemetry.layout import (
    BODY_SIGNALS,
    ScalarLayout,
    entity_path,
    limbs_of,
    select_signals,
    telemetry_selection,
)
from hil.telemetry.sink import (
    RerunSink,
    read_scalar_series,
    serve_until_interrupted,
    stop_serving,
    web_viewer_url,
)

__all__ = [
    "BODY_SIGNALS",
    "RerunMode",
    "RerunSink",
    "ScalarLayout",
    "TelemetryConfig",
    "entity_path",
    "limbs_of",
    "read_scalar_series",
    "select_signals",
    "serve_until_interrupted",
    "stop_serving",
    "telemetry_selection",
    "web_viewer_url",
]
