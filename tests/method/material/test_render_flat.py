"""Flat-swatch renderer and the published light/view scheme (Deschaintre et al. 2018)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from method.material import numerics as nm
from method.material.lightview import LightView, flat_positions, sample_flat_lightview
from method.material.render_flat import render_flat


def reference_radiance(n, d, r, s, l, v):
    """π · f · max(N·l, 0) with f from eq. 14 in float64 numpy, written independently of method/."""
    unit = lambda x: x / np.linalg.norm(x)  # noqa: E731
    n, l, v = unit(n), unit(l), unit(v)
    h = unit(l + v)
    nl, nv, nh, vh = max(n @ l, 0), max(n @ v, 0), max(n @ h, 0), max(v @ h, 0)
    k = r * r / 2
    fres = s + (1 - s) * 2.0 ** (-5.55473 * vh * vh - 6.98316 * vh)
    dggx = r**4 / (math.pi * (nh * nh * (r**4 - 1) + 1) ** 2)
    f = d / math.pi + 0.25 * fres * dggx / ((nl * (1 - k) + k) * (nv * (1 - k) + k))
    return math.pi * f * nl


def random_maps(B, H, W, seed, dtype=torch.float64):
    g = torch.Generator().manual_seed(seed)
    n = torch.tensor([0.0, 0.0, 1.0], dtype=torch.float64).view(1, 3, 1, 1) + 0.3 * torch.randn(
        B, 3, H, W, generator=g, dtype=torch.float64)
    return {
        "normal": torch.nn.functional.normalize(n, dim=1).to(dtype),
        "diffuse": torch.rand(B, 3, H, W, generator=g, dtype=torch.float64).to(dtype),
        "roughness": (0.1 + 0.9 * torch.rand(B, 1, H, W, generator=g, dtype=torch.float64)).to(dtype),
        "specular": torch.rand(B, 3, H, W, generator=g, dtype=torch.float64).to(dtype),
    }


class TestPublishedScheme:
    def test_counts_and_directional_part(self):
        for n, n_dir in ((9, 3), (1, 0), (2, 0), (3, 1), (81, 27)):
            lv = sample_flat_lightview(2, 4, 5, n, torch.Generator().manual_seed(n), dtype=torch.float64)
            assert lv.light.shape == lv.view.shape == (2, n, 4, 5, 3)
            # the directional pairs are unit and the same for every pixel; z = √(1 − r1) with r1 ≤ 0.95
            for x in (lv.light[:, :n_dir], lv.view[:, :n_dir]):
                assert torch.allclose(x, x[:, :, :1, :1].expand_as(x))
                torch.testing.assert_close(x.norm(dim=-1), torch.ones(x.shape[:-1], dtype=torch.float64))
                assert (x[..., 2] >= math.sqrt(1 - nm.DIRECTION_R1_MAX) - 1e-12).all()

    def test_point_configurations_are_mirrored_about_a_shift(self):
        H, W = 3, 4
        lv = sample_flat_lightview(1, H, W, 400, torch.Generator().manual_seed(1), dtype=torch.float64)
        surf = flat_positions(H, W, torch.float64, "cpu")
        n_dir = 400 // 3
        light_pos = lv.light[0, n_dir:] + surf  # (n_point, H, W, 3): one position per configuration
        view_pos = lv.view[0, n_dir:] + surf
        assert torch.allclose(light_pos, light_pos[:, :1, :1].expand_as(light_pos))
        lp, vp = light_pos[:, 0, 0], view_pos[:, 0, 0]  # (n_point, 3)
        # positions = dir·dist + (sx, sy, 1e-4) with the light dir = (−vx, −vy, vz): solve for the shift
        rho = (lp[:, 2] - 1e-4) / (vp[:, 2] - 1e-4)  # = d_light / d_view
        shift = (lp[:, :2] + rho[:, None] * vp[:, :2]) / (1 + rho[:, None])
        assert (shift.abs() <= 1 + 1e-9).all()
        dv = (vp - torch.cat([shift, torch.full_like(shift[:, :1], 1e-4)], -1)).norm(dim=-1)
        dl = (lp - torch.cat([shift, torch.full_like(shift[:, :1], 1e-4)], -1)).norm(dim=-1)
        torch.testing.assert_close(dl / dv, rho)  # mirrored directions share their z
        # log-distances ~ N(0.5, 0.75): the mean of 2·267 samples within 4 standard errors
        logd = torch.cat([dv, dl]).log()
        assert abs(logd.mean().item() - 0.5) < 4 * 0.75 / math.sqrt(logd.numel())
        assert abs(logd.std().item() - 0.75) < 0.15
        # the shift is uniform on [−1, 1]²: mean 0 within 4 standard errors (σ = 1/√3)
        assert shift.mean(0).abs().max() < 4 / math.sqrt(3 * shift.shape[0])

    def test_seeded_reproducible_and_dtype_independent(self):
        a = sample_flat_lightview(2, 3, 3, 9, torch.Generator().manual_seed(5), dtype=torch.float64)
        b = sample_flat_lightview(2, 3, 3, 9, torch.Generator().manual_seed(5), dtype=torch.float64)
        c = sample_flat_lightview(2, 3, 3, 9, torch.Generator().manual_seed(5), dtype=torch.float32)
        d = sample_flat_lightview(2, 3, 3, 9, torch.Generator().manual_seed(6), dtype=torch.float64)
        assert torch.equal(a.light, b.light) and torch.equal(a.view, b.view)
        torch.testing.assert_close(c.light.double(), a.light, rtol=1e-6, atol=1e-6)
        assert not torch.allclose(a.light, d.light)

    def test_hemisphere_scheme_is_uniform_in_solid_angle(self):
        lv = sample_flat_lightview(1, 1, 1, 20000, torch.Generator().manual_seed(2), scheme="hemisphere",
                                   dtype=torch.float64)
        z = lv.light[..., 2].flatten()
        # z = cos θ ~ U(0, 1): mean 1/2, variance 1/12; 5σ bound on the mean (σ = √(1/12 / 20000))
        assert (z >= 0).all() and abs(z.mean().item() - 0.5) < 5 * math.sqrt(1 / 12 / 20000)
        assert abs(z.var().item() - 1 / 12) < 0.005

    def test_bad_arguments(self):
        with pytest.raises(ValueError, match="scheme"):
            sample_flat_lightview(1, 2, 2, 9, scheme="nope")
        with pytest.raises(ValueError, match="at least 1"):
            sample_flat_lightview(1, 2, 2, 0)


class TestRenderFlat:
    def test_against_per_pixel_reference(self, dtype):
        B, H, W, n = 2, 3, 4, 9
        maps = random_maps(B, H, W, seed=3, dtype=dtype)
        lv = sample_flat_lightview(B, H, W, n, torch.Generator().manual_seed(3), dtype=dtype)
        got = render_flat(maps, lv)
        assert got.shape == (B, n, 3, H, W) and got.dtype == dtype
        m = {k: v.double().numpy() for k, v in maps.items()}
        L, V = lv.light.double().numpy(), lv.view.double().numpy()
        want = np.zeros((B, n, 3, H, W))
        for b in range(B):
            for k in range(n):
                for i in range(H):
                    for j in range(W):
                        want[b, k, :, i, j] = reference_radiance(
                            m["normal"][b, :, i, j], m["diffuse"][b, :, i, j], m["roughness"][b, 0, i, j],
                            m["specular"][b, :, i, j], L[b, k, i, j], V[b, k, i, j])
        tol = dict(rtol=1e-10, atol=1e-12) if dtype == torch.float64 else dict(rtol=1e-4, atol=1e-5)
        torch.testing.assert_close(got.double(), torch.from_numpy(want), **tol)

    def test_white_lambertian_lit_head_on_renders_one(self):
        # l = v = N: the diffuse part is π · (1/π) · N·l = 1 (LIGHT_INTENSITY = π); with R = 1, S = 0 the
        # specular part is π · F · 0.25 · D_ggx = π · 2^(−12.539) · 0.25/π
        H = W = 2
        z = torch.tensor([0.0, 0.0, 1.0], dtype=torch.float64)
        maps = {"normal": z.view(1, 3, 1, 1).expand(1, 3, H, W), "diffuse": torch.ones(1, 3, H, W, dtype=torch.float64),
                "roughness": torch.ones(1, 1, H, W, dtype=torch.float64),
                "specular": torch.zeros(1, 3, H, W, dtype=torch.float64)}
        lv = LightView(z.expand(1, 1, H, W, 3), z.expand(1, 1, H, W, 3))
        out = render_flat(maps, lv)
        spec = 0.25 * 2.0 ** (-5.55473 - 6.98316)  # F at v·h = 1 with S = 0, D_ggx = 1/π at R = 1, times π
        torch.testing.assert_close(out, torch.full_like(out, 1.0 + spec))

    def test_missing_or_malformed_map_is_named(self):
        maps = random_maps(1, 2, 2, seed=0)
        lv = sample_flat_lightview(1, 2, 2, 3, dtype=torch.float64)
        with pytest.raises(ValueError, match="specular"):
            render_flat({k: v for k, v in maps.items() if k != "specular"}, lv)
        with pytest.raises(ValueError, match=r"maps\['roughness'\]"):
            render_flat({**maps, "roughness": maps["diffuse"]}, lv)

    def test_nonnegative_and_zero_for_back_facing_normals(self):
        maps = random_maps(1, 4, 4, seed=1)
        maps["normal"] = -maps["normal"]  # every normal points into the surface: N·l < 0 for all lights
        lv = sample_flat_lightview(1, 4, 4, 9, torch.Generator().manual_seed(0), dtype=torch.float64)
        out = render_flat(maps, lv)
        assert (out >= 0).all() and (out == 0).float().mean() > 0.9
