"""Real-time mode (``clock: realtime``): a tick loop paced to the wall clock, and what it
reports in ``metrics.json`` (``realtime``).

The loop of the clock master (the in-process loop; the plant's process across processes)
runs tick ``k`` at its *deadline* ``D_k`` on the monotonic clock, one control period ``P``
apart. Per tick:

* **jitter**: the lateness of the tick's start against its deadline, ``S_k − D_k``, µs: the
  OS waking the loop late (an overrun is a miss, below, not jitter);
* **deadline miss**: the tick had not finished by the next tick's deadline, ``E_k > D_{k+1}``
  (its work overran its period); by how much is its *overrun* ``E_k − D_{k+1}``
  (``overrun_us``: p50 / p99 / max over the missed ticks);
* **overrun policy — run late, never burst**: after a miss the schedule re-anchors at the
  late tick's end (``D_{k+1} = E_k``): the next tick starts at once (with jitter 0), and the
  loop never runs ticks back to back to win the lost time back. Simulated time stays
  continuous (the plant integrates every tick: it cannot skip one) and falls behind the wall
  clock by the overrun, summed in ``slip_s``. A loop that cannot keep up therefore runs at
  the rate it can (``achieved_rate_hz`` < the control rate) and misses (nearly) every
  deadline; one that can keeps ``achieved_rate_hz`` at the control rate with misses only
  where the machine stalled it.

Nodes that are not the clock master (board hosts, the PC, the external PC's gateway in the
multi-process runtime) tick on the master's clock: each runs tick ``j + 1`` when the master's
tick ``j`` reaches it, and when several have arrived it goes to the newest, skipping the ticks
in between (counted as its ``ticks_skipped``; their trace rows are NaN). See
:mod:`hil.runtime.node_realtime`.

**Late frames** (per bus and direction, ``late_frames``): CAN frames that reached their
receiver after the tick they were meant for, i.e. drained only after the receiver's wire
model had already passed their send time (``CanEndpoint`` counter ``late_arrivals``): a
frame sent at tick ``k`` is meant for the receiver's tick ``k + 1``; one that arrives later
is still delivered, at once, and counted. Within one process nothing can be late; across
processes a frame is late when its sender or the transport was slower than a period. Frames
of an external program are stamped with the tick they arrive in (:mod:`hil.runtime.gateway`),
so they are never late by this definition: their delay is the external program's to see.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import time
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

POLICY = "run late: after an overrun the schedule re-anchors at the tick's end, no burst"
"""The overrun policy, as ``metrics.json`` states it (see the module doc)."""

_PR_SET_TIMERSLACK = 29
_TIMER_SLACK_NS = 1_000


def tighten_timer_slack() -> bool:
    """Ask Linux for a 1 µs timer slack on this thread (default 50 µs: every sleep wakes up
    to 50 µs late); True if it took. Elsewhere, or without libc, nothing happens."""
    name = ctypes.util.find_library("c")
    if name is None:
        return False
    try:
        libc = ctypes.CDLL(name, use_errno=True)
        return int(libc.prctl(_PR_SET_TIMERSLACK, _TIMER_SLACK_NS, 0, 0, 0)) == 0
    except (OSError, AttributeError):
        return False


class Pacer:
    """Paces a loop of ``n_ticks`` ticks of ``period_ns`` to the monotonic clock (see the
    module doc). Call :meth:`begin` before every tick (in order, from 0) and :meth:`end` after
    the last one."""

    def __init__(
        self,
        period_ns: int,
        n_ticks: int,
        *,
        now_ns: Callable[[], int] = time.perf_counter_ns,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        self.period_ns = int(period_ns)
        self._now, self._sleep = now_ns, sleep
        self._late = np.zeros(max(int(n_ticks), 0), dtype=np.int64)
        self._over = np.zeros(max(int(n_ticks), 0) + 1, dtype=np.int64)  # per miss, ns
        self.ticks = 0
        self.deadline_misses = 0
        self.slip_ns = 0
        self._next: int | None = None  # the deadline of the next tick
        self._t0 = 0
        self._end: int | None = None

    def begin(self, k: int) -> None:
        """Wait for tick ``k``'s deadline (the previous tick has just ended)."""
        now = self._now()
        if self._next is None:  # the first tick: the schedule starts now
            self._t0 = self._next = now
        elif now > self._next:  # the previous tick overran: a miss, re-anchor, no burst
            self._miss(now - self._next)
            self._next = now
        deadline = self._next
        if now < deadline:
            self._sleep((deadline - now) * 1e-9)
            now = self._now()
        if self.ticks < self._late.size:
            self._late[self.ticks] = now - deadline
        self.ticks += 1
        self._next = deadline + self.period_ns

    def end(self) -> None:
        """After the last tick: its overrun counts too."""
        if self._next is None:
            return
        now = self._now()
        if now > self._next:
            self._miss(now - self._next)
        self._end = max(now, self._next)

    def _miss(self, overrun_ns: int) -> None:
        if self.deadline_misses < self._over.size:
            self._over[self.deadline_misses] = overrun_ns
        self.deadline_misses += 1
        self.slip_ns += overrun_ns

    @property
    def wall_ns(self) -> int:
        """From the first tick's deadline to the end of the last tick (or of its period, if
        it ended early); 0 before :meth:`end`."""
        return 0 if self._end is None else max(self._end - self._t0, 0)

    def stats(self) -> dict[str, Any]:
        """The loop's figures for ``metrics.json`` (see :func:`summary`)."""
        late_us = self._late[: self.ticks] / 1e3
        wall_s = self.wall_ns / 1e9
        return {
            "policy": POLICY,
            "period_us": self.period_ns / 1e3,
            "ticks": self.ticks,
            "deadline_misses": self.deadline_misses,
            "deadline_miss_rate": self.deadline_misses / self.ticks if self.ticks else 0.0,
            "slip_s": self.slip_ns / 1e9,
            "jitter_us": _percentiles(late_us),
            "overrun_us": _percentiles(self._over[: self.deadline_misses] / 1e3),
            "wall_s": wall_s,
            "achieved_rate_hz": self.ticks / wall_s if wall_s > 0 else 0.0,
        }


