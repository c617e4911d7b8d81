"""What L_IR approximates (thesis §4.6.3), evaluated without its approximations: eq. 18 by 1-D quadrature.

Under the thesis's simplification l = v (so h = v and t = N·v), light and view uniform in solid angle over the
hemisphere about the ground-truth normal, so t ~ U(0, 1). The specular render of eq. 15 is then

    spec(t; S, R) = F(1; S) · 0.25 · D_ggx(t; R) / g(t; R)²,   g = t(1 − k) + k, k = R²/2,
    D_ggx = α² / (π (t² α² + 1 − t²)²), α = R², F(1; S) = S + (1 − S) 2^(−5.55473 − 6.98316)

(the BRDF of :mod:`method.material.brdf` at l = v; eq. 15 writes F ≈ S), and eq. 18 takes the expectation over t
of the log-difference of one map at a time:

    roughness:  E_t |log spec(t; Ŝ, R) − log spec(t; Ŝ, R̂)|   (R predicted, Ŝ, R̂ ground truth)
    specular:   E_t |log spec(t; S, R̂) − log spec(t; Ŝ, R̂)| = |log F(1; S) − log F(1; Ŝ)|  (independent of t).

L_IR then linearises log(1 + x) → x (eq. 20) and bounds the integral (eq. 21). Writing the log-difference with
B = 2/R² − 1, C = R⁴ − 1 (eq. 19), linearisation gives 2|(B − B̂) t + (C − Ĉ) t²| = 2|2(1/R² − 1/R̂²) t + (R⁴ − R̂⁴) t²|;
**the thesis's eq. 20 prints 2|(1/R̂² − 1/R²) t + (R̂⁴ − R⁴) t²|, dropping the factor 2 of B − B̂ = 2(1/R² − 1/R̂²)**.
Its bound ∫|a t + b t²| ≤ |a|/2 + |b|/3 gives eq. 21's 2|1/R̂² − 1/R²| + 2/3|R̂⁴ − R⁴| only with that factor (the
printed eq. 20 would bound to |1/R̂² − 1/R²| + 2/3|R̂⁴ − R⁴|): eq. 21/22 are right, eq. 20 has a typo.

:func:`lir_reference` evaluates every stage per pixel with composite Gauss–Legendre quadrature (``panels`` × ``order``
nodes on [0, 1]; the integrands are smooth except at the sign changes of the log-difference, which a fine composite
rule resolves), so that the gap between L_IR and a Monte-Carlo E[L_DR] can be split into the formula's share
(linearisation and bound) and the rest (l = v and the log of the specular term vs the loss's quantity and
sampling).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from method.material import numerics as nm
from method.material.brdf import fresnel_weight

_F1 = 2.0 ** (-5.55473 - 6.98316)
"""Fresnel weight at v·h = 1 (l = v): 2^(−12.53789) ≈ 1.68e-4."""


def log_coincident_specular(t: torch.Tensor, specular: torch.Tensor, roughness: torch.Tensor) -> torch.Tensor:
    """``log spec(t; S, R)`` at l = v = h (module docstring), broadcasting; R floored at ``numerics.ROUGHNESS_MIN``
    as the BRDF floors it, float64 recommended.

    Example:
        >>> t = torch.tensor([1.0], dtype=torch.float64)  # head-on: D_ggx = 1/(π R⁴), g = 1
        >>> round(float(log_coincident_specular(t, torch.tensor(0.04), torch.tensor(0.5)).exp()), 6)
        0.051135
    """
    r = roughness.clamp_min(nm.ROUGHNESS_MIN)
    alpha = r * r
    k = 0.5 * alpha
    q = t * t * alpha * alpha + (1.0 - t * t)
    g = t * (1.0 - k) + k
    f1 = specular + (1.0 - specular) * fresnel_weight(torch.ones_like(t))
    return torch.log(f1) + math.log(0.25 / math.pi) + 2 * torch.log(alpha / q) - 2 * torch.log(g)


def gauss_legendre_unit(panels: int = 128, order: int = 8, dtype=torch.float64) -> tuple[torch.Tensor, torch.Tensor]:
    """Composite Gauss–Legendre nodes and weights on [0, 1]: (panels·order,) each, weights summing to 1.

    The panels are graded towards t = 1, ``edges = 1 − (1 − i/panels)³``: the GGX peak of a low roughness sits
    at t = N·h → 1 with a width of order α² in t².
    """
    x, w = np.polynomial.legendre.leggauss(order)  # on [−1, 1]
    edges = 1.0 - (1.0 - np.linspace(0.0, 1.0, panels + 1)) ** 3
    a, b = edges[:-1, None], edges[1:, None]
    nodes = (a + b) / 2 + (b - a) / 2 * x[None]
    weights = (b - a) / 2 * w[None]
    return torch.as_tensor(nodes.ravel(), dtype=dtype), torch.as_tensor(weights.ravel(), dtype=dtype)


def _abs_quadratic_integral(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """∫₀¹ |a t + b t²| dt elementwise (exact): split at the root t0 = −a/b where it lies in (0, 1)."""
    def prim(t):
        return a * t * t / 2 + b * t**3 / 3

    t0 = torch.where(b != 0, -a / torch.where(b != 0, b, torch.ones_like(b)), torch.full_like(a, -1.0))
    inside = (t0 > 0) & (t0 < 1)
    t0c = t0.clamp(0, 1)
    split = (prim(t0c) - prim(torch.zeros_like(a))).abs() + (prim(torch.ones_like(a)) - prim(t0c)).abs()
    return torch.where(inside, split, prim(torch.ones_like(a)).abs())


@dataclass(frozen=True)
class LIRReference:
    """Per-term stages from eq. 18 to eq. 22, each a mean over pixels (and channels for specular)."""

    roughness_exact: float
    """Eq. 18, roughness: E_t |Δ log spec| by quadrature (no linearisation)."""
    roughness_linearised: float
    """Eq. 20 with the factor 2: E_t 2|2(1/R² − 1/R̂²) t + (R⁴ − R̂⁴) t²|."""
    roughness_linearised_printed: float
    """Eq. 20 as printed: E_t 2|(1/R̂² − 1/R²) t + (R̂⁴ − R⁴) t²|."""
    roughness_bound: float
    """Eq. 21/22: 2|1/R̂² − 1/R²| + 2/3|R̂⁴ − R⁴| (L_IR's roughness term, its clamps)."""
    specular_exact: float
    """Eq. 18, specular: |log F(1; S) − log F(1; Ŝ)| (exact at l = v)."""
    specular_bound: float
    """Eq. 22: |log S − log Ŝ| (L_IR's specular term, its clamps)."""


def lir_reference(pred: dict[str, torch.Tensor], target: dict[str, torch.Tensor], *, panels: int = 128,
                  order: int = 8) -> LIRReference:
    """Eq. 18's exact roughness and specular terms next to L_IR's stages (module docstring), in float64.

    Args:
        pred, target: maps with "roughness" (B, 1, H, W) and "specular" (B, 3, H, W) (values in [0, 1]). In the
            roughness term F(1; Ŝ) cancels; the specular term does not depend on R̂ (l = v).
        panels, order: the composite Gauss–Legendre rule on t ∈ [0, 1].
    Returns:
        :class:`LIRReference`.
    """
    t, w = gauss_legendre_unit(panels, order)  # (Q,)
    rp, rg = pred["roughness"].double().flatten(), target["roughness"].double().flatten()  # (P,)
    s_g = target["specular"].double()
    tt = t[None]  # (1, Q)
    one = torch.ones((), dtype=torch.float64)  # F(1; S) cancels in the roughness term: same S on both sides
    exact = []
    for i in range(0, rp.numel(), 4096):  # pixel chunks: (4096, Q) float64 at a time
        a, b = rp[i:i + 4096, None], rg[i:i + 4096, None]
        d = log_coincident_specular(tt, one, a) - log_coincident_specular(tt, one, b)  # (P', Q)
        exact.append((d.abs() * w).sum(-1))
    exact_r = torch.cat(exact).mean()
    inv_p, inv_g = 1 / rp.clamp_min(nm.ROUGHNESS_MIN) ** 2, 1 / rg.clamp_min(nm.ROUGHNESS_MIN) ** 2
    r4 = rp.clamp_min(nm.ROUGHNESS_MIN) ** 4 - rg.clamp_min(nm.ROUGHNESS_MIN) ** 4
    # ∫ 2|a t + b t²| dt in closed form (the quadrature would need the root): with the root t0 = −a/b in (0, 1),
    # split there; F(t) = a t²/2 + b t³/3
    lin = _abs_quadratic_integral(2 * (inv_p - inv_g), r4).mul(2).mean()
    printed = _abs_quadratic_integral(inv_g - inv_p, -r4).mul(2).mean()
    rpc, rgc = rp.clamp_min(nm.IR_ROUGHNESS_MIN), rg.clamp_min(nm.IR_ROUGHNESS_MIN)
    bound = (2 * (1 / rgc**2 - 1 / rpc**2).abs() + 2 / 3 * (rgc**4 - rpc**4).abs()).mean()
    sp = pred["specular"].double()
    f = lambda s: s + (1 - s) * _F1  # noqa: E731
    spec_exact = (torch.log(f(sp)) - torch.log(f(s_g))).abs().mean()
    spec_bound = (torch.log(sp.clamp_min(nm.SPECULAR_MIN)) - torch.log(s_g.clamp_min(nm.SPECULAR_MIN))).abs().mean()
    return LIRReference(float(exact_r), float(lin), float(printed), float(bound), float(spec_exact), float(spec_bound))
