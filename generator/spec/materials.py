"""Materials of a scene spec: closed-form ones (:class:`MaterialSpec`, with an optional procedural
:class:`TextureSpec`) for glass and emitters, and library materials on room surfaces (:class:`SurfaceSpec`).

The exported passes of a :class:`MaterialSpec` follow ``generator.svbrdf.materials.evaluate_material``.
"""

from __future__ import annotations

from dataclasses import dataclass

from generator.spec.base import Validator, Vec3
from generator.svbrdf import FAMILIES, LibraryMaterial

__all__ = ["TEXTURE_TYPES", "MaterialSpec", "SurfaceSpec", "TextureSpec", "validate_library_material",
           "validate_material"]

TEXTURE_TYPES = ("checker", "bands", "sines")
"""Closed-form procedural textures (formulas in generator.svbrdf.materials)."""


@dataclass(frozen=True)
class TextureSpec:
    """Closed-form procedural texture (evaluated by materials.texture_value; see there for the formulas)."""

    type: str
    """"checker" | "bands" | "sines"."""
    target: str
    """"base_color" | "roughness" | "both"."""
    color_b: Vec3
    """Linear RGB mixed in at v = 1."""
    roughness_b: float
    """Roughness mixed in at v = 1."""
    scale: float
    """checker: cells per metre; 0 for the other types."""
    wavevectors: tuple[Vec3, ...]
    """bands: (k0, k1), sines: (k_0..k_{K-1}), rad/m; checker: ()."""
    amplitudes: tuple[float, ...]
    """bands: (A0, A1) (A1 in rad), sines: A_k; checker: ()."""
    phases: tuple[float, ...]
    """checker: (phi_x, phi_y, phi_z) in cells; bands: (phi0, phi1); sines: phi_k (rad)."""


@dataclass(frozen=True)
class MaterialSpec:
    """Principled BSDF inputs (Blender 4.x/5.0); the exported passes follow materials.evaluate_material."""

    kind: str
    """"dielectric" | "metal" | "glass" | "emissive"."""
    base_color: Vec3
    metallic: float
    roughness: float
    ior: float
    specular_ior_level: float
    specular_tint: Vec3
    transmission: float
    emission_color: Vec3
    emission_strength: float
    texture: TextureSpec | None


@dataclass(frozen=True)
class SurfaceSpec:
    """A library material (generator.svbrdf) on room surfaces, as image textures of ``resolution``^2 texels mapped
    at ``texels_per_m`` texels per metre along the surface (the mesh's UVs are metres; the maps repeat, they tile)."""

    material: LibraryMaterial
    resolution: int
    """Texels per side of its maps."""
    texels_per_m: float
    """Texel density on the surface: one map repeat spans resolution / texels_per_m metres."""


def validate_material(v: Validator, p: str, m: MaterialSpec) -> None:
    v.check(
        f"{p}.kind",
        m.kind,
        m.kind in ("dielectric", "metal", "glass", "emissive"),
        "'dielectric', 'metal', 'glass' or 'emissive'",
    )
    v.unit_rgb(f"{p}.base_color", m.base_color)
    v.check(f"{p}.metallic", m.metallic, 0 <= m.metallic <= 1, "[0, 1]")
    v.check(f"{p}.roughness", m.roughness, 0 <= m.roughness <= 1, "[0, 1]")
    v.check(f"{p}.ior", m.ior, 1.0 <= m.ior <= 3.0, "[1, 3]")
    v.check(f"{p}.specular_ior_level", m.specular_ior_level, 0 <= m.specular_ior_level <= 1, "[0, 1]")
    v.unit_rgb(f"{p}.specular_tint", m.specular_tint)
    v.check(f"{p}.transmission", m.transmission, 0 <= m.transmission <= 1, "[0, 1]")
    if m.transmission > 0:
        # one F0 formula for the whole material: Cycles' transmission lobe ignores IOR Level (materials.py)
        v.check(
            f"{p}.specular_ior_level", m.specular_ior_level, m.specular_ior_level == 0.5, "0.5 when transmission > 0"
        )
    v.unit_rgb(f"{p}.emission_color", m.emission_color)
    v.check(f"{p}.emission_strength", m.emission_strength, 0 <= m.emission_strength <= 1e4, "[0, 1e4]")
    t = m.texture
    if t is None:
        return
    q = f"{p}.texture"
    v.check(f"{q}.type", t.type, t.type in TEXTURE_TYPES, f"one of {list(TEXTURE_TYPES)}")
    v.check(
        f"{q}.target", t.target, t.target in ("base_color", "roughness", "both"), "'base_color', 'roughness' or 'both'"
    )
    v.unit_rgb(f"{q}.color_b", t.color_b)
    v.check(f"{q}.roughness_b", t.roughness_b, 0 <= t.roughness_b <= 1, "[0, 1]")
    if t.type == "checker":
        ok = t.scale > 0 and not t.wavevectors and not t.amplitudes and len(t.phases) == 3
        v.check(f"{q}.scale", t.scale, ok, "scale > 0, 3 phases, no wavevectors/amplitudes for a checker")
    elif t.type == "bands":
        ok = len(t.wavevectors) == 2 and len(t.amplitudes) == 2 and len(t.phases) == 2 and t.scale == 0
        v.check(f"{q}.wavevectors", t.wavevectors, ok, "2 wavevectors, 2 amplitudes, 2 phases for bands")
    else:
        k = len(t.amplitudes)
        ok = 1 <= k <= 4 and len(t.wavevectors) == k and len(t.phases) == k and t.scale == 0
        v.check(f"{q}.amplitudes", t.amplitudes, ok, "1..4 terms with as many wavevectors and phases for sines")


def validate_library_material(v: Validator, p: str, m: LibraryMaterial) -> None:
    """A library material built in code (parsed ones are checked by LibraryMaterial.from_dict): known family,
    its Params type, and the source its parameters name; the same for a mix partner."""
    v.check(f"{p}.family", m.family, m.family in FAMILIES, f"one of {sorted(FAMILIES)}")
    fam = FAMILIES[m.family]
    v.check(f"{p}.params", type(m.params).__name__, isinstance(m.params, fam.Params), f"{m.family}.Params")
    v.check(f"{p}.source", m.source, tuple(m.source) == fam.sources(m.params), f"{fam.sources(m.params)}")
    if m.mix is not None:
        v.check(f"{p}.mix.weight", m.mix.weight, 0.0 <= m.mix.weight <= 1.0, "[0, 1]")
        v.check(f"{p}.mix.other.mix", m.mix.other.mix, m.mix.other.mix is None, "null (no nested mix)")
        validate_library_material(v, f"{p}.mix.other", m.mix.other)
