"""The float32 error model of the BRDF: how far a float32 evaluation may be from float64 on the same inputs.

One model for the value and the gradients (the stability benchmark judges float32 by it, the tests check it):

- float32 forms the unit vectors and their sum with an error of ``δ = FLOAT32_COS_ERR`` (2 ulps at 1) per
  component, so the cosines N·l, N·v are off by ~δ, h = (l̂ + v̂)/|l̂ + v̂| turns by δ/|l̂ + v̂| and
  v·h = |l̂ + v̂|/2 is off by δ/2.
- **Value** (:func:`value_rtol`): the first-order response of f to those errors, through the Smith terms
  1/(k + N·l), 1/(k + N·v) and through h: ``VALUE_RTOL_BASE + δ·(1/(k + N·l) + 1/(k + N·v) + 1/|l̂ + v̂|)``,
  k = max(R, ROUGHNESS_MIN)²/2.
- **Gradients** (:func:`brdf_grad_rtol`): the response is not linear and not only through the cosines' values
  (at the GGX peak, 1e-6 rad wide at R = 1e-3, the float32 h is off the peak, where ∂f/∂N ≠ 0; at l near −v the
  factor 1/|l̂ + v̂| of ∂h/∂l inherits |l̂ + v̂|'s error; at grazing angles k = 5e-7 ≈ 2δ; a clamp may switch),
  so it is measured in float64 by injecting the errors into the evaluation (:func:`brdf_perturbed`).

Errors are normwise relative, ``‖a − b‖ / (‖b‖ + ERR_FLOOR)`` over one vector (:func:`rel_err`).
"""

from __future__ import annotations

import torch

from method.material.numerics import ROUGHNESS_MIN, clamped_dot, safe_norm, safe_normalize

__all__ = ["BRDF_ARGS", "ERR_FLOOR", "FLOAT32_COS_ERR", "GRAD_NOISE_ULPS", "GRAD_RTOL_BASE", "NORM_FLOOR",
           "VALUE_RTOL_BASE", "brdf_grad_rtol", "brdf_perturbed", "rel_err", "value_rtol"]

BRDF_ARGS = ("normal", "diffuse", "roughness", "specular", "light", "view")
"""The BRDF's inputs in :func:`method.material.brdf.brdf`'s order."""
FLOAT32_COS_ERR = 2.4e-7
"""Two float32 ulps at 1.0 (2 · 2⁻²³): the error of a float32 cosine."""
VALUE_RTOL_BASE = 1e-4
"""Conditioning-free part of the value tolerance."""
GRAD_RTOL_BASE = 1e-3
"""Conditioning-free part of the gradient tolerance: 10× the value's :data:`VALUE_RTOL_BASE`, for the backward
pass's longer chain (it re-forms every factor of f and divides by the Smith and GGX denominators once more)."""
GRAD_NOISE_ULPS = 8
"""Absolute part of the gradient tolerance w.r.t. a direction (N, l, v): ``GRAD_NOISE_ULPS · FLOAT32_COS_ERR ·
‖f‖/‖x‖``. f is 0-homogeneous in each direction, so ‖x‖·∇_x f is f's change per radian of rotation and
its terms are of size ≲ ‖f‖; float32 rounds each of the ≈ 8 factors of the chain (normalisation, h, N·h, the
cross product, v·h, Fresnel, GGX, Smith) at 2 ulps of that size. It matters only where the gradient is
analytically ≈ 0 (e.g. S = 1 and R = 1 make f independent of h, N·l clamped at 0): there float32 returns
that rounding noise and a purely relative error is meaningless."""
ERR_FLOOR = 1e-6
"""Absolute floor of the relative error's denominator (values near 0 compare absolutely)."""
NORM_FLOOR = 1e-30
"""Floor of an input direction's length in the gradient noise scale ‖f‖/‖x‖ (a zero normal: scale → huge)."""


def rel_err(a: torch.Tensor, b: torch.Tensor, dim: int | tuple[int, ...] = -1) -> torch.Tensor:
    """Normwise relative error of ``a`` against the reference ``b``: ``‖a − b‖ / (‖b‖ + ERR_FLOOR)`` over ``dim``.

    Args:
        a, b: tensors of one shape (..., C) (any dtype; compared in float64).

    Returns:
        (...) float64, NaN where an entry of either is not finite.

    Example:
        >>> rel_err(torch.tensor([[3.0, 4.0]]), torch.tensor([[0.0, 0.0]]))
        tensor([5000000.], dtype=torch.float64)
    """
    a, b = a.detach().double(), b.detach().double()
    e = (a - b).norm(dim=dim) / (b.norm(dim=dim) + ERR_FLOOR)
    ok = (torch.isfinite(a) & torch.isfinite(b)).all(dim=dim) if a.dim() else torch.isfinite(a) & torch.isfinite(b)
    return torch.where(ok, e, torch.full_like(e, float("nan")))


