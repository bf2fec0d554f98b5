"""Faults the project's PC injects on its CAN buses (the scenario's ``faults`` section,
:class:`hil.config.FaultsSection`), applied by :class:`hil.runtime.nodes.PcNode` to the
frames its controller produced, the same way in every runtime (so traces stay identical).

* ``estop_at_s``: one ESTOP frame (DBC ``ESTOP``, id 0, a broadcast) on every bus in the
  tick of that time, after the controller's frames.
* ``pc_silent_from_s`` .. ``pc_silent_until_s``: nothing at all reaches any bus over
  ``[from, until)`` (the controller keeps running and reading STATUS); in the first tick
  after, an ENABLE(1, clear_faults=1) to every board of every bus goes ahead of the
  controller's frames: the re-enable by command. ``until`` None: silent to the end.

* ``fuzz``: frames every board must reject on every bus (:mod:`hil.runtime.fuzz`), after
  the others; the board hosts add theirs towards the PC (:class:`hil.runtime.nodes.BoardsNode`).

Times are turned into ticks by rounding to the nearest control period.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from bus.can.codec import encode_enable, encode_estop
from bus.messages import CanFrame, Enable
from hil.runtime.fuzz import Direction, WireFuzzer

_NEVER = -1


def _tick(t_s: float | None, period_ns: int) -> int:
    return _NEVER if t_s is None else round(t_s * 1e9 / period_ns)


class PcFaults:
    """The faults of one run, as ticks; :meth:`frames` rewrites one tick's frames.

    :param config: the scenario's ``faults`` (None or empty: nothing injected)
    :param period_ns: the control period, ns
    :param node_ids: the board node ids of each bus (the re-enable's targets)
    """

    def __init__(
        self,
        config: Any | None,
        period_ns: int,
        node_ids: Mapping[str, Sequence[int]],
        fuzzers: Mapping[str, WireFuzzer] | None = None,
    ) -> None:
        self.node_ids = {b: tuple(sorted(ids)) for b, ids in node_ids.items()}
        self.fuzzers = dict(fuzzers or {})
        self.estop_tick = _tick(getattr(config, "estop_at_s", None), period_ns)
        self.silent_from = _tick(getattr(config, "pc_silent_from_s", None), period_ns)
        until = getattr(config, "pc_silent_until_s", None)
        self.silent_until = _tick(until, period_ns) if until is not None else None
        self.active = self.estop_tick != _NEVER or self.silent_from != _NEVER or bool(fuzzers)

    def silent(self, k: int) -> bool:
        """Whether the PC sends nothing at tick ``k``."""
        if self.silent_from == _NEVER or k < self.silent_from:
            return False
        return self.silent_until is None or k < self.silent_until

    def frames(self, k: int, t_ns: int, bus: str, sent: Sequence[CanFrame]) -> Sequence[CanFrame]:
        """What goes on ``bus`` at tick ``k`` instead of the controller's ``sent``."""
        if not self.active:
            return sent
        if self.silent(k):
            return ()
        out = list(sent)
        if k == self.silent_until:
            ids = self.node_ids.get(bus, ())
            out[:0] = [encode_enable(Enable(n, True, clear_faults=True), t_ns) for n in ids]
        if k == self.estop_tick:
            out.append(encode_estop(t_ns))
        fuzzer = self.fuzzers.get(bus)
        return out if fuzzer is None else fuzzer.frames(k, t_ns, out)

    @property
    def signal_names(self) -> tuple[str, ...]:
        """The fuzzers' tallies (:meth:`WireFuzzer.signal_names`), bus by bus."""
        return tuple(n for b in sorted(self.fuzzers) for n in self.fuzzers[b].signal_names())

    def signal_values(self) -> tuple[float, ...]:
        return tuple(v for b in sorted(self.fuzzers) for v in self.fuzzers[b].signal_values())


NO_FAULTS = PcFaults(None, 1, {})


def scenario_faults(scenario: Any, hosts: Mapping[str, Any], period_ns: int) -> PcFaults:
    """The :class:`PcFaults` of ``scenario`` (its ``faults``), with every board host's node
    ids from ``hosts`` (bus → :class:`boards.config.BoardHostConfig`)."""
    ids = {b: tuple(board.node_id for board in h.boards) for b, h in hosts.items()}
    fuzzers = {b: wire_fuzzer(scenario, h, "to_boards", period_ns) for b, h in hosts.items()}
    live = {b: f for b, f in fuzzers.items() if f is not None}
    return PcFaults(scenario.faults, period_ns, ids, live)


def wire_fuzzer(
    scenario: Any, host: Any, direction: Direction, period_ns: int
) -> WireFuzzer | None:
    """The fuzzer of ``host``'s bus in ``direction`` (the scenario's ``faults.fuzz``), or
    None without one."""
    fuzz = getattr(scenario.faults, "fuzz", None)
    if fuzz is None:
        return None
    boards = [(b.joint_name, b.node_id, b) for b in host.boards]
    fd = scenario.bus_configs()[host.bus].fd
    return WireFuzzer(fuzz, host.bus, direction, boards, fd, scenario.seed, period_ns)


__all__ = ["NO_FAULTS", "PcFaults", "scenario_faults", "wire_fuzzer"]
