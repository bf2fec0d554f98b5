"""A one-way link in simulated time: fixed latency, seeded uniform jitter, seeded loss,
duplication and reordering.

Message ``i`` through the link (counting from 0 in the order the caller presents them —
callers present messages in a canonical order) always gets the same draws, however the
calls are batched: the random numbers are drawn in fixed blocks and message ``i`` uses entry
``i`` of the stream. Two draws per message, whatever the outcome, so a loss never shifts the
jitter of the messages after it.

The uniform ``u`` of a message picks at most one outcome, by consecutive ranges of [0, 1):
``u < p_loss`` lost; ``< p_loss + p_dup`` duplicated (two copies, same delay: the copy
arrives with the original, as a retransmission after a lost acknowledgement does); ``<
p_loss + p_dup + p_reorder`` reordered (held back ``reorder_delay_ns`` more, so the messages
sent after it overtake it); else delivered once. With duplication and reordering off the
stream and the outcomes are those of a link that only loses messages.
"""

from __future__ import annotations

import numpy as np

from bus.config import LinkConfig
from bus.seeds import rng_for

_BLOCK = 1024
LOST, ONCE, TWICE, HELD = 0, 1, 2, 3
"""The outcomes of :meth:`LinkModel.next_delivery`: lost, delivered once, delivered twice
(duplicated), delivered once after a hold-back (reordered)."""
COPIES = (0, 1, 2, 1)
"""Copies delivered, by outcome."""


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
        self.duplicated = 0
        self.reordered = 0
        self._dup_below = config.loss_probability + config.duplicate_probability
        self._reorder_below = self._dup_below + config.reorder_probability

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

    def next_delivery(self) -> tuple[int, int]:
        """``(outcome, delay_ns)`` of the next message: :data:`LOST`, :data:`ONCE`,
        :data:`TWICE` (duplicated) or :data:`HELD` (reordered); the delay is ``latency_ns +
        U{0..jitter_ns}`` (0 if lost), plus ``reorder_delay_ns`` if held. Counts ``lost``,
        ``delivered`` (messages, not copies), ``duplicated``, ``reordered``."""
        if self._i >= len(self._u):
            self._refill()
        u, j = self._u[self._i], self._j[self._i]
        self._i += 1
        cfg = self.config
        if u < cfg.loss_probability:
            self.lost += 1
            return LOST, 0
        self.delivered += 1
        delay = cfg.latency_ns + int(j)
        if u < self._dup_below:
            self.duplicated += 1
            return TWICE, delay
        if u < self._reorder_below:
            self.reordered += 1
            return HELD, delay + cfg.reorder_delay_ns
        return ONCE, delay

    def next_delay_ns(self) -> int | None:
        """The delay of :meth:`next_delivery`, None if the message is lost."""
        outcome, delay = self.next_delivery()
        return None if outcome == LOST else delay

    def delays_ns(self, n: int) -> list[int | None]:
        """``next_delay_ns()`` for the next ``n`` messages."""
        return [self.next_delay_ns() for _ in range(n)]

    @property
    def max_delay_ns(self) -> int:
        c = self.config
        return c.latency_ns + c.jitter_ns + (c.reorder_delay_ns if c.reorder_probability else 0)

    @property
    def counters(self) -> dict[str, int]:
        return {
            "lost": self.lost,
            "delivered": self.delivered,
            "duplicated": self.duplicated,
            "reordered": self.reordered,
        }
