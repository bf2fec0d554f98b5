"""The native extension ``hw_native`` (``native/``: Rust + PyO3, built by maturin during
``make setup``): the one place that says what to do when it is missing or stale.

A module that needs a native class imports it directly (so that mypy checks the calls
against ``native/hw_native.pyi``) and turns the ImportError into this module's error::

    try:
        from hw_native import EndpointCore
    except ImportError as e:
        raise missing_native("EndpointCore", e) from e
"""

from __future__ import annotations

import sys

from bus.errors import NativeModuleError


def missing_native(name: str, cause: ImportError) -> NativeModuleError:
    """The error for ``from hw_native import name`` having failed with ``cause``."""
    try:
        import hw_native  # noqa: F401
    except ImportError:
        what = f"the native module hw_native is not installed in this Python ({sys.executable})"
    else:
        what = f"the installed native module hw_native has no {name} (built from older sources)"
    return NativeModuleError(
        f"{what}: run `make setup` (it builds native/ with maturin; after editing native/src, "
        f"`make setup` or `.venv/bin/pip install ./native` rebuilds it) [{cause}]"
    )
