"""The receive side of a ``hil_zenoh`` bus: batches in, frames queued, batch seqs tracked.

Two ways to be fed by other processes, same results:

* callback (default): Zenoh's callback thread decodes each sample as it arrives and rings
  a bell (a ``queue.SimpleQueue``) only when a reader waits: the reader wakes holding
  nothing but the GIL (a ``threading.Condition`` made it wait for its lock as well);
* polled: samples wait in a FIFO (:class:`bus.zenoh.poll.PolledSubscriber`) and whoever
  reads the bus — ``recv``, ``drain``, ``wait_until`` — decodes them in its own thread: no
  receive thread, no GIL hand-over per sample (the multi-process runtime's choice).

Buses of one session (one process) reach each other without Zenoh: a batch is published
to other sessions only (``Locality.REMOTE``) and handed by :meth:`BatchReceiver.fan_out`
to this session's other receivers of the key, in the sender's thread, so a bus never gets
its own samples back and wakes no thread for them.

Frames are decoded as raw records ``(timestamp s, id, data, fd)`` where they are plain
11-bit data frames (:func:`bus.can.wire.decode_batch_raw`), else as :class:`can.Message`;
:meth:`BatchReceiver.drain_raw` hands them on as they are (the raw path of
:class:`bus.can.endpoint.CanEndpoint`), ``pop`` and ``drain`` turn records into messages.

Timestamps: with ``stamp_rx`` every frame of a batch is stamped with its reception time,
``time.time()`` when the batch is decoded (in the callback as it arrives, or in the
sender's thread for a bus of the same process; polled, when the reader takes it); else it
keeps its sender's timestamp (simulated time).

Queue bound: with ``max_queue`` the oldest frames are dropped and counted in
``rx_overflow`` — nothing is dropped silently.
"""

from __future__ import annotations

import contextlib
import queue
import threading
import time
from collections import deque
from collections.abc import Callable
from typing import Any

import can
import zenoh

from bus.can.message import RawFrame
from bus.can.wire import decode_batch_raw, record_message
from bus.errors import ProtocolError
from bus.zenoh.poll import PolledSubscriber

_local_lock = threading.Lock()
_local: dict[tuple[int, str], tuple[BatchReceiver, ...]] = {}  # (id(session), key) -> receivers