def value_rtol(normal: torch.Tensor, light: torch.Tensor, view: torch.Tensor, roughness: torch.Tensor
               ) -> torch.Tensor:
    """The float32 tolerance of the BRDF's value, (..., 1) float64 (the module's value model).

    Args:
        normal, light, view: (..., 3) directions away from the surface (any length; normalised here).
        roughness: (..., 1).

    Grazing inputs at R ≤ 1e-3 (k = 5e-7) and l near −v are ill-conditioned (defined, but a float32 rounding of
    the cosines moves f by up to this much); elsewhere it is ≈ 1e-4.

    Example:
        >>> z = torch.tensor([[0.0, 0.0, 1.0]])
        >>> round(float(value_rtol(z, z, z, torch.ones(1, 1))), 9)  # 1e-4 + 2.4e-7·(1/1.5 + 1/1.5 + 1/2)
        0.00010044
    """
    n, l, v = (safe_normalize(x.double()) for x in (normal, light, view))
    k = 0.5 * roughness.double().clamp_min(ROUGHNESS_MIN) ** 2
    return VALUE_RTOL_BASE + FLOAT32_COS_ERR * (1 / (k + clamped_dot(n, l)) + 1 / (k + clamped_dot(n, v))
                                                + 1 / safe_norm(l + v))


def brdf_perturbed(inputs: list[torch.Tensor], e_half: torch.Tensor | None = None,
                   e_normal: torch.Tensor | None = None) -> torch.Tensor:
    """f of eq. 14 composed as :func:`method.material.brdf.brdf` composes it, with float32-sized errors injected.

    Args:
        inputs: the six BRDF inputs (..., C) in :data:`BRDF_ARGS` order.
        e_half: (3,) added to ``l̂ + v̂`` before h is normalised, or None.
        e_normal: (3,) added to the unit normal (scaled by |N|, so the input's gradient is still the gradient at
            the perturbed point), or None.

    Returns:
        (..., 3); with both errors None exactly ``brdf(*inputs)``.
    """
    from method.material.brdf import HalfVectors, diffuse_term, fresnel, normal_dots, specular_lobe

    normal, diffuse, roughness, specular, light, view = inputs
    l, v = safe_normalize(light), safe_normalize(view)
    h = safe_normalize(l + v if e_half is None else l + v + e_half)
    if e_normal is not None:
        normal = normal + safe_norm(normal).detach() * e_normal
    dots = normal_dots(normal, HalfVectors(l, v, h, clamped_dot(v, h)))
    return diffuse_term(diffuse) + fresnel(specular, dots.v_dot_h) * specular_lobe(dots, roughness)


def brdf_grad_rtol(inputs64: list[torch.Tensor]) -> torch.Tensor:
    """Conditioning-aware float32 tolerance of each BRDF input's gradient, (M, 6) for :data:`BRDF_ARGS`, float64.

    δ·(±e_i) (δ = FLOAT32_COS_ERR) is injected into ``l̂ + v̂`` and, separately, into the unit normal, for the
    three axes e_i and both signs (:func:`brdf_perturbed`), and

        tol(x) = GRAD_RTOL_BASE
                 + Σ_{site ∈ (l̂ + v̂, N̂)} max_{±e_i} ‖∇_x f(perturbed) − ∇_x f‖ / (‖∇_x f‖ + ERR_FLOOR)
                 + [x a direction] GRAD_NOISE_ULPS · δ · (‖f‖/‖x‖) / (‖∇_x f‖ + ERR_FLOOR)

    (the sum over the two sites bounds their joint effect to first order, as :func:`value_rtol`'s sum does;
    the last term is float32's rounding noise on a gradient that is analytically ≈ 0, see GRAD_NOISE_ULPS).
    It is large exactly where no float32 gradient can be accurate: grazing at R ≤ 1e-3, l near −v, the
    peak of a near-mirror lobe, cosines on a clamp.

    Args:
        inputs64: the six BRDF inputs (M, C) in BRDF_ARGS order, float64 (the float32 inputs cast up).
    """

    def grads(**perturb) -> list[torch.Tensor]:
        x = [t.detach().clone().requires_grad_(True) for t in inputs64]
        gr = torch.autograd.grad(brdf_perturbed(x, **perturb).sum(), x, allow_unused=True)
        return [torch.zeros_like(t) if g is None else g.detach() for t, g in zip(x, gr)]

    g0 = grads()
    kappa = torch.zeros(inputs64[0].shape[0], len(BRDF_ARGS), dtype=torch.float64)  # (M, 6)
    eye = torch.eye(3, dtype=torch.float64)
    for site in ("e_half", "e_normal"):
        worst = torch.zeros_like(kappa)
        for e in torch.cat([eye, -eye]) * FLOAT32_COS_ERR:  # (6, 3): ±δ along each axis
            gp = grads(**{site: e})
            worst = torch.maximum(worst, torch.stack([rel_err(a, b) for a, b in zip(gp, g0)], 1))
        kappa = kappa + worst
    # absolute noise floor of direction gradients, relative to ‖∇_x f‖ like the errors (GRAD_NOISE_ULPS)
    f_norm = brdf_perturbed([t.detach() for t in inputs64]).norm(dim=-1)  # (M,)
    noise = torch.zeros_like(kappa)
    for b, name in enumerate(BRDF_ARGS):
        if name in ("normal", "light", "view"):
            scale = f_norm / inputs64[b].norm(dim=-1).clamp_min(NORM_FLOOR)
            noise[:, b] = GRAD_NOISE_ULPS * FLOAT32_COS_ERR * scale / (g0[b].norm(dim=-1) + ERR_FLOOR)
    return GRAD_RTOL_BASE + kappa + noise
