"""One CAN bus as a single server with arbitration by identifier, in simulated time.

Frames are queued at their send time (integer ns). Whenever the bus is free, the pending
frame with the lowest arbitration id wins (CAN's bitwise arbitration: a dominant 0 beats a
recessive 1, so the lowest id has the highest priority); ties — which a correct system never
has, since an id belongs to one sender — go to the earlier queue time, then insertion order.
A frame on the wire is never preempted. Its time on the wire is
:func:`bus.can_timing.frame_time_ns` with worst-case stuffing.

The backlog carries over from cycle to cycle: an over-full cycle shows as frames completing
after the end of the cycle they were sent in (*late*) and cycles with late frames (*deadline
misses*), never as loss.

Incremental use (what :class:`bus.can_endpoint.CanEndpoint` does): :meth:`queue` frames,
then :meth:`advance` to a horizon ``h``. Only frames that *start* before ``h`` are decided,
and such a decision depends on frames queued before ``h`` only — so the schedule does not
depend on how the work was split into calls, as long as every frame queued before ``h`` was
queued before ``advance(h)``. Frames queued before an earlier horizon are late arrivals: they
are queued at that horizon instead and counted (only happens outside lockstep). Insertion
order breaks ties, so callers insert the frames of one instant in a canonical order.
"""

from __future__ import annotations

import heapq
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

from bus.can_timing import frame_time_ns
from bus.config import CanBusConfig
from bus.errors import BusCapacityError
from bus.messages import CanFrame

NS_PER_S = 1_000_000_000


@dataclass(frozen=True)
class Delivery:
    """A frame's schedule: queued, start and end (delivery) of its transmission, ns."""

    tag: Any
    arbitration_id: int
    n_bytes: int
    queued_ns: int
    start_ns: int
    end_ns: int
    late: bool


@dataclass(frozen=True)
class CycleReport:
    """One finished cycle ``[start_ns, start_ns + period)``."""

    cycle: int
    start_ns: int
    busy_ns: int
    load: float
    frames: int
    late_frames: int


@dataclass
class _Acc:
    busy: int = 0
    frames: int = 0
    late: int = 0
    uncommitted: int = 0


@dataclass(order=True)
class _Pending:
    key: tuple[int, int, int]
    queued_ns: int = field(compare=False)
    n_bytes: int = field(compare=False)
    tag: Any = field(compare=False)


