"""Constant materials (``MaterialSpec``): the numpy evaluation of their exported passes, and the sampling of the
ones rooms still use — glass and emitters. Every other surface (flat swatches, floors, walls, furniture) is a
material of the SVBRDF library, ``generator.svbrdf``.

This module is the single source of truth of what the ``diffuse``/``specular``/``roughness``/``ior`` passes hold
for a :class:`generator.spec.MaterialSpec` (Principled BSDF inputs, Blender 4.x/5.0), and of the closed-form
procedural textures a MaterialSpec may carry (hand-built scenes: the faithfulness tests) that the Blender node
graph must reproduce.

Principled BSDF facts (Blender manual "Principled BSDF", 4.x/5.0; Cycles ``svm_closure.h`` / EEVEE
``gpu_shader_material_principled.glsl``, checked with the search tool):
    * dielectric specular layer: f0 = ((ior-1)/(ior+1))^2; if IOR Level != 0.5 then f0 *= 2*IOR Level and the
      Fresnel eta becomes ior_from_F0(f0) ("0.5 means no adjustment, 0 removes all reflections, 1 doubles them
      at normal incidence"); F0 = f0 * Specular Tint (Specular Tint colours dielectric reflection at normal
      incidence), F90 = 1, and the angular falloff is the *real* dielectric Fresnel of that eta, rescaled to
      run from F0 to F90 ("generalised Schlick" with exponent -eta). EEVEE clamps F0 to [0, 1]; Cycles does not
      (our ranges keep F0 <= 0.23, so the clamp never acts).
    * metallic lobe: F0 = min(Base Color, 1), F82 = min(Specular Tint, 1) (Hoffman's F82-tint model: with a
      white tint it is plain Schlick of F0); it ignores IOR and IOR Level.
    * transmission lobe: F0 = ((ior-1)/(ior+1))^2 * Specular Tint, **not** IOR-Level adjusted, real Fresnel of ior.
      We therefore require IOR Level = 0.5 whenever transmission > 0 (spec validation), so one F0 holds.
    * diffuse lobe weight: Base Color * (1 - metallic) * (1 - transmission), below the specular layer, which
      attenuates it by (1 - albedo of the specular lobe) (view dependent).
    * GGX alpha = Roughness^2 (DESIGN.md's R).

Exported passes (what the benchmark's BRDF of DESIGN.md consumes), per point, after texturing:
    D = base_color * (1 - metallic) * (1 - transmission)
    F0_dielectric = min(((ior - 1)/(ior + 1))^2 * 2 * specular_ior_level, 1) * specular_tint
    S = mix(F0_dielectric, min(base_color, 1), metallic)          (IOR Level = 0.5 when transmission > 0)
    R = roughness;   ior = ior

Where this departs from the benchmark's BRDF (f = D/pi + GGX with Schlick F = S + (1-S) 2^(...)):
    * dielectrics: Blender's F(theta) is the exact dielectric Fresnel rescaled between F0 and 1, not Schlick's
      (they agree at normal incidence; Schlick is a few per cent low at grazing angles for ior 1.5);
    * the spherical-Gaussian exponent 2^(-5.55473 c^2 - 6.98316 c) approximates Schlick's (1-c)^5;
    * Blender attenuates the diffuse lobe by the specular layer's albedo (energy conserving), the benchmark adds
      D/pi unattenuated;
    * "Multiscatter GGX" (the Principled default) adds energy at high roughness: render with distribution 'GGX'
      for faithfulness tests;
    * metals with a non-white Specular Tint (F82) are not Schlick: we always sample a white tint.

Sampled ranges (linear RGB; U = uniform):

    ========== ===================================== ======== ============= ============ ========== ============
    kind       base_color                            metallic roughness     ior          IOR Level  F0 (S)
    ========== ===================================== ======== ============= ============ ========== ============
    glass      grey U[0.9, 1] x tint U[0.9, 1]         0      U[0.02, 0.1]  U[1.45,1.6]  0.5        0.034..0.053
    emissive   grey U[0.02, 0.2]                       0      U[0.3, 0.9]   1.5          0.5        0.04
    ========== ===================================== ======== ============= ============ ========== ============

    specular_tint is white (1, 1, 1); transmission is 1 for glass, else 0; emissive: emission_color a warm..cool
    white (r, g, b) = lerp((1, .8, .6), (.85, .9, 1), U), emission_strength U[3, 12] (Blender Emission Strength).
    Sampled materials carry no texture.

Procedural textures, v(p) at p = p_obj (metres, the part's frame), then base_color = mix(base_color, color_b, v)
and/or roughness = mix(roughness, roughness_b, v) (mix(a, b, v) = (1 - v) a + v b):
    checker: v = (floor(s x + phi_x) + floor(s y + phi_y) + floor(s z + phi_z)) mod 2
    bands:   v = clamp(0.5 + A0 sin(k0 . p + A1 sin(k1 . p + phi1) + phi0), 0, 1)         (wood-like)
    sines:   v = clamp(0.5 + sum_k A_k sin(k_k . p + phi_k), 0, 1),  K <= 4                  (noise-like)
"""

from __future__ import annotations

import numpy as np

from generator.spec import (
    BandsTexture,
    CheckerTexture,
    EmissiveMaterial,
    GlassMaterial,
    MaterialSpec,
    SinesTexture,
    TextureSpec,
)
from generator.svbrdf import round9

__all__ = ["evaluate_material", "f0_dielectric", "sample_material", "texture_value"]

WHITE = (1.0, 1.0, 1.0)
BLACK = (0.0, 0.0, 0.0)

_r = round9
"""Sampled floats are rounded to 1e-9 (generator.svbrdf.round9, the generator's one rounding rule)."""


