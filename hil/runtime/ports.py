"""Message ports between nodes, by tick: in memory, or over Zenoh.

A port carries one message per tick (``msg.seq`` is the tick). ``get(k)`` returns the message
of tick ``k``; over Zenoh it waits for it (the lockstep), with a timeout that names the peer.
In real time (:class:`LatestPort`) nobody waits: ``get(k)`` is the newest message of a tick
``≤ k`` that has arrived, or None (the reader holds what it had).
"""

from __future__ import annotations

import time
from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import Any, Generic, TypeVar

import zenoh

from bus.errors import PeerTimeoutError
from bus.messages import decode, encode
from bus.zenoh.poll import PolledSubscriber

M = TypeVar("M")


class Port(ABC, Generic[M]):
    @abstractmethod
    def put(self, tick: int, msg: M) -> None: ...

    @abstractmethod
    def get(self, tick: int) -> M | None: ...

    def close(self) -> None:
        pass


class MemoryPort(Port[M]):
    """Same-process port; keeps only the newest few ticks."""

    def __init__(self) -> None:
        self._msgs: dict[int, M] = {}

    def put(self, tick: int, msg: M) -> None:
        self._msgs[tick] = msg
        self._msgs.pop(tick - 4, None)

    def get(self, tick: int) -> M | None:
        return self._msgs.get(tick) if tick >= 0 else None


class SharedPort(Port[M]):
    """Several readers of one subscribing port in one thread: the message of a tick is taken
    from ``inner`` once and handed to every reader asking for that tick."""

    def __init__(self, inner: Port[M]) -> None:
        self.inner = inner
        self._tick: int | None = None
        self._msg: M | None = None

    def put(self, tick: int, msg: M) -> None:
        raise TypeError("a SharedPort is read-only")

    def get(self, tick: int) -> M | None:
        if tick != self._tick:
            self._msg = self.inner.get(tick)
            self._tick = tick
        return self._msg

    def close(self) -> None:
        self.inner.close()


class ZenohPort(Port[M]):
    """One Zenoh key. The publishing side calls ``put``; the subscribing side ``get``.

    The subscriber is read by the caller of ``get`` (:class:`bus.zenoh.poll.PolledSubscriber`:
    no callback thread): samples are decoded and kept by tick until asked for; one whose
    tick was already consumed is counted in ``late``, never dropped silently.
    """

    def __init__(
        self,
        session: Any,
        key: str,
        type_: type[M],
        *,
        publish: bool,
        subscribe: bool,
        tick_of: Callable[[M], int] = lambda m: m.seq,  # type: ignore[attr-defined]
        timeout_s: float = 10.0,
        peer: str = "?",
    ) -> None:
        self.key, self.type_, self.timeout_s, self.peer = key, type_, timeout_s, peer
        self._tick_of = tick_of
        self._msgs: dict[int, M] = {}
        self._consumed = -1
        self.late = 0
        self.stale = 0
        self._pub = (  # not express: queued for Zenoh's sending thread (bus.zenoh.can_bus)
            session.declare_publisher(
                key, express=False, congestion_control=zenoh.CongestionControl.BLOCK
            )
            if publish
            else None
        )
        self._sub = PolledSubscriber(session, key) if subscribe else None

    def _take(self, sample: Any) -> None:
        msg = decode(sample.payload.to_bytes(), self.type_)
        k = self._tick_of(msg)
        if k <= self._consumed:
            self.late += 1
        else:
            self._msgs[k] = msg

    def put(self, tick: int, msg: M) -> None:
        assert self._pub is not None
        self._pub.put(encode(msg))  # type: ignore[arg-type]

    def get(self, tick: int) -> M | None:
        if tick < 0:
            return None
        assert self._sub is not None
        msgs = self._msgs
        deadline = time.monotonic() + self.timeout_s
        while tick not in msgs:
            sample = self._sub.recv(max(deadline - time.monotonic(), 0.0))
            if sample is None:
                raise PeerTimeoutError(
                    f"no message of tick {tick} on '{self.key}' from {self.peer} within "
                    f"{self.timeout_s} s: is that node running?"
                )
            self._take(sample)
        msg = msgs.pop(tick)
        self._consumed = tick
        for old in [t for t in msgs if t < tick]:
            del msgs[old]
        return msg

    # ---------------------------------------------------------------- real time

    def _pump(self) -> None:
        assert self._sub is not None
        while (sample := self._sub.try_recv()) is not None:
            self._take(sample)

    def wait_newer(self, after: int, timeout_s: float) -> int:
        """Real time: block until a message of a tick ``> after`` has arrived; returns the
        newest tick held (kept for :meth:`latest`; older ones are dropped).
        PeerTimeoutError names the peer."""
        assert self._sub is not None
        msgs = self._msgs
        deadline = time.monotonic() + timeout_s
        self._pump()
        while not msgs or max(msgs) <= after:
            sample = self._sub.recv(max(deadline - time.monotonic(), 0.0))
            if sample is None:
                raise PeerTimeoutError(
                    f"no message of a tick after {after} on '{self.key}' from {self.peer} "
                    f"within {timeout_s} s: is that node running?"
                )
            self._take(sample)
            self._pump()
        newest = max(msgs)
        for t in [t for t in msgs if t < newest]:  # a reader goes to the newest anyway
            del msgs[t]
        return newest

    def latest(self, tick: int) -> M | None:
        """Real time: the newest message of a tick ``≤ tick`` that has arrived and was not
        taken yet (older ones are dropped), or None; never waits. A call that does not get
        the message of ``tick`` itself counts in ``stale``."""
        if tick < 0:
            return None
        self._pump()
        msgs = self._msgs
        ready = [t for t in msgs if t <= tick]
        if not ready:
            self.stale += 1
            return None
        best = max(ready)
        if best != tick:
            self.stale += 1
        msg = msgs.pop(best)
        for t in ready:
            msgs.pop(t, None)
        self._consumed = best
        return msg

    def close(self) -> None:
        if self._sub is not None:
            self._sub.close()
        if self._pub is not None:
            self._pub.undeclare()


class LatestPort(Port[M]):
    """Real time: a Zenoh port read without waiting (:meth:`ZenohPort.latest`)."""

    def __init__(self, inner: ZenohPort[M]) -> None:
        self.inner = inner

    def put(self, tick: int, msg: M) -> None:
        self.inner.put(tick, msg)

    def get(self, tick: int) -> M | None:
        return self.inner.latest(tick)

    def close(self) -> None:
        self.inner.close()


class ReplayPort(Port[M]):
    """A publishing port that keeps its last message: :meth:`replay` sends it again. The
    real-time clock master replays its last tick while it waits for the supervisor, so that
    the nodes it drives, whose copies were lost on the way (a router restarted), go on to
    it instead of waiting for a tick that never comes (a reader counts a copy it has in
    ``late``)."""

    def __init__(self, inner: Port[M]) -> None:
        self.inner = inner
        self._last: tuple[int, M] | None = None

    def put(self, tick: int, msg: M) -> None:
        self._last = (tick, msg)
        self.inner.put(tick, msg)

    def get(self, tick: int) -> M | None:
        raise TypeError("a ReplayPort only publishes")

    def replay(self) -> None:
        if self._last is not None:
            self.inner.put(*self._last)

    def close(self) -> None:
        self.inner.close()
