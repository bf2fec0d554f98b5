"""A Zenoh subscriber read by its owner's thread, with timeouts (no Python callback thread).

A callback subscriber costs a hop per sample: Zenoh's network thread hands the sample to a
Python callback thread, which takes the GIL and wakes the reader through a condition
variable. Here the sample waits in a bounded :class:`zenoh.handlers.FifoChannel` and the
reader takes it with ``recv`` (which releases the GIL while it blocks): one hop, no GIL
contention (docs/design-notes.md has the round trips measured).

Zenoh's blocking ``recv`` has no timeout, so a watchdog thread wakes a reader that has
waited past its deadline by publishing an empty sample on the same key, visible to this
session only (``Locality.SESSION_LOCAL``). Every subscriber of that key in this session
sees such wake-ups: they are empty payloads, which readers here skip (no project payload is
empty). The reader must drain the channel regularly (a full FIFO blocks the session).

One reading thread at a time (Zenoh refuses concurrent receives on one handler): callers
that read from several threads serialise on :attr:`lock`.
"""

from __future__ import annotations

import contextlib
import threading
import time
from typing import Any

import zenoh

WATCHDOG_PERIOD_S = 0.1


class PolledSubscriber:
    """``recv(timeout)`` / ``try_recv()`` of the samples on ``key`` (empty wake-ups skipped)."""

    def __init__(self, session: zenoh.Session, key: str, capacity: int = 4096) -> None:
        self.key = key
        self.lock = threading.RLock()
        self._sub = session.declare_subscriber(key, zenoh.handlers.FifoChannel(capacity))
        self._wake = session.declare_publisher(
            key, allowed_destination=zenoh.Locality.SESSION_LOCAL
        )
        self._deadline: float | None = None  # of the reader blocked in recv, if any
        self._closed = threading.Event()
        self._watchdog = threading.Thread(target=self._watch, name=f"wake {key}", daemon=True)
        self._watchdog.start()

    def try_recv(self) -> Any | None:
        """The next sample, or None at once if there is none."""
        with self.lock:
            while (s := self._sub.try_recv()) is not None:
                if len(s.payload):
                    return s
            return None

    def recv(self, timeout_s: float | None, *, wakeable: bool = False) -> Any | None:
        """The next sample; None after ``timeout_s`` seconds (None: wait forever) or, with
        ``wakeable``, as soon as :meth:`wake` is called."""
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        with self.lock:
            while True:
                s = self._sub.try_recv()
                if s is None:
                    if deadline is not None and time.monotonic() >= deadline:
                        return None
                    if self._closed.is_set():
                        return None
                    self._deadline = deadline if deadline is not None else float("inf")
                    try:
                        s = self._sub.recv()
                    finally:
                        self._deadline = None
                if len(s.payload):
                    return s
                if wakeable:
                    return None

    def wake(self) -> None:
        """Wake a reader blocked in :meth:`recv` (it looks again, then waits on)."""
        with contextlib.suppress(Exception):  # the session may be closed already
            self._wake.put(b"")

    def _watch(self) -> None:
        while not self._closed.wait(WATCHDOG_PERIOD_S):
            d = self._deadline
            if d is not None and time.monotonic() >= d:
                self._wake.put(b"")

    def close(self) -> None:
        """Stop the watchdog and undeclare (wakes a blocked reader first)."""
        if self._closed.is_set():
            return
        self._closed.set()
        with contextlib.suppress(Exception):  # the session may be closed already
            self._wake.put(b"")
        with self.lock:
            for entity in (self._wake, self._sub):
                with contextlib.suppress(Exception):
                    entity.undeclare()
