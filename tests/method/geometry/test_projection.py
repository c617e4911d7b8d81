"""method.geometry.projection and .zbuffer: OpenCV pixel centres, round trips, gradients, bad input, z-buffer rules."""

import math

import pytest
import torch

from method.geometry.projection import pixel_rays, project_points, unproject_depth
from method.geometry.zbuffer import pixel_index, zbuffer


def _K(B=1, dtype=torch.float64, skew=0.0):
    K = torch.tensor([[120.0, skew, 15.3], [0.0, 110.0, 11.7], [0.0, 0.0, 1.0]], dtype=dtype)
    return K.expand(B, 3, 3).clone()


class TestProjectUnproject:
    def test_principal_point_is_pixel_centre(self, device, dtype):
        # a point on the optical axis lands on (cx, cy); OpenCV: pixel (col, row) centred at integers
        K = _K(dtype=dtype).to(device)
        uv = project_points(torch.tensor([[0.0, 0.0, 3.0]], dtype=dtype, device=device), K)
        assert torch.allclose(uv, K[:, :2, 2])
        # pixel (0, 0) of a 2×2 image with cx = cy = 0.5 (an unshifted camera) looks up-left by 0.5/f
        K2 = torch.tensor([[[10.0, 0, 0.5], [0, 10.0, 0.5], [0, 0, 1]]], dtype=dtype, device=device)
        ray = pixel_rays(K2, 2, 2)[0, 0, 0]
        assert torch.allclose(ray, torch.tensor([-0.05, -0.05, 1.0], dtype=dtype, device=device))

    @pytest.mark.parametrize("skew", [0.0, 2.5])
    def test_round_trip(self, device, skew):
        B, H, W = 2, 5, 7
        K = _K(B, skew=skew).to(device)
        K[1, 0, 0] = 90.0
        depth = 0.5 + torch.rand(B, H, W, 1, dtype=torch.float64, device=device)
        pts = unproject_depth(depth, K)  # (B, H, W, 3)
        assert torch.allclose(pts[..., 2:], depth)
        uv = project_points(pts, K)  # K (B,3,3) aligned with leading dims of (B,H,W,3)
        v, u = torch.meshgrid(torch.arange(H, dtype=torch.float64), torch.arange(W, dtype=torch.float64),
                              indexing="ij")
        expect = torch.stack([u, v], -1).to(device).expand(B, H, W, 2)
        assert (uv - expect).abs().max() < 1e-12

    def test_smoke_batch_shapes(self, device, dtype):
        K = _K(3, dtype).to(device)
        for shape in [(3, 3), (3, 4, 3), (3, 2, 5, 3)]:
            p = torch.rand(shape, dtype=dtype, device=device) + torch.tensor([0, 0, 1.0], dtype=dtype, device=device)
            assert project_points(p, K).shape == shape[:-1] + (2,)
        assert project_points(torch.rand(4, 3, dtype=dtype, device=device) + 1, K[0]).shape == (4, 2)

    def test_gradcheck(self, device):
        K = _K(2).to(device).requires_grad_()
        p = (torch.rand(2, 4, 3, dtype=torch.float64, device=device) + torch.tensor([0, 0, 1.0], device=device)
             ).requires_grad_()
        assert torch.autograd.gradcheck(project_points, (p, K))
        d = (torch.rand(2, 3, 4, 1, dtype=torch.float64, device=device) + 0.5).requires_grad_()
        assert torch.autograd.gradcheck(unproject_depth, (d, K))

    def test_bad_shapes_name_the_argument(self, device):
        with pytest.raises(ValueError, match="depth"):
            unproject_depth(torch.ones(1, 4, 4, device=device), _K().to(device))
        with pytest.raises(ValueError, match="K"):
            project_points(torch.ones(4, 3, device=device), torch.eye(4, device=device))


