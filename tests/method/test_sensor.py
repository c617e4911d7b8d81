"""method.io.sensor: the structured-light model's statistics against its formulas (seeded), analytic cases."""

import dataclasses
import math

import pytest
import torch

from method.io import synthetic as S
from method.io.sensor import KINECT_V1, StructuredLight, axial_sigma

F64 = torch.float64
QUIET = dataclasses.replace(KINECT_V1, axial_a_m=0.0, axial_b_per_m=0.0)
"""No axial noise (quantisation, range, incidence and lateral noise only)."""


def _plane(z: float, H: int = 200, W: int = 200):
    """A fronto-parallel plane at depth z: depth (1, H, W, 1), normals (1, H, W, 3) facing the camera, K (3, 3)."""
    K = S.intrinsics(H, W, dtype=F64)
    depth = torch.full((1, H, W, 1), z, dtype=F64)
    normals = torch.tensor([0.0, 0.0, -1.0], dtype=F64).expand(1, H, W, 3)
    return depth, normals, K


def _gen(seed: int = 0) -> torch.Generator:
    return torch.Generator().manual_seed(seed)


@pytest.mark.parametrize("z", [0.8, 1.5, 3.0])
def test_axial_noise_matches_its_formula(z):
    # quantisation off: z + N(0, σ_z²) with σ_z = 0.0012 + 0.0019 (z − 0.4)² (Nguyen et al. 2012); 40,000 pixels:
    # the sample std's standard error is σ/√(2N) = 0.35 % of σ, so 2 % is > 5 standard errors; the mean's is σ/√N
    model = dataclasses.replace(KINECT_V1, disparity_subpixel=None)
    depth, normals, K = _plane(z)
    out = model.apply(depth, normals, K, _gen(1))[..., 0]
    sigma = 0.0012 + 0.0019 * (z - 0.4) ** 2
    assert axial_sigma(torch.tensor(z, dtype=F64)).item() == pytest.approx(sigma)
    err = out - z
    assert (out > 0).all()
    assert err.std().item() == pytest.approx(sigma, rel=0.02)
    assert abs(err.mean().item()) < 5 * sigma / math.sqrt(err.numel())


@pytest.mark.parametrize("z", [0.7, 1.3, 2.9])
def test_disparity_is_quantised_to_an_eighth_pixel(z):
    # d = f_d·b / z rounded to 1/8 px, with f_d = 580 px, b = 0.075 m (Khoshelham & Elberink 2012): every value on
    # the grid, and without axial noise the nearest step, at most half a step Δz ≈ z²/(f_d·b·8) from z
    depth, normals, K = _plane(z, 20, 20)
    out = QUIET.apply(depth, normals, K, _gen())[..., 0]
    d8 = 580.0 * 0.075 / out * 8
    torch.testing.assert_close(d8, torch.round(d8), rtol=0, atol=1e-6)
    step = z * z / (580.0 * 0.075 * 8)
    assert (out - z).abs().max().item() <= 0.5 * step * 1.01
    # the noisy depths lie on the grid too, and the quantisation adds its uniform variance Δz²/12 to σ_z²
    z2 = 2.0
    depth, normals, K = _plane(z2)
    noisy = KINECT_V1.apply(depth, normals, K, _gen(2))[..., 0]
    d8 = 580.0 * 0.075 / noisy * 8
    torch.testing.assert_close(d8, torch.round(d8), rtol=0, atol=1e-6)
    step2 = z2 * z2 / (580.0 * 0.075 * 8)
    want = math.sqrt((0.0012 + 0.0019 * (z2 - 0.4) ** 2) ** 2 + step2**2 / 12)
    assert (noisy - z2).std().item() == pytest.approx(want, rel=0.03)


