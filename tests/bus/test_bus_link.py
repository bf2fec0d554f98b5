"""Seeded link model: latency, jitter, loss, duplication, reordering."""

from __future__ import annotations

import math

import pytest
from pydantic import ValidationError

from bus.config import LinkConfig
from bus.link import HELD, LOST, ONCE, TWICE, LinkModel


def test_latency_and_jitter_bounds() -> None:
    cfg = LinkConfig(latency_ns=7_500_000, jitter_ns=500_000)
    link = LinkModel.for_link(cfg, 1, "pc")
    delays = [d for d in link.delays_ns(5000) if d is not None]
    assert len(delays) == 5000
    assert min(delays) >= 7_500_000 and max(delays) <= 8_000_000
    assert min(delays) < 7_510_000 and max(delays) > 7_990_000  # the whole range is used
    assert all(isinstance(d, int) for d in delays)


def test_zero_jitter_is_exact() -> None:
    link = LinkModel.for_link(LinkConfig(latency_ns=1_000_000), 1, "x")
    assert set(link.delays_ns(100)) == {1_000_000}


def test_loss_rate_within_binomial_tolerance() -> None:
    n, p = 20_000, 0.1
    link = LinkModel.for_link(LinkConfig(loss_probability=p), 42, "lossy")
    lost = sum(d is None for d in link.delays_ns(n))
    assert abs(lost - n * p) < 5 * math.sqrt(n * p * (1 - p))
    assert link.counters == {"lost": lost, "delivered": n - lost, "duplicated": 0, "reordered": 0}


def test_outcome_rates_within_binomial_tolerance_and_counted() -> None:
    n = 30_000
    cfg = LinkConfig(
        latency_ns=1_000_000,
        jitter_ns=200_000,
        loss_probability=0.05,
        duplicate_probability=0.1,
        reorder_probability=0.15,
        reorder_delay_ns=4_000_000,
    )
    link = LinkModel.for_link(cfg, 3, "faulty")
    draws = [link.next_delivery() for _ in range(n)]
    seen = {o: [d for oc, d in draws if oc == o] for o in (LOST, ONCE, TWICE, HELD)}
    for outcome, p in ((LOST, 0.05), (TWICE, 0.1), (HELD, 0.15)):
        assert abs(len(seen[outcome]) - n * p) < 5 * math.sqrt(n * p * (1 - p)), outcome
    assert link.counters == {
        "lost": len(seen[LOST]),
        "delivered": n - len(seen[LOST]),
        "duplicated": len(seen[TWICE]),
        "reordered": len(seen[HELD]),
    }
    assert set(seen[LOST]) == {0}
    for outcome in (ONCE, TWICE):
        assert min(seen[outcome]) >= 1_000_000 and max(seen[outcome]) <= 1_200_000
    assert min(seen[HELD]) >= 5_000_000 and max(seen[HELD]) <= 5_200_000
    assert link.max_delay_ns == 5_200_000


def test_duplication_and_reordering_off_give_the_lossy_link_stream() -> None:
    lossy = LinkConfig(latency_ns=10, jitter_ns=99, loss_probability=0.3)
    also = lossy.model_copy(update={"reorder_delay_ns": 123})
    assert LinkModel.for_link(lossy, 4, "l").delays_ns(3000) == LinkModel.for_link(
        also, 4, "l"
    ).delays_ns(3000)


def test_outcome_probabilities_must_leave_room() -> None:
    with pytest.raises(ValidationError, match="must be below 1"):
        LinkConfig(loss_probability=0.5, duplicate_probability=0.3, reorder_probability=0.2)


def test_same_seed_same_sequence_other_seed_other() -> None:
    cfg = LinkConfig(latency_ns=0, jitter_ns=1_000, loss_probability=0.2)
    a = LinkModel.for_link(cfg, 5, "pc").delays_ns(3000)
    b = LinkModel.for_link(cfg, 5, "pc").delays_ns(3000)
    c = LinkModel.for_link(cfg, 6, "pc").delays_ns(3000)
    d = LinkModel.for_link(cfg, 5, "other").delays_ns(3000)
    assert a == b and a != c and a != d


def test_batching_does_not_change_the_sequence() -> None:
    cfg = LinkConfig(latency_ns=10, jitter_ns=99, loss_probability=0.3)
    ref = LinkModel.for_link(cfg, 9, "l").delays_ns(2500)
    chunked = LinkModel.for_link(cfg, 9, "l")
    got: list[int | None] = []
    for n in (1, 7, 1000, 3, 1489):
        got += chunked.delays_ns(n)
    assert got == ref
