"""Holm's step-down correction of a family of p-values, and the two-sided p-value a t interval implies.

Holm (1979), "A simple sequentially rejective multiple test procedure": sort the m p-values ascending,
p_(1) ≤ … ≤ p_(m); the adjusted value of the i-th smallest is max_{j ≤ i} min(1, (m − j + 1) p_(j)). Rejecting
where the adjusted value is below α controls the family-wise error rate at α under any dependence between the
tests (no independence assumption, unlike Šidák).

The p-value of a claim comes from the same t statistic as its interval (:mod:`method.metrics.intervals`):
an :class:`Interval` (mean, low, high, df) has half-width t_{df}(0.5 + level/2) · se, so se is recovered
from it and p = 2 · P(T_df > |mean| / se). p < 1 − level exactly when the interval excludes 0.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import stats

from method.metrics.intervals import LEVEL, Interval

__all__ = ["holm", "interval_p_value"]


def holm(p_values) -> np.ndarray:
    """Holm-adjusted p-values, in the input order.

    Args:
        p_values: (m,) p-values in [0, 1]; NaN entries (a test that could not be formed) are left NaN and do
            not count towards m.

    Returns:
        (m,) float64 adjusted p-values in [0, 1].

    Example:
        >>> holm([0.01, 0.04, 0.03, 0.005]).round(4).tolist()  # sorted: 0.005·4, 0.01·3, 0.03·2, 0.04·1
        [0.03, 0.06, 0.06, 0.02]
    """
    p = np.asarray(p_values, dtype=np.float64).ravel()
    out = np.full_like(p, np.nan)
    ok = np.isfinite(p)
    if (p[ok] < 0).any() or (p[ok] > 1).any():
        raise ValueError(f"p_values: expected values in [0, 1], got {p}")
    idx = np.flatnonzero(ok)
    m = idx.size
    if m == 0:
        return out
    order = idx[np.argsort(p[idx], kind="stable")]  # ascending
    scaled = np.minimum(1.0, (m - np.arange(m)) * p[order])  # (m − j + 1) p_(j), j from 1
    out[order] = np.maximum.accumulate(scaled)  # monotone: never below an earlier (smaller) one
    return out


def interval_p_value(interval: Interval, level: float = LEVEL) -> float:
    """Two-sided p-value of "mean = 0" implied by a t interval (module docstring); NaN without an interval.

    A zero-width interval (every paired difference identical, df = ∞) gives 0 for a non-zero mean, 1 for 0.

    Example:
        >>> from method.metrics.intervals import crossed_interval
        >>> round(interval_p_value(crossed_interval([[0.1, 0.3, 0.2]])), 4)  # t = 0.2 / (0.1/√3), df 2
        0.0742
    """
    mean, low, high, df = interval
    if not (math.isfinite(low) and math.isfinite(high)):
        return math.nan
    half = 0.5 * (high - low)
    if half <= 0:
        return 0.0 if mean != 0 else 1.0
    q = stats.t.ppf(0.5 + level / 2, df) if math.isfinite(df) else stats.norm.ppf(0.5 + level / 2)
    se = half / q
    t = abs(mean) / se
    return float(2 * (stats.t.sf(t, df) if math.isfinite(df) else stats.norm.sf(t)))
