"""Periodic noise primitives against naive references written here: an explicit Fourier sum, brute-force toroidal
nearest points and segment distances, scipy.ndimage's wrap-mode Gaussian filter, and analytic derivatives."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import ndimage

from generator.svbrdf import noise
from generator.svbrdf.maps import normal_from_height


def _centres(n):
    c = (np.arange(n) + 0.5) / n
    v, u = np.meshgrid(c, c, indexing="ij")
    return u, v


class TestSpectralNoise:
    @pytest.mark.parametrize("n", [16, 32, 64])
    @pytest.mark.parametrize("f_min, f_max, stretch, angle", [(1, 8, 1, 0.0), (2, 5, 3, 0.7), (1, 20, 1, 0.0)])
    def test_matches_explicit_fourier_sum(self, n, f_min, f_max, stretch, angle):
        # Naive: f(u, v) = Re sum_k w_k k_eff^-slope c_k exp(2 pi i k.x) over the same draws, at texel centres,
        # then divided by its standard deviation over the texels (= the torus' one for |k| < n/2).
        slope = 1.2
        x = noise.spectral_noise(
            np.random.default_rng(3), n, f_min=f_min, f_max=f_max, slope=slope, stretch=stretch, angle=angle
        )
        rng = np.random.default_rng(3)
        K = math.ceil(f_max)
        coef = rng.standard_normal((2 * K + 1, K + 1)) + 1j * rng.standard_normal((2 * K + 1, K + 1))
        U, V = _centres(n)
        f = np.zeros((n, n))
        for a, ky in enumerate(range(-K, K + 1)):
            for kx in range(K + 1):
                c, s = math.cos(angle), math.sin(angle)
                ke = math.hypot(stretch * (kx * c + ky * s), -kx * s + ky * c)
                if not (f_min <= ke <= f_max and abs(ky) < n / 2 and kx < n / 2):
                    continue
                f += np.real((1 if kx == 0 else 2) * ke**-slope * coef[a, kx] * np.exp(2j * np.pi * (kx * U + ky * V)))
        np.testing.assert_allclose(x, f / f.std(), atol=1e-12)
        assert abs(x.mean()) < 1e-12 and abs(x.std() - 1.0) < 1e-12

    def test_stretch_makes_streaks(self):
        # stretch 40 along u: the mean |d/du| is far below the mean |d/dv| (variation across the streaks)
        x = noise.spectral_noise(np.random.default_rng(0), 128, f_min=2, f_max=64, slope=0.5, stretch=40.0, angle=0.0)
        du, dv = noise.height_gradient(x)
        assert np.abs(du).mean() < 0.1 * np.abs(dv).mean()

    def test_empty_band_is_zero(self):
        x = noise.spectral_noise(np.random.default_rng(0), 16, f_min=20, f_max=40)
        assert np.all(x == 0.0)


class TestCellular:
    @pytest.mark.parametrize("cells, jitter", [(5, 1.0), (7, 0.5), (3, 0.9)])
    def test_matches_brute_force(self, cells, jitter):
        n = 40
        f1, f2, ident = noise.cellular(np.random.default_rng(1), n, cells, jitter=jitter)
        jit = np.random.default_rng(1).uniform(0.0, 1.0, size=(cells, cells, 2))
        pts = []
        for a in range(cells):
            for b in range(cells):
                pts.append(
                    (
                        (b + 0.5 + jitter * (jit[a, b, 0] - 0.5)) / cells,
                        (a + 0.5 + jitter * (jit[a, b, 1] - 0.5)) / cells,
                    )
                )
        pts = np.asarray(pts)  # (cells^2, 2), id = a * cells + b
        U, V = _centres(n)
        du = U[..., None] - pts[:, 0]
        dv = V[..., None] - pts[:, 1]
        d = np.hypot(du - np.round(du), dv - np.round(dv))  # toroidal: nearest periodic image, (n, n, cells^2)
        order = np.sort(d, axis=-1)
        np.testing.assert_allclose(f1, order[..., 0], atol=1e-12)
        np.testing.assert_allclose(f2, order[..., 1], atol=1e-12)
        np.testing.assert_array_equal(ident, d.argmin(axis=-1))


class TestSegments:
    def test_matches_brute_force(self):
        n, width = 64, 0.02
        rng = np.random.default_rng(4)
        a = rng.uniform(0, 1, size=(6, 2))
        b = a + rng.uniform(-0.3, 0.3, size=(6, 2))  # some cross the map's edges
        mask = noise.segments_mask(n, a, b, width)
        U, V = _centres(n)
        best = np.full((n, n), np.inf)
        for k in range(len(a)):
            for su in (-1, 0, 1):  # all periodic images of the segment
                for sv in (-1, 0, 1):
                    p0 = a[k] + (su, sv)
                    d = b[k] - a[k]
                    t = np.clip(((U - p0[0]) * d[0] + (V - p0[1]) * d[1]) / (d @ d), 0, 1)
                    best = np.minimum(best, np.hypot(U - p0[0] - t * d[0], V - p0[1] - t * d[1]))
        np.testing.assert_allclose(mask, 1.0 - noise.smoothstep(0.0, width, best), atol=1e-12)
        assert mask.max() > 0.9 and (mask == 0).mean() > 0.5

    def test_no_segments(self):
        assert np.all(noise.segments_mask(8, np.zeros((0, 2)), np.zeros((0, 2)), 0.1) == 0)


class TestBondBlurGradient:
    def test_bond_cells(self):
        # 2 rows of 4 cells, row 1 shifted by half a cell: texel column 1 of n = 16 is at u = 1.5 / 16; in row 1 it
        # lies at 4 u - 0.5 = -0.125 cells -> cell -1 = 3 (wrapped), local x = 0.875; in row 0 at 0.375 (cell 0)
        row, col, x, y = noise.bond(16, 2, 4, [0.0, 0.5])
        assert row[12, 1] == 1 and col[12, 1] == 3 and x[12, 1] == pytest.approx(0.875)
        assert row[0, 1] == 0 and col[0, 1] == 0 and x[0, 1] == pytest.approx(0.375)
        assert y[0, 0] == pytest.approx((0.5 / 16) * 2)

    def test_blur_matches_scipy_wrap(self):
        x = np.random.default_rng(0).standard_normal((64, 64))
        sigma_texels = 2.5
        ours = noise.blur(x, sigma_texels / 64)
        ref = ndimage.gaussian_filter(x, sigma_texels, mode="wrap", truncate=8.0)
        # FFT (continuous Gaussian's spectrum) vs sampled kernel: they differ by O(exp(-2 pi^2 sigma^2)) aliasing
        np.testing.assert_allclose(ours, ref, atol=2e-3)

    def test_gradient_and_normal_of_a_sine(self):
        # h = A sin(2 pi (2u + 3v)): dh/du = 4 pi A cos(.), central differences over 1/n: times sinc-like factor
        # sin(2 pi k / n) / (2 pi k / n) per axis
        n, A = 64, 0.01
        U, V = _centres(n)
        h = A * np.sin(2 * np.pi * (2 * U + 3 * V))
        gu, gv = noise.height_gradient(h)
        fu = math.sin(2 * math.pi * 2 / n) / (2 * math.pi * 2 / n)
        fv = math.sin(2 * math.pi * 3 / n) / (2 * math.pi * 3 / n)
        c = np.cos(2 * np.pi * (2 * U + 3 * V))
        np.testing.assert_allclose(gu, 4 * np.pi * A * c * fu, atol=1e-12)
        np.testing.assert_allclose(gv, 6 * np.pi * A * c * fv, atol=1e-12)
        nrm = normal_from_height(h)
        np.testing.assert_allclose(np.linalg.norm(nrm, axis=-1), 1.0, atol=1e-12)
        np.testing.assert_allclose(nrm[..., 0] / nrm[..., 2], -gu, atol=1e-12)
        assert noise.slope_rms(noise.with_slope(h, 0.1)) == pytest.approx(0.1, rel=1e-12)
