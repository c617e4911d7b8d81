"""Reconstructed-map quality: accuracy and completeness (Aanæs et al. 2016, DTU protocol).

accuracy: distance from each predicted point to the nearest ground-truth point; completeness: from each
ground-truth point to the nearest predicted point (metres, scipy cKDTree, exact nearest neighbour).
precision / recall are the fractions of those distances below ``threshold_m``; fscore their harmonic mean.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.spatial import cKDTree

from bench.metrics._arrays import finite_float64


@dataclasses.dataclass(frozen=True)
class MapQuality:
    accuracy_mean_m: float
    accuracy_median_m: float
    completeness_mean_m: float
    completeness_median_m: float
    precision: float
    """Fraction of predicted points within threshold_m of the ground truth."""
    recall: float
    """Fraction of ground-truth points within threshold_m of the prediction."""
    fscore: float
    threshold_m: float

    def to_dict(self) -> dict[str, float]:
        return dataclasses.asdict(self)


def _points(p, name: str) -> np.ndarray:
    return finite_float64(p, "N 3", name, "points")


def nearest_distances(query: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """(Q,) distance from each query point (Q,3) to its nearest reference point (R,3)."""
    return cKDTree(reference).query(query, k=1)[0]


def accuracy_completeness(pred_points, gt_points, threshold_m: float) -> MapQuality:
    """Accuracy/completeness of a point map against ground-truth surface samples.

    Args:
        pred_points: (N,3) reconstructed points (m, world frame); tensor or array.
        gt_points: (M,3) ground-truth points in the same frame.
        threshold_m: distance (m, > 0) under which a point counts as correct.

    Returns:
        MapQuality (distances in metres, fractions in [0, 1]).

    Example:
        >>> q = accuracy_completeness(np.zeros((1, 3)), np.array([[0., 0., 0.], [0., 0., 1.]]), 0.5)
        >>> q.accuracy_mean_m, q.completeness_mean_m, q.recall
        (0.0, 0.5, 0.5)
    """
    if not (threshold_m > 0 and np.isfinite(threshold_m)):
        raise ValueError(f"threshold_m: expected a positive finite distance (m), got {threshold_m}")
    pred = _points(pred_points, "pred_points")
    gt = _points(gt_points, "gt_points")
    acc = nearest_distances(pred, gt)
    comp = nearest_distances(gt, pred)
    precision = float((acc < threshold_m).mean())
    recall = float((comp < threshold_m).mean())
    f = 2 * precision * recall / (precision + recall) if precision + recall > 0 else 0.0
    return MapQuality(
        float(acc.mean()), float(np.median(acc)), float(comp.mean()), float(np.median(comp)),
        precision, recall, f, float(threshold_m),
    )
