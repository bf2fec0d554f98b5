"""One CAN bus as a single server with arbitration by identifier, in simulated time.

This Python model is the *reference implementation* and the test oracle of the native wire
model (``hw_native.WireModel``, ``native/src/wire.rs``), which the runtimes use inside
:class:`bus.can.endpoint.CanEndpoint`: ``tests/bus/test_native_wire.py`` drives both with
random traffic and asserts the same deliveries, reports and counters. A change of semantics
here is a change there too.

Frames are queued at their send time (integer ns). Whenever the bus is free, the pending
frame with the lowest arbitration id wins (CAN's bitwise arbitration: a dominant 0 beats a
recessive 1, so the lowest id has the highest priority); ties — which a correct system never
has, since an id belongs to one sender — go to the earlier queue time, then insertion order.
A frame on the wire is never preempted. Its time on the wire is
:func:`bus.can.timing.frame_time_ns` with worst-case stuffing.

The backlog carries over from cycle to cycle: an over-full cycle shows as frames completing
after the end of the cycle they were sent in (*late*) and cycles with late frames (*deadline
misses*), never as loss.

Incremental use (what :class:`bus.can.endpoint.CanEndpoint` does): :meth:`queue` frames,
then :meth:`advance` to a horizon ``h``. Only frames that *start* before ``h`` are decided,
and such a decision depends on frames queued before ``h`` only — so the schedule does not
depend on how the work was split into calls, as long as every frame queued before ``h`` was
queued before ``advance(h)``. Frames queued before an earlier horizon are late arrivals: they
are queued at that horizon instead and counted (only happens outside lockstep). Insertion
order breaks ties, so callers insert the frames of one instant in a canonical order.
"""

from __future__ import annotations

import heapq
from collections.abc import Sequence
from typing import Any, Final, NamedTuple

from bus.can.timing import cycle_capacity_check, cycle_time_ns, frame_time_ns
from bus.config import CanBusConfig
from bus.messages import CanFrame

NS_PER_S = 1_000_000_000


class Delivery(NamedTuple):
    """A frame's schedule: queued, start and end (delivery) of its transmission, ns."""

    tag: Any
    arbitration_id: int
    n_bytes: int
    queued_ns: int
    start_ns: int
    end_ns: int
    late: bool


class CycleReport(NamedTuple):
    """One finished cycle ``[start_ns, start_ns + period)``."""

    cycle: int
    start_ns: int
    busy_ns: int
    load: float
    frames: int
    late_frames: int


class _Acc:
    """One cycle's accumulators ."""

    __slots__ = ("busy", "frames", "late", "uncommitted")

    def __init__(self) -> None:
        self.busy = 0  # ns on the wire
        self.frames = 0  # queued in the cycle
        self.late = 0  # of those, finished after the cycle's end
        self.uncommitted = 0  # of those, not yet on the wire


_heappush: Final = heapq.heappush
_heappop: Final = heapq.heappop
_new_tuple: Final = tuple.__new__
_Delivery: Final = Delivery

# A queued frame: (arbitration id, queued ns, insertion seq, n_bytes, tag, wire ns). Tuples
# order in C by (id, queued, seq) — unique, so the rest is never compared.
_Pending = tuple[int, int, int, int, Any, int]


def _one_instant(batch: list[_Pending]) -> bool:
    """Whether every frame of ``batch`` was queued at the same time."""
    t = batch[0][1]
    return all(p[1] == t for p in batch)


