"""Point-voxel convolution: voxel means, trilinear devoxelisation, gradients, set behaviour."""

from __future__ import annotations

import pytest
import torch

from method.nets.pvconv import PointVoxelNet, PVConv, devoxelize, voxel_coordinates, voxelize


def _naive_voxel_mean(features, coords, R, valid):
    """Loop reference: for every voxel, the mean of the features of the valid points rounding into it."""
    B, N, C = features.shape
    grid = torch.zeros(B, C, R, R, R, dtype=features.dtype)
    for b in range(B):
        members: dict[tuple[int, int, int], list[torch.Tensor]] = {}
        for n in range(N):
            if not valid[b, n]:
                continue
            key = tuple(min(max(int(round(float(c))), 0), R - 1) for c in coords[b, n])
            members.setdefault(key, []).append(features[b, n])
        for (i, j, k), feats in members.items():
            grid[b, :, i, j, k] = torch.stack(feats).mean(0)
    return grid


class TestVoxelize:
    def test_voxel_is_mean_of_its_points(self):
        g = torch.Generator().manual_seed(1)
        B, N, C, R = 2, 200, 3, 4
        points = torch.randn(B, N, 3, generator=g, dtype=torch.float64)
        valid = torch.rand(B, N, generator=g) > 0.2
        coords = voxel_coordinates(points, R, valid)
        features = torch.randn(B, N, C, generator=g, dtype=torch.float64)
        got = voxelize(features, coords, R, valid)
        want = _naive_voxel_mean(features, coords, R, valid)
        assert (want != 0).any(dim=1).sum() > 10  # many occupied voxels, so the test can fail
        torch.testing.assert_close(got, want, rtol=1e-12, atol=1e-12)

    def test_coordinates_lie_in_grid_and_ignore_padding(self):
        g = torch.Generator().manual_seed(2)
        points = torch.randn(1, 50, 3, generator=g)
        valid = torch.ones(1, 50, dtype=torch.bool)
        valid[0, 40:] = False
        far = points.clone()
        far[0, 40:] = 1e6  # padding far away must not move the frame
        R = 8
        c = voxel_coordinates(points, R, valid)
        c_far = voxel_coordinates(far, R, valid)
        torch.testing.assert_close(c[0, :40], c_far[0, :40])
        assert c[0, :40].min() >= 0 and c[0, :40].max() <= R - 1
        # the farthest valid point sits on the sphere of diameter R-1 about the grid centre
        radius = (c[0, :40] - (R - 1) / 2).norm(dim=-1).max()
        torch.testing.assert_close(radius, torch.tensor((R - 1) / 2), rtol=1e-5, atol=1e-5)

    def test_single_point_is_finite(self):
        c = voxel_coordinates(torch.ones(1, 1, 3), 4)
        assert torch.isfinite(c).all()
        torch.testing.assert_close(c, torch.full((1, 1, 3), 1.5))


class TestDevoxelize:
    def test_affine_field_is_exact(self):
        # Trilinear interpolation reproduces any affine function of (i, j, k) exactly: on each cell it is the
        # unique multilinear interpolant, and an affine function is multilinear.
        R = 5
        a = torch.tensor([0.7, -1.3, 2.1], dtype=torch.float64)
        c0 = 0.25
        ijk = torch.stack(torch.meshgrid(*[torch.arange(R, dtype=torch.float64)] * 3, indexing="ij"), dim=-1)
        grid = torch.stack([ijk @ a + c0, -(ijk @ a)], dim=0)[None]  # (1, 2, R, R, R)
        g = torch.Generator().manual_seed(3)
        coords = torch.rand(1, 300, 3, generator=g, dtype=torch.float64) * (R - 1)
        coords[0, :8] = torch.tensor([[0, 0, 0], [R - 1] * 3, [0, R - 1, 2], [1, 2, 3], [R - 1, 0, 0.5],
                                      [2.5, 2.5, 2.5], [0, 0, R - 1], [3.999, 0.001, 4]], dtype=torch.float64)
        got = devoxelize(grid, coords)  # (1, N, 2)
        want = torch.stack([coords @ a + c0, -(coords @ a)], dim=-1)
        torch.testing.assert_close(got, want, rtol=0, atol=1e-12)

    def test_at_voxel_centres_returns_voxel(self):
        g = torch.Generator().manual_seed(4)
        grid = torch.randn(2, 3, 4, 4, 4, generator=g)
        idx = torch.randint(0, 4, (2, 20, 3), generator=g)
        got = devoxelize(grid, idx.float())
        want = torch.stack([grid[b][:, idx[b, :, 0], idx[b, :, 1], idx[b, :, 2]].T for b in range(2)])
        torch.testing.assert_close(got, want)


