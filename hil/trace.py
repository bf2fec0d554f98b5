"""The run trace: every logged signal of every node, hashed in a fixed order.

Order is (tick, node in the runtime's fixed node order, signal in the node's declared order).
The hashed byte sequence is, per tick: the tick as little-endian int64; then per node, its
schema ``"\\0schema\\0" + node + "\\0" + "\\0".join(names)`` (UTF-8) whenever its names
changed (so at tick 0), and its values as little-endian float64. The same config and seed
give the same ``sha256`` in every runtime.

Rows are packed as they arrive (one ``struct`` call per node and tick: cheaper than a numpy
conversion of Python floats, and no tuples held for the collector to scan) and converted and
hashed in chunks of ticks (one numpy buffer per chunk, byte for byte the sequence above, so
chunking never changes the hash).
A row's values are a sequence of numbers (converted as ``float(v)``) or bytes (``bytes``,
``memoryview``) already packed as little-endian float64. Signal names are assumed unique
across nodes.
"""

from __future__ import annotations

import hashlib
import struct
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from itertools import chain

import numpy as np

Values = Sequence[float] | bytes | memoryview
Row = tuple[tuple[str, ...], Values]

CHUNK_TICKS = 1024


@dataclass
class _Segment:
    """The rows of one node under one list of names, from trace row ``start`` on."""

    names: tuple[str, ...]
    start: int
    blocks: list[np.ndarray] = field(default_factory=list)
    rows: int = 0
    _col: dict[str, int] | None = None

    def array(self) -> np.ndarray:
        if len(self.blocks) != 1:
            blocks = self.blocks or [np.empty((0, len(self.names)))]
            self.blocks = [np.concatenate(blocks, axis=0)]
        return self.blocks[0]

    def add(self, block: np.ndarray) -> None:
        self.blocks.append(block)
        self.rows += block.shape[0]

    def col_index(self) -> dict[str, int]:
        """Column of each name (built once)."""
        if self._col is None:
            self._col = {n: j for j, n in enumerate(self.names)}
        return self._col


_PACKED = (bytes, bytearray, memoryview)


def _packer(width: int) -> struct.Struct:
    """Packs ``width`` numbers as little-endian float64 (the trace's row bytes)."""
    return struct.Struct(f"<{width}d")


def pack_rows(rows: Sequence[Values], width: int) -> np.ndarray:
    """``rows`` as an (n, width) little-endian float64 array."""
    kinds = set(map(type, rows))
    if kinds.isdisjoint(_PACKED):
        flat = np.fromiter(chain.from_iterable(rows), dtype="<f8", count=len(rows) * width)
    elif kinds.issubset(_PACKED):
        flat = np.frombuffer(b"".join(rows), dtype="<f8")  # type: ignore[arg-type]
    else:
        flat = np.concatenate([pack_rows([r], width).ravel() for r in rows])
    return flat.reshape(len(rows), width)


def pack_row(packer: struct.Struct, values: Sequence[float]) -> bytes:
    """One row as little-endian float64 bytes: ``packer`` (``<{width}d``) for plain numbers,
    else numpy's conversion, as :func:`pack_rows` (the same bytes either way)."""
    try:
        return packer.pack(*values)
    except struct.error:  # not all plain numbers (numpy scalars, strings)
        return pack_rows([values], len(values)).tobytes()


def _width(values: Values) -> int:
    return len(values) // 8 if isinstance(values, _PACKED) else len(values)


