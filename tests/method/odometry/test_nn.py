"""Voxel-grid and brute-force nearest neighbours against naive loop references written here."""

from __future__ import annotations

import math

import pytest
import torch

from method.odometry.nn import KEY_BITS, VoxelGridNN, nearest_brute


def _naive_representatives(points: torch.Tensor, valid: torch.Tensor, cell: float) -> dict:
    """{(b, i, j, k): lowest valid index m in that voxel}, by a Python loop."""
    reps = {}
    for b in range(points.shape[0]):
        for m in range(points.shape[1]):
            if valid[b, m]:
                key = (b, *(math.floor(float(c) / cell) for c in points[b, m]))
                reps.setdefault(key, m)
    return reps


def _naive_nearest(q: torch.Tensor, cands: torch.Tensor) -> tuple[int, float]:
    best, best_d = -1, math.inf
    for m in range(cands.shape[0]):
        d = float(((q - cands[m]) ** 2).sum())
        if d < best_d:
            best, best_d = m, d
    return best, best_d


@pytest.mark.parametrize("cell", [0.05, 0.2])
def test_voxel_grid_matches_naive(cell):
    gen = torch.Generator().manual_seed(0)
    B, M, N = 2, 300, 120
    points = torch.rand(B, M, 3, generator=gen, dtype=torch.float64) * 2 - 1
    valid = torch.rand(B, M, generator=gen) > 0.2
    queries = torch.rand(B, N, 3, generator=gen, dtype=torch.float64) * 2.2 - 1.1
    idx, d2 = VoxelGridNN(points, valid, cell).query(queries)
    reps = _naive_representatives(points, valid, cell)
    for b in range(B):
        rep_idx = sorted(m for (bb, *_), m in reps.items() if bb == b)
        cands = points[b, rep_idx]
        for n in range(N):
            m, d = _naive_nearest(queries[b, n], cands)
            if d <= cell * cell:  # guaranteed exact within one voxel edge
                assert int(idx[b, n]) == rep_idx[m], (b, n)
                assert math.isclose(float(d2[b, n]), d, rel_tol=1e-12)
            if idx[b, n] >= 0:  # whatever it returns is a representative at the distance it reports
                assert int(idx[b, n]) in rep_idx
                assert math.isclose(float(((queries[b, n] - points[b, idx[b, n]]) ** 2).sum()), float(d2[b, n]))
                assert float(d2[b, n]) >= d - 1e-15
            else:
                assert math.isinf(float(d2[b, n]))


def test_voxel_grid_negative_coordinates_and_voxel_count():
    # Points straddling 0 in every axis land in 8 voxels (floor, not truncation toward 0).
    pts = torch.tensor([[[sx * 0.01, sy * 0.01, sz * 0.01] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]])
    grid = VoxelGridNN(pts, torch.ones(1, 8, dtype=torch.bool), 0.1)
    assert grid.num_voxels == 8
    idx, _ = grid.query(pts)
    assert torch.equal(idx, torch.arange(8)[None])


def test_empty_and_bad_input():
    grid = VoxelGridNN(torch.zeros(1, 4, 3), torch.zeros(1, 4, dtype=torch.bool), 0.1)
    idx, d2 = grid.query(torch.zeros(1, 2, 3))
    assert (idx == -1).all() and torch.isinf(d2).all()
    with pytest.raises(ValueError, match="cell: expected a voxel size > 0"):
        VoxelGridNN(torch.zeros(1, 4, 3), torch.ones(1, 4, dtype=torch.bool), 0.0)
    with pytest.raises(ValueError, match="points: coordinates beyond"):
        VoxelGridNN(torch.full((1, 1, 3), 2.0 ** KEY_BITS), torch.ones(1, 1, dtype=torch.bool), 1.0)
    with pytest.raises(ValueError, match="queries: expected shape"):
        grid.query(torch.zeros(2, 2, 3))


def test_brute_force_matches_naive():
    gen = torch.Generator().manual_seed(1)
    points = torch.randn(2, 50, 3, generator=gen, dtype=torch.float64)
    valid = torch.rand(2, 50, generator=gen) > 0.3
    queries = torch.randn(2, 17, 3, generator=gen, dtype=torch.float64)
    idx, d2 = nearest_brute(queries, points, valid, chunk=5)  # several chunks
    for b in range(2):
        keep = valid[b].nonzero()[:, 0]
        for n in range(17):
            m, d = _naive_nearest(queries[b, n], points[b, keep])
            assert int(idx[b, n]) == int(keep[m]) and math.isclose(float(d2[b, n]), d, rel_tol=1e-9)
    none_valid = nearest_brute(queries, points, torch.zeros_like(valid))[0]
    assert (none_valid == -1).all()
