"""The capture model (method.material.capture): 1/d² and cosine under the flash, clip → gamma → quantise, seeding."""

from __future__ import annotations

import math

import pytest
import torch

from method.material.capture import CaptureConfig, CaptureSetup, capture, encode, render_linear, sample_setup

D64 = dict(dtype=torch.float64)


def lambert_swatch(rho: float, H=9, W=7):
    """A flat Lambertian swatch: N = +z, D = rho, S = 0, R = 1 (the lobe is then at most F·0.25/π ≈ 1.4e-5/π)."""
    return {"normal": torch.tensor([0.0, 0.0, 1.0], **D64).view(1, 3, 1, 1).expand(1, 3, H, W).clone(),
            "diffuse": torch.full((1, 3, H, W), rho, **D64), "roughness": torch.ones(1, 1, H, W, **D64),
            "specular": torch.zeros(1, 3, H, W, **D64)}


def fixed_setup(camera, light, exposure=0.6, wb=(1.0, 1.0, 1.0), noise=0.0):
    return CaptureSetup(camera=torch.tensor([[camera]], **D64), light=torch.tensor([[light]], **D64),
                        exposure=torch.tensor([[[exposure]]], **D64), white_balance=torch.tensor([[wb]], **D64),
                        noise_sd=torch.tensor([[noise]], **D64))


def test_flash_shot_of_a_lambert_swatch_follows_inverse_square_and_cosine():
    """Under a point light at L, a Lambertian pixel at p renders I · (ρ/π) · cos θ / d², with d = |L − p|,
    cos θ = (L − p)_z / d (N = +z) and I = π · view_distance² · exposure (capture's definition); times the white
    balance per channel. The specular part with S = 0 (F = 2^(−12.5) at v·h ≈ 1, lobe ≤ 0.25/π) is < 1e-4 of it."""
    cfg = CaptureConfig()
    H, W, rho = 9, 7, 0.5
    cam, light = (0.02, -0.03, cfg.view_distance), (0.12, -0.03, cfg.view_distance)
    wb = (1.0, 0.9, 1.1)
    img = render_linear(lambert_swatch(rho, H, W), fixed_setup(cam, light, 0.6, wb), cfg)  # (1, 1, 3, H, W)
    xs = (2 * torch.arange(W, **D64) + 1) / W - 1
    ys = (2 * torch.arange(H, **D64) + 1) / H - 1
    yy, xx = torch.meshgrid(ys, xs, indexing="ij")
    dx, dy, dz = light[0] - xx, light[1] - yy, torch.full_like(xx, light[2])
    d2 = dx**2 + dy**2 + dz**2
    cos = dz / d2.sqrt()
    intensity = math.pi * cfg.view_distance**2 * 0.6
    for c in range(3):
        want = intensity * wb[c] * rho / math.pi * cos / d2
        torch.testing.assert_close(img[0, 0, c], want, rtol=1e-4, atol=0)
    # moving the light twice as far (straight up) divides the centre's intensity by ≈ 4 (cos → 1)
    far = render_linear(lambert_swatch(rho, 1, 1), fixed_setup(cam, (0.0, 0.0, 2 * 2.75)), cfg)
    near = render_linear(lambert_swatch(rho, 1, 1), fixed_setup(cam, (0.0, 0.0, 2.75)), cfg)
    assert (near / far)[0, 0, 0, 0, 0].item() == pytest.approx(4.0, rel=1e-4)
    # and a white swatch lit head-on from the camera's distance renders the exposure (the definition of I)
    assert near[0, 0, 0, 0, 0].item() * 2 == pytest.approx(0.6, rel=1e-4)


def test_clip_then_gamma_then_quantise():
    """encode = round(clip(x + noise, 0, 1)^(1/2.2) · 255) / 255; the other orders give other values here."""
    x = torch.tensor([-0.1, 0.0, 0.002, 0.2, 0.5, 0.9999, 1.7], **D64).view(1, 1, 7, 1, 1).expand(1, 1, 7, 1, 3)
    x = x.permute(0, 1, 4, 2, 3).contiguous()  # (1, 1, 3, 7, 1)
    setup = fixed_setup((0, 0, 2.75), (0, 0, 2.75), noise=0.0)
    got = encode(x, setup, torch.Generator().manual_seed(0))
    want = torch.round(x.clamp(0, 1) ** (1 / 2.2) * 255) / 255
    assert torch.equal(got, want)
    assert torch.equal(got, torch.round(got * 255) / 255)  # 8-bit levels
    # quantising before the gamma: 0.002 → 1/255 → 0.080, not round(0.059 · 255)/255 = 0.0588
    before = (torch.round(x.clamp(0, 1) * 255) / 255) ** (1 / 2.2)
    assert not torch.allclose(before, got)
    # clipping after the gamma: a negative value has no real 1/2.2 power
    assert torch.isnan(x ** (1 / 2.2)).any() and torch.isfinite(got).all()
    assert got.min().item() == 0.0 and got.max().item() == 1.0  # over-exposure clips to white


