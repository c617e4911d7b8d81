"""bench.metrics.surface_samples: samples lie on the analytic room, one per voxel; a map of them scores perfectly."""

from __future__ import annotations

import numpy as np
import pytest

from bench.metrics.surface_samples import GT_VOXEL_M, analytic_scene, points_cam, score_map, surface_samples
from bench.tracks.geometry import _synthetic_sequence


def test_gt_points_lie_on_the_room_surfaces():
    seq = _synthetic_sequence(24, 32, 2)
    seq["gt_scale"] = np.array(2)
    pts = surface_samples(seq, 2)
    # every point of the box room's walls/floor/objects: the room interior bounds hold (4 × 3 × 2.5 m)
    assert len(pts) > 100
    assert (np.abs(pts[:, 0]) <= 2.0 + 1e-4).all() and (np.abs(pts[:, 1]) <= 1.5 + 1e-4).all()
    assert (pts[:, 2] >= -1e-4).all() and (pts[:, 2] <= 2.5 + 1e-4).all()
    # one point per 5 mm voxel
    keys = np.floor(pts / GT_VOXEL_M).astype(np.int64)
    assert len(np.unique(keys, axis=0)) == len(pts)


def test_the_samples_as_a_map_score_perfectly():
    seq = _synthetic_sequence(24, 32, 2)
    gt = surface_samples(seq, 2)
    q = score_map(gt, gt, seq)
    assert q["recall"] == 1.0 and q["precision"] == 1.0 and q["accuracy_mean_m"] == 0.0
    assert q["surface_error_mean_m"] < 1e-9  # ray-cast points lie on the surface (float64)
    assert "surface_error_mean_m" not in score_map(gt, gt, {k: v for k, v in seq.items() if k != "gt_scale"})
    assert analytic_scene({"depth": seq["depth"]}) is None


def test_points_cam_naive_reference():
    # each pixel (col, row) with depth z back-projects to ((col − cx) z / fx, (row − cy) z / fy, z)
    rng = np.random.default_rng(0)
    K = np.array([[30.0, 0.0, 3.5], [0.0, 28.0, 2.5], [0.0, 0.0, 1.0]])
    depth = rng.uniform(0.5, 3.0, (6, 8)) * (rng.random((6, 8)) > 0.3)
    keep = rng.random((6, 8)) > 0.2
    ref = [((c - 3.5) * depth[r, c] / 30.0, (r - 2.5) * depth[r, c] / 28.0, depth[r, c])
           for r in range(6) for c in range(8) if depth[r, c] > 0 and keep[r, c]]
    assert points_cam(depth, K, keep) == pytest.approx(np.array(ref), rel=1e-12)


def test_prefixes_are_the_samples_of_each_length():
    # a naive reference: each length on its own, every frame back-projected at its pose, one point per voxel
    # (the first in frame order), the lengths' frames rendered once by surface_samples_prefixes
    from bench.metrics.surface_samples import surface_samples_prefixes

    seq = _synthetic_sequence(12, 16, 4)
    seq["gt_scale"] = np.array(1)
    got = surface_samples_prefixes(seq, [3, 1, 3])
    assert sorted(got) == [1, 3]
    for L in (1, 3):
        pts = []
        for i in range(L):
            T = seq["poses"][i].astype(np.float64)
            pts.append(points_cam(seq["depth"][i].astype(np.float64), seq["K"].astype(np.float64)) @ T[:3, :3].T
                       + T[:3, 3])
        p = np.concatenate(pts)
        keys = np.floor(p / GT_VOXEL_M).astype(np.int64)
        _, first = np.unique(keys, axis=0, return_index=True)  # in voxel order, each voxel's first point
        np.testing.assert_array_equal(got[L], p[first])
        np.testing.assert_array_equal(got[L], surface_samples(seq, L))
