"""The tick loops of a node process in real time (``clock: realtime``, multi-process).

* the **clock master** (the plant's process) runs every tick at its deadline
  (:class:`hil.runtime.realtime.Pacer`: jitter, deadline misses, run late without
  bursting) and announces each finished tick on ``tick``;
* every other process is **driven**: it runs tick ``j + 1`` when the master's tick ``j``
  reaches it (the board hosts through ``plant/sensors``, the PC or gateway through ``tick``),
  and takes from its other inputs whatever has arrived (its CAN buses, the IMU: nobody
  waits for a peer's batch). When it falls behind — several master ticks arrived while it
  worked — it goes straight to the newest and skips the ticks in between: they are counted
  (``ticks_skipped``) and their trace rows are NaN, so the trace keeps one row per tick.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from typing import Any

from bus.errors import PeerTimeoutError
from hil.runtime.realtime import Pacer
from hil.runtime.timing import MARK_PERIOD_S, TICK_TIMEOUT_S

Step = tuple[Callable[[int], None], Callable[[int], Any], Callable[..., None]]
"""``(wait, tick, add)`` of one trace node: before tick k ``wait(k)``, ``tick(k)`` gives
``(names, values)``, ``add(k, names, values)`` sends them to the trace."""


def run_master(steps: Sequence[Step], ticks: int, pacer: Pacer) -> None:
    """Every tick at its deadline; the pacer's figures are its stats."""
    for k in range(ticks):
        pacer.begin(k)
        for wait, tick, add in steps:
            wait(k)
            names, values = tick(k)
            add(k, names, values)
    pacer.end()


def run_driven(
    steps: Sequence[Step],
    ticks: int,
    newest: Callable[[int, float], int],
    timeout_s: float = TICK_TIMEOUT_S,
    mark: Callable[[], None] = lambda: None,
) -> dict[str, int]:
    """Tick 0 at once, then tick ``min(j + 1, ticks − 1)`` for the master's newest finished
    tick ``j`` (``newest(after, timeout_s)`` blocks until one ``> after`` arrived, at most
    ``timeout_s``: the peer timeout), until
    tick ``ticks − 1``. Returns ``ticks_run`` and ``ticks_skipped``."""
    last: list[tuple[str, ...]] = [() for _ in steps]
    run = skipped = 0
    k = 0
    while True:
        for i, (wait, tick, add) in enumerate(steps):
            wait(k)
            names, values = tick(k)
            add(k, names, values)
            last[i] = names
        run += 1
        if k >= ticks - 1:
            break
        j = _newest(newest, k - 1, timeout_s, mark)
        nxt = min(j + 1, ticks - 1)
        for gap in range(k + 1, nxt):  # fell behind: to the newest tick, rows of NaN
            for i, (_, _, add) in enumerate(steps):
                add(gap, last[i], (math.nan,) * len(last[i]))
        skipped += max(nxt - k - 1, 0)
        k = nxt
    return {"ticks_run": run, "ticks_skipped": skipped}


def _newest(
    newest: Callable[[int, float], int], after: int, timeout_s: float, mark: Callable[[], None]
) -> int:
    """``newest(after, timeout_s)``, in slices of ``MARK_PERIOD_S`` with a ``mark()`` after
    each empty one (the supervisor learns that the chunks sent before it are all there
    are: it fills in the ones lost on the way)."""
    deadline = time.monotonic() + timeout_s
    while True:
        left = deadline - time.monotonic()
        try:
            return newest(after, min(MARK_PERIOD_S, max(left, 0.0)))
        except PeerTimeoutError as e:
            if left <= MARK_PERIOD_S:  # the port's words ("… from <peer>"), the whole wait
                what = str(e).split(" within ")[0]
                raise PeerTimeoutError(
                    f"{what} within {timeout_s:g} s: is that node running?"
                ) from None
            mark()


__all__ = ["Step", "run_driven", "run_master"]
