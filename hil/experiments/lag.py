"""The delay of one signal behind another by cross-correlation, honest about its limits.

A cross-correlation searched over a finite window always has a largest value; when it lies on
the window's edge the search has saturated, and the edge is not a delay. :func:`lag_by_xcorr`
returns a :class:`Lag` that carries a number only when the peak is inside the window and the
signals do correlate, and otherwise the reason.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from bus.errors import MeasurementError

MIN_LAG_CORRELATION = 0.5
"""Below this normalised correlation at its peak, ``y`` is not a delayed copy of ``ref``."""


@dataclass(frozen=True)
class Lag:
    """A cross-correlation delay of ``y`` behind ``ref``, or why there is none.

    ``seconds`` (> 0: ``y`` lags) is ``None`` exactly when ``reason`` says why the delay is not
    measurable: the correlation's peak lies on the edge of the search window (the delay is
    beyond it, or ``y`` is not a delayed copy: the edge is where a saturated search stops, not
    a lag), or ``y`` does not correlate with ``ref``. ``correlation`` is the normalised
    correlation (−1…1) at the peak, NaN when a signal is constant.
    """

    seconds: float | None
    correlation: float
    reason: str | None = None

    @property
    def ms(self) -> float | None:
        return None if self.seconds is None else 1e3 * self.seconds

    def as_dict(self, prefix: str = "lag") -> dict[str, float | str | None]:
        """``{prefix}_ms`` (None when not measurable), ``{prefix}_correlation``,
        ``{prefix}_error`` (the reason, or None): the summary fields of one lag."""
        return {
            f"{prefix}_ms": self.ms,
            f"{prefix}_correlation": self.correlation,
            f"{prefix}_error": self.reason,
        }


def lag_by_xcorr(
    t_s: np.ndarray,
    ref: np.ndarray,
    y: np.ndarray,
    max_lag_s: float = 0.2,
    min_correlation: float = MIN_LAG_CORRELATION,
) -> Lag:
    """Delay of ``y`` behind ``ref`` from the peak of their normalised cross-correlation over
    lags in ±``max_lag_s``, refined to a fraction of a sample by a parabola through the peak.

    ``t_s`` is uniformly sampled (s); NaNs count as the signal's mean. A peak on the window's
    edge, or one below ``min_correlation``, gives a :class:`Lag` without ``seconds`` and with
    the reason. Raises :class:`MeasurementError` for signals it cannot measure on.
    """
    t_s, ref, y = np.asarray(t_s, float), np.asarray(ref, float), np.asarray(y, float)
    if not (len(t_s) == len(ref) == len(y)):
        raise MeasurementError(
            f"lag_by_xcorr: t_s, ref and y have {len(t_s)}, {len(ref)}, {len(y)} samples;"
            " pass equally long arrays"
        )
    if len(t_s) < 3:
        raise MeasurementError(f"lag_by_xcorr: {len(t_s)} samples; pass at least 3")
    steps = np.diff(t_s)
    dt = float(np.mean(steps))
    if dt <= 0 or np.max(np.abs(steps - dt)) > 1e-6 * dt:
        raise MeasurementError(
            "lag_by_xcorr: t_s is not uniformly sampled; pass one contiguous window"
        )
    n = round(max_lag_s / dt)
    m = len(t_s)
    if n < 1 or 2 * n >= m:
        raise MeasurementError(
            f"lag_by_xcorr: a ±{max_lag_s * 1e3:g} ms window needs between 1 sample and half"
            f" the {m} samples ({dt * 1e3:g} ms apart); pass a longer record or another window"
        )
    r = np.nan_to_num(ref - np.nanmean(ref))
    z = np.nan_to_num(y - np.nanmean(y))
    lags = range(-n, n + 1)
    cc = np.empty(len(lags))
    for k, L in enumerate(lags):
        a, b = r[max(0, -L) : m - max(0, L)], z[max(0, L) : m - max(0, -L)]
        den = math.sqrt(float(np.dot(a, a)) * float(np.dot(b, b)))
        cc[k] = float(np.dot(a, b)) / den if den > 0 else math.nan
    if not np.all(np.isfinite(cc)):
        return Lag(None, math.nan, "a signal is constant over the window: no delay to measure")
    i = int(np.argmax(cc))
    peak = float(cc[i])
    window = f"±{max_lag_s * 1e3:g} ms"
    edge = i == 0 or i == len(cc) - 1
    where = f"at the window's edge ({lags[i] * dt * 1e3:+g} ms of {window})"
    if peak < min_correlation:
        return Lag(
            None,
            peak,
            f"no correlation: the best normalised correlation within {window} is {peak:.2f}"
            f" (< {min_correlation:g}){', ' + where if edge else ''};"
            " y is not a delayed copy of ref",
        )
    if edge:
        return Lag(
            None,
            peak,
            f"peak {where}: the delay is beyond the window or y is not a delayed copy of ref;"
            " not a lag",
        )
    y0, y1, y2 = cc[i - 1], cc[i], cc[i + 1]
    den = y0 - 2 * y1 + y2
    frac = 0.5 * (y0 - y2) / den if den != 0 else 0.0
    return Lag(float((lags[i] + frac) * dt), peak)
