"""Holm's step-down adjustment (method.metrics.intervals.holm) against a hand-computed family, and the p-value of a
claim's interval (p_value) against scipy's t test."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats


class TestHolmAndPValues:
    """Holm's step-down adjustment against a hand-computed family, and the p-value against scipy's t tests."""

    def test_holm_by_hand(self):
        from method.metrics.intervals import holm

        # sorted: 0.005·4 = 0.02, 0.01·3 = 0.03, 0.03·2 = 0.06, 0.04·1 = 0.04 -> running max 0.06
        got = holm([0.01, 0.04, 0.03, 0.005])
        assert got.tolist() == pytest.approx([0.03, 0.06, 0.06, 0.02])
        # NaN is outside the family (m = 2) and stays NaN; the adjustment is capped at 1
        got = holm([0.2, float("nan"), 0.7])
        assert got[0] == pytest.approx(0.4) and math.isnan(got[1]) and got[2] == pytest.approx(0.7)
        assert holm([0.6, 0.9]).tolist() == pytest.approx([1.0, 1.0])

    def test_p_value_is_the_t_test(self):
        from method.metrics.intervals import crossed_interval, p_value

        rng = np.random.default_rng(4)
        x = rng.normal(0.05, 0.1, size=9)
        assert p_value(crossed_interval(x[None])) == pytest.approx(stats.ttest_1samp(x, 0).pvalue, rel=1e-9)
        # a two-seed, three-swatch design without a seed effect above the residual: the one-way test over the
        # swatch means with W − 1 = 2 degrees of freedom is not what the crossed interval does; check only its own
        # consistency: p < 0.05 exactly when the interval excludes 0
        for _ in range(50):
            d = rng.normal(rng.normal(0, 0.05), 0.05, size=(3, 5))
            iv = crossed_interval(d)
            assert (p_value(iv) < 0.05) == (iv.low > 0 or iv.high < 0)

    def test_degenerate_intervals(self):
        from method.metrics.intervals import Interval, p_value

        assert math.isnan(p_value(Interval(0.1, math.nan, math.nan, 0.0)))
        assert p_value(Interval(0.1, 0.1, 0.1, math.inf)) == 0.0
        assert p_value(Interval(0.0, 0.0, 0.0, math.inf)) == 1.0
