"""Point renderer and per-point hemisphere sampling about the normal."""

from __future__ import annotations

import math

import pytest
import torch

import method
from method.material.lightview import local_frame, sample_point_lightview
from method.material.render_points import render_points


def normals_incl_hard_cases(n_random: int, seed: int) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    hard = torch.tensor([[0, 0, 1.0], [0, 0, -1.0], [1e-9, 0, -1.0], [1, 0, 0], [0, 1, 0], [0.6, 0, -0.8]],
                        dtype=torch.float64)
    rnd = torch.randn(n_random, 3, generator=g, dtype=torch.float64) * 3.0  # non-unit lengths
    return torch.cat([hard, rnd])[None]  # (1, N, 3)


def test_local_frame_is_orthonormal_and_right_handed():
    n = normals_incl_hard_cases(200, seed=0)[0]
    t1, t2, nn = local_frame(n)
    frame = torch.stack([t1, t2, nn], dim=-2)  # (N, 3, 3) rows
    eye = torch.eye(3, dtype=torch.float64).expand_as(frame)
    torch.testing.assert_close(frame @ frame.transpose(-1, -2), eye, rtol=0, atol=1e-12)
    torch.testing.assert_close(torch.linalg.det(frame), torch.ones(len(n), dtype=torch.float64), rtol=0, atol=1e-12)
    torch.testing.assert_close(nn, n / n.norm(dim=-1, keepdim=True))


def test_directions_uniform_over_the_hemisphere_about_each_normal():
    normals = normals_incl_hard_cases(4, seed=1)  # (1, 10, 3)
    n_samples = 4000
    lv = sample_point_lightview(normals, n_samples, torch.Generator().manual_seed(1))
    assert lv.light.shape == lv.view.shape == (1, n_samples, normals.shape[1], 3)
    nn = normals / normals.norm(dim=-1, keepdim=True)
    for x in (lv.light, lv.view):
        torch.testing.assert_close(x.norm(dim=-1), torch.ones(x.shape[:-1], dtype=torch.float64))
        cos = (x * nn[:, None]).sum(-1)  # (1, n, N): uniform on [0, 1) for uniform solid angle
        assert (cos >= 0).all()
        # per point: mean 1/2 within 5 standard errors (σ² = 1/12); mean direction ∥ normal (tangential ≈ 0)
        se = math.sqrt(1 / 12 / n_samples)
        assert (cos.mean(1) - 0.5).abs().max() < 5 * se
        tangential = x.mean(1) - cos.mean(1)[..., None] * nn  # (1, N, 3)
        assert tangential.norm(dim=-1).max() < 5 * math.sqrt(0.5 / n_samples)
    # light and view are independent: their cosines are uncorrelated
    cl = (lv.light * nn[:, None]).sum(-1).flatten()
    cv = (lv.view * nn[:, None]).sum(-1).flatten()
    assert abs(torch.corrcoef(torch.stack([cl, cv]))[0, 1].item()) < 5 / math.sqrt(cl.numel())


def test_seeded_and_no_gradient_through_sampling():
    normals = normals_incl_hard_cases(3, seed=2).float().requires_grad_()
    a = sample_point_lightview(normals, 5, torch.Generator().manual_seed(3))
    b = sample_point_lightview(normals, 5, torch.Generator().manual_seed(3))
    assert torch.equal(a.light, b.light) and not a.light.requires_grad
    assert a.light.dtype == torch.float32


def test_render_points_is_the_brdf_times_pi_cos(dtype):
    g = torch.Generator().manual_seed(4)
    B, N, K = 2, 7, 5
    normals = torch.nn.functional.normalize(torch.randn(B, N, 3, generator=g, dtype=torch.float64), dim=-1).to(dtype)
    d, r, s = (torch.rand(B, N, c, generator=g, dtype=torch.float64).to(dtype) for c in (3, 1, 3))
    lv = sample_point_lightview(normals, K, g)
    out = render_points(normals, d, r, s, lv)
    assert out.shape == (B, K, N, 3)
    # naive loop over points and samples, each through the public brdf
    for b in range(B):
        for k in range(K):
            for i in range(N):
                l, v = lv.light[b, k, i], lv.view[b, k, i]
                want = math.pi * method.brdf(normals[b, i], d[b, i], r[b, i], s[b, i], l, v) * (normals[b, i] @ l)
                torch.testing.assert_close(out[b, k, i], want)


def test_bad_shapes_are_named():
    lv = sample_point_lightview(torch.randn(1, 4, 3), 2, torch.Generator().manual_seed(0))
    with pytest.raises(ValueError, match="roughness"):
        render_points(torch.randn(1, 4, 3), torch.rand(1, 4, 3), torch.rand(1, 4, 3), torch.rand(1, 4, 3), lv)
    with pytest.raises(ValueError, match="normals"):
        sample_point_lightview(torch.randn(4, 3), 2)
