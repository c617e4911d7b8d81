"""Materials: sampling with documented ranges, and the numpy evaluation of the exported material passes.

This module is the single source of truth of what the ``diffuse``/``specular``/``roughness``/``ior`` passes hold
for a :class:`generator.spec.MaterialSpec` (Principled BSDF inputs, Blender 4.x/5.0), and of the closed-form
procedural textures and swatch normals that the Blender node graph must reproduce.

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
    dielectric HSV: h U[0,1), s U[0,0.7], v U[.04,.85] 0      U[0.02, 1.0]  1.5          U[.25, 1]  0.02 .. 0.08
    metal      measured metal F0 x U[0.92, 1]          1      U[0.02, 0.6]  1.5          0.5        0.32 .. 1.0
    glass      grey U[0.9, 1] x tint U[0.9, 1]         0      U[0.02, 0.1]  U[1.45,1.6]  0.5        0.034..0.053
    emissive   grey U[0.02, 0.2]                       0      U[0.3, 0.9]   1.5          0.5        0.04
    ========== ===================================== ======== ============= ============ ========== ============

    specular_tint is white (1, 1, 1) for every kind; transmission is 1 for glass, else 0; emissive: emission_color
    a warm..cool white (r, g, b) = lerp((1, .8, .6), (.85, .9, 1), U), emission_strength U[3, 12] (Blender
    Emission Strength). Measured metal F0 (linear; Hoffman, SIGGRAPH 2015 PBS course / Real-Time Rendering 4th
    ed. table 9.2): silver, aluminium, gold, copper, iron, chromium, nickel, titanium, zinc, platinum.
    Textures (probability 0.4 for dielectrics, 0.25 for metals (roughness only)) are sampled by sample_texture.

Procedural textures, v(p) at p = p_obj (metres, the part's frame), then base_color = mix(base_color, color_b, v)
and/or roughness = mix(roughness, roughness_b, v) (mix(a, b, v) = (1 - v) a + v b):
    checker: v = (floor(s x + phi_x) + floor(s y + phi_y) + floor(s z + phi_z)) mod 2
    bands:   v = clamp(0.5 + A0 sin(k0 . p + A1 sin(k1 . p + phi1) + phi0), 0, 1)         (wood-like)
    sines:   v = clamp(0.5 + sum_k A_k sin(k_k . p + phi_k), 0, 1),  K <= 4                  (noise-like)
"""

from __future__ import annotations

import colorsys
import dataclasses
import math

import numpy as np

from generator.spec import MaterialSpec, TextureSpec

__all__ = [
    "METAL_F0",
    "evaluate_material",
    "f0_dielectric",
    "sample_material",
    "sample_texture",
    "texture_value",
]

WHITE = (1.0, 1.0, 1.0)
BLACK = (0.0, 0.0, 0.0)

METAL_F0 = {
    "silver": (0.972, 0.960, 0.915),
    "aluminium": (0.913, 0.922, 0.924),
    "gold": (1.000, 0.782, 0.344),
    "copper": (0.955, 0.638, 0.538),
    "iron": (0.562, 0.565, 0.578),
    "chromium": (0.549, 0.556, 0.554),
    "nickel": (0.660, 0.609, 0.526),
    "titanium": (0.542, 0.497, 0.449),
    "zinc": (0.664, 0.824, 0.850),
    "platinum": (0.673, 0.637, 0.585),
}
"""Linear-RGB F0 of measured metals (Hoffman 2015; Real-Time Rendering 4th ed., table 9.2)."""


def _r(x: float) -> float:
    """Round a sampled float to 1e-9 (byte-stable JSON across platforms' last-ulp differences); -0.0 -> 0.0."""
    return round(float(x), 9) + 0.0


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
    if tex.type == "checker":
        cells = np.floor(tex.scale * p + np.asarray(tex.phases))  # (N, 3)
        return np.mod(cells.sum(axis=1), 2.0)
    k = np.asarray(tex.wavevectors, dtype=np.float64)  # (K, 3)
    a = np.asarray(tex.amplitudes, dtype=np.float64)
    phi = np.asarray(tex.phases, dtype=np.float64)
    if tex.type == "bands":
        warp = a[1] * np.sin(p @ k[1] + phi[1])
        v = 0.5 + a[0] * np.sin(p @ k[0] + warp + phi[0])
    elif tex.type == "sines":
        v = 0.5 + (a * np.sin(p @ k.T + phi)).sum(axis=1)  # (N, K) -> (N,)
    else:
        raise ValueError(f"texture.type = {tex.type!r}: expected 'checker', 'bands' or 'sines'")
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
def _hsv_color(rng: np.random.Generator, v_range=(0.04, 0.85), s_max=0.7) -> tuple[float, float, float]:
    h, s, v = rng.uniform(0.0, 1.0), rng.uniform(0.0, s_max), rng.uniform(*v_range)
    return _rgb(colorsys.hsv_to_rgb(h, s, v))


def _unit(rng: np.random.Generator) -> np.ndarray:
    d = rng.normal(size=3)
    return d / np.linalg.norm(d)


