"""Eq. 18 by quadrature (method.material.lir_exact) against a fine Monte Carlo with l = v, and L_IR's stages."""

from __future__ import annotations

import math

import pytest
import torch

import method
from method.material.lightview import uniform_hemisphere
from method.material.lir_exact import gauss_legendre_unit, lir_reference, log_coincident_specular
from method.material.losses import integrated_rendering_loss

D64 = dict(dtype=torch.float64)


def maps_1px(r, s):
    return {"roughness": torch.full((1, 1, 1, 1), r, **D64), "specular": torch.full((1, 3, 1, 1), s, **D64)}


@pytest.mark.parametrize("r, rh", [(0.2, 0.7), (0.9, 0.3), (0.5, 0.55), (0.08, 0.4)])
def test_quadrature_matches_a_fine_monte_carlo_with_l_equal_v(r, rh):
    """Monte Carlo: v uniform in solid angle over the hemisphere about N = +z (so t = N·v ~ U(0, 1)), l = v, the
    public BRDF (method.brdf) with D = 0, |log f(R) − log f(R̂)|; 400 000 samples, batch means over 40 chunks;
    the quadrature must lie within 4 standard errors."""
    g = torch.Generator().manual_seed(0)
    n = torch.tensor([0.0, 0.0, 1.0], **D64)
    S = torch.full((3,), 0.04, **D64)
    chunks = []
    for _ in range(40):
        v = uniform_hemisphere((10_000,), g)  # (M, 3)
        f = [method.brdf(n, torch.zeros(3, **D64), torch.tensor([x], **D64), S, v, v)[:, 0] for x in (r, rh)]
        chunks.append((f[0].log() - f[1].log()).abs().mean())
    chunks = torch.stack(chunks)
    mc, se = chunks.mean().item(), (chunks.std() / math.sqrt(len(chunks))).item()
    got = lir_reference(maps_1px(r, 0.04), maps_1px(rh, 0.04)).roughness_exact
    assert abs(got - mc) <= 4 * se, (got, mc, se)
    assert se < 0.01 * mc  # the check is sharp: the standard error is below 1 % of the value


def test_quadrature_converged_and_weights_sum_to_one():
    t, w = gauss_legendre_unit(64, 8)
    assert w.sum().item() == pytest.approx(1.0, abs=1e-14) and 0 < t.min() and t.max() < 1
    assert (w * t**5).sum().item() == pytest.approx(1 / 6, abs=1e-14)  # exact for polynomials
    # R = 0.1: a sharp peak near t = 1 and a kink where the log-difference changes sign; the default rule
    # (128 graded panels × 8) agrees with 16× more panels to 1e-6 (measured: 64 panels 2e-7 off)
    a = lir_reference(maps_1px(0.1, 0.04), maps_1px(0.6, 0.04)).roughness_exact
    b = lir_reference(maps_1px(0.1, 0.04), maps_1px(0.6, 0.04), panels=2048).roughness_exact
    assert a == pytest.approx(b, rel=1e-6)


def test_specular_term_is_exact_at_l_equal_v():
    # at l = v, v·h = 1 for every direction: |log F(1; S) − log F(1; Ŝ)| is the whole expectation
    ref = lir_reference(maps_1px(0.4, 0.5), maps_1px(0.4, 0.04))
    w = 2.0 ** (-5.55473 - 6.98316)
    want = abs(math.log(0.5 + 0.5 * w) - math.log(0.04 + 0.96 * w))
    assert ref.specular_exact == pytest.approx(want, rel=1e-12)
    assert ref.specular_bound == pytest.approx(abs(math.log(0.5) - math.log(0.04)), rel=1e-12)  # eq. 22 drops F's w
    n = torch.tensor([0.0, 0.0, 1.0], **D64)
    v = uniform_hemisphere((1000,), torch.Generator().manual_seed(1))
    f = [method.brdf(n, torch.zeros(3, **D64), torch.tensor([0.4], **D64), torch.full((3,), s, **D64), v, v)
         for s in (0.5, 0.04)]
    torch.testing.assert_close((f[0].log() - f[1].log()).abs(), torch.full_like(f[0], want))


@pytest.mark.parametrize("r, rh", [(0.2, 0.7), (0.9, 0.3), (0.5, 0.55)])
def test_stages_of_l_ir(r, rh):
    """The bound (eq. 21) is L_IR's roughness term and bounds the linearised integral (triangle inequality); the
    linearised integral with eq. 20's factor 2 restored equals ∫ 2|2(1/R² − 1/R̂²)t + (R⁴ − R̂⁴)t²| computed here by
    hand; the printed eq. 20 (without it) bounds to |Δ 1/R²| + 2/3 |ΔR⁴|, not eq. 21."""
    ref = lir_reference(maps_1px(r, 0.04), maps_1px(rh, 0.04))
    lir_r = integrated_rendering_loss({"roughness": maps_1px(r, 0.04)["roughness"]},
                                      {"roughness": maps_1px(rh, 0.04)["roughness"]}).item()
    assert ref.roughness_bound == pytest.approx(lir_r, rel=1e-12)
    assert ref.roughness_linearised <= ref.roughness_bound * (1 + 1e-12)
    a, b = 2 * (1 / r**2 - 1 / rh**2), r**4 - rh**4
    t = torch.linspace(0, 1, 200_001, **D64)
    y = 2 * (a * t + b * t * t).abs()
    trap = ((y[1:] + y[:-1]) / 2 * (t[1] - t[0])).sum().item()
    assert ref.roughness_linearised == pytest.approx(trap, rel=1e-6)
    printed_bound = abs(1 / rh**2 - 1 / r**2) + 2 / 3 * abs(rh**4 - r**4)
    assert ref.roughness_linearised_printed <= printed_bound * (1 + 1e-12) < ref.roughness_bound


def test_log_coincident_specular_is_the_brdf_at_l_equal_v():
    n = torch.tensor([0.0, 0.0, 1.0], **D64)
    v = uniform_hemisphere((64,), torch.Generator().manual_seed(2))
    S, R = torch.tensor([0.3], **D64), torch.tensor([0.35], **D64)
    f = method.brdf(n, torch.zeros(3, **D64), R, S.expand(3), v, v)[:, :1]  # (64, 1)
    torch.testing.assert_close(log_coincident_specular(v[:, 2:3], S, R), f.log(), rtol=1e-12, atol=1e-12)
