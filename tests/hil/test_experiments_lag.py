"""The cross-correlation lag on synthetic signals: a number only when there is a delay to read."""

from __future__ import annotations

import numpy as np
import pytest

from bus.errors import HilError, MeasurementError
from hil.experiments.lag import lag_by_xcorr

DT_S = 1e-3
WINDOW_S = 0.1


def _t(duration_s: float = 3.0) -> np.ndarray:
    return np.arange(round(duration_s / DT_S)) * DT_S


def _multisine(
    t: np.ndarray, delay_s: float = 0.0, freqs: tuple[float, ...] = (0.7, 1.3, 2.9, 4.1)
) -> np.ndarray:
    """A smooth signal of a few incommensurate sines, delayed by ``delay_s``."""
    rng = np.random.default_rng(7)
    phases = rng.uniform(0, 2 * np.pi, len(freqs))
    return np.sum(
        [np.sin(2 * np.pi * f * (t - delay_s) + p) for f, p in zip(freqs, phases, strict=True)],
        axis=0,
    )


@pytest.mark.parametrize("delay_s", [0.0234, -0.0371, 0.0, 0.0915])
def test_a_lag_inside_the_window_is_recovered_within_a_tick(delay_s: float) -> None:
    t = _t()
    noise = np.random.default_rng(3).normal(0, 0.05, len(t))
    lag = lag_by_xcorr(t, _multisine(t), _multisine(t, delay_s) + noise, WINDOW_S)
    assert lag.reason is None
    assert lag.seconds is not None and abs(lag.seconds - delay_s) < DT_S
    assert lag.correlation > 0.95
    assert lag.as_dict()["lag_ms"] == pytest.approx(1e3 * lag.seconds)


@pytest.mark.parametrize("delay_s", [0.01, -0.032])
def test_a_sine_over_a_fraction_of_periods_is_not_pulled_toward_zero(delay_s: float) -> None:
    """The holding window holds 2.8 periods of 1 Hz: an unnormalised correlation read a 10 ms
    delay there as 0 ms and −32 ms as −21 ms (the overlap's ends weigh differently per lag)."""
    t = 2.7 + _t(2.8)
    lag = lag_by_xcorr(t, np.sin(2 * np.pi * t), np.sin(2 * np.pi * (t - delay_s)), WINDOW_S)
    assert lag.seconds is not None and abs(lag.seconds - delay_s) < DT_S


@pytest.mark.parametrize("delay_s", [0.15, -0.2])
def test_a_lag_beyond_the_window_is_not_a_number(delay_s: float) -> None:
    t = _t()
    slow = (0.3, 0.7, 1.1)  # still well correlated 100 ms away from the true delay
    lag = lag_by_xcorr(t, _multisine(t, 0.0, slow), _multisine(t, delay_s, slow), WINDOW_S)
    assert lag.seconds is None and lag.ms is None
    assert lag.correlation > 0.5
    assert lag.reason is not None and "edge" in lag.reason
    d = lag.as_dict("held_lag")
    assert d["held_lag_ms"] is None and d["held_lag_error"] == lag.reason


def test_a_sine_shifted_by_a_quarter_period_saturates_the_window() -> None:
    """The holding failure's shape: a 1 Hz τ whose phase is off by ~80° (not a delayed copy
    within ±100 ms): the old search returned −100.0 ms, the edge."""
    t = _t()
    ref = np.sin(2 * np.pi * t)
    y = np.sin(2 * np.pi * t + np.deg2rad(78))
    lag = lag_by_xcorr(t, ref, y, WINDOW_S)
    assert lag.seconds is None and lag.reason is not None and "-100 ms" in lag.reason


def test_uncorrelated_signals_have_no_lag() -> None:
    t = _t()
    rng = np.random.default_rng(11)
    lag = lag_by_xcorr(t, rng.normal(size=len(t)), rng.normal(size=len(t)), WINDOW_S)
    assert lag.seconds is None
    assert lag.reason is not None and lag.reason.startswith("no correlation")
    assert abs(lag.correlation) < 0.2


def test_a_constant_signal_has_no_lag() -> None:
    t = _t()
    lag = lag_by_xcorr(t, _multisine(t), np.full(len(t), 2.0), WINDOW_S)
    assert lag.seconds is None and lag.reason is not None and "constant" in lag.reason


def test_signals_it_cannot_measure_on_are_errors() -> None:
    t = _t(0.15)
    x = np.sin(t)
    with pytest.raises(MeasurementError, match="samples"):
        lag_by_xcorr(t, x, x[:-1], WINDOW_S)
    with pytest.raises(MeasurementError, match="window"):
        lag_by_xcorr(t, x, x, WINDOW_S)  # 150 samples cannot hold a ±100-sample search
    gappy = np.concatenate([t[:50], t[60:]])
    with pytest.raises(HilError, match="uniformly"):
        lag_by_xcorr(gappy, np.sin(gappy), np.sin(gappy), 0.01)
