"""The run trace: every logged signal of every node, hashed in a fixed order.

Order is (tick, node in the runtime's fixed node order, signal in the node's declared order).
A node's signal names are hashed whenever they change (its schema), its values every tick
as little-endian float64. The same config and seed give the same ``sha256`` in every runtime.
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping, Sequence

import numpy as np


class TraceRecorder:
    """Collects per-tick signals of the nodes, hashes them, keeps columns for metrics."""

    def __init__(self, node_order: Sequence[str], period_ns: int) -> None:
        self.node_order = tuple(node_order)
        self.period_ns = period_ns
        self._hash = hashlib.sha256()
        self._schema: dict[str, tuple[str, ...]] = {}
        self._columns: dict[str, list[float]] = {}
        self.ticks: list[int] = []

    def add_tick(self, tick: int, records: Mapping[str, tuple[Sequence[str], Sequence[float]]]):
        """``records[node] = (names, values)`` for every node of ``node_order``."""
        h = self._hash
        h.update(tick.to_bytes(8, "little", signed=True))
        for node in self.node_order:
            names, values = records[node]
            names = tuple(names)
            if self._schema.get(node) != names:
                self._schema[node] = names
                h.update(("\x00schema\x00" + node + "\x00" + "\x00".join(names)).encode())
            h.update(np.asarray(values, dtype="<f8").tobytes())
            for n, v in zip(names, values, strict=True):
                col = self._columns.get(n)
                if col is None:
                    col = self._columns[n] = [float("nan")] * len(self.ticks)
                col.append(float(v))
        self.ticks.append(tick)
        for col in self._columns.values():
            if len(col) < len(self.ticks):
                col.append(float("nan"))

    @property
    def sha256(self) -> str:
        return self._hash.hexdigest()

    def column(self, name: str) -> np.ndarray:
        return np.asarray(self._columns[name], dtype=float)

    def names(self) -> list[str]:
        return list(self._columns)

    def time_s(self) -> np.ndarray:
        return np.asarray(self.ticks, dtype=float) * self.period_ns * 1e-9

    def last(self, name: str, default: float = float("nan")) -> float:
        col = self._columns.get(name)
        return col[-1] if col else default
