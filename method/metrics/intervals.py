"""95 % intervals over seeds and over seeds × swatches, and the verdict a claim gets from its interval.

Two questions, one rule each (written once; the materials track and its tests use these):

- **A loss's score** (a table cell): the mean over seeds of the per-seed mean over swatches, with Student's
  t interval over the seeds (:func:`seed_interval`; no interval from a single seed).
- **A claim "A beats B"**: the paired difference d[s, w] = score_A(seed s, swatch w) − score_B(s, w) on the same
  seeds and swatches. Seeds (training randomness) and swatches (the test materials) are two crossed random
  factors, so the variance of the grand mean is estimated from the two-way ANOVA mean squares without
  replication (:func:`crossed_interval`):

      MS_seed = W Σ_s (r_s − m)²/(S − 1),  MS_sw = S Σ_w (c_w − m)²/(W − 1),
      MS_res = Σ (d_sw − r_s − c_w + m)² / ((S − 1)(W − 1)),
      Var(m) = [max(MS_seed − MS_res, 0) + max(MS_sw − MS_res, 0) + MS_res] / (S W)

  (the seed, swatch and residual components σ²_s/S + σ²_w/W + σ²_e/(SW), each clamped at 0), with
  Satterthwaite's degrees of freedom for that combination of mean squares and a t quantile. One factor
  with a single level reduces it to the one-way t interval over the other.
- **Verdict** (:func:`verdict`): ``supports`` when the interval lies above 0, ``contradicts`` when it lies
  below 0, else ``inconclusive``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from scipy import stats

LEVEL = 0.95
"""Coverage of every interval."""


class Interval(NamedTuple):
    """A mean with its two-sided LEVEL interval (NaN bounds where none can be formed) and degrees of freedom."""

    mean: float
    low: float
    high: float
    df: float


def _t_interval(mean: float, var_of_mean: float, df: float, level: float) -> Interval:
    if not (df > 0 and math.isfinite(var_of_mean)):
        return Interval(mean, math.nan, math.nan, df)
    half = stats.t.ppf(0.5 + level / 2, df) * math.sqrt(max(var_of_mean, 0.0))
    return Interval(mean, mean - half, mean + half, df)


def seed_interval(per_seed, level: float = LEVEL) -> Interval:
    """Mean of per-seed values (S,) with Student's t interval (S − 1 degrees of freedom; NaN bounds for S < 2).

    Example:
        >>> iv = seed_interval([0.70, 0.72, 0.74])
        >>> round(iv.mean, 3), round(iv.low, 4), round(iv.high, 4)  # 0.72 ± t(0.975, 2) · 0.02/√3
        (0.72, 0.6703, 0.7697)
    """
    x = np.asarray(per_seed, dtype=np.float64).ravel()
    if x.size == 0 or not np.isfinite(x).all():
        raise ValueError(f"per_seed: expected finite values, got {x}")
    if x.size < 2:
        return Interval(float(x.mean()), math.nan, math.nan, 0.0)
    return _t_interval(float(x.mean()), float(x.var(ddof=1)) / x.size, x.size - 1.0, level)


def crossed_interval(diff, level: float = LEVEL) -> Interval:
    """Grand mean of ``diff`` (S seeds, W swatches) with the crossed two-factor interval (module docstring).

    Args:
        diff: (S, W) paired differences (or any per-(seed, swatch) values), finite.
    Returns:
        :class:`Interval`; S = W = 1 gives NaN bounds.
    """
    d = np.asarray(diff, dtype=np.float64)
    if d.ndim != 2 or d.size == 0 or not np.isfinite(d).all():
        raise ValueError(f"diff: expected a finite (seeds, swatches) array, got shape {d.shape}")
    S, W = d.shape
    m = float(d.mean())
    if S == 1 and W == 1:
        return Interval(m, math.nan, math.nan, 0.0)
    if S == 1 or W == 1:  # one factor: the one-way t interval over the other
        return _t_interval(m, float(d.ravel().var(ddof=1)) / d.size, d.size - 1.0, level)
    r = d.mean(axis=1, keepdims=True)  # (S, 1) seed means
    c = d.mean(axis=0, keepdims=True)  # (1, W) swatch means
    ms_seed = W * float(((r - m) ** 2).sum()) / (S - 1)
    ms_sw = S * float(((c - m) ** 2).sum()) / (W - 1)
    df_res = (S - 1) * (W - 1)
    ms_res = float(((d - r - c + m) ** 2).sum()) / df_res
    # Var(m)·SW as a combination Σ a_k MS_k of mean squares (components clamped at 0), and its Satterthwaite df
    terms = []  # (coefficient, mean square, df)
    coef_res = 1.0
    if ms_seed > ms_res:
        terms.append((1.0, ms_seed, S - 1))
        coef_res -= 1.0
    if ms_sw > ms_res:
        terms.append((1.0, ms_sw, W - 1))
        coef_res -= 1.0
    terms.append((coef_res, ms_res, df_res))
    total = sum(a * ms for a, ms, _ in terms)
    if total <= 0:  # every difference identical: no spread, a zero-width interval
        return Interval(m, m, m, math.inf)
    denom = sum((a * ms) ** 2 / df for a, ms, df in terms if a != 0)
    df = total**2 / denom if denom > 0 else math.inf
    return _t_interval(m, total / (S * W), df, level)


def verdict(interval: Interval) -> str:
    """``supports`` if the interval excludes 0 from above, ``contradicts`` from below, else ``inconclusive``.

    Example:
        >>> verdict(Interval(0.02, 0.005, 0.035, 4.0)), verdict(Interval(-0.02, -0.03, -0.01, 4.0))
        ('supports', 'contradicts')
        >>> verdict(Interval(0.02, -0.01, 0.05, 4.0)), verdict(Interval(0.02, float("nan"), float("nan"), 0.0))
        ('inconclusive', 'inconclusive')
    """
    if interval.low > 0:
        return "supports"
    if interval.high < 0:
        return "contradicts"
    return "inconclusive"


def p_value(interval: Interval, level: float = LEVEL) -> float:
    """Two-sided p-value of "mean = 0" from a t interval made at ``level``: se = half-width / t_q(df),
    p = 2 · P(T_df > |mean| / se). NaN where the interval has no bounds; a zero-width interval (every difference
    identical) gives 0 for a non-zero mean and 1 for a zero one.

    Example:
        >>> iv = crossed_interval([[0.1, 0.3, 0.2, 0.4]])  # one seed: the one-sample t test over 4 swatches
        >>> round(p_value(iv), 4)  # scipy.stats.ttest_1samp([0.1, 0.3, 0.2, 0.4], 0).pvalue
        0.0305
    """
    if not (math.isfinite(interval.low) and math.isfinite(interval.high)) or not interval.df > 0:
        return math.nan
    half = (interval.high - interval.low) / 2
    if half <= 0:
        return 0.0 if interval.mean != 0 else 1.0
    se = half / stats.t.ppf(0.5 + level / 2, interval.df)
    return float(2 * stats.t.sf(abs(interval.mean) / se, interval.df))


def holm(p_values) -> np.ndarray:
    """Holm's step-down adjustment of a family of p-values (Holm 1979): sorted ascending p_(1) ≤ … ≤ p_(m),
    adjusted p_(i) = max_{j ≤ i} min(1, (m − j + 1) p_(j)). NaN entries are not part of the family (m counts the
    finite ones) and stay NaN.

    Example:
        >>> holm([0.01, 0.04, 0.03, 0.005]).round(4).tolist()
        [0.03, 0.06, 0.06, 0.02]
    """
    p = np.asarray(p_values, dtype=np.float64).ravel()
    out = np.full(p.shape, np.nan)
    idx = np.flatnonzero(np.isfinite(p))
    m = idx.size
    if m == 0:
        return out
    order = idx[np.argsort(p[idx], kind="stable")]
    adjusted = np.maximum.accumulate(np.minimum(1.0, (m - np.arange(m)) * p[order]))
    out[order] = adjusted
    return out