class CanBusModel:
    """Arbitration, wire time, bus load and lateness of one bus."""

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
        self.last_report: CycleReport | None = None
        # counters (cumulative)
        self.frames = 0
        self.late_frames = 0
        self.deadline_misses = 0
        self.late_arrivals = 0
        self.bus_load = 0.0
        self.bus_load_max = 0.0
        self.busy_ns_total = 0
        # state
        self._arrivals: list[tuple[int, int, _Pending]] = []  # (queued, seq, p)
        self._ready: list[_Pending] = []  # by (id, queued, seq)
        self._seq = 0
        self._free_ns = 0  # the bus is idle from here on
        self._horizon = 0  # everything that starts before this is decided
        self._next_final = 0  # first cycle not yet reported
        self._acc: dict[int, _Acc] = {}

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
        return frame_time_ns(n_bytes, self.fd, self.fd, self.nominal_bps, self.data_bps)

    @property
    def backlog(self) -> int:
        """Frames queued and not yet on the wire."""
        return len(self._arrivals) + len(self._ready)

    # ------------------------------------------------------------------ scheduling

    def queue(self, t_ns: int, arbitration_id: int, n_bytes: int, tag: Any = None) -> None:
        """Queue one frame for transmission at ``t_ns``."""
        if t_ns < self._horizon:
            self.late_arrivals += 1
            t_ns = self._horizon
        self.frame_time_ns(n_bytes)  # validates the length now, not at arbitration time
        p = _Pending((arbitration_id, t_ns, self._seq), t_ns, n_bytes, tag)
        heapq.heappush(self._arrivals, (t_ns, self._seq, p))
        self._seq += 1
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
        while True:
            self._admit(self._free_ns)
            if not self._ready:
                if not self._arrivals:
                    break
                self._free_ns = max(self._free_ns, self._arrivals[0][0])
                self._admit(self._free_ns)
            start = self._free_ns
            if start >= horizon_ns:
                break
            out.append(self._commit(heapq.heappop(self._ready), start))
        self._finalize(horizon_ns)
        return out

    def drain(self) -> list[Delivery]:
        """Send everything queued and report every cycle up to the last frame's end."""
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

    def _admit(self, t_ns: int) -> None:
        arr = self._arrivals
        while arr and arr[0][0] <= t_ns:
            heapq.heappush(self._ready, heapq.heappop(arr)[2])

    def _commit(self, p: _Pending, start: int) -> Delivery:
        end = start + self.frame_time_ns(p.n_bytes)
        self._free_ns = end
        c = p.queued_ns // self.period_ns
        late = end > (c + 1) * self.period_ns
        if c >= self._next_final:
            acc = self._acc[c]
            acc.uncommitted -= 1
            acc.late += late
        T = self.period_ns
        for k in range(start // T, (end - 1) // T + 1):
            self._cycle(k).busy += min(end, (k + 1) * T) - max(start, k * T)
        self.busy_ns_total += end - start
        return Delivery(p.tag, p.key[0], p.n_bytes, p.queued_ns, start, end, late)

    def _cycle(self, c: int) -> _Acc:
        acc = self._acc.get(c)
        if acc is None:
            acc = self._acc[c] = _Acc()
        return acc

    def _finalize(self, horizon_ns: int) -> None:
        T = self.period_ns
        last = horizon_ns // T  # cycles < last have ended by the horizon
        while self._next_final < last:
            if not self._acc and not self.keep_reports:  # idle: skip to the end
                self._next_final = last
                self.bus_load = 0.0
                self.last_report = CycleReport(last - 1, (last - 1) * T, 0, 0.0, 0, 0)
                break
            c = self._next_final
            acc = self._acc.pop(c, None) or _Acc()
            late = acc.late + acc.uncommitted
            self.late_frames += late
            self.deadline_misses += late > 0
            self.bus_load = acc.busy / T
            self.bus_load_max = max(self.bus_load_max, self.bus_load)
            report = CycleReport(c, c * T, acc.busy, self.bus_load, acc.frames, late)
            self.last_report = report
            if self.keep_reports:
                self.reports.append(report)
            self._next_final = c + 1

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


def cycle_time_ns(frames_per_cycle: Iterable[tuple[int, int]], cfg: CanBusConfig) -> int:
    """Worst-case wire time of one cycle given as ``(data bytes, count)`` pairs."""
    return sum(
        count * frame_time_ns(n_bytes, cfg.fd, cfg.fd, cfg.arbitration_bitrate, cfg.data_bitrate)
        for n_bytes, count in frames_per_cycle
    )


def cycle_capacity_check(frames_per_cycle: Iterable[tuple[int, int]], cfg: CanBusConfig) -> int:
    """Raise BusCapacityError if one nominal cycle does not fit on ``cfg``'s bus.

    ``frames_per_cycle``: ``(data bytes, count)`` pairs, e.g. ``[(8, 6), (20, 6)]`` for six
    joints with an 8-byte command and a 20-byte status. Returns the needed time (ns).
    """
    spec = list(frames_per_cycle)
    needed = cycle_time_ns(spec, cfg)
    period = round(NS_PER_S / cfg.cycle_hz)
    if needed > period:
        kind = (
            f"CAN FD {cfg.arbitration_bitrate / 1e6:g}/{cfg.data_bitrate / 1e6:g} Mbit/s"
            if cfg.fd
            else f"classic CAN {cfg.arbitration_bitrate / 1e6:g} Mbit/s"
        )
        hint = (
            "put fewer joints on this bus or raise the data bit rate"
            if cfg.fd
            else "use CAN FD (fd: true, e.g. 1/5 Mbit/s) or put fewer joints on this bus"
        )
        frames = ", ".join(f"{c} x {n} B" for n, c in spec)
        raise BusCapacityError(
            f"CAN bus '{cfg.name}' ({kind}): one {cfg.cycle_hz:g} Hz cycle needs "
            f"{needed / 1e3:.1f} µs on the wire with worst-case stuffing ({frames}) but the "
            f"cycle is {period / 1e3:.1f} µs; {hint}"
        )
    return needed