class TraceRecorder:
    """Collects per-tick signals of the nodes, hashes them, keeps columns for metrics."""

    def __init__(
        self, node_order: Sequence[str], period_ns: int, chunk_ticks: int = CHUNK_TICKS
    ) -> None:
        self.node_order = tuple(node_order)
        self.period_ns = period_ns
        self.chunk_ticks = chunk_ticks
        self.ticks: list[int] = []
        self._hash = hashlib.sha256()
        n = len(self.node_order)
        self._schema: list[tuple[str, ...] | None] = [None] * n
        self._segments: list[list[_Segment]] = [[] for _ in range(n)]
        self._pending: list[list[Values]] = [[] for _ in range(n)]
        self._packers: list[struct.Struct] = [_packer(0)] * n  # per node, for its schema
        self._pending_ticks: list[int] = []
        self._names: dict[str, None] = {}  # every signal, in order of first appearance

    # ------------------------------------------------------------------ recording

    def add_tick(self, tick: int, records: Mapping[str, tuple[Sequence[str], Values]]) -> None:
        """``records[node] = (names, values)`` for every node of ``node_order``."""
        self.add_rows(tick, [(tuple(records[n][0]), records[n][1]) for n in self.node_order])

    def add_rows(self, tick: int, rows: Sequence[Row]) -> None:
        """One tick: ``rows[i] = (names, values)`` of node ``node_order[i]``."""
        schema, pending, packers = self._schema, self._pending, self._packers
        if len(rows) != len(schema):
            raise ValueError(f"tick {tick}: {len(rows)} rows for nodes {self.node_order}")
        for i, (names, values) in enumerate(rows):
            cur = schema[i]
            if (
                (names is not cur and names != cur)
                or cur is None
                or (len(values) if type(values) is tuple else _width(values)) != len(cur)
            ):
                for pend in pending[:i]:
                    pend.pop()
                self._add_with_schema(tick, rows)
                return
            if type(values) is tuple:
                values = pack_row(packers[i], values)
            pending[i].append(values)
        self._pending_ticks.append(tick)
        self.ticks.append(tick)
        if len(self._pending_ticks) >= self.chunk_ticks:
            self._flush()

    def _add_with_schema(self, tick: int, rows: Sequence[Row]) -> None:
        """A tick where some node's names changed: hashed on its own, schema bytes included."""
        for node, (names, values) in zip(self.node_order, rows, strict=True):
            if _width(values) != len(names):
                raise ValueError(
                    f"tick {tick}: node {node} gave {_width(values)} values for {len(names)} names"
                )
        self._flush()
        h = self._hash
        h.update(tick.to_bytes(8, "little", signed=True))
        row = len(self.ticks)
        for i, (names, values) in enumerate(rows):
            names = tuple(names)
            if self._schema[i] != names:
                self._schema[i] = names
                self._packers[i] = _packer(len(names))
                node = self.node_order[i]
                h.update(("\x00schema\x00" + node + "\x00" + "\x00".join(names)).encode())
                self._segments[i].append(_Segment(names, row))
                self._names.update(dict.fromkeys(names))
            block = pack_rows([values], len(names))
            h.update(block.tobytes())
            self._segments[i][-1].add(block)
        self.ticks.append(tick)

    def _flush(self) -> None:
        """Hash and convert the pending ticks (one buffer, the same bytes as tick by tick)."""
        ticks = self._pending_ticks
        if not ticks:
            return
        blocks = [
            pack_rows(pend, len(schema or ()))
            for pend, schema in zip(self._pending, self._schema, strict=True)
        ]
        buf = np.empty((len(ticks), 1 + sum(b.shape[1] for b in blocks)), dtype="<f8")
        buf.view("<i8")[:, 0] = ticks
        col = 1
        for segs, b in zip(self._segments, blocks, strict=True):
            buf[:, col : col + b.shape[1]] = b
            col += b.shape[1]
            segs[-1].add(b)
        self._hash.update(buf.data)  # C-contiguous: the bytes in row order
        self._pending = [[] for _ in self._pending]
        self._pending_ticks = []

    # ------------------------------------------------------------------ reading

    @property
    def sha256(self) -> str:
        self._flush()
        return self._hash.hexdigest()

    def column(self, name: str, start: int = 0, stop: int | None = None) -> np.ndarray:
        """Signal ``name`` at trace rows ``[start, stop)`` (NaN where the node did not log it)."""
        if name not in self._names:
            raise KeyError(name)
        self._flush()
        n = len(self.ticks)
        stop = n if stop is None else min(stop, n)
        out = np.full(max(stop - start, 0), np.nan)
        for segs in self._segments:
            for seg in segs:
                if name not in seg.names:
                    continue
                lo, hi = max(seg.start, start), min(seg.start + seg.rows, stop)
                if lo < hi:
                    j = seg.names.index(name)
                    out[lo - start : hi - start] = seg.array()[lo - seg.start : hi - seg.start, j]
        return out

    def columns(self, names: Sequence[str], start: int = 0, stop: int | None = None) -> np.ndarray:
        """Signals ``names`` at trace rows ``[start, stop)`` as one ``(len(names), rows)``
        array (NaN where a node did not log a signal, or for a name the trace does not have):
        :meth:`column` for many signals at once, one slice per segment."""
        self._flush()
        n = len(self.ticks)
        stop = n if stop is None else min(stop, n)
        out = np.full((len(names), max(stop - start, 0)), np.nan)
        for segs in self._segments:
            for seg in segs:
                lo, hi = max(seg.start, start), min(seg.start + seg.rows, stop)
                if lo >= hi:
                    continue
                col = seg.col_index()
                rows, cols = [], []
                for i, name in enumerate(names):
                    j = col.get(name)
                    if j is not None:
                        rows.append(i)
                        cols.append(j)
                if not rows:
                    continue
                at = seg.start  # the blocks one by one: no copy of the whole segment
                for block in seg.blocks:
                    b_lo, b_hi = max(at, lo), min(at + block.shape[0], hi)
                    if b_lo < b_hi:
                        part = block[b_lo - at : b_hi - at][:, cols]
                        out[rows, b_lo - start : b_hi - start] = part.T
                    at += block.shape[0]
        return out

    def names(self) -> list[str]:
        return list(self._names)

    def time_s(self) -> np.ndarray:
        return np.asarray(self.ticks, dtype=float) * self.period_ns * 1e-9

    def last(self, name: str, default: float = float("nan")) -> float:
        if name not in self._names or not self.ticks:
            return default
        return float(self.column(name, len(self.ticks) - 1)[0])
