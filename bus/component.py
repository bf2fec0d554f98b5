"""The one seam every node implements: a plain component with ``reset`` and ``step``.

A component owns no sockets, threads, files or clocks. Runtimes wrap it with transports.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping
from typing import Generic, TypeVar

C = TypeVar("C")
I = TypeVar("I")
O = TypeVar("O")


class Component(ABC, Generic[C, I, O]):
    """A deterministic step function over typed messages.

    ``step(t_ns, inputs)`` computes tick ``t_ns`` from messages of earlier ticks only.
    ``signals()`` names the scalar values of the last step that go into the trace (and its
    hash) and the telemetry; keys are ``<group>/<name>`` with units in the name.
    ``signal_names`` and ``signal_values()`` are the same as two tuples (keys, values in
    that order): what a runtime records every tick. A component with fixed names overrides
    both (and builds ``signals()`` from them), so that no dict is built per tick.
    """

    name: str = "component"

    @abstractmethod
    def reset(self, config: C) -> None: ...

    @abstractmethod
    def step(self, t_ns: int, inputs: I) -> O: ...

    def signals(self) -> Mapping[str, float]:
        return {}

    @property
    def signal_names(self) -> tuple[str, ...]:
        """The keys of :meth:`signals`, in order."""
        return tuple(self.signals())

    def signal_values(self) -> tuple[float, ...]:
        """The values of :meth:`signals`, in the order of :attr:`signal_names`."""
        return tuple(self.signals().values())