class BatchReceiver:
    """Frames of the other nodes on ``key``, for the bus of ``node``."""

    def __init__(
        self,
        session: Any,
        key: str,
        node: str,
        channel: Any,
        *,
        polled: bool = False,
        max_queue: int | None = None,
        stamp_rx: bool = False,
    ) -> None:
        self.node, self.channel, self.max_queue = node, channel, max_queue
        self.stamp_rx = stamp_rx
        self.lock = threading.Lock()  # guards the queue's contents, seqs and counters
        self.rx: deque[can.Message | RawFrame] = deque()
        self.last_batch_seq: dict[str, int] = {}
        self.frames_received = 0
        self.batches_received = 0
        self.rx_overflow = 0
        self.batch_gaps = 0
        self.malformed_batches = 0
        self._bell: queue.SimpleQueue[None] = queue.SimpleQueue()
        self._sleepers = 0  # readers waiting for the bell (changed with ``lock`` held)
        self._closed = False
        self._poll = PolledSubscriber(session, key) if polled else None
        self._sub = (
            None
            if polled
            else session.declare_subscriber(
                key,
                self._on_sample,
                allowed_origin=zenoh.Locality.REMOTE,
            )
        )
        self._local_key = (id(session), key)
        with _local_lock:
            _local[self._local_key] = (*_local.get(self._local_key, ()), self)

    # ------------------------------------------------------------------ feeding

    def _on_sample(self, sample: Any) -> None:
        self.on_payload(sample.payload.to_bytes())

    def on_payload(self, payload: bytes) -> None:
        if not payload:  # a reader's wake-up (bus.zenoh.poll), not a batch
            return
        try:
            rx_time = time.time() if self.stamp_rx else None
            sender, seq, msgs = decode_batch_raw(payload, self.channel, rx_time)
        except ProtocolError:
            with self.lock:
                self.malformed_batches += 1
            return
        if sender == self.node:  # never from this bus (see the module doc): a namesake's
            return
        with self.lock:
            last = self.last_batch_seq.get(sender)
            if last is not None and seq > last + 1:
                self.batch_gaps += seq - last - 1
            self.last_batch_seq[sender] = seq
            self.batches_received += 1
            self._push(msgs)
        self._ring()

    def deliver(self, frames: list[can.Message | RawFrame]) -> None:
        """Queue frames that did not come as a batch (a bus's own, looped back)."""
        with self.lock:
            self._push(frames)
        self._ring()

    def fan_out(self, payload: bytes) -> None:
        """Hand a batch this bus published to the other receivers of its key in this
        session (Zenoh delivers it to other sessions only)."""
        peers = _local.get(self._local_key, ())
        if len(peers) < 2:
            return
        for r in peers:
            if r is not self:
                r.on_payload(payload)
                if r._poll is not None:
                    r._poll.wake()  # a polled reader may block in Zenoh's recv

    def _push(self, msgs: list[can.Message | RawFrame]) -> None:
        self.rx.extend(msgs)
        self.frames_received += len(msgs)
        if self.max_queue is not None:
            while len(self.rx) > self.max_queue:
                self.rx.popleft()
                self.rx_overflow += 1

    def _ring(self) -> None:
        if self._sleepers:
            for _ in range(self._sleepers):  # a stale ring only makes a reader look again
                self._bell.put(None)

    def pump(self, timeout_s: float | None = 0.0) -> None:
        """Polled mode: decode what has arrived; wait up to ``timeout_s`` for a first sample."""
        poll = self._poll
        if poll is None:
            return
        with poll.lock:
            s = poll.try_recv()
            if s is None and timeout_s != 0.0:
                s = poll.recv(timeout_s, wakeable=True)
            while s is not None:
                self.on_payload(s.payload.to_bytes())
                s = poll.try_recv()

    # ------------------------------------------------------------------ reading

    def wait_until(self, done: Callable[[], bool], timeout_s: float | None) -> bool:
        """Block until ``done()`` (evaluated with ``lock`` held) or :meth:`close`; False
        on timeout or when closed."""
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        while True:
            self.pump(0.0)
            with self.lock:
                if done():
                    return True
                left = None if deadline is None else deadline - time.monotonic()
                if self._closed or (left is not None and left <= 0):
                    return False
                if self._poll is None:
                    self._sleepers += 1
            if self._poll is not None:
                self.pump(left)
                continue
            try:
                self._bell.get(timeout=left)
            except queue.Empty:
                pass
            finally:
                with self.lock:
                    self._sleepers -= 1

    def pop(self, timeout_s: float | None, shut: Callable[[], bool]) -> can.Message | None:
        """The next frame; None after ``timeout_s`` or when ``shut()``."""
        rx = self.rx
        if not rx:
            if timeout_s is not None and timeout_s <= 0:
                self.pump(0.0)
            elif self._poll is None:
                self._wait_for_frame(timeout_s, shut)
            else:
                self.wait_until(lambda: bool(rx) or shut(), timeout_s)
            if not rx:
                return None
        return self._message(rx.popleft())

    def _wait_for_frame(self, timeout_s: float | None, shut: Callable[[], bool]) -> None:
        """Callback mode: :meth:`wait_until` a frame is queued, inlined (the hot path of a
        python-can reader)."""
        rx, lock, bell = self.rx, self.lock, self._bell
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        left = timeout_s
        while True:
            with lock:
                if rx or self._closed or shut():
                    return
                if deadline is not None:
                    left = deadline - time.monotonic()
                    if left <= 0:
                        return
                self._sleepers += 1
            try:
                bell.get(True, left)
            except queue.Empty:
                pass
            finally:
                with lock:
                    self._sleepers -= 1

    def _message(self, frame: can.Message | RawFrame) -> can.Message:
        return record_message(frame, self.channel) if isinstance(frame, tuple) else frame

    def drain(self) -> list[can.Message]:
        """Every frame received and not yet read, in order."""
        return [self._message(f) for f in self.drain_raw()]

    def drain_raw(self) -> list[can.Message | RawFrame]:
        """Every frame received and not yet read, in order, as decoded: a record for a plain
        data frame, a :class:`can.Message` for the rest."""
        self.pump(0.0)
        with self.lock:
            out = list(self.rx)
            self.rx.clear()
        return out

    def stats(self) -> dict[str, int]:
        with self.lock:
            return {
                "frames_received": self.frames_received,
                "batches_received": self.batches_received,
                "rx_overflow": self.rx_overflow,
                "batch_gaps": self.batch_gaps,
                "malformed_batches": self.malformed_batches,
            }

    def close(self) -> None:
        """Stop receiving and wake every waiting reader."""
        with _local_lock:
            rest = tuple(r for r in _local.get(self._local_key, ()) if r is not self)
            if rest:
                _local[self._local_key] = rest
            else:
                _local.pop(self._local_key, None)
        with self.lock:
            self._closed = True
        self._ring()
        if self._poll is not None:
            self._poll.close()
        if self._sub is not None:
            with contextlib.suppress(Exception):  # the session may be closed already
                self._sub.undeclare()
