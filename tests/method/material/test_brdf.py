"""method.brdf (thesis eq. 14) against an independent float64 evaluation, its GGX peak, gradcheck."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

import method
from method.material import numerics as nm
from method.material.brdf import ggx, radiance

TOL = {torch.float32: dict(rtol=2e-5, atol=1e-6), torch.float64: dict(rtol=1e-12, atol=1e-14)}


def reference_brdf(n, d, r, s, l, v):
    """Eq. 14 written out in float64 numpy, term by term as the thesis prints it (no stabilisation;
    valid for R ≥ ~0.05 and directions above the horizon, where nothing cancels)."""
    n, d, r, s, l, v = (np.asarray(x, dtype=np.float64) for x in (n, d, r, s, l, v))
    unit = lambda x: x / np.linalg.norm(x, axis=-1, keepdims=True)  # noqa: E731
    n, l, v = unit(n), unit(l), unit(v)
    h = unit(l + v)
    nl = np.sum(n * l, -1, keepdims=True)
    nv = np.sum(n * v, -1, keepdims=True)
    nh = np.sum(n * h, -1, keepdims=True)
    vh = np.sum(v * h, -1, keepdims=True)
    fres = s + (1 - s) * 2.0 ** (-5.55473 * vh**2 - 6.98316 * vh)
    g1 = 1.0 / (nl * (1 - 0.5 * r**2) + 0.5 * r**2)
    g2 = 1.0 / (nv * (1 - 0.5 * r**2) + 0.5 * r**2)
    dggx = r**4 / (np.pi * (nh**2 * (r**4 - 1) + 1) ** 2)
    return d / np.pi + 0.25 * fres * g1 * g2 * dggx


def random_inputs(m: int, seed: int, dtype=torch.float64):
    """M random valid configurations: normals near +z, light/view above the horizon, R in [0.05, 1]."""
    g = torch.Generator().manual_seed(seed)
    n = torch.tensor([0.0, 0.0, 1.0], dtype=torch.float64) + 0.3 * torch.randn(m, 3, generator=g, dtype=torch.float64)
    n = n * (0.5 + torch.rand(m, 1, generator=g, dtype=torch.float64))  # non-unit lengths
    nn = n / n.norm(dim=-1, keepdim=True)

    def above(x):
        x = x / x.norm(dim=-1, keepdim=True)
        return torch.where((x * nn).sum(-1, keepdim=True) > 0.05, x, -x + 2 * nn)

    l = above(torch.randn(m, 3, generator=g, dtype=torch.float64)) * 3.0
    v = above(torch.randn(m, 3, generator=g, dtype=torch.float64))
    d = torch.rand(m, 3, generator=g, dtype=torch.float64)
    r = 0.05 + 0.95 * torch.rand(m, 1, generator=g, dtype=torch.float64)
    s = torch.rand(m, 3, generator=g, dtype=torch.float64)
    return [x.to(dtype) for x in (n, d, r, s, l, v)]


class TestBRDF:
    def test_against_independent_float64(self, device, dtype):
        args = random_inputs(500, seed=1)
        want = torch.from_numpy(reference_brdf(*[a.numpy() for a in args]))
        got = method.brdf(*[a.to(device=device, dtype=dtype) for a in args]).cpu().double()
        # a few valid-but-degenerate samples (N·l ≈ 0.05) still satisfy the reference exactly
        torch.testing.assert_close(got, want, **TOL[dtype])

    @pytest.mark.parametrize("r", [1e-3, 0.013, 0.1, 0.5, 1.0])
    def test_ggx_peak(self, r, device, dtype):
        # At h = N (l = v = N): sin² = 0, so D_ggx = R⁴/(π R⁸) = 1/(πR⁴); with nl = nv = 1 the Smith
        # denominators are 1 - k + k = 1 and with S = 1, F = 1 and D = 0: f = 0.25/(πR⁴).
        kw = dict(device=device, dtype=dtype)
        z = torch.tensor([0.0, 0.0, 1.0], **kw)
        rr = torch.tensor([r], **kw)
        peak = 1.0 / (math.pi * r**4)
        got_ggx = ggx(torch.ones(1, **kw), torch.zeros(1, **kw), rr).item()
        assert got_ggx == pytest.approx(peak, rel=1e-6)
        f = method.brdf(z, torch.zeros(3, **kw), rr, torch.ones(3, **kw), z, z)
        torch.testing.assert_close(f, torch.full((3,), 0.25 * peak, **kw), rtol=1e-6, atol=0)

    def test_ggx_peak_is_the_maximum_over_n_dot_h(self, dtype):
        # D_ggx decreases monotonically away from N·h = 1 for every R (eq. 12).
        c = torch.linspace(0, 1, 1001, dtype=torch.float64)
        for r in (1e-3, 0.013, 0.1, 1.0):
            d = ggx(c[:, None].to(dtype), (1 - c * c)[:, None].to(dtype), torch.tensor([r], dtype=dtype))
            assert torch.all(d[1:] >= d[:-1] * (1 - 1e-6)), r

    def test_reciprocity(self, device, dtype):
        n, d, r, s, l, v = (a.to(device=device, dtype=dtype) for a in random_inputs(200, seed=2))
        torch.testing.assert_close(method.brdf(n, d, r, s, l, v), method.brdf(n, d, r, s, v, l), **TOL[dtype])

    def test_analytic_lambertian_plus_fresnel_floor(self, dtype):
        # l = v = N, R = 1, S = 0: vh = 1, F = 2^(-5.55473-6.98316), D_ggx = 1/π, Smith = 1
        z = torch.tensor([0.0, 0.0, 1.0], dtype=dtype)
        f = method.brdf(z, torch.ones(3, dtype=dtype), torch.ones(1, dtype=dtype), torch.zeros(3, dtype=dtype), z, z)
        want = 1 / math.pi + 0.25 * 2.0 ** (-5.55473 - 6.98316) / math.pi
        torch.testing.assert_close(f, torch.full((3,), want, dtype=dtype), **TOL[dtype])

    @pytest.mark.parametrize("batch_dims", [(), (1,), (5,), (2, 3)])
    def test_smoke_batch_and_broadcast(self, batch_dims, device, dtype):
        kw = dict(device=device, dtype=dtype)
        n = torch.randn(*batch_dims, 3, **kw)
        # light/view broadcast from a new leading axis of 4 configurations
        l = torch.randn(4, *([1] * len(batch_dims)), 3, **kw)
        v = torch.randn(4, *([1] * len(batch_dims)), 3, **kw)
        f = method.brdf(n, torch.rand(*batch_dims, 3, **kw), torch.rand(*batch_dims, 1, **kw),
                        torch.rand(*batch_dims, 3, **kw), l, v)
        assert f.shape == (4, *batch_dims, 3) and f.dtype == dtype and f.device.type == device.type
        assert torch.isfinite(f).all() and (f >= 0).all()

    def test_radiance_is_pi_f_cos(self, dtype):
        n, d, r, s, l, v = (a.to(dtype) for a in random_inputs(100, seed=3))
        nl = ((n / n.norm(dim=-1, keepdim=True)) * (l / l.norm(dim=-1, keepdim=True))).sum(-1, keepdim=True)
        torch.testing.assert_close(radiance(n, d, r, s, l, v), math.pi * method.brdf(n, d, r, s, l, v) * nl,
                                   **TOL[dtype])
        # below the horizon the radiance is exactly 0
        assert torch.equal(radiance(n, d, r, s, -l, v), torch.zeros_like(d))

    def test_gradcheck_float64(self):
        args = [a[:20].clone().requires_grad_() for a in random_inputs(20, seed=4)]
        assert torch.autograd.gradcheck(method.brdf, args, eps=1e-6, atol=1e-5, rtol=1e-4)
        assert torch.autograd.gradcheck(radiance, args, eps=1e-6, atol=1e-5, rtol=1e-4)

    def test_roughness_floor_is_documented_value(self, dtype):
        # Below ROUGHNESS_MIN the BRDF is evaluated at the floor (stated in numerics).
        n, d, _, s, l, v = (a.to(dtype) for a in random_inputs(10, seed=5))
        lo = method.brdf(n, d, torch.zeros(10, 1, dtype=dtype), s, l, v)
        at = method.brdf(n, d, torch.full((10, 1), nm.ROUGHNESS_MIN, dtype=dtype), s, l, v)
        assert torch.equal(lo, at)

    def test_bad_shape_names_the_tensor(self):
        with pytest.raises(ValueError, match="roughness"):
            method.brdf(torch.ones(3), torch.ones(3), torch.ones(3), torch.ones(3), torch.ones(3), torch.ones(3))
        good = dict(normal=torch.ones(2, 3), diffuse=torch.ones(2, 3), roughness=torch.ones(2, 1),
                    specular=torch.ones(2, 3), light=torch.ones(2, 3), view=torch.ones(2, 3))
        for name in ("normal", "diffuse", "specular", "light", "view"):
            # a (…, 1) albedo or direction would broadcast silently: it must be refused by name
            with pytest.raises(ValueError, match=rf"^{name}: expected shape .*3\), got \(2, 1\)"):
                method.brdf(**{**good, name: torch.ones(2, 1)})
