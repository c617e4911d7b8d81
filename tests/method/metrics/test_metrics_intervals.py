"""Intervals and verdicts (method.metrics.intervals) on synthetic per-seed numbers: win, loss, overlap, coverage."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from method.metrics.intervals import crossed_interval, seed_interval, verdict


def crossed(rng, S, W, mean, sd_seed, sd_swatch, sd_res):
    """d[s, w] = mean + a_s + b_w + e_sw, the crossed random-effects model the interval assumes."""
    return (mean + sd_seed * rng.standard_normal((S, 1)) + sd_swatch * rng.standard_normal((1, W))
            + sd_res * rng.standard_normal((S, W)))


def test_seed_interval_is_students_t():
    x = np.array([0.71, 0.74, 0.69, 0.73, 0.75])
    iv = seed_interval(x)
    lo, hi = stats.t.interval(0.95, df=4, loc=x.mean(), scale=stats.sem(x))
    assert (iv.mean, iv.df) == (pytest.approx(x.mean()), 4.0)
    assert iv.low == pytest.approx(lo, abs=1e-14) and iv.high == pytest.approx(hi, abs=1e-14)
    one = seed_interval([0.7])
    assert one.mean == 0.7 and math.isnan(one.low) and verdict(one) == "inconclusive"
    with pytest.raises(ValueError, match="per_seed: expected finite"):
        seed_interval([0.7, float("nan")])


def test_crossed_interval_by_hand_on_a_2x2_table():
    # d = [[1, 2], [3, 4]]: m = 2.5, seed means (1.5, 3.5), swatch means (2, 3), residuals 0;
    # MS_seed = 2·(1 + 1)/1 = 4, MS_sw = 2·(0.25 + 0.25)/1 = 1, MS_res = 0 ⇒ Var(m) = (4 + 1 − 0)/4 = 1.25,
    # Satterthwaite df = 5² / (4²/1 + 1²/1) = 25/17.
    iv = crossed_interval([[1.0, 2.0], [3.0, 4.0]])
    half = stats.t.ppf(0.975, 25 / 17) * math.sqrt(1.25)
    assert iv.mean == 2.5 and iv.df == pytest.approx(25 / 17)
    assert (iv.low, iv.high) == (pytest.approx(2.5 - half), pytest.approx(2.5 + half))


def test_one_level_of_a_factor_reduces_to_the_one_way_interval():
    rng = np.random.default_rng(0)
    col = rng.standard_normal((5, 1))
    assert crossed_interval(col) == pytest.approx(seed_interval(col[:, 0]))
    assert crossed_interval(col.T) == pytest.approx(seed_interval(col[:, 0]))
    assert math.isnan(crossed_interval([[0.3]]).low)
    flat = crossed_interval(np.full((3, 4), 0.2))  # no spread: a zero-width interval (up to rounding)
    assert flat[:3] == pytest.approx((0.2, 0.2, 0.2), abs=1e-12) and verdict(flat) == "supports"


@pytest.mark.parametrize("case, mean, want", [("clear win", 0.05, "supports"), ("clear loss", -0.05, "contradicts"),
                                              ("overlap", 0.004, "inconclusive")])
def test_verdicts_on_synthetic_seed_by_swatch_differences(case, mean, want):
    # 5 seeds × 32 swatches; seed sd 0.01, swatch sd 0.02, residual sd 0.01: the interval's half-width is about
    # t · √(0.01²/5 + 0.02²/32 + 0.01²/160) ≈ 0.014, so ±0.05 is far outside it and 0.004 well inside
    rng = np.random.default_rng(42)
    iv = crossed_interval(crossed(rng, 5, 32, mean, 0.01, 0.02, 0.01))
    assert verdict(iv) == want, (case, iv)
    assert iv.low < iv.mean < iv.high


def test_coverage_of_the_crossed_interval_and_why_pooling_is_wrong():
    """1000 simulated experiments (5 seeds × 32 swatches, the default profile's shape) with a seed effect:
    the crossed interval covers the true mean 95 % of the time (binomial sd 0.7 %: accept [0.925, 0.975]),
    while a t interval over the 160 pairs as if they were independent covers far less (< 0.8): it ignores
    that the pairs of one seed share that seed's network."""
    rng = np.random.default_rng(7)
    hits = pooled_hits = 0
    n = 1000
    for _ in range(n):
        d = crossed(rng, 5, 32, 0.0, 0.02, 0.01, 0.01)
        iv = crossed_interval(d)
        hits += iv.low <= 0.0 <= iv.high
        pooled = stats.t.interval(0.95, df=d.size - 1, loc=d.mean(), scale=stats.sem(d.ravel()))
        pooled_hits += pooled[0] <= 0.0 <= pooled[1]
    assert 0.925 <= hits / n <= 0.975, hits / n
    assert pooled_hits / n < 0.8, pooled_hits / n