def _percentiles(x: np.ndarray) -> dict[str, float]:
    if x.size == 0:
        return {"p50": 0.0, "p99": 0.0, "max": 0.0}
    p50, p99 = np.percentile(x, [50, 99])
    return {"p50": float(p50), "p99": float(p99), "max": float(x.max())}


def late_frames(
    boards_side: Mapping[str, Any], pc_side: Mapping[str, Any]
) -> dict[str, dict[str, int]]:
    """Per bus, the late frames of each direction: ``to_boards`` (counted by the board
    host's endpoint) and ``to_pc`` (by the PC's, or the gateway's, endpoint); the values are
    endpoints (their ``late_arrivals`` counter) or counts."""
    out: dict[str, dict[str, int]] = {}
    for side, eps in (("to_boards", boards_side), ("to_pc", pc_side)):
        for bus, ep in eps.items():
            n = ep if isinstance(ep, int) else int(ep.model.late_arrivals)
            out.setdefault(bus, {"to_boards": 0, "to_pc": 0})[side] = n
    return dict(sorted(out.items()))


def summary(
    master: Mapping[str, Any],
    late: Mapping[str, Mapping[str, int]],
    nodes: Mapping[str, Mapping[str, Any]] | None = None,
) -> dict[str, Any]:
    """``metrics.json``'s ``realtime``: the clock master's loop (:meth:`Pacer.stats`), the
    late frames per bus and direction, and (multi-process) each driven node's figures."""
    out = {"clock": "realtime", **master, "late_frames": {b: dict(v) for b, v in late.items()}}
    out["late_frames_total"] = sum(sum(v.values()) for v in late.values())
    if nodes is not None:
        out["nodes"] = {n: dict(v) for n, v in nodes.items()}
    return out


__all__ = ["POLICY", "Pacer", "late_frames", "summary", "tighten_timer_slack"]