def sample_texture(rng: np.random.Generator, base_color, roughness: float, target: str) -> TextureSpec:
    """A procedural texture around (base_color, roughness); target "base_color" | "roughness" | "both".

    Ranges: checker s U[2, 8] cells/m, phases U[0.1, 0.9]; bands: period 1/f, f U[5, 20] /m along a random
    direction, A0 = 0.5, warp A1 U[0.5, 3] rad at g U[1, 4] /m; sines: K U{2..4} terms, |k| = 2 pi U[2, 15] /m,
    A_k U[0.1, 0.3]; color_b: same hue, value x U[0.3, 0.7] (bands) or a fresh HSV colour; roughness_b U[0.02, 1].
    """
    ttype = ("checker", "bands", "sines")[int(rng.choice(3, p=[0.3, 0.35, 0.35]))]
    if ttype == "bands":
        color_b = _rgb(np.asarray(base_color) * rng.uniform(0.3, 0.7))
    else:
        color_b = _hsv_color(rng)
    roughness_b = _r(rng.uniform(0.02, 1.0))
    if ttype == "checker":
        return TextureSpec(
            type="checker",
            target=target,
            color_b=color_b,
            roughness_b=roughness_b,
            scale=_r(rng.uniform(2.0, 8.0)),
            wavevectors=(),
            amplitudes=(),
            phases=tuple(_r(x) for x in rng.uniform(0.1, 0.9, size=3)),
        )
    if ttype == "bands":
        k0 = 2 * math.pi * rng.uniform(5.0, 20.0) * _unit(rng)
        k1 = 2 * math.pi * rng.uniform(1.0, 4.0) * _unit(rng)
        return TextureSpec(
            type="bands",
            target=target,
            color_b=color_b,
            roughness_b=roughness_b,
            scale=0.0,
            wavevectors=(tuple(_r(x) for x in k0), tuple(_r(x) for x in k1)),
            amplitudes=(0.5, _r(rng.uniform(0.5, 3.0))),
            phases=tuple(_r(x) for x in rng.uniform(0.0, 2 * math.pi, size=2)),
        )
    K = int(rng.integers(2, 5))
    ks = [2 * math.pi * rng.uniform(2.0, 15.0) * _unit(rng) for _ in range(K)]
    return TextureSpec(
        type="sines",
        target=target,
        color_b=color_b,
        roughness_b=roughness_b,
        scale=0.0,
        wavevectors=tuple(tuple(_r(x) for x in k) for k in ks),
        amplitudes=tuple(_r(x) for x in rng.uniform(0.1, 0.3, size=K)),
        phases=tuple(_r(x) for x in rng.uniform(0.0, 2 * math.pi, size=K)),
    )


def sample_material(rng: np.random.Generator, kind: str, *, textured: bool | None = None) -> MaterialSpec:
    """Sample a material of ``kind`` ("dielectric" | "metal" | "glass" | "emissive") from the table above.

    Args:
        textured: force a texture on (True) / off (False); None: at the kind's probability (dielectric 0.4,
            metal 0.25; glass and emissive are never textured).
    """
    common = {
        "specular_tint": WHITE,
        "emission_color": BLACK,
        "emission_strength": 0.0,
        "texture": None,
        "transmission": 0.0,
    }
    if kind == "dielectric":
        m = MaterialSpec(
            kind=kind,
            base_color=_hsv_color(rng),
            metallic=0.0,
            roughness=_r(rng.uniform(0.02, 1.0)),
            ior=1.5,
            specular_ior_level=_r(rng.uniform(0.25, 1.0)),
            **common,
        )
        p_tex, targets = 0.4, ("base_color", "roughness", "both")
    elif kind == "metal":
        names = sorted(METAL_F0)
        f0 = np.asarray(METAL_F0[names[int(rng.integers(len(names)))]]) * rng.uniform(0.92, 1.0)
        m = MaterialSpec(
            kind=kind,
            base_color=_rgb(f0),
            metallic=1.0,
            roughness=_r(rng.uniform(0.02, 0.6)),
            ior=1.5,
            specular_ior_level=0.5,
            **common,
        )
        p_tex, targets = 0.25, ("roughness",)
    elif kind == "glass":
        tint = rng.uniform(0.9, 1.0, size=3) * rng.uniform(0.9, 1.0)
        common["transmission"] = 1.0
        m = MaterialSpec(
            kind=kind,
            base_color=_rgb(tint),
            metallic=0.0,
            roughness=_r(rng.uniform(0.02, 0.1)),
            ior=_r(rng.uniform(1.45, 1.6)),
            specular_ior_level=0.5,
            **common,
        )
        p_tex, targets = 0.0, ()
    elif kind == "emissive":
        u = rng.uniform()
        color = (1 - u) * np.array([1.0, 0.8, 0.6]) + u * np.array([0.85, 0.9, 1.0])
        common.update(emission_color=_rgb(color), emission_strength=_r(rng.uniform(3.0, 12.0)))
        m = MaterialSpec(
            kind=kind,
            base_color=_rgb([rng.uniform(0.02, 0.2)] * 3),
            metallic=0.0,
            roughness=_r(rng.uniform(0.3, 0.9)),
            ior=1.5,
            specular_ior_level=0.5,
            **common,
        )
        p_tex, targets = 0.0, ()
    else:
        raise ValueError(f"material kind = {kind!r}: expected 'dielectric', 'metal', 'glass' or 'emissive'")
    use_texture = (rng.uniform() < p_tex) if textured is None else (textured and bool(targets))
    if use_texture:
        target = targets[int(rng.integers(len(targets)))]
        m = dataclasses.replace(m, texture=sample_texture(rng, m.base_color, m.roughness, target))
    return m
