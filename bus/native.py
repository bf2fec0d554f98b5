"""The native hardware module ``hw_native`` (``native/``: Rust + PyO3, built by maturin).

Import it from here (``from bus.native import hw_native``): a missing or stale build
raises :class:`bus.errors.NativeModuleError` saying how to build it, instead of an
ImportError or AttributeError deep in a run. Its types: ``native/hw_native.pyi``.
"""

from __future__ import annotations

from bus.errors import NativeModuleError

try:
    import hw_native
except ImportError as e:
    raise NativeModuleError(
        f"the native module hw_native is not installed ({e}); build it with `make setup` "
        "(or `.venv/bin/pip install ./native`)"
    ) from e

#: What this Python tree needs of the native module (a build older than these lacks them).
REQUIRED = ("BoardHostCore", "BoardParams", "pack_values", "unpack_values", "codec_messages")

_missing = [n for n in REQUIRED if not hasattr(hw_native, n)]
if _missing:
    raise NativeModuleError(
        f"the installed hw_native ({getattr(hw_native, '__file__', '?')}) is stale: it lacks "
        f"{_missing}; rebuild it with `make setup` (or `.venv/bin/pip install ./native`)"
    )

__all__ = ["REQUIRED", "hw_native"]
