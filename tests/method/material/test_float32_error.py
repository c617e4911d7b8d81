"""method.material.float32_error: the float32 error model of the BRDF (value and gradient tolerances)."""

from __future__ import annotations

import math

import pytest
import torch

from method.material import float32_error as E
from method.material.brdf import brdf
from method.material.numerics import extreme_grid


class TestRelErr:
    def test_normwise_with_floor_and_nan(self):
        a = torch.tensor([[1.0, 0.0], [3.0, 4.0], [float("nan"), 1.0]])
        b = torch.tensor([[1.0, 1.0], [0.0, 0.0], [1.0, 1.0]])
        e = E.rel_err(a, b)
        # ‖(0, −1)‖ / (‖(1, 1)‖ + floor); ‖(3, 4)‖ / floor (a zero reference compares absolutely); NaN propagates
        assert e[0].item() == pytest.approx(1 / (math.sqrt(2) + E.ERR_FLOOR))
        assert e[1].item() == pytest.approx(5 / E.ERR_FLOOR) and math.isnan(e[2].item())

    def test_over_several_dims(self):
        a, b = torch.ones(2, 3, 3), torch.ones(2, 3, 3)
        b[1, 0, 0] = 2.0
        e = E.rel_err(a, b, (-2, -1))  # per 3×3 matrix: ‖Δ‖ = 1, ‖b‖ = √(8 + 4)
        assert e[0].item() == 0 and e[1].item() == pytest.approx(1 / (math.sqrt(12) + E.ERR_FLOOR))


class TestValueRtol:
    def test_analytic_head_on_and_grazing(self):
        z = torch.tensor([[0.0, 0.0, 1.0]], dtype=torch.float64)
        # N = l = v, R = 1: k = 0.5, N·l = N·v = 1, |l̂ + v̂| = 2
        assert E.value_rtol(z, z, z, torch.ones(1, 1)).item() == pytest.approx(
            1e-4 + 2.4e-7 * (1 / 1.5 + 1 / 1.5 + 1 / 2), rel=1e-12)
        # grazing light at the roughness floor: k = 5e-7 and N·l = 0 make the first Smith term 1/k
        x = torch.tensor([[1.0, 0.0, 0.0]], dtype=torch.float64)
        tol = E.value_rtol(z, x, z, torch.zeros(1, 1)).item()
        assert tol == pytest.approx(1e-4 + 2.4e-7 * (1 / 5e-7 + 1 / (1 + 5e-7) + 1 / math.sqrt(2)), rel=1e-9)

    def test_on_the_extreme_grid(self):
        # (M, 1) float64, at least the base everywhere, finite on every row (the floors keep 1/(k + N·l) and
        # 1/|l̂ + v̂| bounded, also where l = −v)
        g = extreme_grid(torch.float32)
        tol = E.value_rtol(g.normal, g.light, g.view, g.roughness)
        assert tol.shape == (len(g), 1) and tol.dtype == torch.float64
        assert torch.isfinite(tol).all() and (tol >= E.VALUE_RTOL_BASE).all()


class TestGradRtol:
    def test_unperturbed_composition_is_the_brdf(self):
        g = extreme_grid(torch.float32)
        x64 = [getattr(g, n).double() for n in E.BRDF_ARGS]
        torch.testing.assert_close(E.brdf_perturbed(x64), brdf(*x64), rtol=0, atol=0)

    def test_perturbed_composition_gradcheck(self):
        # float64 gradcheck of the perturbed evaluation at a well-conditioned point (the gradients the model reads)
        gen = torch.Generator().manual_seed(0)
        n = torch.tensor([[0.1, -0.2, 1.0]], dtype=torch.float64)
        x = [n, torch.rand(1, 3, generator=gen, dtype=torch.float64), torch.full((1, 1), 0.4, dtype=torch.float64),
             torch.full((1, 3), 0.04, dtype=torch.float64), torch.tensor([[0.3, 0.2, 1.0]], dtype=torch.float64),
             torch.tensor([[-0.2, 0.1, 1.0]], dtype=torch.float64)]
        x = [t.requires_grad_(True) for t in x]
        e = torch.tensor([E.FLOAT32_COS_ERR, 0.0, 0.0], dtype=torch.float64)
        assert torch.autograd.gradcheck(lambda *t: E.brdf_perturbed(list(t), e_half=e, e_normal=-e), x)

    def test_follows_conditioning(self):
        g = extreme_grid(torch.float32)
        tol = E.brdf_grad_rtol([getattr(g, n).double() for n in E.BRDF_ARGS])  # (M, 6)
        assert tol.shape == (len(g), 6) and (tol >= E.GRAD_RTOL_BASE).all()
        # ∂f/∂D = 1/π whatever the errors: only the base; a head-on, well-conditioned row: small everywhere
        assert (tol[:, 1] == E.GRAD_RTOL_BASE).all()
        i = g.labels.index("R=0.1 S=0.04 N.l=1 N.v=0.5 az=1.57 |N|=1")
        assert tol[i].max() < 2e-2, tol[i]  # measured ≤ 1.4e-2 (∂f/∂v), 1e-3 for D, R, S
        # the peak of a near-mirror lobe (l = v = N, R = 1e-3): no float32 digit of ∂f/∂N is determined
        assert tol[g.labels.index("R=0.001 S=0.04 peak l=v=N"), 0] > 1
