"""The run loop's heap: set-up frozen out of the collector's scans, unfrozen afterwards."""

from __future__ import annotations

import gc

import pytest

from hil.runtime.heap import frozen_heap


def test_frozen_heap_freezes_set_up_and_unfreezes_even_on_error() -> None:
    setup = [object() for _ in range(100)]  # noqa: F841 - alive across the block
    assert gc.get_freeze_count() == 0
    with frozen_heap():
        assert gc.get_freeze_count() > 0
    assert gc.get_freeze_count() == 0
    with pytest.raises(RuntimeError), frozen_heap():
        raise RuntimeError("a failing run")
    assert gc.get_freeze_count() == 0
