"""Materials by role: what a part of a piece of furniture is made of (wood top, fabric cushion, metal leg ...).

:func:`material_for` is the one place where a role becomes a material:

    * opaque roles take a library material (``generator.svbrdf``) of the family ``LIBRARY_FAMILY[role]``, as a
      ``SurfaceSpec`` at the room surfaces' resolution and texel density (``sampling.surfaces``);
    * glass: a constant glass (``generator.svbrdf.materials.sample_material``);
    * bulb: emissive (``generator.svbrdf.materials.sample_material``) when the lamps are on, else the plastic family;
    * mirror: a constant silver metal, roughness U[0, 0.02] (F0 of silver, Hoffman 2015: 0.972, 0.960, 0.915).
"""

from __future__ import annotations

import numpy as np

from generator.sampling.surfaces import SURFACE_RESOLUTION, TEXELS_PER_METRE
from generator.spec import MaterialSpec, MetalMaterial, SurfaceSpec
from generator.svbrdf import sample_material as sample_library
from generator.svbrdf.materials import WHITE, _r, sample_material

__all__ = ["LIBRARY_FAMILY", "ROLES", "material_for"]

LIBRARY_FAMILY = {
    "wood": "wood",
    "fabric": "fabric",
    "leather": "leather",
    "metal": "brushed_metal",
    "chrome": "brushed_metal",
    "ceramic": "tiles",
    "plastic": "plastic",
    "paint": "plaster",
    "stone": "marble",
    "paper": "plastic",
    "canvas": "fabric",
    "plant": "rubber",
    "soil": "concrete",
    "shade": "fabric",
    "screen": "plastic",
}
"""Role -> the library family (generator.svbrdf) its surfaces are drawn from."""
ROLES = (*LIBRARY_FAMILY, "glass", "bulb", "mirror")
_SILVER = (0.972, 0.960, 0.915)


def material_for(rng: np.random.Generator, role: str, *, lit: bool = False) -> MaterialSpec | SurfaceSpec:
    """A material for a part of ``role`` (module docstring); ``lit``: bulbs emit (lamps on)."""
    if role == "glass":
        return sample_material(rng, "glass")
    if role == "bulb":
        if lit:
            return sample_material(rng, "emissive")
        role = "plastic"
    if role == "mirror":
        return MetalMaterial(base_color=_SILVER, metallic=1.0, roughness=_r(rng.uniform(0.0, 0.02)),
                             ior=1.5, specular_ior_level=0.5, specular_tint=WHITE, transmission=0.0,
                             emission_color=(0.0, 0.0, 0.0), emission_strength=0.0, texture=None)
    try:
        family = LIBRARY_FAMILY[role]
    except KeyError:
        raise ValueError(f"material role = {role!r}: expected one of {sorted(ROLES)}") from None
    material = sample_library(rng, families=(family,), mix_fraction=0.0)
    return SurfaceSpec(material=material, resolution=SURFACE_RESOLUTION, texels_per_m=TEXELS_PER_METRE)
