"""Nearest neighbours in pure torch (no custom CUDA/C++ build): a voxel hash grid and a chunked brute force.

``VoxelGridNN`` keeps one representative target point per voxel of edge ``cell`` (the point of lowest
index in it) in a sorted table of 64-bit voxel keys. A query looks up its own and the 26 neighbouring
voxels with ``torch.searchsorted`` and returns the nearest representative: exact among the
representatives for every representative within distance ``cell`` of the query (such a point lies in
one of the 27 voxels). Cost: 27 binary searches and 27 distances per query, O((N + M) log M).

``nearest_brute`` is the exact O(N·M) reference (what gradslam's ICP calls 40 times per frame),
chunked to bound memory.
"""

from __future__ import annotations

import itertools

import torch

from method._check import check_shape

__all__ = ["KEY_BITS", "VoxelGridNN", "NNAssociation", "nearest_brute"]

KEY_BITS = 19
"""Bits per axis of a voxel key: voxel coordinates must lie in [−2¹⁸, 2¹⁸) (±2.6 km at 1 cm voxels);
3 × 19 bits + the batch index (< 64) fit in an int64."""

_OFFSETS = torch.tensor(list(itertools.product((-1, 0, 1), repeat=3)), dtype=torch.long)  # (27, 3)


def _keys(batch: torch.Tensor, cells: torch.Tensor) -> torch.Tensor:
    """int64 keys of voxel coordinates (..., 3) in batch ``batch`` (...,)."""
    half = 1 << (KEY_BITS - 1)
    c = cells + half
    return ((batch << KEY_BITS | c[..., 0]) << KEY_BITS | c[..., 1]) << KEY_BITS | c[..., 2]


class VoxelGridNN:
    """Voxel hash grid over a padded batch of point sets.

    Args:
        points: (B, M, 3) reference points.
        valid: (B, M) bool.
        cell: voxel edge (same unit as the points, > 0).
    """

    def __init__(self, points: torch.Tensor, valid: torch.Tensor, cell: float):
        check_shape(points, "B M 3", "points")
        B, M, _ = points.shape
        check_shape(valid, f"{B} {M}", "valid")
        if not cell > 0:
            raise ValueError(f"cell: expected a voxel size > 0, got {cell}")
        if B >= 64:
            raise ValueError(f"points: at most 63 point sets per batch (voxel key layout), got {B}")
        self.cell, self.B, self.M = float(cell), B, M
        with torch.no_grad():
            self.points = points.detach()
            cells = torch.floor(self.points / self.cell).long()  # (B, M, 3)
            limit = 1 << (KEY_BITS - 1)
            in_range = (cells.abs() < limit - 1).all(-1)
            if not bool(in_range[valid].all()):
                raise ValueError(f"points: coordinates beyond ±{(limit - 1) * self.cell:g} at voxel size {self.cell:g}")
            b = torch.arange(B, device=points.device)[:, None].expand(B, M)
            keys = _keys(b, cells)[valid]  # (V,)
            flat_index = (b * M + torch.arange(M, device=points.device))[valid]  # b·M + m
            keys_sorted, order = keys.sort()
            uniq, inverse = torch.unique_consecutive(keys_sorted, return_inverse=True)
            rep = torch.full((uniq.numel(),), B * M, dtype=torch.long, device=points.device)
            rep.scatter_reduce_(0, inverse, flat_index[order], reduce="amin")
            self.keys, self.rep = uniq, rep  # sorted voxel keys and their representative (b·M + m)

    @property
    def num_voxels(self) -> int:
        return int(self.keys.numel())

    def query(self, queries: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Nearest representative of each query.

        Args:
            queries: (B, N, 3).

        Returns:
            index (B, N) long into the M reference points (−1: no representative in the 27 voxels) and
            squared distance (B, N) (inf where index is −1). No gradient.
        """
        check_shape(queries, f"{self.B} N 3", "queries")
        with torch.no_grad():
            B, N, _ = queries.shape
            q = queries.detach()
            limit = 1 << (KEY_BITS - 1)
            # far-away queries are clamped into the key range; they can only meet border voxels (true distances)
            cells = torch.floor(q / self.cell).clamp(-limit + 1, limit - 2).long()  # (B, N, 3)
            b = torch.arange(B, device=q.device)[:, None].expand(B, N)
            best_d2 = torch.full((B, N), float("inf"), dtype=q.dtype, device=q.device)
            best = torch.full((B, N), -1, dtype=torch.long, device=q.device)
            if self.keys.numel() == 0:
                return best, best_d2
            ref_flat = self.points.reshape(-1, 3)
            for off in _OFFSETS.to(q.device):
                key = _keys(b, cells + off)  # (B, N)
                pos = torch.searchsorted(self.keys, key).clamp(max=self.keys.numel() - 1)
                found = self.keys[pos] == key
                rep = self.rep[pos]  # (B, N) flat index b·M + m
                d2 = ((ref_flat[rep] - q) ** 2).sum(-1)
                better = found & (d2 < best_d2)
                best_d2 = torch.where(better, d2, best_d2)
                best = torch.where(better, rep - b * self.M, best)
            return best, best_d2


class NNAssociation:
    """ICP association by :class:`VoxelGridNN` (same ``lookup`` interface as the projective one)."""

    def __init__(self, points_world: torch.Tensor, valid: torch.Tensor, cell: float):
        self.grid = VoxelGridNN(points_world, valid, cell)

    def lookup(self, points_world: torch.Tensor) -> torch.Tensor:
        """Target index (B, N) paired with each query (B, N, 3); −1 where none."""
        return self.grid.query(points_world)[0]


def nearest_brute(queries: torch.Tensor, points: torch.Tensor, valid: torch.Tensor | None = None,
                  chunk: int = 4096) -> tuple[torch.Tensor, torch.Tensor]:
    """Exact nearest neighbour by exhaustive search.

    Args:
        queries: (B, N, 3); points: (B, M, 3); valid: (B, M) bool or None (all valid).
        chunk: queries per distance block (memory ≈ chunk·M numbers).

    Returns:
        index (B, N) long (−1 if a set has no valid point) and squared distance (B, N).
    """
    check_shape(queries, "B N 3", "queries")
    check_shape(points, f"{queries.shape[0]} M 3", "points")
    with torch.no_grad():
        B, N, _ = queries.shape
        idx_all, d_all = [], []
        for s in range(0, N, chunk):
            d2 = torch.cdist(queries[:, s:s + chunk], points).square()  # (B, n, M)
            if valid is not None:
                d2 = d2.masked_fill(~valid[:, None, :], float("inf"))
            d, i = d2.min(-1)
            idx_all.append(torch.where(torch.isfinite(d), i, torch.full_like(i, -1)))
            d_all.append(d)
        if N == 0:
            return torch.zeros(B, 0, dtype=torch.long), torch.zeros(B, 0, dtype=queries.dtype)
        return torch.cat(idx_all, 1), torch.cat(d_all, 1)
