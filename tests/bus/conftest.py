"""Fixtures shared by the bus tests."""

from __future__ import annotations

import uuid
from collections.abc import Iterator

import pytest

from bus.can.memory import MemoryCanBus


@pytest.fixture
def memory_pair() -> Iterator[tuple[MemoryCanBus, MemoryCanBus]]:
    """Two ``memory`` buses on a fresh channel (shut down afterwards)."""
    channel = uuid.uuid4().hex
    a, b = MemoryCanBus(channel), MemoryCanBus(channel)
    yield a, b
    a.shutdown()
    b.shutdown()