def test_range_and_grazing_angles_have_no_depth():
    depth, normals, K = _plane(0.3, 10, 10)  # nearer than 0.4 m
    assert (QUIET.apply(depth, normals, K, _gen()) == 0).all()
    depth, normals, K = _plane(4.5, 10, 10)  # beyond 4 m
    assert (QUIET.apply(depth, normals, K, _gen()) == 0).all()
    # the floor seen by a camera 1 m above it, looking 30° down: the incidence angle of every pixel from its ray
    H, W = 60, 80
    K = S.intrinsics(H, W, dtype=F64)
    T = S.look_at((0.0, 0.0, 1.0), (math.cos(math.radians(30)) * 3, 0.0, 1.0 - 3 * math.sin(math.radians(30))))
    depth, normals, ok = S.render(S.single_plane(), T[None], K, H, W)
    out = dataclasses.replace(QUIET, sigma_lateral_px=0.0).apply(depth, normals, K, _gen())[..., 0]  # no edge shifts
    from method.geometry.projection import pixel_rays

    r = pixel_rays(K[None], H, W)
    theta = torch.rad2deg(torch.acos((normals * r).sum(-1).abs() / r.norm(dim=-1)))  # (1, H, W)
    z = depth[..., 0]
    inside = ok & (z >= 0.4) & (z <= 4.0)
    far = inside & (theta > 70.5)
    near = inside & (theta < 69.5)
    assert far.any() and near.any()  # the image spans both sides of 70°
    assert (out[far] == 0).all()
    assert (out[near & (z < 3.99) & (z > 0.41)] > 0).all()


def test_lateral_noise_moves_only_edge_pixels_between_the_two_sides():
    # a step: the left half at 1 m, the right half at 2 m; without axial noise or quantisation, every pixel keeps
    # one of the two depths, the pixels away from the step keep their own, and σ_L = 0.8 px swaps some at the step:
    # P(|round(N(0, 0.8²))| ≥ 1) = 2·(1 − Φ(0.5/0.8)) = 0.53 along the axis across the step
    model = dataclasses.replace(QUIET, disparity_subpixel=None)
    H, W = 400, 40
    depth = torch.ones(1, H, W, 1, dtype=F64)
    depth[:, :, W // 2:] = 2.0
    normals = torch.tensor([0.0, 0.0, -1.0], dtype=F64).expand(1, H, W, 3)
    K = torch.tensor([[2000.0, 0, (W - 1) / 2], [0, 2000.0, (H - 1) / 2], [0, 0, 1]], dtype=F64)  # rays within 6°
    out = model.apply(depth, normals, K, _gen(4))[..., 0]
    assert set(out.unique().tolist()) <= {1.0, 2.0}
    torch.testing.assert_close(out[:, :, : W // 2 - 1], depth[:, :, : W // 2 - 1, 0], rtol=0, atol=0)
    torch.testing.assert_close(out[:, :, W // 2 + 1:], depth[:, :, W // 2 + 1:, 0], rtol=0, atol=0)
    left, right = out[0, :, W // 2 - 1], out[0, :, W // 2]
    # the left edge pixel takes 2 m when shifted right (round(x) ≥ 1: P = 1 − Φ(0.625) = 0.266), and symmetrically
    p = 0.5 * (1 - math.erf(0.625 / math.sqrt(2)))
    for frac in ((left == 2.0).double().mean().item(), (right == 1.0).double().mean().item()):
        assert frac == pytest.approx(p, abs=4 * math.sqrt(p * (1 - p) / H))  # 4 binomial standard errors


def test_seeded_and_options_checked():
    depth, normals, K = _plane(1.5, 30, 30)
    a = KINECT_V1.apply(depth, normals, K, _gen(7))
    b = KINECT_V1.apply(depth, normals, K, _gen(7))
    c = KINECT_V1.apply(depth, normals, K, _gen(8))
    assert torch.equal(a, b) and not torch.equal(a, c)
    assert a.dtype == F64 and a.shape == depth.shape
    with pytest.raises(ValueError, match="z_min_m, z_max_m"):
        StructuredLight(z_min_m=2.0, z_max_m=1.0)
    with pytest.raises(ValueError, match="disparity_subpixel"):
        StructuredLight(disparity_subpixel=0)