class TestGradcheck:
    def test_voxelize_wrt_features(self):
        g = torch.Generator().manual_seed(5)
        coords = torch.rand(1, 12, 3, generator=g, dtype=torch.float64) * 2
        valid = torch.ones(1, 12, dtype=torch.bool)
        valid[0, -2:] = False
        feats = torch.randn(1, 12, 2, generator=g, dtype=torch.float64, requires_grad=True)
        assert torch.autograd.gradcheck(lambda f: voxelize(f, coords, 3, valid), (feats,))

    def test_devoxelize_wrt_grid_and_coords(self):
        g = torch.Generator().manual_seed(6)
        grid = torch.randn(1, 2, 3, 3, 3, generator=g, dtype=torch.float64, requires_grad=True)
        # keep coordinates away from integers, where the trilinear weights have kinks
        coords = (torch.randint(0, 2, (1, 6, 3), generator=g) + 0.2 + 0.6 * torch.rand(1, 6, 3, generator=g))
        coords = coords.to(torch.float64).requires_grad_(True)
        assert torch.autograd.gradcheck(devoxelize, (grid, coords))

    def test_pvconv_layer_wrt_features(self):
        layer = PVConv(2, 4, 3).double()
        g = torch.Generator().manual_seed(7)
        coords = torch.rand(1, 9, 3, generator=g, dtype=torch.float64) * 2
        feats = torch.randn(1, 9, 2, generator=g, dtype=torch.float64, requires_grad=True)
        assert torch.autograd.gradcheck(lambda f: layer(f, coords), (feats,))


class TestPointVoxelNet:
    @staticmethod
    def _net():
        torch.manual_seed(0)
        return PointVoxelNet(4, {"diffuse": 3, "specular": 3, "roughness": 1}, widths=(8, 8), resolutions=(6, 4),
                             head_width=16)

    @pytest.mark.parametrize("N", [1, 7, 64])
    def test_any_number_of_points_and_range(self, N, device):
        net = self._net().to(device)
        g = torch.Generator().manual_seed(N)
        out = net(torch.randn(2, N, 3, generator=g).to(device), torch.randn(2, N, 4, generator=g).to(device))
        assert set(out) == {"diffuse", "specular", "roughness"}
        assert out["diffuse"].shape == (2, N, 3) and out["roughness"].shape == (2, N, 1)
        for v in out.values():
            assert v.device.type == device.type and ((v > 0) & (v < 1)).all()

    def test_permuting_points_permutes_outputs(self):
        net = self._net()
        g = torch.Generator().manual_seed(8)
        pts, feats = torch.randn(1, 100, 3, generator=g), torch.randn(1, 100, 4, generator=g)
        perm = torch.randperm(100, generator=g)
        a = net(pts, feats)
        b = net(pts[:, perm], feats[:, perm])
        for k in a:
            # float summation order in the voxel means is the only difference
            torch.testing.assert_close(b[k], a[k][:, perm], rtol=1e-5, atol=1e-6)

    def test_padding_changes_nothing(self):
        net = self._net()
        g = torch.Generator().manual_seed(9)
        pts, feats = torch.randn(1, 30, 3, generator=g), torch.randn(1, 30, 4, generator=g)
        pad_pts = torch.cat([pts, 50 * torch.randn(1, 10, 3, generator=g)], dim=1)
        pad_feats = torch.cat([feats, 9 * torch.randn(1, 10, 4, generator=g)], dim=1)
        valid = torch.arange(40)[None] < 30
        a = net(pts, feats)
        b = net(pad_pts, pad_feats, valid)
        for k in a:
            torch.testing.assert_close(b[k][:, :30], a[k], rtol=1e-5, atol=1e-6)

    def test_rejects_wrong_feature_width(self):
        with pytest.raises(ValueError, match="features"):
            self._net()(torch.zeros(1, 5, 3), torch.zeros(1, 5, 3))


