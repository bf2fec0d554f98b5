"""Errors the plant raises on purpose (all under ``bus.errors.HilError``)."""

from __future__ import annotations

from bus.errors import HilError


class PlantInputError(HilError, ValueError):
    """A step's inputs are unusable: wrong number of voltages, a time that is not the next tick,
    or a step before ``reset``. The message says what was expected."""


class NativeModuleError(HilError, ImportError):
    """The native extension ``hw_native`` (``native/``, Rust) is missing or was built from other
    sources than this tree's: the message says to run ``make setup``."""
