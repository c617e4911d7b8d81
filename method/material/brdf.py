"""The BRDF of thesis eq. 14 (Cook–Torrance: GGX, Smith–Schlick, Schlick–Fresnel; Lambertian D/π).

    f = D/π + 0.25 · F · D_ggx / ((N·l(1−k)+k)(N·v(1−k)+k)),   k = R²/2,
    D_ggx = R⁴ / (π ((N·h)² R⁴ + 1 − (N·h)²)²),
    F = S + (1−S) · 2^(−5.55473 (v·h)² − 6.98316 (v·h)).

Term by term this is the thesis's eq. 14 (eqs. 9, 11, 12, 13 inside it) with two deliberate
differences: the GGX denominator is rearranged, (N·h)²(R⁴ − 1) + 1 = (N·h)² R⁴ + (1 − (N·h)²), with
1 − (N·h)² formed stably (same value; float32-safe, DESIGN.md numerics); and the Fresnel exponents are
the unrounded 5.55473 and 6.98316 of DESIGN.md and the published L_R code, where the thesis prints
5.5 and 6.98 (the weight differs by at most 2^0.059 − 1 ≈ 4 %, at v·h = 1).

Vectors point away from the surface (towards the light, towards the camera); they need not be unit
length (they are normalised here with a floor, see method.material.numerics). Roughness R is the
"perceptual" roughness (GGX α = R²). Every clamp is in :mod:`method.material.numerics`.

The pieces (:func:`dot_terms`, :func:`specular_lobe`, :func:`fresnel`, :func:`diffuse_term`) are
public so that the disentangled losses can re-use the ground truth's pieces and re-evaluate only
the one that changes; :func:`brdf` and :func:`radiance` compose them.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import torch

from method._check import check_shape
from method.material import numerics as nm


class DotTerms(NamedTuple):
    """Cosines of one shading configuration, each (..., 1), clamped at ``numerics.DOT_MIN``.

    ``n_dot_h_sin2`` is ``1 − (N·h)²`` formed stably (``|N×h|²``; 1 where N·h was clamped to 0).
    ``v_dot_h`` does not depend on the normal.
    """

    n_dot_l: torch.Tensor
    n_dot_v: torch.Tensor
    n_dot_h: torch.Tensor
    n_dot_h_sin2: torch.Tensor
    v_dot_h: torch.Tensor


class HalfVectors(NamedTuple):
    """Unit light, view and half vectors (..., 3) and v·h (..., 1): the part that no map changes."""

    light: torch.Tensor
    view: torch.Tensor
    half: torch.Tensor
    v_dot_h: torch.Tensor


def half_vectors(light: torch.Tensor, view: torch.Tensor) -> HalfVectors:
    """Normalise l and v and form h = (l̂ + v̂)/|l̂ + v̂| (l = −v gives h = 0, see numerics.NORM_EPS).

    Args:
        light, view: (..., 3) broadcastable, any length.
    """
    l = nm.safe_normalize(light)
    v = nm.safe_normalize(view)
    h = nm.safe_normalize(l + v)
    return HalfVectors(l, v, h, nm.clamped_dot(v, h))


def normal_dots(normal: torch.Tensor, hv: HalfVectors) -> DotTerms:
    """The clamped cosines of ``normal`` (..., 3) with precomputed :class:`HalfVectors`."""
    n = nm.safe_normalize(normal)
    n_dot_h_raw = (n * hv.half).sum(-1, keepdim=True)
    n_dot_h = n_dot_h_raw.clamp_min(nm.DOT_MIN)
    # 1 - (N·h)² without cancellation near the peak; consistent with the clamp below the horizon
    sin2 = torch.where(n_dot_h_raw > 0, nm.sin2_between(n, hv.half), torch.ones_like(n_dot_h))
    return DotTerms(
        n_dot_l=nm.clamped_dot(n, hv.light),
        n_dot_v=nm.clamped_dot(n, hv.view),
        n_dot_h=n_dot_h,
        n_dot_h_sin2=sin2,
        v_dot_h=hv.v_dot_h,
    )


def dot_terms(normal: torch.Tensor, light: torch.Tensor, view: torch.Tensor) -> DotTerms:
    """Normalise N, l, v, form h = (l̂ + v̂)/|l̂ + v̂| and the clamped cosines.

    Args:
        normal, light, view: (..., 3), broadcastable, any non-zero length.
    Returns:
        :class:`DotTerms` with (..., 1) fields (broadcast shape).
    """
    return normal_dots(normal, half_vectors(light, view))


def ggx(n_dot_h: torch.Tensor, n_dot_h_sin2: torch.Tensor, roughness: torch.Tensor) -> torch.Tensor:
    """GGX/Trowbridge–Reitz NDF (eq. 12) ``R⁴ / (π ((N·h)² R⁴ + sin²))²`` with R ≥ ROUGHNESS_MIN.

    Written as ``(α / q)² / π`` with ``α = R²``, ``q = (N·h)² α² + sin²`` so that neither the forward
    nor the backward pass forms ``q²`` or ``q³`` (1e-24, 1e-36 at the float32 peak). Peak 1/(πR⁴).

    Args:
        n_dot_h, n_dot_h_sin2, roughness: (..., 1) broadcastable.
    """
    alpha = roughness.clamp_min(nm.ROUGHNESS_MIN) ** 2
    q = n_dot_h * n_dot_h * alpha * alpha + n_dot_h_sin2
    return (alpha / q) ** 2 / math.pi


def specular_lobe(dots: DotTerms, roughness: torch.Tensor) -> torch.Tensor:
    """``0.25 · D_ggx / ((N·l(1−k)+k)(N·v(1−k)+k))``, k = R²/2: the specular BRDF without F (..., 1).

    Smith–Schlick G (eq. 11) divided by 4(N·l)(N·v) (eq. 8), simplified; the dot products were
    clamped at 0 before this form (its pole is at N·l = −k/(1−k)).
    """
    r = roughness.clamp_min(nm.ROUGHNESS_MIN)
    k = 0.5 * r * r
    g_l = dots.n_dot_l * (1.0 - k) + k
    g_v = dots.n_dot_v * (1.0 - k) + k
    return 0.25 * ggx(dots.n_dot_h, dots.n_dot_h_sin2, r) / (g_l * g_v)


def fresnel_weight(v_dot_h: torch.Tensor) -> torch.Tensor:
    """Schlick's spherical-Gaussian weight ``2^(−5.55473 (v·h)² − 6.98316 (v·h))`` (eq. 9), (..., 1)."""
    return torch.exp2((-5.55473 * v_dot_h - 6.98316) * v_dot_h)