def test_noise_level_is_the_drawn_one():
    # gamma 1 and 16 bits keep the noise visible: the spread of a flat 0.5 image is σ (± quantisation and sampling)
    cfg = CaptureConfig(gamma=1.0, bits=16)
    x = torch.full((1, 1, 3, 64, 64), 0.5, **D64)
    setup = fixed_setup((0, 0, 2.75), (0, 0, 2.75), noise=0.02)
    y = encode(x, setup, torch.Generator().manual_seed(1), cfg)
    assert (y - 0.5).std().item() == pytest.approx(0.02, rel=0.05)  # 12288 samples: sd of the sd ≈ 0.6 %
    assert abs((y - 0.5).mean().item()) < 4 * 0.02 / math.sqrt(y.numel())


def test_setup_geometry_and_seeding():
    cfg = CaptureConfig()
    g = torch.Generator().manual_seed(3)
    s = sample_setup(256, 6, g, cfg)
    # view 0: near-frontal camera at the view distance, the flash beside it in the xy-plane
    assert (s.camera[:, 0, :2].abs() <= cfg.flash_jitter).all()
    assert torch.allclose(s.camera[:, 0, 2], torch.full((256,), cfg.view_distance, **D64))
    offset = s.light[:, 0] - s.camera[:, 0]
    torch.testing.assert_close(offset[:, :2].norm(dim=-1), torch.full((256,), cfg.flash_offset, **D64))
    assert (offset[:, 2] == 0).all()
    # views 1…: on the hemisphere at their distances, above the horizon (z ≥ √(1 − 0.98) · distance)
    torch.testing.assert_close(s.camera[:, 1:].norm(dim=-1), torch.full((256, 5), cfg.view_distance, **D64))
    torch.testing.assert_close(s.light[:, 1:].norm(dim=-1), torch.full((256, 5), cfg.light_distance, **D64))
    assert (s.camera[:, 1:, 2] >= math.sqrt(1 - cfg.direction_r1_max) * cfg.view_distance - 1e-12).all()
    # exposures log-normal about the median: mean of log over 1536 draws within 4 standard errors
    logs = s.exposure.log()
    assert abs(logs.mean().item() - math.log(cfg.exposure_median)) < 4 * cfg.exposure_log_sd / math.sqrt(logs.numel())
    # seeded: the same seed gives the same capture, another seed another one
    maps = lambert_swatch(0.4)
    maps["roughness"] = torch.full_like(maps["roughness"], 0.3)
    maps["specular"] = torch.full_like(maps["specular"], 0.2)
    a = capture(maps, 4, torch.Generator().manual_seed(7))
    b = capture(maps, 4, torch.Generator().manual_seed(7))
    c = capture(maps, 4, torch.Generator().manual_seed(8))
    assert torch.equal(a, b) and not torch.equal(a, c)
    assert a.shape == (1, 4, 3, 9, 7) and a.dtype == torch.float64


def test_bad_input_is_named():
    with pytest.raises(ValueError, match="views: expected at least 1"):
        sample_setup(1, 0, torch.Generator().manual_seed(0))
    with pytest.raises(ValueError, match="missing"):
        render_linear({"diffuse": torch.zeros(1, 3, 4, 4)}, sample_setup(1, 1, torch.Generator().manual_seed(0)))
    with pytest.raises(ValueError, match="view_distance, light_distance"):
        CaptureConfig(view_distance=0.5)


class TestWindowGeometry:
    """A crop rendered at its place in the full swatch (``surface`` = :func:`window_positions`) is the same crop of
    the full swatch's render: training crops then see the per-pixel light and view geometry of scoring."""

    def test_window_positions_are_the_full_swatch_pixels(self):
        from method.material.lightview import flat_positions, window_positions

        full = flat_positions(12, 10, torch.float64, "cpu")
        win = window_positions(torch.tensor([0, 7]), torch.tensor([3, 0]), 5, 4, 12, 10, torch.float64, "cpu")
        assert win.shape == (2, 5, 4, 3)
        torch.testing.assert_close(win[0], full[0:5, 3:7], rtol=0, atol=0)
        torch.testing.assert_close(win[1], full[7:12, 0:4], rtol=0, atol=0)

    def test_crop_render_equals_full_render_cropped(self):
        from method.material.lightview import window_positions
        from method.train.flat import synthetic_swatches

        maps = {k: v.double() for k, v in synthetic_swatches(1, 16, torch.Generator().manual_seed(4)).items()}
        setup = sample_setup(1, 3, torch.Generator().manual_seed(5))
        full = render_linear(maps, setup)  # (1, 3, 3, 16, 16)
        r, c, h = 9, 2, 6
        crop = {k: v[:, :, r:r + h, c:c + h] for k, v in maps.items()}
        surface = window_positions(torch.tensor([r]), torch.tensor([c]), h, h, 16, 16, torch.float64, "cpu")
        got = render_linear(crop, setup, surface=surface)
        torch.testing.assert_close(got, full[..., r:r + h, c:c + h], rtol=1e-12, atol=1e-12)
        # the crop rendered as a whole swatch spanning [−1, 1]² (the old training geometry) is a different image
        whole = render_linear(crop, setup)
        assert (whole - full[..., r:r + h, c:c + h]).abs().max() > 1e-2
