"""Message ports between nodes, by tick: in memory, or over Zenoh.

A port carries one message per tick (``msg.seq`` is the tick). ``get(k)`` returns the message
of tick ``k``; over Zenoh it waits for it (the lockstep), with a timeout that names the peer.
"""

from __future__ import annotations

import threading
from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import Any, Generic, TypeVar

import zenoh

from bus.errors import PeerTimeoutError
from bus.messages import decode, encode

M = TypeVar("M")


class Port(ABC, Generic[M]):
    @abstractmethod
    def put(self, tick: int, msg: M) -> None: ...

    @abstractmethod
    def get(self, tick: int) -> M | None: ...

    def close(self) -> None:  # noqa: B027 - optional hook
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


class ZenohPort(Port[M]):
    """One Zenoh key. The publishing side calls ``put``; the subscribing side ``get``.

    The subscriber callback stores samples by tick (nothing is dropped: a sample whose tick
    was already consumed is counted in ``late``); ``get`` waits on a condition variable.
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
        self._cv = threading.Condition()
        self._consumed = -1
        self.late = 0
        self._pub = session.declare_publisher(key, express=True, congestion_control=zenoh.CongestionControl.BLOCK) if publish else None
        self._sub = session.declare_subscriber(key, self._on_sample) if subscribe else None

    def _on_sample(self, sample: Any) -> None:
        msg = decode(bytes(sample.payload.to_bytes()), self.type_)
        k = self._tick_of(msg)
        with self._cv:
            if k <= self._consumed:
                self.late += 1
                return
            self._msgs[k] = msg
            self._cv.notify_all()

    def put(self, tick: int, msg: M) -> None:
        assert self._pub is not None
        self._pub.put(encode(msg))  # type: ignore[arg-type]

    def get(self, tick: int) -> M | None:
        if tick < 0:
            return None
        with self._cv:
            ok = self._cv.wait_for(lambda: tick in self._msgs, timeout=self.timeout_s)
            if not ok:
                raise PeerTimeoutError(
                    f"no message of tick {tick} on '{self.key}' from {self.peer} within "
                    f"{self.timeout_s} s: is that node running?"
                )
            msg = self._msgs.pop(tick)
            self._consumed = tick
            for old in [t for t in self._msgs if t < tick]:
                del self._msgs[old]
            return msg

    def close(self) -> None:
        for h in (self._sub, self._pub):
            if h is not None:
                h.undeclare()
