"""Map accuracy/completeness against a brute-force loop and analytic offsets."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from bench.metrics.mapquality import accuracy_completeness


def _naive_nn(q, r):
    return np.array([min(np.linalg.norm(a - b) for b in r) for a in q])


class TestAccuracyCompleteness:
    def test_matches_brute_force(self):
        rng = np.random.default_rng(0)
        pred, gt = rng.random((40, 3)), rng.random((55, 3))
        q = accuracy_completeness(torch.from_numpy(pred), gt, threshold_m=0.1)
        acc, comp = _naive_nn(pred, gt), _naive_nn(gt, pred)
        assert q.accuracy_mean_m == pytest.approx(acc.mean()) and q.accuracy_median_m == pytest.approx(np.median(acc))
        assert q.completeness_mean_m == pytest.approx(comp.mean())
        assert q.completeness_median_m == pytest.approx(np.median(comp))
        p, r = (acc < 0.1).mean(), (comp < 0.1).mean()
        assert (q.precision, q.recall) == (pytest.approx(p), pytest.approx(r))
        assert q.fscore == pytest.approx(2 * p * r / (p + r))

    def test_known_offset(self):
        # A grid shifted by 3 mm along its normal: every distance is 3 mm both ways.
        g = np.stack(np.meshgrid(np.arange(10) * 0.01, np.arange(10) * 0.01, [0.0]), -1).reshape(-1, 3)
        q = accuracy_completeness(g + [0, 0, 0.003], g, threshold_m=0.005)
        assert q.accuracy_mean_m == pytest.approx(0.003) and q.completeness_median_m == pytest.approx(0.003)
        assert q.precision == 1.0 and q.recall == 1.0
        # Half the ground truth missing from the prediction: completeness suffers, accuracy does not.
        q = accuracy_completeness(g[:50], g, threshold_m=0.005)
        assert q.accuracy_mean_m == 0.0 and q.recall == pytest.approx(0.5) and q.precision == 1.0

    def test_rejects_bad_input(self):
        p = np.zeros((3, 3))
        with pytest.raises(ValueError, match=r"pred_points: expected shape \(N, 3\)"):
            accuracy_completeness(np.zeros((3, 2)), p, 0.1)
        with pytest.raises(ValueError, match="gt_points: expected at least one point"):
            accuracy_completeness(p, np.zeros((0, 3)), 0.1)
        with pytest.raises(ValueError, match="threshold_m: expected a positive"):
            accuracy_completeness(p, p, 0.0)
        with pytest.raises(ValueError, match="gt_points: expected finite"):
            accuracy_completeness(p, p + np.nan, 0.1)
