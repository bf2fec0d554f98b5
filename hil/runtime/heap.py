"""The interpreter's heap during a run's tick loop."""

from __future__ import annotations

import gc
from collections.abc import Iterator
from contextlib import contextmanager


@contextmanager
def frozen_heap() -> Iterator[None]:
    """Collect once, then keep every object of set-up (models, configs, buffers) out of the
    cyclic collector's scans for the loop (:func:`gc.freeze`): otherwise a full collection
    of set-up's heap lands in whichever tick it falls (docs/design-notes.md). Unfrozen
    afterwards. Never changes a result."""
    gc.collect()
    gc.freeze()
    try:
        yield
    finally:
        gc.unfreeze()