def _rgb(c) -> tuple[float, float, float]:
    return tuple(_r(min(max(v, 0.0), 1.0)) for v in c)


# ------------------------------------------------------------------------------------------------ evaluation
def f0_dielectric(ior, specular_ior_level, specular_tint):
    """F0 of the Principled dielectric layer: min(((ior-1)/(ior+1))^2 * 2 * level, 1) * tint.

    Args:
        ior: (...,) or float; specular_ior_level: (...,) or float; specular_tint: (..., 3).
    Returns:
        (..., 3) F0 in [0, 1].

    Example:
        >>> f0_dielectric(1.5, 0.5, (1.0, 1.0, 1.0)).round(6).tolist()   # glass: 4 %
        [0.04, 0.04, 0.04]
        >>> f0_dielectric(1.5, 1.0, (1.0, 0.5, 0.0)).round(6).tolist()   # IOR Level 1 doubles it
        [0.08, 0.04, 0.0]
    """
    ior = np.asarray(ior, dtype=np.float64)
    f0 = np.minimum(((ior - 1.0) / (ior + 1.0)) ** 2 * 2.0 * np.asarray(specular_ior_level, dtype=np.float64), 1.0)
    return f0[..., None] * np.asarray(specular_tint, dtype=np.float64)


def texture_value(tex: TextureSpec, p_obj: np.ndarray) -> np.ndarray:
    """Mix factor v in [0, 1] of a procedural texture (module docstring), p_obj (N, 3) in metres -> (N,)."""
    p = np.asarray(p_obj, dtype=np.float64)
    if isinstance(tex, CheckerTexture):
        cells = np.floor(tex.scale * p + np.asarray(tex.phases))  # (N, 3)
        return np.mod(cells.sum(axis=1), 2.0)
    k = np.asarray(tex.wavevectors, dtype=np.float64)  # (K, 3)
    a = np.asarray(tex.amplitudes, dtype=np.float64)
    phi = np.asarray(tex.phases, dtype=np.float64)
    if isinstance(tex, BandsTexture):
        warp = a[1] * np.sin(p @ k[1] + phi[1])
        v = 0.5 + a[0] * np.sin(p @ k[0] + warp + phi[0])
    elif isinstance(tex, SinesTexture):
        v = 0.5 + (a * np.sin(p @ k.T + phi)).sum(axis=1)  # (N, K) -> (N,)
    else:
        raise TypeError(f"texture_value: no formula for {type(tex).__name__}")
    return np.clip(v, 0.0, 1.0)


def evaluate_material(material: MaterialSpec, p_obj: np.ndarray) -> dict[str, np.ndarray]:
    """Material passes at points on a surface with this material.

    Args:
        material: the spec.
        p_obj: (N, 3) points in the frame of the part they lie on (metres); ignored by untextured materials.
    Returns:
        {"diffuse": (N, 3), "specular": (N, 3) (F0), "roughness": (N, 1), "ior": (N, 1)}, float64.
    """
    p = np.asarray(p_obj, dtype=np.float64).reshape(-1, 3)
    N = p.shape[0]
    base = np.broadcast_to(np.asarray(material.base_color, dtype=np.float64), (N, 3))
    rough = np.full((N, 1), material.roughness, dtype=np.float64)
    tex = material.texture
    if tex is not None:
        v = texture_value(tex, p)[:, None]  # (N, 1)
        if tex.target in ("base_color", "both"):
            base = (1.0 - v) * base + v * np.asarray(tex.color_b, dtype=np.float64)
        if tex.target in ("roughness", "both"):
            rough = (1.0 - v) * rough + v * tex.roughness_b
    m, t = material.metallic, material.transmission
    diffuse = base * (1.0 - m) * (1.0 - t)
    f0 = f0_dielectric(material.ior, material.specular_ior_level, material.specular_tint)  # (3,)
    specular = (1.0 - m) * f0 + m * np.minimum(base, 1.0)
    return {
        "diffuse": diffuse,
        "specular": specular,
        "roughness": np.clip(rough, 0.0, 1.0),
        "ior": np.full((N, 1), material.ior, dtype=np.float64),
    }


# ------------------------------------------------------------------------------------------------ sampling
def sample_material(rng: np.random.Generator, kind: str) -> MaterialSpec:
    """Sample a constant material of ``kind`` ("glass" | "emissive") from the table above."""
    common = {
        "specular_tint": WHITE,
        "emission_color": BLACK,
        "emission_strength": 0.0,
        "texture": None,
        "transmission": 0.0,
        "metallic": 0.0,
        "specular_ior_level": 0.5,
    }
    if kind == "glass":
        tint = rng.uniform(0.9, 1.0, size=3) * rng.uniform(0.9, 1.0)
        common["transmission"] = 1.0
        return GlassMaterial(
            base_color=_rgb(tint), roughness=_r(rng.uniform(0.02, 0.1)), ior=_r(rng.uniform(1.45, 1.6)),
            **common,
        )
    if kind == "emissive":
        u = rng.uniform()
        color = (1 - u) * np.array([1.0, 0.8, 0.6]) + u * np.array([0.85, 0.9, 1.0])
        common.update(emission_color=_rgb(color), emission_strength=_r(rng.uniform(3.0, 12.0)))
        return EmissiveMaterial(
            base_color=_rgb([rng.uniform(0.02, 0.2)] * 3), roughness=_r(rng.uniform(0.3, 0.9)), ior=1.5,
            **common,
        )
    raise ValueError(
        f"material kind = {kind!r}: expected 'glass' or 'emissive' (opaque surfaces are generator.svbrdf materials)"
    )
