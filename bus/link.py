"""A one-way link in simulated time: fixed latency, seeded uniform jitter, seeded loss.

Message ``i`` through the link (counting from 0 in the order the caller presents them —
callers present messages in a canonical order) always gets the same draws, however the
calls are batched: the random numbers are drawn in fixed blocks and message ``i`` uses entry
``i`` of the stream. Two draws per message, whatever the outcome, so a loss never shifts the
jitter of the messages after it.
"""

from __future__ import annotations

import numpy as np

from bus.config import LinkConfig
from bus.seeds import rng_for

_BLOCK = 1024


class LinkModel:
    """Delay and loss of one link. ``next_delay_ns()`` → extra delay, or None if lost."""

    def __init__(self, config: LinkConfig, rng: np.random.Generator) -> None:
        self.config = config
        self._rng = rng
        self._u: list[float] = []
        self._j: list[int] = []
        self._i = 0
        self.lost = 0
        self.delivered = 0

    @classmethod
    def for_link(cls, config: LinkConfig, run_seed: int, link_name: str) -> LinkModel:
        """The link named ``link_name`` of a run seeded ``run_seed`` (hashlib-derived seed)."""
        return cls(config, rng_for(run_seed, f"link/{link_name}"))

    def draw_block(self) -> tuple[np.ndarray, np.ndarray]:
        """The next block of the stream: ``_BLOCK`` uniforms in [0, 1) (float64, the loss
        draws) and ``_BLOCK`` jitters in ``0..jitter_ns`` ns (int64), in this order from the
        generator. :meth:`next_delay_ns` consumes blocks through here, and so does the CAN
        endpoint's native core (``hw_native.EndpointCore``): one stream, however consumed."""
        u = self._rng.random(_BLOCK)
        j = self._rng.integers(0, self.config.jitter_ns, _BLOCK, endpoint=True, dtype=np.int64)
        return u, j

    def _refill(self) -> None:
        u, j = self.draw_block()
        self._u = u.tolist()
        self._j = j.tolist()
        self._i = 0

    def next_delay_ns(self) -> int | None:
        """Extra delay of the next message: ``latency_ns + U{0..jitter_ns}``; None if lost."""
        if self._i >= len(self._u):
            self._refill()
        u, j = self._u[self._i], self._j[self._i]
        self._i += 1
        if u < self.config.loss_probability:
            self.lost += 1
            return None
        self.delivered += 1
        return self.config.latency_ns + int(j)

    def delays_ns(self, n: int) -> list[int | None]:
        """``next_delay_ns()`` for the next ``n`` messages."""
        return [self.next_delay_ns() for _ in range(n)]

    @property
    def max_delay_ns(self) -> int:
        return self.config.latency_ns + self.config.jitter_ns

    @property
    def counters(self) -> dict[str, int]:
        return {"lost": self.lost, "delivered": self.delivered}
