"""The trace over Zenoh: nodes send their logged rows in chunks, the supervisor reassembles.

A node's :class:`ChunkWriter` buffers the ``(names, values)`` row of every tick and publishes
one :class:`~bus.messages.TraceChunk` per ``chunk_ticks`` ticks (and whenever its signal
names change), values packed as little-endian float64 — bit for bit what the trace hashes.
The supervisor's :class:`ChunkCollector` stores the chunks of every node (in a Zenoh
callback, never blocking the session) and hands back complete ticks, in tick order, as the
rows of :meth:`hil.trace.TraceRecorder.add_rows`.

A chunk lost on the way (a Zenoh session that lost its router or its link drops what is
published meanwhile) is an error in lockstep (the trace must be complete). In real time the
collector is made with ``fill_gaps``: the ticks of the missing chunks become rows of NaN
(as a tick a node skipped), counted per node in ``lost`` and announced to ``on_gap``.
"""

from __future__ import annotations

import queue
import struct
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence
from typing import Any

import msgspec
import numpy as np

from bus.messages import Ack, NodeFailed, TraceChunk, encode
from hil.runtime.timing import TRACE_CHUNK_TICKS
from hil.trace import Row, pack_row

_decoder = msgspec.msgpack.Decoder(TraceChunk | Ack | NodeFailed)


class ChunkWriter:
    """Node side: ``add`` every tick's row, ``flush`` at the end.

    Each row is packed as it comes (:func:`~hil.trace.pack_row`), so that the tick that
    completes a chunk only joins bytes (docs/design-notes.md)."""

    def __init__(
        self, put: Callable[[bytes], Any], node: str, chunk_ticks: int = TRACE_CHUNK_TICKS
    ) -> None:
        self._put, self.node, self.chunk_ticks = put, node, chunk_ticks
        self._names: tuple[str, ...] | None = None
        self._packer = struct.Struct("<")
        self._schema = -1
        self._sent_names = True
        self._first = 0
        self._rows: list[bytes] = []

    def add(self, tick: int, names: tuple[str, ...], values: Sequence[float]) -> None:
        if len(values) != len(names):
            raise ValueError(f"{self.node} tick {tick}: {len(values)} values, {len(names)} names")
        if names is not self._names and names != self._names:
            self.flush()
            self._names, self._schema, self._sent_names = names, self._schema + 1, False
            self._packer = struct.Struct(f"<{len(names)}d")
        if not self._rows:
            self._first = tick
        self._rows.append(pack_row(self._packer, values))
        if len(self._rows) >= self.chunk_ticks:
            self.flush()

    def flush(self) -> None:
        if not self._rows:
            return
        names = None if self._sent_names else self._names
        chunk = TraceChunk(
            self.node, self._first, len(self._rows), self._schema, names, b"".join(self._rows)
        )
        self._put(encode(chunk))
        self._sent_names = True
        self._first += len(self._rows)
        self._rows = []

    @property
    def sent(self) -> int:
        """Every tick ``< sent`` has left in a chunk (what a progress mark may claim)."""
        return self._first


class BackgroundSender:
    """``put`` from a thread of its own, in order: a Zenoh put blocks while Zenoh's sending
    thread is busy (milliseconds for a trace chunk on a loaded machine: docs/design-notes.md),
    and a node's tick loop must not wait for its trace. Zenoh releases the GIL meanwhile.

    :meth:`put` queues (it blocks only while ``max_pending`` payloads wait: nothing is
    dropped); :meth:`close` sends what is queued, then stops, and raises what a put raised."""

    def __init__(self, put: Callable[[bytes], Any], max_pending: int = 256) -> None:
        self._send = put
        self._queue: queue.Queue[bytes | None] = queue.Queue(max_pending)
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, name="trace sender", daemon=True)
        self._thread.start()

    def put(self, payload: bytes) -> None:
        while True:
            if self._error is not None:
                raise self._error
            try:
                self._queue.put(payload, timeout=0.1)
                return
            except queue.Full:  # the sender is behind (or stopped: the check above)
                continue

    def put_now(self, payload: bytes) -> None:
        """Put in the caller's thread, ahead of anything still queued (a failing node's last
        word: the queue may be stuck behind a put to a lost link)."""
        self._send(payload)

    def _run(self) -> None:
        while (payload := self._queue.get()) is not None:
            try:
                self._send(payload)
            except BaseException as e:  # the owner learns it at its next put or close
                self._error = e
                return

    def close(self, timeout_s: float | None = None) -> None:
        """Send what is queued, then stop; gives up after ``timeout_s`` (twice at most: to
        queue the stop, then to join) when a put hangs (a cut link)."""
        if self._thread.is_alive():
            try:
                self._queue.put(None, timeout=timeout_s)
            except queue.Full:
                pass  # the sender hangs in a put with the queue full: leave it
            else:
                self._thread.join(timeout_s)
        if self._error is not None:
            raise self._error


def _names(error: str, node: str) -> bool:
    """Whether an error message names trace node ``node`` (``boards/rig`` or its CAN
    sender name ``boards.rig``, quoted or not)."""
    alt = node.replace("/", ".")
    return any(
        f"{q}{n}{q}" in error or f"from {n} " in error or f"from {n}:" in error
        for n in (node, alt)
        for q in ("'",)
    )