def fresnel(specular: torch.Tensor, v_dot_h: torch.Tensor) -> torch.Tensor:
    """Schlick–Fresnel ``S + (1 − S) w`` (eq. 9): (..., 3) from S (..., 3), v·h (..., 1)."""
    w = fresnel_weight(v_dot_h)
    return specular + (1.0 - specular) * w


def diffuse_term(diffuse: torch.Tensor) -> torch.Tensor:
    """Lambertian ``D/π`` (eq. 13; ``numerics.DIFFUSE_MODEL``), (..., 3)."""
    return diffuse / math.pi


def brdf(
    normal: torch.Tensor,
    diffuse: torch.Tensor,
    roughness: torch.Tensor,
    specular: torch.Tensor,
    light: torch.Tensor,
    view: torch.Tensor,
) -> torch.Tensor:
    """The BRDF value f of thesis eq. 14 (no cosine, no light intensity), broadcasting.

    Args:
        normal: (..., 3) surface normal, any non-zero length (normalised here).
        diffuse: (..., 3) diffuse albedo D in [0, 1].
        roughness: (..., 1) roughness R in [0, 1] (GGX α = R²); values below
            ``numerics.ROUGHNESS_MIN`` = 1e-3 are evaluated at the floor.
        specular: (..., 3) specular albedo S (F0) in [0, 1].
        light: (..., 3) direction from the surface point towards the light (any length).
        view: (..., 3) direction from the surface point towards the camera (any length).

    Returns:
        (..., 3) f in 1/sr, broadcast over the leading dimensions of all inputs.

    .. note:: Back-facing l or v are clamped to N·l = 0 (N·v = 0): f stays finite there, and
       :func:`radiance` multiplies by max(N·l, 0) = 0. ``l = −v`` gives h = 0 (numerics.NORM_EPS).

    Example:
        >>> n = torch.tensor([0.0, 0.0, 1.0])
        >>> f = brdf(n, torch.full((3,), 0.5), torch.tensor([1.0]), torch.zeros(3), n, n)
        >>> round(f[0].item(), 5)  # 0.5/π + 2^(−12.539) · 0.25/π
        0.15917
    """
    for x, name in ((normal, "normal"), (diffuse, "diffuse"), (specular, "specular"), (light, "light"),
                    (view, "view")):
        check_shape(x, "* 3", name)
    check_shape(roughness, "* 1", "roughness")
    return _brdf_and_dots(normal, diffuse, roughness, specular, light, view)[0]


def _brdf_and_dots(normal, diffuse, roughness, specular, light, view) -> tuple[torch.Tensor, DotTerms]:
    """f of eq. 14 (..., 3) and the :class:`DotTerms` it was evaluated with."""
    dots = dot_terms(normal, light, view)
    return diffuse_term(diffuse) + fresnel(specular, dots.v_dot_h) * specular_lobe(dots, roughness), dots


def radiance(
    normal: torch.Tensor,
    diffuse: torch.Tensor,
    roughness: torch.Tensor,
    specular: torch.Tensor,
    light: torch.Tensor,
    view: torch.Tensor,
) -> torch.Tensor:
    """Reflected radiance under one light: ``LIGHT_INTENSITY · f · max(N·l, 0)`` (..., 3).

    Same arguments as :func:`brdf`. ``numerics.LIGHT_INTENSITY = π``: a white Lambertian surface lit
    head-on renders 1. No distance falloff.
    """
    f, dots = _brdf_and_dots(normal, diffuse, roughness, specular, light, view)
    return nm.LIGHT_INTENSITY * f * dots.n_dot_l
