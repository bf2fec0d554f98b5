"""The reference implementation of :class:`bus.can.endpoint.CanEndpoint`, in Python: the test
oracle of its native core (``hw_native.EndpointCore``; ``tests/bus/test_native_wire.py``
drives both with random traffic and compares every returned frame and counter, tick by
tick). Not used by the runtimes. Its semantics are :mod:`bus.can.endpoint`'s, written out
step by step:

``receive(t)``:

1. drains the bus (``recv(timeout=0)`` until empty, or in one call where the bus has
   ``drain_received()``: ``memory``, ``hil_zenoh``); a message that is not a valid 11-bit
   data frame (extended id, remote or error frame, too long) is dropped and counted as
   ``malformed``;
2. queues every frame — own and received — with send time ``< t`` into the bus model in
   the canonical order ``(t_ns, id, k, data, role)`` (``k``: the frame's rank among the
   same sender's frames with that time and id, which keeps a sender's FIFO order), so both
   ends of the bus model the same wire: same arbitration, load, late frames (the order only
   matters where two frames share a send time and an id, so the sort is skipped otherwise);
3. advances the :class:`~bus.can.bus_model.CanBusModel` to ``t``; each frame of the other
   role, in wire order, then passes the PC link (``cfg.pc_link``, seeded by run seed and
   direction; a loss, a duplicate and a hold-back are counted: ``frames_lost``,
   ``frames_duplicated``, ``frames_reordered``) and becomes usable at the first receiver tick
   ``≥ max(send + receiver period, wire delivery + link delay)``;
4. returns the frames usable at ``t`` in canonical order, as ``CanFrame`` with ``t_ns``
   the sender's simulated send time.

Assumes one endpoint per role on a bus (one PC, one board host): every frame that is not
this endpoint's own is treated as the other role's.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Sequence
from typing import ClassVar, Final, Literal

import can

from bus.can.bus_model import CanBusModel
from bus.can.message import RawFrame, data_message
from bus.can.timing import CLASSIC_MAX, FD_MAX
from bus.config import CanBusConfig
from bus.errors import ConfigError, FrameLengthError
from bus.link import COPIES, LOST, ONCE, TWICE, LinkModel
from bus.messages import CanFrame

Role = Literal["pc", "boards"]
ROLES: tuple[Role, ...] = ("boards", "pc")  # index = rank in the canonical order

_Key = tuple[int, int, int, bytes, int]  # (t_ns, id, k, data, role rank): unique per frame
_Pending = tuple[int, int, bytes, bool]  # (t_ns, id, data, fd) of a frame not yet queued
_Tagged = tuple[_Key, "tuple[_Key, bool] | None"]  # (key, tag in the bus model)
_heappush: Final = heapq.heappush
_heappop: Final = heapq.heappop
_CanFrame: Final = CanFrame


def _take_due(
    frames: list[_Pending], t_ns: int, rank: int, theirs: bool, keyed: list[_Tagged]
) -> int:
    """Move the frames sent before ``t_ns`` from ``frames`` to ``keyed`` as ``(key, tag)``;
    the tag is ``(key, fd)`` for the other role's frames (delivered later), None for this
    endpoint's own. ``k`` in the key counts a sender's frames of the same time and id (its
    FIFO order). Returns how many were moved."""
    if len(frames) == 1:  # the common case: one frame per tick (k = 0)
        t, aid, data, fd = frames[0]
        if t >= t_ns:
            return 0
        frames.clear()
        key = (t, aid, 0, data, rank)
        keyed.append((key, (key, fd) if theirs else None))
        return 1
    t0 = frames[0][0]
    if t0 < t_ns:  # the common case: one tick's frames, all due, one per id (k = 0)
        ids: set[int] = set()
        for f in frames:
            if f[0] != t0 or f[1] in ids:
                break
            ids.add(f[1])
        else:
            for t, aid, data, fd in frames:
                key = (t, aid, 0, data, rank)
                keyed.append((key, (key, fd) if theirs else None))
            n = len(frames)
            frames.clear()
            return n
    seen: dict[tuple[int, int], int] = {}
    keep: list[_Pending] = []
    for f in frames:
        t, aid, data, fd = f
        if t >= t_ns:
            keep.append(f)
            continue
        k = seen.get((t, aid), 0)
        seen[(t, aid)] = k + 1
        key = (t, aid, k, data, rank)
        keyed.append((key, (key, fd) if theirs else None))
    n = len(frames) - len(keep)
    frames[:] = keep
    return n


class ReferenceCanEndpoint:
    """``CanEndpoint`` in Python (see the module doc): the same constructor, methods and
    counters."""

    def __init__(
        self,
        bus: can.BusABC,
        cfg: CanBusConfig,
        role: Role,
        run_seed: int,
        rx_period_ns: int,
        *,
        sim_timestamps: bool | None = None,
        keep_reports: bool = False,
    ) -> None:
        if role not in ROLES:
            raise ConfigError(f"CAN endpoint role must be one of {ROLES}, got {role!r}")
        if rx_period_ns <= 0:
            raise ConfigError(f"receiver tick period must be positive, got {rx_period_ns} ns")
        if getattr(bus, "preserve_timestamps", True) is False:
            raise ConfigError(
                f"bus {cfg.name}: open python-can's virtual bus with preserve_timestamps=True "
                "(the simulated send time travels in msg.timestamp)"
            )
        self.bus = bus
        self.cfg = cfg
        self.role: Role = role
        self.other: Role = "boards" if role == "pc" else "pc"
        self.rx_period_ns = int(rx_period_ns)
        self._max_len = FD_MAX if cfg.fd else CLASSIC_MAX
        if sim_timestamps is None:  # SocketCAN stamps frames with the kernel's receive time
            sim_timestamps = type(bus).__name__ != "SocketcanBus"
        self.sim_timestamps = sim_timestamps
        self.model = CanBusModel.from_config(cfg, keep_reports=keep_reports)
        self.link = LinkModel.for_link(
            cfg.pc_link, run_seed, f"can/{cfg.name}/{self.other}->{role}"
        )
        self._flush = getattr(bus, "flush_batch", None)
        self._drain_all = getattr(bus, "drain_received", None)  # all pending at once
        # the raw path of the memory bus: frames as plain records, no can.Message built
        self._send_frame = getattr(bus, "send_frame", None)
        self._drain_frames = getattr(bus, "drain_frames", None)
        self._own: list[_Pending] = []  # sent, not yet in the bus model
        self._rx: list[_Pending] = []  # received, not yet in the bus model
        self._bad: list[int] = []  # send times of malformed messages, counted once due
        # frames delivered and not yet usable: (key, fd) by the tick they become usable at,
        # and those ticks as a heap (ints: cheap to order; the keys are sorted once, on use)
        self._usable: dict[int, list[tuple[_Key, bool]]] = {}
        self._usable_at: list[int] = []
        self._own_rank = ROLES.index(self.role)  # rank in the canonical order
        self._rx_rank = ROLES.index(self.other)
        self.frames_sent = 0
        self.frames_received = 0
        self.frames_delivered = 0
        self.frames_lost = 0
        self.frames_duplicated = 0
        self.frames_reordered = 0
        self.malformed = 0

    # ------------------------------------------------------------------ send

    def send(self, frames: Sequence[CanFrame], t_ns: int, flush: bool = True) -> None:
        """Put ``frames`` on the bus at simulated time ``t_ns`` (then flush the batch)."""
        fd, send, own, max_len = self.cfg.fd, self.bus.send, self._own, self._max_len
        send_frame = self._send_frame
        ts = t_ns / 1e9
        for f in frames:
            data = bytes(f.data)
            if len(data) > max_len:
                raise FrameLengthError(
                    f"bus {self.cfg.name}: {len(data)}-byte frame 0x{f.arbitration_id:03X} "
                    f"exceeds the {max_len} bytes of {'CAN FD' if fd else 'classic CAN'}"
                )
            aid = f.arbitration_id
            if send_frame is not None:
                send_frame(aid, data, fd, ts)
            else:
                send(data_message(aid, data, fd, ts))
            own.append((t_ns, aid, data, fd))
            self.frames_sent += 1
        if flush and self._flush is not None:
            self._flush()

    def wait_for(self, senders: Sequence[str], seq: int, timeout_s: float) -> None:
        """Multi-process lockstep: wait until ``senders`` flushed batch ``seq`` (no-op on
        transports without batches)."""
        wait = getattr(self.bus, "wait_for_batches", None)
        if wait is not None:
            wait(senders, seq, timeout_s)

    # ------------------------------------------------------------------ receive

    def receive(self, t_ns: int) -> tuple[CanFrame, ...]:
        """The frames of the other role usable at tick ``t_ns`` (see the module doc)."""
        self._drain(t_ns)
        if self._own or self._rx or self._bad:
            self._queue_due(t_ns)
        usable = self._usable
        usable_at = self._usable_at
        deliveries = self.model.advance(t_ns)
        if deliveries:
            P = self.rx_period_ns
            link = self.link
            for d in deliveries:
                tag = d.tag  # None for this endpoint's own frames, else (key, fd)
                if tag is None:
                    continue
                outcome, delay = link.next_delivery()
                if outcome != ONCE:
                    if outcome == LOST:
                        self.frames_lost += 1
                        continue
                    if outcome == TWICE:
                        self.frames_duplicated += 1
                    else:
                        self.frames_reordered += 1
                key = tag[0]
                sent: int = key[0]
                end: int = d.end_ns
                ready = sent + P  # max(send + receiver period, delivery + delay)
                if end + delay > ready:
                    ready = end + delay
                at = -(-ready // P) * P
                bucket = usable.get(at)
                if bucket is None:
                    usable[at] = bucket = []
                    _heappush(usable_at, at)
                bucket.extend([(key, tag[1])] * COPIES[outcome])
        if not usable_at or usable_at[0] > t_ns:
            return ()
        out = usable.pop(_heappop(usable_at))
        while usable_at and usable_at[0] <= t_ns:
            out += usable.pop(_heappop(usable_at))
        if len(out) == 1:  # the common case on the PC side of a one-board bus
            key, fd = out[0]
            self.frames_delivered += 1
            return (_CanFrame(key[1], key[3], key[0], fd),)
        out.sort()  # keys are unique but for a duplicate's copies (see _queue_due)
        self.frames_delivered += len(out)
        return tuple([_CanFrame(k[1], k[3], k[0], fd) for k, fd in out])

    def _messages(self) -> list[can.Message]:
        """Every message pending on the bus, one ``recv`` at a time."""
        recv, out = self.bus.recv, []
        while (msg := recv(timeout=0)) is not None:
            out.append(msg)
        return out

    def _drain(self, t_ns: int) -> None:
        drain_frames, drain_all = self._drain_frames, self._drain_all
        msgs: list[can.Message | RawFrame]
        if drain_frames is not None:
            msgs = drain_frames()
        else:
            msgs = list(drain_all() if drain_all is not None else self._messages())
        if not msgs:
            return
        sim, max_len, rx = self.sim_timestamps, self._max_len, self._rx
        isfinite = math.isfinite
        for msg in msgs:
            if isinstance(msg, tuple):  # a data frame of the raw path
                ts, aid, data, fd = msg
                t = round(ts * 1e9) if sim and isfinite(ts) else t_ns - self.rx_period_ns
                if len(data) > max_len or not 0 <= aid <= 0x7FF:
                    self._bad.append(t)
                else:
                    rx.append((t, aid, data, fd))
                continue
            ts = msg.timestamp
            t = round(ts * 1e9) if sim and isfinite(ts) else t_ns - self.rx_period_ns
            data = bytes(msg.data)
            aid = msg.arbitration_id
            if (
                msg.is_extended_id
                or msg.is_error_frame
                or msg.is_remote_frame
                or len(data) > max_len
                or not 0 <= aid <= 0x7FF
            ):
                self._bad.append(t)
                continue
            rx.append((t, aid, data, bool(msg.is_fd)))

    def _queue_due(self, t_ns: int) -> None:
        """Move the frames sent before ``t_ns`` into the bus model, in canonical order.

        The canonical key ``(t_ns, id, k, data, role rank)`` is unique: ``k`` counts a
        sender's frames of the same time and id, and the rank tells the two senders apart.
        """
        keyed: list[_Tagged] = []
        if self._own:
            _take_due(self._own, t_ns, self._own_rank, False, keyed)
        if self._rx:
            self.frames_received += _take_due(self._rx, t_ns, self._rx_rank, True, keyed)
        if self._bad:
            due = [t for t in self._bad if t < t_ns]
            self.malformed += len(due)
            self._bad = [t for t in self._bad if t >= t_ns]
        # The model's schedule depends on the insertion order only where two frames share an
        # id and a send time (its tie-break); without such a pair any order gives the same
        # schedule, so only then sort into the canonical order.
        if len(keyed) > 1:
            pairs: set[int] = set()
            for key, _ in keyed:
                pair = (key[0] << 11) | key[1]  # (t, id): ids are 11-bit
                if pair in pairs:
                    keyed.sort()  # unique keys: tags are never compared
                    break
                pairs.add(pair)
        model = self.model
        for key, tag in keyed:
            model.queue(key[0], key[1], len(key[3]), tag)

    # ------------------------------------------------------------------ metrics

    @property
    def pending(self) -> int:
        """Frames of the other role received or on the wire and not yet usable."""
        return len(self._rx) + sum(len(b) for b in self._usable.values())

    COUNTERS: ClassVar[tuple[str, ...]] = (
        "frames_sent",
        "frames_received",
        "frames_delivered",
        "frames_lost",
        "frames_duplicated",
        "frames_reordered",
        "late_frames",
        "deadline_misses",
        "bus_load",
        "bus_load_max",
        "malformed",
        "late_arrivals",
        "backlog_frames",
    )
    """The names of :meth:`counter_values`, in order."""

    def counter_values(self) -> tuple[float, ...]:
        """The counters of :attr:`COUNTERS` (cheap: for a per-tick trace)."""
        m = self.model
        return (
            self.frames_sent,
            self.frames_received,
            self.frames_delivered,
            self.frames_lost,
            self.frames_duplicated,
            self.frames_reordered,
            m.late_frames,
            m.deadline_misses,
            m.bus_load,
            m.bus_load_max,
            self.malformed,
            m.late_arrivals,
            m.backlog,
        )

    @property
    def counters(self) -> dict[str, float]:
        return dict(zip(self.COUNTERS, self.counter_values(), strict=True))
