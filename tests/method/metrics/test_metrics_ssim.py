"""method.metrics.ssim (re-exported as bench.ssim) against scikit-image's structural_similarity (the DESIGN.md
reference call)."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from skimage.metrics import structural_similarity

import bench
from method.metrics.ssim import RADIUS, WIN_SIZE, gaussian_window, ssim, ssim_map


def _skimage(x: np.ndarray, y: np.ndarray, data_range: float = 1.0) -> np.ndarray:
    """The reference: skimage per image, channels on axis 0."""
    return np.array([
        structural_similarity(
            a, b, gaussian_weights=True, sigma=1.5, use_sample_covariance=False, data_range=data_range, channel_axis=0
        )
        for a, b in zip(x, y)
    ])


def _images(kind: str, rng: np.random.Generator, shape=(3, 2, 24, 19)):
    B, C, H, W = shape
    if kind == "random":
        x = rng.random(shape)
        y = rng.random(shape)
    elif kind == "noisy":
        x = rng.random(shape)
        y = np.clip(x + 0.05 * rng.standard_normal(shape), 0, 1)
    elif kind == "constant":  # variance 0 in every window: S = C1·C2 terms only
        x = np.full(shape, 0.25)
        y = np.full(shape, 0.75)
        y[0] = 0.25  # identical constants ⇒ 1
    elif kind == "constant_vs_random":
        x = np.full(shape, 0.5)
        y = rng.random(shape)
    elif kind == "structured":  # gradients, edges and a checkerboard
        r, c = np.mgrid[0:H, 0:W]
        base = np.stack([c / (W - 1), ((r // 4 + c // 4) % 2).astype(float)])[:C]
        x = np.broadcast_to(base, shape).copy()
        y = np.clip(x * 0.8 + 0.1 * (r > H // 2), 0, 1)
        y = np.broadcast_to(y, shape).copy()
        y[1] = np.roll(x[1], 2, axis=-1)
    return x, y


class TestSSIM:
    def test_bench_ssim_is_method_ssim(self):
        # DESIGN.md: bench.ssim is the same function as method's own SSIM, re-exported (one implementation).
        assert bench.ssim is ssim

    @pytest.mark.parametrize("kind", ["random", "noisy", "constant", "constant_vs_random", "structured"])
    def test_matches_skimage_float64(self, kind):
        x, y = _images(kind, np.random.default_rng(1))
        got = ssim(torch.from_numpy(x), torch.from_numpy(y)).numpy()
        want = _skimage(x, y)
        assert np.abs(got - want).max() < 1e-6, (got, want)

    def test_constant_values_analytic(self):
        # Constant images a, b: σ = 0 ⇒ S = (2ab + C1)/(a² + b² + C1), C1 = 0.01² (C2 cancels).
        x = torch.full((1, 1, 11, 11), 0.25, dtype=torch.float64)
        y = torch.full((1, 1, 11, 11), 0.75, dtype=torch.float64)
        c1 = 1e-4
        assert ssim(x, y).item() == pytest.approx((2 * 0.25 * 0.75 + c1) / (0.25**2 + 0.75**2 + c1), abs=1e-12)

    def test_data_range(self):
        rng = np.random.default_rng(2)
        x, y = _images("noisy", rng)
        got = ssim(torch.from_numpy(x * 255), torch.from_numpy(y * 255), data_range=255.0).numpy()
        assert np.abs(got - _skimage(x * 255, y * 255, 255.0)).max() < 1e-6

    @pytest.mark.parametrize("kind", ["noisy", "constant", "structured"])
    def test_float32_close_to_skimage(self, device, kind):
        # float32 keeps 1e-6 of skimage's float64 result, constant images included (mean-centred moments).
        x, y = _images(kind, np.random.default_rng(3))
        got = ssim(torch.from_numpy(x).float().to(device), torch.from_numpy(y).float().to(device))
        assert got.dtype == torch.float32 and got.device.type == device.type
        assert np.abs(got.cpu().double().numpy() - _skimage(x, y)).max() < 1e-6

    def test_window_is_skimage_11_taps(self):
        # scipy.ndimage: radius = int(truncate·σ + 0.5) = int(5.75) = 5 ⇒ 11 taps, normalised.
        assert (RADIUS, WIN_SIZE) == (5, 11)
        w = gaussian_window(torch.float64, "cpu")
        x = np.arange(-5, 6)
        ref = np.exp(-(x**2) / (2 * 1.5**2))
        assert np.allclose(w.numpy(), ref / ref.sum(), atol=1e-15)

    def test_map_is_valid_region(self):
        x = torch.rand(2, 3, 20, 15, dtype=torch.float64)
        assert ssim_map(x, x).shape == (2, 3, 10, 5)

    def test_identical_is_one_and_gradient_finite(self):
        x = torch.rand(1, 3, 16, 16, dtype=torch.float64)
        y = x.clone().requires_grad_(True)
        s = ssim(x, y)
        assert s.item() == pytest.approx(1.0, abs=1e-12)
        s.sum().backward()
        assert torch.isfinite(y.grad).all()

    def test_gradcheck(self):
        x = torch.rand(1, 1, 12, 13, dtype=torch.float64) * 0.8 + 0.1
        y = (torch.rand(1, 1, 12, 13, dtype=torch.float64) * 0.8 + 0.1).requires_grad_(True)
        assert torch.autograd.gradcheck(lambda b: ssim(x, b), (y,))

    def test_rejects_bad_input(self):
        x = torch.rand(1, 3, 16, 16)
        with pytest.raises(ValueError, match="y: expected the shape of x"):
            ssim(x, torch.rand(1, 3, 16, 15))
        with pytest.raises(ValueError, match=r"x: expected shape \(B, C, H, W\)"):
            ssim(x[0], x[0])
        with pytest.raises(ValueError, match="at least 11×11"):
            ssim(x[..., :10], x[..., :10])
        with pytest.raises(ValueError, match=r"y: expected values in \[0, 1.0\]"):
            ssim(x, x * 2 - 0.5)
        with pytest.raises(ValueError, match=r"x: expected values in \[0, 1.0\]"):
            ssim(x * float("nan"), x)
        with pytest.raises(ValueError, match="data_range: expected a positive"):
            ssim(x, x, data_range=0.0)
        with pytest.raises(ValueError, match="dtype/device"):
            ssim(x, x.double())