class TestZBuffer:
    """method.geometry.zbuffer: the one rounding and tie rule of fusion, odometry and splatting."""

    @staticmethod
    def _naive(points_cam, score, K, H, W, min_depth):
        """Loop reference: col = floor(u + 0.5), row = floor(v + 0.5); smallest score, then lowest index."""
        best = {}
        for i, (x, y, z) in enumerate(points_cam.tolist()):
            if not z > min_depth:
                continue
            u = K[0, 0] * x / z + K[0, 1] * y / z + K[0, 2]
            v = K[1, 1] * y / z + K[1, 2]
            c, r = math.floor(u + 0.5), math.floor(v + 0.5)
            if 0 <= c < W and 0 <= r < H and ((r, c) not in best or score[i] < best[(r, c)][0]):
                best[(r, c)] = (score[i], i)
        out = torch.full((H * W,), -1, dtype=torch.long)
        for (r, c), (_, i) in best.items():
            out[r * W + c] = i
        return out

    def test_matches_naive_loop_with_ties(self, dtype):
        g = torch.Generator().manual_seed(0)
        H, W = 7, 9
        K = _K(dtype=torch.float64)[0]
        K[0, 2], K[1, 2] = 4.0, 3.0
        K[0, 0] = K[1, 1] = 5.0
        p = torch.rand(300, 3, generator=g, dtype=torch.float64) * torch.tensor([2.0, 2.0, 1.5]) - torch.tensor(
            [1.0, 1.0, 0.2])  # some behind the camera, some outside the image
        score = torch.randint(0, 4, (300,), generator=g).to(torch.float64)  # few values: many exact ties
        pix, ok = pixel_index(p.to(dtype), K.to(dtype), H, W, min_depth=1e-3)
        got = zbuffer(pix, score.to(dtype), ok, H * W)
        ref = self._naive(p.to(dtype).double(), score.tolist(), K.to(dtype).double(), H, W, 1e-3)
        assert torch.equal(got, ref) and (ref >= 0).sum() > 30

    def test_half_pixel_and_borders(self):
        # fx = 10, cx = 2 on a 5-wide image: u = 2 + 10·x; x = 0.05 is exactly half-way → the right pixel (col 3);
        # u = −0.5 lands in column 0 and u = 4.5 (= W − 0.5) is outside; z ≤ min_depth never lands
        K = torch.tensor([[10.0, 0, 2.0], [0, 10.0, 1.0], [0, 0, 1]], dtype=torch.float64)
        p = torch.tensor([[0.05, 0, 1], [0.0499, 0, 1], [-0.25, 0, 1], [0.25, 0, 1], [0, 0, 1e-4], [0, 0, -1]],
                         dtype=torch.float64)
        pix, ok = pixel_index(p, K, 3, 5, min_depth=1e-3)
        assert ok.tolist() == [True, True, True, False, False, False]
        assert pix[:3].tolist() == [1 * 5 + 3, 1 * 5 + 2, 1 * 5 + 0]

    def test_batched_K_aligns_with_points(self):
        # (B, N, 3) points with (B, 3, 3) intrinsics: each batch element uses its own K
        K = torch.tensor([[10.0, 0, 1.0], [0, 10.0, 1.0], [0, 0, 1]], dtype=torch.float64).repeat(2, 1, 1)
        K[1, 0, 2] = 2.0
        pix, ok = pixel_index(torch.zeros(2, 1, 3, dtype=torch.float64) + torch.tensor([0, 0, 1.0]), K, 3, 4)
        assert ok.all() and pix[:, 0].tolist() == [1 * 4 + 1, 1 * 4 + 2]

    def test_empty_and_shapes(self):
        assert torch.equal(zbuffer(torch.zeros(0, dtype=torch.long), torch.zeros(0), torch.zeros(0, dtype=torch.bool),
                                   4), torch.full((4,), -1))
        with pytest.raises(ValueError, match="score: expected shape"):
            zbuffer(torch.zeros(3, dtype=torch.long), torch.zeros(2), torch.ones(3, dtype=torch.bool), 4)

    def test_packed_pass_matches_two_passes(self):
        # float32 scores take the one-pass packed key, float64 the two scatter passes: same winners with
        # negative scores, ±0, ±inf, many ties and NaN (a pixel a NaN reaches stays empty)
        g = torch.Generator().manual_seed(1)
        N, P = 2000, 97
        pixel = torch.randint(0, P, (N,), generator=g)
        score = torch.randint(-3, 4, (N,), generator=g).float() * 0.37
        for value, share in ((float("nan"), 0.005), (-0.0, 0.1), (float("-inf"), 0.01), (float("inf"), 0.01)):
            score[torch.rand(N, generator=g) < share] = value
        valid = torch.rand(N, generator=g) < 0.8
        got, ref = zbuffer(pixel, score, valid, P), zbuffer(pixel, score.double(), valid, P)
        assert torch.equal(got, ref) and (ref == -1).sum() > 3 and (ref >= 0).sum() > 50

    def test_nan_and_signed_zero(self):
        nan = float("nan")
        got = zbuffer(torch.tensor([0, 0, 1, 1, 2, 2]), torch.tensor([nan, 1.0, 0.0, -0.0, 2.0, nan]),
                      torch.tensor([True, True, True, True, True, False]), 4)
        assert got.tolist() == [-1, 2, 4, -1]  # NaN empties pixel 0; −0 ties +0 (lower index); invalid NaN ignored

    def test_non_finite_points_do_not_land(self):
        # NaN or infinite x, y (or a NaN z) never land; an infinite z projects to the principal point, like any
        # finite point far along the axis
        K = torch.tensor([[10.0, 0, 2.0], [0, 10.0, 1.0], [0, 0, 1]])
        inf, nan = float("inf"), float("nan")
        p = torch.tensor([[inf, 0, 1], [-inf, 0, 1], [0, inf, 1], [nan, 0, 1], [0, nan, 1], [0, 0, nan], [0, 0, inf]])
        pix, ok = pixel_index(p, K, 3, 5, min_depth=1e-3)
        assert ok.tolist() == [False] * 6 + [True] and pix.tolist() == [0] * 6 + [1 * 5 + 2]