class CanBusModel:
    """Arbitration, wire time, bus load and lateness of one bus (the reference
    implementation; see the module doc)."""

    def __init__(
        self,
        name: str,
        fd: bool = True,
        nominal_bps: int = 1_000_000,
        data_bps: int = 5_000_000,
        cycle_hz: float = 1000.0,
        keep_reports: bool = False,
    ) -> None:
        self.name = name
        self.fd = fd
        self.nominal_bps = int(nominal_bps)
        self.data_bps = int(data_bps)
        self.period_ns = round(NS_PER_S / cycle_hz)
        self.keep_reports = keep_reports
        self.reports: list[CycleReport] = []
        self._last: tuple[int, int, int, float, int, int] | None = None  # the last report's fields
        # counters (cumulative)
        self.frames = 0
        self.late_frames = 0
        self.deadline_misses = 0
        self.late_arrivals = 0
        self.bus_load = 0.0
        self.bus_load_max = 0.0
        self.busy_ns_total = 0
        # state
        self._batch: list[_Pending] = []  # queued since the last advance, in queue order
        self._arrivals: list[tuple[int, int, _Pending]] = []  # heap by (queued, seq)
        self._ready: list[_Pending] = []  # heap by (id, queued, seq)
        self._frame_ns: dict[int, int] = {}  # wire time by data length
        self._seq = 0
        self._free_ns = 0  # the bus is idle from here on
        self._horizon = 0  # everything that starts before this is decided
        self._next_final = 0  # first cycle not yet reported
        self._acc: dict[int, _Acc] = {}
        self._cached_cycle = -1  # _cycle()'s one-entry cache (dropped when finalized)
        self._cached_acc = _Acc()

    @classmethod
    def from_config(cls, cfg: CanBusConfig, keep_reports: bool = False) -> CanBusModel:
        return cls(
            cfg.name,
            cfg.fd,
            cfg.arbitration_bitrate,
            cfg.data_bitrate,
            cfg.cycle_hz,
            keep_reports,
        )

    def frame_time_ns(self, n_bytes: int) -> int:
        t = self._frame_ns.get(n_bytes)
        if t is None:
            t = frame_time_ns(n_bytes, self.fd, self.fd, self.nominal_bps, self.data_bps)
            self._frame_ns[n_bytes] = t
        return t

    @property
    def backlog(self) -> int:
        """Frames queued and not yet on the wire."""
        return len(self._batch) + len(self._arrivals) + len(self._ready)

    # ------------------------------------------------------------------ scheduling

    def queue(self, t_ns: int, arbitration_id: int, n_bytes: int, tag: Any = None) -> None:
        """Queue one frame for transmission at ``t_ns``."""
        if t_ns < self._horizon:
            self.late_arrivals += 1
            t_ns = self._horizon
        wire = self._frame_ns.get(n_bytes)
        if wire is None:  # validates the length now, not at arbitration time
            wire = self.frame_time_ns(n_bytes)
        seq = self._seq
        self._batch.append((arbitration_id, t_ns, seq, n_bytes, tag, wire))
        self._seq = seq + 1
        self.frames += 1
        acc = self._cycle(t_ns // self.period_ns)
        acc.frames += 1
        acc.uncommitted += 1

    def advance(self, horizon_ns: int) -> list[Delivery]:
        """Decide every frame that starts before ``horizon_ns``; report finished cycles.

        Returns the decided frames in transmission order.
        """
        out: list[Delivery] = []
        if horizon_ns <= self._horizon:
            return out
        self._horizon = horizon_ns
        arr, ready = self._arrivals, self._ready
        push, pop = _heappush, _heappop
        free = self._free_ns  # the start of the next frame on the wire
        batch = self._batch
        if batch:
            if not arr and not ready and _one_instant(batch) and batch[0][1] >= free:
                return self._advance_batch(horizon_ns, out)
            self._spill()
        while True:
            while arr and arr[0][0] <= free:  # admit what was queued by then
                push(ready, pop(arr)[2])
            if not ready:
                if not arr:
                    break
                free = max(free, arr[0][0])
                while arr and arr[0][0] <= free:
                    push(ready, pop(arr)[2])
            if free >= horizon_ns:
                break
            d = self._commit(pop(ready), free)
            free = d.end_ns
            out.append(d)
        return self._settle(horizon_ns, free, out)

    def _advance_batch(self, horizon_ns: int, out: list[Delivery]) -> list[Delivery]:
        """:meth:`advance` when nothing else is pending and every frame of the batch was
        queued at one instant with the bus idle by then (the lockstep case): arbitration
        then sends them back to back by id, from that instant. The same schedule as the
        general loop, without its two heaps."""
        batch = self._batch
        self._batch = []
        if len(batch) > 1:
            batch.sort()  # by (id, queued, seq): unique, tags are never compared
        free = batch[0][1]
        for i, p in enumerate(batch):
            if free >= horizon_ns:  # the rest starts at the horizon or later: undecided
                for q in batch[i:]:
                    _heappush(self._ready, q)
                break
            d = self._commit(p, free)
            free = d.end_ns
            out.append(d)
        return self._settle(horizon_ns, free, out)

    def _settle(self, horizon_ns: int, free_ns: int, out: list[Delivery]) -> list[Delivery]:
        """The end of an :meth:`advance`: the bus is free from ``free_ns``; report the cycles
        that ended by the horizon; return the decided frames ``out``."""
        self._free_ns = free_ns
        if horizon_ns // self.period_ns > self._next_final:
            self._finalize(horizon_ns)
        return out

    def _spill(self) -> None:
        """Move the batch into the arrival heap (the general path)."""
        arr = self._arrivals
        for p in self._batch:
            _heappush(arr, (p[1], p[2], p))
        self._batch = []

    def drain(self) -> list[Delivery]:
        """Send everything queued and report every cycle up to the last frame's end."""
        self._spill()
        out: list[Delivery] = []
        while self.backlog:
            nxt = max(self._free_ns, self._arrivals[0][0] if self._arrivals else 0)
            out += self.advance(max(nxt, self._horizon) + 1)
        end = max(self._free_ns, self._horizon)
        self.advance(-(-end // self.period_ns) * self.period_ns)
        return out

    def schedule(self, frames: Sequence[CanFrame]) -> list[int]:
        """Queue ``frames`` (any order), drain, return each frame's delivery time (ns) in
        the order given. Frames are inserted in canonical order (t_ns, id, data)."""
        order = sorted(
            range(len(frames)),
            key=lambda i: (frames[i].t_ns, frames[i].arbitration_id, frames[i].data),
        )
        for i in order:
            f = frames[i]
            self.queue(f.t_ns, f.arbitration_id, len(f.data), tag=i)
        ends = [0] * len(frames)
        for d in self.drain():
            ends[d.tag] = d.end_ns
        return ends

    def _commit(self, p: _Pending, start: int) -> Delivery:
        """Put ``p`` on the wire from ``start`` (the caller keeps track of the free time)."""
        arbitration_id, queued_ns, _, n_bytes, tag, wire = p
        T = self.period_ns
        end = start + wire
        c = queued_ns // T
        late = end > (c + 1) * T
        if c >= self._next_final:
            acc = self._cycle(c)
            acc.uncommitted -= 1
            acc.late += late
        k0 = start // T
        if k0 == (end - 1) // T:  # the frame lies within one cycle
            self._cycle(k0).busy += wire
        else:
            for k in range(k0, (end - 1) // T + 1):
                self._cycle(k).busy += min(end, (k + 1) * T) - max(start, k * T)
        self.busy_ns_total += wire
        # Delivery(...) without the Python-level __new__ of a NamedTuple
        return _new_tuple(_Delivery, (tag, arbitration_id, n_bytes, queued_ns, start, end, late))

    def _cycle(self, c: int) -> _Acc:
        """Cycle ``c``'s accumulators (created on first use; the last one is cached)."""
        if c == self._cached_cycle:
            return self._cached_acc
        acc = self._acc.get(c)
        if acc is None:
            acc = self._acc[c] = _Acc()
        self._cached_cycle, self._cached_acc = c, acc
        return acc

    def _finalize(self, horizon_ns: int) -> None:
        T = self.period_ns
        last = horizon_ns // T  # cycles < last have ended by the horizon
        while self._next_final < last:
            if not self._acc and not self.keep_reports:  # idle: skip to the end
                self._next_final = last
                self.bus_load = 0.0
                self._last = (last - 1, (last - 1) * T, 0, 0.0, 0, 0)
                break
            c = self._next_final
            acc = self._acc.pop(c, None) or _Acc()
            if c == self._cached_cycle:
                self._cached_cycle = -1
            late = acc.late + acc.uncommitted
            self.late_frames += late
            self.deadline_misses += late > 0
            self.bus_load = load = acc.busy / T
            if load > self.bus_load_max:  # max(); loads are never NaN nor -0.0
                self.bus_load_max = load
            self._last = (c, c * T, acc.busy, load, acc.frames, late)
            if self.keep_reports:
                self.reports.append(CycleReport(*self._last))
            self._next_final = c + 1

    @property
    def last_report(self) -> CycleReport | None:
        """The last finished cycle (None before the first)."""
        return None if self._last is None else CycleReport(*self._last)

    @property
    def counters(self) -> dict[str, float]:
        return {
            "frames": self.frames,
            "late_frames": self.late_frames,
            "deadline_misses": self.deadline_misses,
            "late_arrivals": self.late_arrivals,
            "bus_load": self.bus_load,
            "bus_load_max": self.bus_load_max,
            "backlog_frames": self.backlog,
        }


__all__ = ["CanBusModel", "CycleReport", "Delivery", "cycle_capacity_check", "cycle_time_ns"]
