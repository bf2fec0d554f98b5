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
from hil.telemetry.reader import (
    blueprint_views,
    read_blueprint,
    read_recording,
    read_scalar_series,
)
from hil.telemetry.sink import (
    RerunSink,
    serve_until_interrupted,
    serving_urls,
    stop_serving,
    web_viewer_url,
)

__all__ = [
    "BODY_SIGNALS",
    "RerunMode",
    "RerunSink",
    "ScalarLayout",
    "TelemetryConfig",
    "blueprint_views",
    "entity_path",
    "limbs_of",
    "read_blueprint",
    "read_recording",
    "read_scalar_series",
    "select_signals",
    "serve_until_interrupted",
    "serving_urls",
    "stop_serving",
    "telemetry_selection",
    "web_viewer_url",
]
