"""A node process's fault log: one line on its output each time a fault signal of one of its
trace nodes changes, so that a node in another container or on another host says what its
boards latched while the run goes on (the supervisor's trace may stop short of it: in real
time the boards keep ticking after the PC went silent, and the PC's missing trace holds the
supervisor back).

Watched signals (the trace's own, read from each tick's row, no extra work in the node):

* ``board/<joint>/faults``: the fault bits (:class:`bus.messages.Fault`), e.g.
  ``fault: boards/rig: board joint faults COMM_TIMEOUT at t 1.234 s``;
* ``pc/boards_lost`` and ``pc/buses_lost``: the whole-body PC's boards lost (a count, and a
  bit per bus in sorted bus order).

A value that turns NaN (a dead host's rows, a skipped tick) is not a change. The lines start
with ``fault:`` (:data:`FAULT_LINE`), which :mod:`hil.runtime.launch` quotes when a run fails.
"""

from __future__ import annotations

import math
import re
import struct
from collections.abc import Callable, Sequence

from bus.messages import Fault

FAULT_PREFIX = "fault: "
FAULT_LINE = re.compile(r"^fault: .*$", re.M)
"""A fault line in a node's log."""

_D = struct.Struct("<d")


def fault_names(bits: int) -> str:
    """``COMM_TIMEOUT|CMD_RANGE`` for the bits set, ``none`` for 0."""
    names = [f.name for f in Fault if f and bits & f and f.name]
    return "|".join(names) if names else "none"


class FaultLog:
    """Watches one trace node's rows (``add`` after each tick, the trace writer's
    signature) and prints a line per change of a watched signal.

    :param node: the trace node's name (``boards/rig``, ``pc``)
    :param period_ns: the control period: tick k is at ``k * period_ns``
    :param buses: the buses in sorted order (the bits of ``pc/buses_lost``)
    :param out: where a line goes (default: ``print`` with flush)
    """

    def __init__(
        self,
        node: str,
        period_ns: int,
        buses: Sequence[str] = (),
        out: Callable[[str], None] | None = None,
    ) -> None:
        self.node, self.period_s = node, period_ns * 1e-9
        self.buses = tuple(sorted(buses))
        self.out = out or (lambda line: print(line, flush=True))
        self._names: tuple[str, ...] | None = None
        self._watch: list[tuple[int, str]] = []
        self._last: list[float] = []
        self.lines: list[str] = []
        self.tick = -1  # the last tick seen

    def _index(self, names: tuple[str, ...]) -> None:
        self._names = names
        self._watch = [
            (i, n)
            for i, n in enumerate(names)
            if (n.startswith("board/") and n.endswith("/faults"))
            or n in ("pc/boards_lost", "pc/buses_lost")
        ]
        self._last = [0.0] * len(self._watch)

    def add(self, k: int, names: tuple[str, ...], values: Sequence[float] | bytes) -> None:
        self.tick = k
        if names is not self._names and names != self._names:
            self._index(names)
        if not self._watch:
            return
        packed = isinstance(values, bytes | bytearray | memoryview)
        for j, (i, name) in enumerate(self._watch):
            v = _D.unpack_from(values, 8 * i)[0] if packed else float(values[i])  # type: ignore[arg-type]
            if v == self._last[j] or math.isnan(v):
                continue
            self._last[j] = v
            self._say(k, name, int(v))

    def _say(self, k: int, name: str, v: int) -> None:
        if name.startswith("board/"):
            what = f"board {name.split('/')[1]} faults {fault_names(v)}"
        elif name == "pc/boards_lost":
            what = f"boards lost {v}"
        else:
            lost = [b for i, b in enumerate(self.buses) if v >> i & 1]
            what = f"buses lost {', '.join(lost) or 'none'}"
        line = f"{FAULT_PREFIX}{self.node}: {what} at t {k * self.period_s:.3f} s"
        self.lines.append(line)
        self.out(line)


def watched(add: Callable[..., None], log: FaultLog) -> Callable[..., None]:
    """``add`` (a trace writer's), then ``log.add`` with the same row."""

    def both(k: int, names: tuple[str, ...], values: Sequence[float]) -> None:
        add(k, names, values)
        log.add(k, names, values)

    return both


__all__ = ["FAULT_LINE", "FAULT_PREFIX", "FaultLog", "fault_names", "watched"]
