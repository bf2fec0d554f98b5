"""``memory``: a light in-process python-can bus (the in-process runtime's default).

Like python-can's ``virtual`` bus — every bus object opened on the same ``channel`` in this
process sees the frames the others send, in order, reliably — but without copying: ``send``
hands the very :class:`can.Message` to every receiver's queue. Frames are immutable by
convention here: never change a message after sending it (python-can's ``virtual`` bus
deep-copies each message per receiver: docs/design-notes.md). Because nothing is copied, a
received message keeps the sender's ``channel`` and ``is_rx`` attributes.

The simulated send time travels in ``msg.timestamp`` (``preserve_timestamps`` is always on).
Thread-safe: a ``recv`` with a timeout blocks until a frame arrives; after ``shutdown``
(which wakes blocked readers) ``send`` and ``recv`` raise ``CanOperationError``, as on
python-can's ``virtual`` bus. :meth:`drain_received` returns every pending frame at once.

Besides python-can's API, a raw path for :class:`bus.can.endpoint.CanEndpoint`, which
sends and reads nothing but 11-bit data frames: :meth:`send_frame` queues a frame as a plain
``(timestamp, id, data, fd)`` record (:meth:`send_frames` a list of them) and
:meth:`drain_frames` returns such records, so in-process lockstep builds no
:class:`can.Message` at all. The two paths mix freely: a
record is turned into a message (:func:`bus.can.message.data_message`) for ``recv`` and
:meth:`drain_received`, a message into a record for :meth:`drain_frames`.
"""

from __future__ import annotations

import threading
from collections import deque
from typing import Any

import can

from bus.can.message import RawFrame, data_message


class _Channel:
    """The buses on one channel; ``buses`` is replaced (never mutated) on open/shutdown, so a
    sender iterates a consistent snapshot without locking."""

    def __init__(self) -> None:
        self.buses: tuple[MemoryCanBus, ...] = ()


_channels: dict[Any, _Channel] = {}
_channels_lock = threading.Lock()


class MemoryCanBus(can.BusABC):
    """One node's view of an in-process CAN channel (see the module doc).

    :param channel: any hashable; buses with the same channel share the wire
    :param fd: CAN FD (reported as the bus protocol); frames of either kind are carried
    :param receive_own_messages: also receive this bus object's own frames
    """

    def __init__(
        self,
        channel: Any = "memory0",
        can_filters: can.typechecking.CanFilters | None = None,
        *,
        fd: bool = True,
        receive_own_messages: bool = False,
        **kwargs: Any,
    ) -> None:
        self.channel_id = channel
        self.channel_info = f"memory CAN channel {channel!r}"
        self.receive_own_messages = receive_own_messages
        self.preserve_timestamps = True
        self._can_protocol = can.CanProtocol.CAN_FD if fd else can.CanProtocol.CAN_20
        self._rx: deque[can.Message | RawFrame] = deque()
        self._cond = threading.Condition()
        self._waiting = 0  # receivers blocked in recv (senders notify only then)
        super().__init__(channel, can_filters=can_filters, **kwargs)
        with _channels_lock:
            self._wire = _channels.setdefault(channel, _Channel())
            self._wire.buses = (*self._wire.buses, self)

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        self._put(msg)

    def send_frame(self, arbitration_id: int, data: bytes, fd: bool, timestamp: float) -> None:
        """``send(data_message(arbitration_id, data, fd, timestamp))`` without building the
        message (see the module doc); ``data`` must be ``bytes``."""
        self._put((timestamp, arbitration_id, data, fd))

    def send_frames(self, frames: list[RawFrame]) -> None:
        """:meth:`send_frame` for each ``(timestamp, id, data, fd)`` record of ``frames``, in
        order, in one call (one tick's frames of a :class:`~bus.can.endpoint.CanEndpoint`)."""
        self._check_open()
        for bus in self._wire.buses:
            if bus is not self or self.receive_own_messages:
                bus._rx.extend(frames)
                if bus._waiting:
                    with bus._cond:
                        bus._cond.notify_all()

    def _put(self, frame: can.Message | RawFrame) -> None:
        """Hand ``frame`` to every receiver on the channel (and to this bus on request)."""
        self._check_open()
        for bus in self._wire.buses:
            if bus is not self or self.receive_own_messages:
                bus._rx.append(frame)
                if bus._waiting:
                    with bus._cond:
                        bus._cond.notify_all()

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        rx = self._rx
        if rx:
            return _message(rx.popleft()), False
        self._check_open()
        if timeout is not None and timeout <= 0:
            return None, False
        with self._cond:
            self._waiting += 1
            try:
                self._cond.wait_for(lambda: bool(rx) or self._is_shutdown, timeout)
            finally:
                self._waiting -= 1
        if rx:
            return _message(rx.popleft()), False
        self._check_open()
        return None, False

    def _check_open(self) -> None:
        if self._is_shutdown:
            raise can.CanOperationError(f"{self.channel_info}: bus is shut down")

    def drain_received(self) -> list[can.Message]:
        """Every frame received and not yet read, in order (filters applied)."""
        rx = self._rx
        out = [_message(rx.popleft()) for _ in range(len(rx))]
        if self._filters is not None:
            out = [m for m in out if self._matches_filters(m)]
        return out

    def drain_frames(self) -> list[can.Message | RawFrame]:
        """Every frame received and not yet read, in order, as sent: a :data:`RawFrame` for
        what came by :meth:`send_frame`, a :class:`can.Message` for the rest (filters
        applied to both)."""
        rx = self._rx
        out = [rx.popleft() for _ in range(len(rx))]
        if self._filters is not None:
            out = [f for f in out if self._matches_filters(_message(f))]
        return out

    @property
    def pending(self) -> int:
        """Frames received and not yet read."""
        return len(self._rx)

    def shutdown(self) -> None:
        if self._is_shutdown:
            return
        super().shutdown()
        with _channels_lock:
            wire = self._wire
            wire.buses = tuple(b for b in wire.buses if b is not self)
            if not wire.buses and _channels.get(self.channel_id) is wire:
                del _channels[self.channel_id]
        with self._cond:
            self._cond.notify_all()


def _message(frame: can.Message | RawFrame) -> can.Message:
    if isinstance(frame, tuple):
        ts, aid, data, fd = frame
        return data_message(aid, data, fd, ts)
    return frame
