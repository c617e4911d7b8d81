"""Holm's step-down correction and the p-value of a t interval."""

from __future__ import annotations

import math

import numpy as np
import pytest

from method.metrics.holm import holm, interval_p_value
from method.metrics.intervals import Interval, crossed_interval


class TestHolm:
    def test_hand_computed_family(self):
        # m = 4, sorted p: 0.005 (×4 = 0.02), 0.01 (×3 = 0.03), 0.03 (×2 = 0.06), 0.04 (×1 = 0.04 → 0.06: monotone)
        got = holm([0.01, 0.04, 0.03, 0.005])
        np.testing.assert_allclose(got, [0.03, 0.06, 0.06, 0.02], rtol=0, atol=1e-15)

    def test_capped_at_one_and_nan_left_out(self):
        # NaN does not count towards m: m = 2, sorted 0.3 (×2 = 0.6), 0.7 (×1 = 0.7)
        got = holm([0.7, math.nan, 0.3])
        np.testing.assert_allclose(got, [0.7, math.nan, 0.6])
        assert holm([0.6, 0.9]).tolist() == [1.0, 1.0]

    def test_single_test_is_unchanged(self):
        assert holm([0.0123]).tolist() == [0.0123]

    def test_rejects_out_of_range(self):
        with pytest.raises(ValueError, match=r"expected values in \[0, 1\]"):
            holm([0.2, 1.5])


class TestIntervalPValue:
    def test_one_way_t(self):
        # values 0.1, 0.3, 0.2: mean 0.2, sd 0.1, se 0.1/√3, t = 2√3 ≈ 3.464 on 2 df: p = 2·sf(3.464; 2) = 0.0742
        p = interval_p_value(crossed_interval([[0.1, 0.3, 0.2]]))
        assert abs(p - 0.07418) < 1e-4

    def test_p_below_005_exactly_when_the_interval_excludes_0(self):
        rng = np.random.default_rng(0)
        for _ in range(50):
            d = rng.normal(rng.normal(0, 0.05), 0.05, size=(3, 6))
            iv = crossed_interval(d)
            p = interval_p_value(iv)
            assert (p < 0.05) == (iv.low > 0 or iv.high < 0), (iv, p)

    def test_no_interval_and_zero_width(self):
        assert math.isnan(interval_p_value(Interval(0.1, math.nan, math.nan, 0.0)))
        assert interval_p_value(Interval(0.1, 0.1, 0.1, math.inf)) == 0.0
