"""The native hardware module ``hw_native`` (``native/``: Rust + PyO3, built by maturin during
``make setup``): the one place that loads it and says what to do when it is missing or stale.

``from bus.native import hw_native`` gives the module, or raises
:class:`bus.errors.NativeModuleError` (a :class:`~bus.errors.HilError`) saying how to build
it, instead of an ImportError or AttributeError deep in a run; a build that lacks a class
this tree uses (built from older sources) is refused the same way. A module that imports
names from ``hw_native`` directly (so that mypy checks the calls against
``native/hw_native.pyi``) turns its ImportError into the same error::

    try:
        from hw_native import EndpointCore
    except ImportError as e:
        raise missing_native("EndpointCore", e) from e
"""

from __future__ import annotations

import sys

from bus.errors import NativeModuleError

REQUIRED = (
    # board firmware and codecs (boards.host, bus codecs)
    "BoardHostCore",
    "BoardParams",
    "pack_values",
    "unpack_values",
    "codec_messages",
    # CAN wire model and endpoint core (bus.can.endpoint)
    "WireModel",
    "LinkDraws",
    "EndpointCore",
    # actuators and sensors (plant.native)
    "ActuatorArrayCore",
    "JointSensorCore",
    "FtSensorCore",
)
"""What this Python tree needs of the native module (a build older than these lacks some)."""

_HOW = (
    "run `make setup` (it builds native/ with maturin; after editing native/src, `make setup` "
    "or `.venv/bin/pip install ./native` rebuilds it)"
)


def missing_native(name: str, cause: ImportError | None = None) -> NativeModuleError:
    """The error for ``hw_native`` or its ``name`` being unavailable (``cause``: the failure)."""
    try:
        import hw_native  # noqa: F401
    except ImportError:
        what = f"the native module hw_native is not installed in this Python ({sys.executable})"
    else:
        what = f"the installed native module hw_native has no {name} (built from older sources)"
    return NativeModuleError(f"{what}: {_HOW}" + (f" [{cause}]" if cause else ""))


try:
    import hw_native
except ImportError as e:
    raise missing_native("hw_native", e) from e

_missing = [n for n in REQUIRED if not hasattr(hw_native, n)]
if _missing:
    raise missing_native(", ".join(_missing))

__all__ = ["REQUIRED", "hw_native", "missing_native"]
