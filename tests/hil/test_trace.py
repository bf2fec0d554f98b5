"""The trace hash is over one fixed byte sequence, however rows are given or chunked."""

from __future__ import annotations

import hashlib
import math
import threading
import time

import numpy as np
import pytest

from bus.messages import Ack, TraceChunk, encode
from hil.runtime.trace_link import BackgroundSender, ChunkCollector, ChunkWriter
from hil.trace import TraceRecorder

NODES = ("plant", "boards/rig", "pc")


def _ticks(n: int = 700) -> list[list[tuple[tuple[str, ...], tuple[float, ...]]]]:
    """Rows of three nodes; the pc's names change at tick 300 (a new signal appears)."""
    rng = np.random.default_rng(5)
    out = []
    for k in range(n):
        pc_names = ("pc/a", "pc/b") if k < 300 else ("pc/a", "pc/b", "pc/c")
        vals = rng.normal(size=2 + len(pc_names)).tolist()
        if k % 50 == 0:
            vals[0] = math.nan
        out.append([
            (("plant/x",), (vals[0],)),
            (("boards/y",), (int(k),)),  # an int: hashed as float(k)
            (pc_names, tuple(vals[2:])),
        ])  # fmt: skip
    return out


def _reference_sha(ticks) -> str:  # type: ignore[no-untyped-def]
    """The documented byte sequence, tick by tick (what the trace must hash)."""
    h, schema = hashlib.sha256(), {}
    for k, rows in enumerate(ticks):
        h.update(k.to_bytes(8, "little", signed=True))
        for node, (names, values) in zip(NODES, rows, strict=True):
            if schema.get(node) != names:
                schema[node] = names
                h.update(("\x00schema\x00" + node + "\x00" + "\x00".join(names)).encode())
            h.update(np.asarray([float(v) for v in values], dtype="<f8").tobytes())
    return h.hexdigest()


@pytest.mark.parametrize("chunk", [1, 7, 1024])
def test_chunked_hash_is_the_tick_by_tick_hash(chunk: int) -> None:
    ticks = _ticks()
    tr = TraceRecorder(NODES, 1_000_000, chunk_ticks=chunk)
    for k, rows in enumerate(ticks):
        tr.add_rows(k, rows)
    assert tr.sha256 == _reference_sha(ticks)
    assert tr.sha256 == _reference_sha(ticks)  # reading does not change it


def test_bytes_rows_and_the_mapping_api_hash_the_same() -> None:
    ticks = _ticks(120)
    a, b = TraceRecorder(NODES, 1), TraceRecorder(NODES, 1)
    for k, rows in enumerate(ticks):
        a.add_tick(k, {n: r for n, r in zip(NODES, rows, strict=True)})
        b.add_rows(k, [(n, np.asarray(v, dtype="<f8").tobytes()) for n, v in rows])
    assert a.sha256 == b.sha256 == _reference_sha(ticks)


def test_columns_names_and_last() -> None:
    ticks = _ticks(400)
    tr = TraceRecorder(NODES, 2_000_000, chunk_ticks=64)
    for k, rows in enumerate(ticks):
        tr.add_rows(k, rows)
    assert tr.names() == ["plant/x", "boards/y", "pc/a", "pc/b", "pc/c"]
    c = tr.column("pc/c")
    assert np.isnan(c[:300]).all() and not np.isnan(c[300:]).any()
    np.testing.assert_array_equal(tr.column("boards/y"), np.arange(400.0))
    np.testing.assert_array_equal(tr.column("boards/y", 10, 13), [10.0, 11.0, 12.0])
    assert tr.last("pc/b") == ticks[-1][2][1][1]
    assert math.isnan(tr.last("nope"))
    np.testing.assert_allclose(tr.time_s()[:3], [0.0, 0.002, 0.004])
    with pytest.raises(KeyError):
        tr.column("nope")


def test_wrong_number_of_values_is_refused_before_hashing() -> None:
    tr = TraceRecorder(NODES, 1)
    good = _ticks(1)[0]
    tr.add_rows(0, good)
    before = tr.sha256
    bad = [good[0], (("boards/y",), (1.0, 2.0)), good[2]]
    with pytest.raises(ValueError, match="boards/rig gave 2 values for 1 names"):
        tr.add_rows(1, bad)
    assert tr.sha256 == before and len(tr.ticks) == 1


class _Sample:
    def __init__(self, key: str, payload: bytes) -> None:
        self.key_expr, self._p = key, payload

    @property
    def payload(self):  # type: ignore[no-untyped-def]
        return self

    def to_bytes(self) -> bytes:
        return self._p


