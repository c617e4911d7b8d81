"""method.geometry.projection: OpenCV pixel centres, round trips, gradients, bad input."""

import pytest
import torch

from method.geometry.projection import pixel_rays, project_points, unproject_depth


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
