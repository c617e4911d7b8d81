"""Materials of a scene spec: closed-form ones (:class:`MaterialSpec`, with an optional procedural
:class:`TextureSpec`) for glass and emitters, and library materials on room surfaces (:class:`SurfaceSpec`).

The exported passes of a :class:`MaterialSpec` follow ``generator.svbrdf.materials.evaluate_material``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from generator.spec.base import Validator, Vec3
from generator.spec.kinds import Kind
from generator.svbrdf import FAMILIES, LibraryMaterial

__all__ = [
    "MATERIAL_KINDS",
    "TEXTURE_TYPES",
    "BandsTexture",
    "CheckerTexture",
    "DielectricMaterial",
    "EmissiveMaterial",
    "GlassMaterial",
    "MaterialSpec",
    "MetalMaterial",
    "SinesTexture",
    "SurfaceSpec",
    "TextureSpec",
    "validate_library_material",
]

_TEXTURE_FIELDS = ("target", "color_b", "roughness_b", "scale", "wavevectors", "amplitudes", "phases")
_TARGETS = ("base_color", "roughness", "both")


class TextureSpec(Kind, tag_field="type", fields=_TEXTURE_FIELDS, what="texture type"):
    """Closed-form procedural texture: a mix factor v(p_obj) in [0, 1] (formulas in generator.svbrdf.materials)
    mixing ``color_b`` into the base colour and/or ``roughness_b`` into the roughness, as ``target`` says.

    Kinds: :class:`CheckerTexture`, :class:`BandsTexture`, :class:`SinesTexture`; a JSON field a kind does not
    use is a class constant (checker: ``wavevectors = amplitudes = ()``; bands, sines: ``scale = 0.0``).
    """

    type: ClassVar[str]
    target: str
    """"base_color" | "roughness" | "both"."""
    color_b: Vec3
    """Linear RGB mixed in at v = 1."""
    roughness_b: float
    """Roughness mixed in at v = 1."""
    scale: float
    wavevectors: tuple[Vec3, ...]
    amplitudes: tuple[float, ...]
    phases: tuple[float, ...]

    def validate(self, v: Validator) -> None:
        v.check("target", self.target, self.target in _TARGETS, "'base_color', 'roughness' or 'both'")
        v.unit_rgb("color_b", self.color_b)
        v.check("roughness_b", self.roughness_b, 0 <= self.roughness_b <= 1, "[0, 1]")


@dataclass(frozen=True)
class CheckerTexture(TextureSpec, tag="checker"):
    """v = (floor(s x + phi_x) + floor(s y + phi_y) + floor(s z + phi_z)) mod 2."""

    target: str
    color_b: Vec3
    roughness_b: float
    scale: float
    """Cells per metre, s."""
    phases: tuple[float, ...]
    """(phi_x, phi_y, phi_z), in cells."""
    wavevectors: ClassVar[tuple] = ()
    amplitudes: ClassVar[tuple] = ()

    def validate(self, v: Validator) -> None:
        super().validate(v)
        v.check("scale", self.scale, self.scale > 0, "> 0 cells per metre for a checker")
        v.check("phases", self.phases, len(self.phases) == 3, "3 phases (phi_x, phi_y, phi_z) for a checker")


@dataclass(frozen=True)
class BandsTexture(TextureSpec, tag="bands"):
    """Wood-like: v = clamp(0.5 + A0 sin(k0 . p + A1 sin(k1 . p + phi1) + phi0), 0, 1)."""

    target: str
    color_b: Vec3
    roughness_b: float
    wavevectors: tuple[Vec3, ...]
    """(k0, k1), rad/m."""
    amplitudes: tuple[float, ...]
    """(A0, A1), A1 in rad."""
    phases: tuple[float, ...]
    """(phi0, phi1), rad."""
    scale: ClassVar[float] = 0.0

    def validate(self, v: Validator) -> None:
        super().validate(v)
        ok = len(self.wavevectors) == 2 and len(self.amplitudes) == 2 and len(self.phases) == 2
        v.check("wavevectors", self.wavevectors, ok, "2 wavevectors, 2 amplitudes, 2 phases for bands")


@dataclass(frozen=True)
class SinesTexture(TextureSpec, tag="sines"):
    """Noise-like: v = clamp(0.5 + sum_k A_k sin(k_k . p + phi_k), 0, 1), K <= 4 terms."""

    target: str
    color_b: Vec3
    roughness_b: float
    wavevectors: tuple[Vec3, ...]
    """k_0..k_{K-1}, rad/m."""
    amplitudes: tuple[float, ...]
    """A_k."""
    phases: tuple[float, ...]
    """phi_k, rad."""
    scale: ClassVar[float] = 0.0

    def validate(self, v: Validator) -> None:
        super().validate(v)
        k = len(self.amplitudes)
        ok = 1 <= k <= 4 and len(self.wavevectors) == k and len(self.phases) == k
        v.check("amplitudes", self.amplitudes, ok, "1..4 terms with as many wavevectors and phases for sines")


TEXTURE_TYPES = TextureSpec.REGISTRY
"""Texture type -> its class (closed-form procedural textures, formulas in generator.svbrdf.materials)."""

_MATERIAL_FIELDS = (
    "base_color",
    "metallic",
    "roughness",
    "ior",
    "specular_ior_level",
    "specular_tint",
    "transmission",
    "emission_color",
    "emission_strength",
    "texture",
)


@dataclass(frozen=True)
class MaterialSpec(Kind, tag_field="kind", fields=_MATERIAL_FIELDS, what="material kind"):
    """Principled BSDF inputs (Blender 4.x/5.0); the exported passes follow materials.evaluate_material.

    Every kind feeds all of them to the BSDF: :class:`DielectricMaterial`, :class:`MetalMaterial`
    (metallic > 0), :class:`GlassMaterial` (transmission > 0), :class:`EmissiveMaterial` (emission_strength > 0).
    """

    kind: ClassVar[str]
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

    def validate(self, v: Validator) -> None:
        v.unit_rgb("base_color", self.base_color)
        v.check("metallic", self.metallic, 0 <= self.metallic <= 1, "[0, 1]")
        v.check("roughness", self.roughness, 0 <= self.roughness <= 1, "[0, 1]")
        v.check("ior", self.ior, 1.0 <= self.ior <= 3.0, "[1, 3]")
        v.check("specular_ior_level", self.specular_ior_level, 0 <= self.specular_ior_level <= 1, "[0, 1]")
        v.unit_rgb("specular_tint", self.specular_tint)
        v.check("transmission", self.transmission, 0 <= self.transmission <= 1, "[0, 1]")
        if self.transmission > 0:
            # one F0 formula for the whole material: Cycles' transmission lobe ignores IOR Level (materials.py)
            level = self.specular_ior_level
            v.check("specular_ior_level", level, level == 0.5, "0.5 when transmission > 0")
        v.unit_rgb("emission_color", self.emission_color)
        v.check("emission_strength", self.emission_strength, 0 <= self.emission_strength <= 1e4, "[0, 1e4]")


@dataclass(frozen=True)
class DielectricMaterial(MaterialSpec, tag="dielectric"):
    """An opaque or translucent non-metal (hand-built scenes)."""


@dataclass(frozen=True)
class MetalMaterial(MaterialSpec, tag="metal"):
    """A conductor: metallic > 0 (base_color is its F0)."""

    def validate(self, v: Validator) -> None:
        super().validate(v)
        v.check("metallic", self.metallic, self.metallic > 0, "> 0 for a metal")


@dataclass(frozen=True)
class GlassMaterial(MaterialSpec, tag="glass"):
    """A transmissive dielectric: transmission > 0."""

    def validate(self, v: Validator) -> None:
        super().validate(v)
        v.check("transmission", self.transmission, self.transmission > 0, "> 0 for glass")


@dataclass(frozen=True)
class EmissiveMaterial(MaterialSpec, tag="emissive"):
    """An emitter: emission_strength > 0 (Blender Emission Strength)."""

    def validate(self, v: Validator) -> None:
        super().validate(v)
        v.check("emission_strength", self.emission_strength, self.emission_strength > 0, "> 0 for an emitter")


MATERIAL_KINDS = MaterialSpec.REGISTRY
"""Material kind -> its class."""


@dataclass(frozen=True)
class SurfaceSpec:
    """A library material (generator.svbrdf) on room surfaces, as image textures of ``resolution``^2 texels mapped
    at ``texels_per_m`` texels per metre along the surface (the mesh's UVs are metres; the maps repeat, they tile)."""

    material: LibraryMaterial
    resolution: int
    """Texels per side of its maps."""
    texels_per_m: float
    """Texel density on the surface: one map repeat spans resolution / texels_per_m metres."""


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