class _NodeStream:
    def __init__(self) -> None:
        self.chunks: deque[tuple[int, int, int, bytes]] = deque()  # tick, count, width, values
        self.schemas: dict[int, tuple[str, ...]] = {}
        self.names: dict[int, tuple[str, ...]] = {}  # first tick of a chunk -> its names
        self.end = 0  # ticks < end have arrived


class ChunkCollector:
    """Supervisor side: the callback ``on_sample`` and the reader ``take``."""

    def __init__(
        self,
        node_order: Sequence[str],
        *,
        fill_gaps: bool = False,
        on_gap: Callable[[str, int, int], None] | None = None,
    ) -> None:
        """``fill_gaps``: ticks of lost chunks become NaN rows (real time; see the module
        doc); ``on_gap(node, first tick, ticks)`` is told of each, in the Zenoh callback."""
        self.node_order = tuple(node_order)
        self.cv = threading.Condition()
        self.ready: set[str] = set()
        self._streams = {n: _NodeStream() for n in self.node_order}
        self.errors: list[str] = []
        self._next = 0
        self.fill_gaps = fill_gaps
        self.on_gap = on_gap
        self.lost: dict[str, int] = {}  # node -> trace ticks lost on the way (NaN rows)
        self.failed: dict[str, NodeFailed] = {}  # node -> its last word (NodeFailed)
        self.heard: dict[str, float] = {}  # node -> monotonic time of its last chunk

    def on_sample(self, sample: Any) -> None:
        """Zenoh callback of ``ack/*``: a node's readiness (Ack) or a chunk of its rows."""
        with self.cv:
            try:
                msg = _decoder.decode(sample.payload.to_bytes())
                if isinstance(msg, TraceChunk):
                    self._store(msg)
                elif isinstance(msg, NodeFailed):
                    self.failed.setdefault(msg.node, msg)
                elif msg.node in self._streams:  # (the supervisor's own acks: ignored)
                    if msg.tick < 0:
                        self.ready.add(msg.node)
                    else:
                        self._mark(msg.node, msg.tick)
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
        if len(c.values) != 8 * c.count * len(names):
            raise ValueError(f"{c.node}: chunk at tick {c.tick} has {len(c.values)} bytes")
        if c.tick > st.end and self.fill_gaps:
            gap = c.tick - st.end
            nan = np.full(gap * len(names), np.nan, dtype="<f8").tobytes()
            st.chunks.append((st.end, gap, len(names), nan))
            st.names[st.end] = names
            self.lost[c.node] = self.lost.get(c.node, 0) + gap
            if self.on_gap is not None:
                self.on_gap(c.node, st.end, gap)
            st.end = c.tick
        if c.tick != st.end:
            raise ValueError(f"{c.node}: chunk at tick {c.tick}, expected {st.end}")
        st.chunks.append((c.tick, c.count, len(names), c.values))
        st.names[c.tick] = names
        st.end = c.tick + c.count
        self.heard[c.node] = time.monotonic()

    def _mark(self, node: str, tick: int) -> None:
        """``node`` has sent every chunk of the ticks ``< tick`` (a progress mark, sent on
        the same key after them: what has not arrived by then was lost on the way). Real
        time: the missing ticks become NaN rows, counted; lockstep: marks are ignored."""
        st = self._streams[node]
        if not self.fill_gaps or tick <= st.end or not st.schemas:
            return
        names = st.schemas[max(st.schemas)]
        gap = tick - st.end
        st.chunks.append((st.end, gap, len(names), np.full(gap * len(names), np.nan).tobytes()))
        st.names[st.end] = names
        self.lost[node] = self.lost.get(node, 0) + gap
        if self.on_gap is not None:
            self.on_gap(node, st.end, gap)
        st.end = tick
        self.heard[node] = time.monotonic()

    def silent(self, since: float, timeout_s: float) -> list[str]:
        """The nodes whose last chunk (or ``since``, the start, before the first) is older
        than ``timeout_s`` while another node's is not (call with ``cv`` held): in real time
        the others go on without them."""
        now = time.monotonic()
        age = {n: now - self.heard.get(n, since) for n in self.node_order}
        if all(a > timeout_s for a in age.values()):
            return []
        return [n for n, a in age.items() if a > timeout_s]

    def failure_report(self) -> str:
        """The nodes that said they failed (:class:`~bus.messages.NodeFailed`), and the silent
        ones: those that neither failed nor finished, which the failed ones waited for
        (empty: none said so)."""
        if not self.failed:
            return ""
        lines = [f"node '{n}' failed at tick {f.tick}: {f.error}" for n, f in self.failed.items()]
        silent = [n for n in self.node_order if n not in self.failed]
        named = [n for n in silent if any(_names(f.error, n) for f in self.failed.values())]
        if named:
            lines.insert(0, f"silent: {', '.join(named)} (named by the nodes that waited for it)")
        elif not silent:
            lines.insert(
                0,
                "every node timed out waiting for another: a message was lost on the way "
                "(the router restarted, or a link was cut, for longer than Zenoh could hide)",
            )
        return "\n".join(lines)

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