class TestPointMLP:
    @staticmethod
    def _net(seed=0):
        from method.nets.pvconv import PointMLP

        torch.manual_seed(seed)
        return PointMLP(4, {"diffuse": 3, "roughness": 1}, width=8, depth=2).double()

    def test_shapes_and_range(self):
        g = torch.Generator().manual_seed(0)
        out = self._net()(torch.randn(3, 7, 3, generator=g, dtype=torch.float64),
                          torch.randn(3, 7, 4, generator=g, dtype=torch.float64))
        assert out["diffuse"].shape == (3, 7, 3) and out["roughness"].shape == (3, 7, 1)
        assert all(((v > 0) & (v < 1)).all() for v in out.values())

    def test_a_point_does_not_see_the_others_features(self):
        # no voxel branch, no pooling: changing another point's features leaves this point's output unchanged
        # (a PointVoxelNet would change it through the voxel means and the global max)
        g = torch.Generator().manual_seed(1)
        pts = torch.randn(1, 20, 3, generator=g, dtype=torch.float64)
        f = torch.randn(1, 20, 4, generator=g, dtype=torch.float64)
        f2 = f.clone()
        f2[0, 1:] += 5.0
        net = self._net()
        a, b = net(pts, f), net(pts, f2)
        torch.testing.assert_close(a["diffuse"][0, 0], b["diffuse"][0, 0], rtol=0, atol=0)
        assert not torch.allclose(a["diffuse"][0, 1:], b["diffuse"][0, 1:])
        pv = PointVoxelNet(4, {"diffuse": 3}, widths=(8,), resolutions=(4,), head_width=8).double()
        assert not torch.allclose(pv(pts, f)["diffuse"][0, 0], pv(pts, f2)["diffuse"][0, 0])

    def test_padding_changes_nothing(self):
        g = torch.Generator().manual_seed(2)
        pts = torch.randn(1, 9, 3, generator=g, dtype=torch.float64)
        f = torch.randn(1, 9, 4, generator=g, dtype=torch.float64)
        net = self._net()
        valid = torch.ones(1, 12, dtype=torch.bool)
        valid[0, 9:] = False
        padded = net(torch.cat([pts, torch.full((1, 3, 3), 7.0, dtype=torch.float64)], 1),
                     torch.cat([f, torch.zeros(1, 3, 4, dtype=torch.float64)], 1), valid)
        torch.testing.assert_close(padded["diffuse"][:, :9], net(pts, f)["diffuse"])
        assert (padded["diffuse"][:, 9:] == 0).all()

    def test_matching_reaches_the_parameter_count(self):
        from method.nets.pvconv import PointMLP

        pv = PointVoxelNet(19, {"diffuse": 3, "specular": 3, "roughness": 1}, widths=(16, 16), resolutions=(8, 4),
                           head_width=32)
        target = sum(p.numel() for p in pv.parameters())
        mlp = PointMLP.matching(target, 19, pv.outputs, depth=4)
        n = sum(p.numel() for p in mlp.parameters())
        w = mlp.mlp[0].out_features
        narrower = sum(p.numel() for p in PointMLP(19, pv.outputs, width=w - 1, depth=4).parameters())
        assert narrower < target <= n  # the narrowest width that reaches it

    def test_gradcheck(self):
        g = torch.Generator().manual_seed(3)
        net = self._net()
        pts = torch.randn(1, 5, 3, generator=g, dtype=torch.float64, requires_grad=True)
        f = torch.randn(1, 5, 4, generator=g, dtype=torch.float64, requires_grad=True)
        assert torch.autograd.gradcheck(lambda p, x: net(p, x)["diffuse"], (pts, f))
