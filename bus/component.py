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
    """

    name: str = "component"

    @abstractmethod
    def reset(self, config: C) -> None: ...

    @abstractmethod
    def step(self, t_ns: int, inputs: I) -> O: ...

    def signals(self) -> Mapping[str, float]:
        return {}