def test_chunks_over_the_wire_give_the_same_trace() -> None:
    """Node-side ChunkWriters → supervisor-side ChunkCollector → the same hash and columns."""
    ticks = _ticks()
    col = ChunkCollector(NODES)
    writers = [
        ChunkWriter(lambda b, n=n: col.on_sample(_Sample(f"ack/{n}", b)), n, chunk_ticks=64)
        for n in NODES
    ]
    for n in NODES:
        col.on_sample(_Sample(f"ack/{n}", encode(Ack(n, -1))))
    col.on_sample(_Sample("ack/supervisor", encode(Ack("supervisor", 5))))  # ignored
    assert col.ready == set(NODES)
    tr = TraceRecorder(NODES, 1)
    for k, rows in enumerate(ticks):
        for w, (names, values) in zip(writers, rows, strict=True):
            w.add(k, names, values)
        if k % 97 == 0:
            for tick, r in col.take(col.available()):
                tr.add_rows(tick, r)
    for w in writers:
        w.flush()
    for tick, r in col.take(col.available()):
        tr.add_rows(tick, r)
    assert not col.errors
    assert len(tr.ticks) == len(ticks)
    assert tr.sha256 == _reference_sha(ticks)


def test_chunks_through_a_background_sender_give_the_same_trace() -> None:
    """The node processes' way: every writer of a process puts through one sender thread
    (marks between the chunks), with a slow, blocking put; the rows that ``struct`` cannot
    pack (strings) are converted as ``pack_rows`` does."""
    ticks = _ticks(300)
    col = ChunkCollector(NODES)
    order: list[bytes] = []

    def slow_put(payload: bytes, n: str) -> None:
        time.sleep(0.0005)  # a put that blocks while Zenoh's sending thread is busy
        order.append(payload)
        col.on_sample(_Sample(f"ack/{n}", payload))

    senders = {n: BackgroundSender(lambda b, n=n: slow_put(b, n), max_pending=4) for n in NODES}
    writers = [ChunkWriter(senders[n].put, n, chunk_ticks=16) for n in NODES]
    for n in NODES:
        senders[n].put(encode(Ack(n, -1)))
    for k, rows in enumerate(ticks):
        for w, (names, values) in zip(writers, rows, strict=True):
            if w.node == "boards/rig" and k % 3 == 0:
                values = tuple(str(v) for v in values)  # numbers as strings: the fallback
            w.add(k, names, values)
        if k % 40 == 0:
            senders["pc"].put(encode(Ack("pc", writers[2].sent)))  # a progress mark
    for w in writers:
        w.flush()
    for s in senders.values():
        s.close(10.0)
    tr = TraceRecorder(NODES, 1)
    for tick, r in col.take(col.available()):
        tr.add_rows(tick, r)
    assert not col.errors and len(tr.ticks) == len(ticks)
    assert tr.sha256 == _reference_sha(ticks)


def test_a_background_sender_reports_a_failed_put() -> None:
    def fail(payload: bytes) -> None:
        raise ConnectionError("session closed")

    s = BackgroundSender(fail, max_pending=1)
    s.put(b"x")
    with pytest.raises(ConnectionError, match="session closed"):
        for _ in range(100):  # the next put (or close) raises what the thread met
            s.put(b"y")
            time.sleep(0.01)
    with pytest.raises(ConnectionError):
        s.close(1.0)


def test_closing_a_sender_whose_put_hangs_gives_up() -> None:
    """A put that never returns (a cut link) must not hang the node at its end."""
    release = threading.Event()
    s = BackgroundSender(lambda payload: release.wait(), max_pending=1)
    s.put(b"stuck")  # taken by the thread, which hangs in it
    time.sleep(0.05)
    s.put(b"queued")  # fills the queue
    t0 = time.monotonic()
    s.close(0.2)
    assert time.monotonic() - t0 < 1.0
    release.set()


def test_a_chunk_out_of_order_is_an_error_not_a_wrong_trace() -> None:
    col = ChunkCollector(NODES)
    chunk = TraceChunk("pc", 5, 1, 0, ("pc/a",), np.zeros(1).tobytes())
    col.on_sample(_Sample("ack/pc", encode(chunk)))
    assert col.errors and "expected 0" in col.errors[0]


def test_rows_struct_cannot_pack_are_converted_the_same() -> None:
    """A row ``struct`` cannot pack (here numbers given as strings) falls back to numpy's
    conversion: the same bytes, the same hash, the same columns."""
    ticks = _ticks(60)
    odd = [
        [(n, tuple(str(v) for v in vals) if i == 1 else vals) for i, (n, vals) in enumerate(rows)]
        for rows in ticks
    ]
    a, b = TraceRecorder(NODES, 1, chunk_ticks=16), TraceRecorder(NODES, 1, chunk_ticks=16)
    for k in range(60):
        a.add_rows(k, ticks[k])
        b.add_rows(k, odd[k])
    assert a.sha256 == b.sha256 == _reference_sha(ticks)
    assert np.array_equal(a.column("boards/y"), b.column("boards/y"))
