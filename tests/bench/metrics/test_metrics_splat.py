"""splat_points against a naive per-point z-buffer loop, and analytic projections."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from bench.metrics.splat import splat_points, splat_rmse
from method.geometry.projection import unproject_depth


def _naive_splat(points_world, values, K, T_world_cam, H, W):
    """Loop reference: project each point, keep the nearest (then lowest-index) per pixel."""
    T_cam_world = np.linalg.inv(T_world_cam)
    best = {}
    for i, p in enumerate(points_world):
        x, y, z = T_cam_world[:3, :3] @ p + T_cam_world[:3, 3]
        if z <= 1e-6:
            continue
        u = K[0, 0] * x / z + K[0, 2]
        v = K[1, 1] * y / z + K[1, 2]
        c, r = math.floor(u + 0.5), math.floor(v + 0.5)
        if 0 <= c < W and 0 <= r < H and ((r, c) not in best or z < best[(r, c)][0]):
            best[(r, c)] = (z, i)
    img = np.zeros((values.shape[1], H, W))
    mask = np.zeros((H, W), bool)
    for (r, c), (_, i) in best.items():
        img[:, r, c] = values[i]
        mask[r, c] = True
    return img, mask


def _camera():
    K = np.array([[20.0, 0, 7.5], [0, 20.0, 5.5], [0, 0, 1]])
    T = np.eye(4)
    T[:3, :3] = [[1, 0, 0], [0, 0, 1], [0, -1, 0]]  # camera z forward = world y
    T[:3, 3] = [0.2, -1.0, 0.1]
    return K, T


class TestSplat:
    def test_matches_naive_zbuffer(self, device, dtype):
        rng = np.random.default_rng(0)
        K, T = _camera()
        pts = rng.uniform([-1, -0.5, -0.8], [1, 3, 0.8], size=(400, 3))
        vals = rng.random((400, 2))
        H, W = 12, 16
        img, mask = splat_points(*(torch.from_numpy(a).to(device, dtype) for a in (pts, vals, K, T)), H, W)
        ref_img, ref_mask = _naive_splat(pts, vals, K, T, H, W)
        assert img.shape == (2, H, W) and mask.dtype == torch.bool
        assert np.array_equal(mask.cpu().numpy(), ref_mask) and ref_mask.sum() > 20
        assert np.allclose(img.cpu().double().numpy(), ref_img, atol=1e-6)

    def test_integer_pixel_centres_and_occlusion(self):
        # Camera at the origin looking down +z: a point at (0,0,1) projects to (cx, cy) = pixel (2, 1);
        # u = 2.49 still lands in column 2 and u = 2.5 in column 3 (centres at integer coords).
        K = torch.tensor([[10.0, 0, 2.0], [0, 10.0, 1.0], [0, 0, 1]], dtype=torch.float64)
        pts = torch.tensor([[0, 0, 1.0], [0, 0, 2.0], [0.049, 0, 1], [0.05, 0.1, 1]], dtype=torch.float64)
        vals = torch.tensor([[1.0], [2.0], [3.0], [4.0]], dtype=torch.float64)
        img, mask = splat_points(pts, vals, K, torch.eye(4, dtype=torch.float64), 3, 5)
        # the nearer point wins over the one behind it; point 2 (value 3) ties at z = 1 but has a larger index
        assert img[0, 1, 2] == 1.0
        assert img[0, 2, 3] == 4.0 and mask.sum() == 2

    def test_splat_rmse_known_offset(self):
        K, T = _camera()
        H, W = 12, 16
        # Points on a plane 2 m in front of the camera, dense enough to cover all pixels.
        pc = unproject_depth(torch.full((1, H, W, 1), 2.0, dtype=torch.float64), torch.from_numpy(K)[None])[0].numpy()
        pw = pc.reshape(-1, 3) @ T[:3, :3].T + T[:3, 3]
        target = np.random.default_rng(1).random((1, 1, H, W))
        vals = target[0, 0].reshape(-1, 1) + 0.25  # every prediction 0.25 off its own pixel
        err, cov = splat_rmse(*(torch.from_numpy(a) for a in (pw, vals, K, T[None], target)))
        assert err.item() == pytest.approx(0.25, abs=1e-9) and cov.item() == 1.0

    def test_rejects_bad_input(self):
        K, T = torch.eye(3), torch.eye(4)
        with pytest.raises(ValueError, match=r"values: expected shape \(4, C\)"):
            splat_points(torch.zeros(4, 3), torch.zeros(5, 1), K, T, 4, 4)
        with pytest.raises(ValueError, match="T_world_cam: expected shape"):
            splat_points(torch.zeros(4, 3), torch.zeros(4, 1), K, T[:3], 4, 4)
        with pytest.raises(ValueError, match="H, W: expected a positive"):
            splat_points(torch.zeros(4, 3), torch.zeros(4, 1), K, T, 0, 4)
        with pytest.raises(ValueError, match="target: expected shape"):
            splat_rmse(torch.zeros(4, 3), torch.zeros(4, 1), K, T[None], torch.zeros(1, 2, 4, 4))
