"""Simulated time: integer nanoseconds, ticks of a fixed rate."""

from __future__ import annotations

from dataclasses import dataclass

from bus.errors import ConfigError

NS_PER_S = 1_000_000_000


@dataclass(frozen=True)
class TickClock:
    """A clock ticking at ``rate_hz``; tick ``k`` is at ``k * period_ns`` nanoseconds."""

    rate_hz: float

    def __post_init__(self) -> None:
        if self.rate_hz <= 0 or NS_PER_S % round(NS_PER_S / self.rate_hz) != 0:
            raise ConfigError(
                f"rate {self.rate_hz} Hz does not give a whole number of nanoseconds per tick "
                "dividing one second; use a rate such as 500, 1000, 2000 Hz"
            )

    @property
    def period_ns(self) -> int:
        return round(NS_PER_S / self.rate_hz)

    @property
    def period_s(self) -> float:
        return self.period_ns / NS_PER_S

    def t_ns(self, tick: int) -> int:
        return tick * self.period_ns

    def ticks_for(self, duration_s: float) -> int:
        return round(duration_s * NS_PER_S) // self.period_ns


def substeps(outer: TickClock, inner: TickClock) -> int:
    """How many ``inner`` ticks fit in one ``outer`` tick (must be a whole number)."""
    if outer.period_ns % inner.period_ns:
        raise ConfigError(
            f"{inner.rate_hz} Hz does not divide into {outer.rate_hz} Hz ticks; "
            "make the faster rate an integer multiple of the slower one"
        )
    return outer.period_ns // inner.period_ns
