"""The trace over Zenoh: nodes send their logged rows in chunks, the supervisor reassembles.

A node's :class:`ChunkWriter` buffers the ``(names, values)`` row of every tick and publishes
one :class:`~bus.messages.TraceChunk` per ``chunk_ticks`` ticks (and whenever its signal
names change), values packed as little-endian float64 — bit for bit what the trace hashes.
The supervisor's :class:`ChunkCollector` stores the chunks of every node (in a Zenoh
callback, never blocking the session) and hands back complete ticks, in tick order, as the
rows of :meth:`hil.trace.TraceRecorder.add_rows`.
"""

from __future__ import annotations

import threading
from collections import deque
from collections.abc import Callable, Sequence
from typing import Any

import msgspec

from bus.messages import Ack, TraceChunk, encode
from hil.runtime.timing import TRACE_CHUNK_TICKS
from hil.trace import Row, pack_rows

_decoder = msgspec.msgpack.Decoder(TraceChunk | Ack)


class ChunkWriter:
    """Node side: ``add`` every tick's row, ``flush`` at the end."""

    def __init__(
        self, put: Callable[[bytes], Any], node: str, chunk_ticks: int = TRACE_CHUNK_TICKS
    ) -> None:
        self._put, self.node, self.chunk_ticks = put, node, chunk_ticks
        self._names: tuple[str, ...] | None = None
        self._schema = -1
        self._sent_names = True
        self._first = 0
        self._rows: list[Sequence[float]] = []

    def add(self, tick: int, names: tuple[str, ...], values: Sequence[float]) -> None:
        if len(values) != len(names):
            raise ValueError(f"{self.node} tick {tick}: {len(values)} values, {len(names)} names")
        if names is not self._names and names != self._names:
            self.flush()
            self._names, self._schema, self._sent_names = names, self._schema + 1, False
        if not self._rows:
            self._first = tick
        self._rows.append(values)
        if len(self._rows) >= self.chunk_ticks:
            self.flush()

    def flush(self) -> None:
        if not self._rows:
            return
        width = len(self._names or ())
        values = pack_rows(self._rows, width).tobytes()
        names = None if self._sent_names else self._names
        chunk = TraceChunk(self.node, self._first, len(self._rows), self._schema, names, values)
        self._put(encode(chunk))
        self._sent_names = True
        self._rows = []


class _NodeStream:
    def __init__(self) -> None:
        self.chunks: deque[tuple[int, int, int, bytes]] = deque()  # tick, count, width, values
        self.schemas: dict[int, tuple[str, ...]] = {}
        self.names: dict[int, tuple[str, ...]] = {}  # first tick of a chunk -> its names
        self.end = 0  # ticks < end have arrived


class ChunkCollector:
    """Supervisor side: the callback ``on_sample`` and the reader ``take``."""

    def __init__(self, node_order: Sequence[str]) -> None:
        self.node_order = tuple(node_order)
        self.cv = threading.Condition()
        self.ready: set[str] = set()
        self._streams = {n: _NodeStream() for n in self.node_order}
        self.errors: list[str] = []
        self._next = 0

    def on_sample(self, sample: Any) -> None:
        """Zenoh callback of ``ack/*``: a node's readiness (Ack) or a chunk of its rows."""
        with self.cv:
            try:
                msg = _decoder.decode(sample.payload.to_bytes())
                if isinstance(msg, TraceChunk):
                    self._store(msg)
                elif msg.node in self._streams:  # (the supervisor's own acks: ignored)
                    self.ready.add(msg.node)
            except Exception as e:  # a broken chunk fails the run (the supervisor checks)
                self.errors.append(f"bad trace chunk on {sample.key_expr}: {e}")
            finally:
                self.cv.notify_all()

    def _store(self, c: TraceChunk) -> None:
        st = self._streams.get(c.node)
        if st is None:
            raise ValueError(f"unknown node {c.node!r}")
        if c.names is not None:
            st.schemas[c.schema] = c.names
        names = st.schemas.get(c.schema)
        if names is None:
            raise ValueError(f"{c.node}: chunk at tick {c.tick} of unannounced schema {c.schema}")
        if c.tick != st.end:
            raise ValueError(f"{c.node}: chunk at tick {c.tick}, expected {st.end}")
        if len(c.values) != 8 * c.count * len(names):
            raise ValueError(f"{c.node}: chunk at tick {c.tick} has {len(c.values)} bytes")
        st.chunks.append((c.tick, c.count, len(names), c.values))
        st.names[c.tick] = names
        st.end = c.tick + c.count

    def available(self) -> int:
        """Ticks ``< available()`` have arrived from every node (call with ``cv`` held)."""
        return min(st.end for st in self._streams.values())

    def take(self, upto: int) -> list[tuple[int, list[Row]]]:
        """Every complete tick from the last taken one to ``upto`` (exclusive), in order."""
        out: list[tuple[int, list[Row]]] = []
        with self.cv:
            parts = [self._slices(st, upto) for st in self._streams.values()]
        for i, k in enumerate(range(self._next, upto)):
            out.append((k, [p[i] for p in parts]))
        self._next = max(self._next, upto)
        return out

    def _slices(self, st: _NodeStream, upto: int) -> list[Row]:
        rows: list[Row] = []
        k = self._next
        while k < upto:
            tick, count, width, values = st.chunks[0]
            names = st.names[tick]
            n = 8 * width
            mv = memoryview(values)
            last = min(tick + count, upto)
            rows += [(names, mv[(j - tick) * n : (j - tick + 1) * n]) for j in range(k, last)]
            k = last
            if last == tick + count:
                st.chunks.popleft()
                del st.names[tick]
        return rows
