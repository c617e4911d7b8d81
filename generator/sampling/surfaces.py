"""Library materials for room surfaces: which families suit which object category, and the texel density.

Every opaque surface of a room (floor, ceiling, walls, furniture, items; not glass, not emitters) gets a material
of the SVBRDF library (``generator.svbrdf``), drawn from the room's generator: the family uniformly from its
category's list below, then the family's parameters. Its maps are SURFACE_RESOLUTION^2 texels at
TEXELS_PER_METRE along the surface (the meshes' UVs are metres), so one map repeat spans
SURFACE_RESOLUTION / TEXELS_PER_METRE = 1 m; the maps tile. Room surfaces are not mixed (pairwise mixing is for
swatches).
"""

from __future__ import annotations

import numpy as np

from generator.spec import SurfaceSpec
from generator.svbrdf import FAMILIES, sample_material

__all__ = ["CATEGORY_FAMILIES", "SURFACE_RESOLUTION", "TEXELS_PER_METRE", "sample_surface"]

TEXELS_PER_METRE = 256.0
"""Texel density of room surfaces (texels per metre; 3.9 mm per texel)."""
SURFACE_RESOLUTION = 256
"""Texels per side of a room surface's maps."""

CATEGORY_FAMILIES: dict[str, tuple[str, ...]] = {
    "floor": ("wood", "tiles", "concrete", "terrazzo", "marble", "cork", "rubber"),
    "ceiling": ("plaster", "concrete"),
    "wall": ("plaster", "brick", "tiles", "concrete", "wood"),
    "table": ("wood", "marble", "plastic", "brushed_metal", "terrazzo"),
    "shelf": ("wood", "plastic", "brushed_metal", "worn_metal"),
    "cabinet": ("wood", "plastic", "worn_metal", "brushed_metal"),
    "box": ("cork", "plastic", "fabric", "leather", "wood", "worn_metal"),
    "cylinder": ("brushed_metal", "plastic", "worn_metal", "rubber", "marble"),
    "sphere": ("leather", "plastic", "rubber", "marble", "fabric", "brushed_metal"),
}
"""Object category -> the library families its surfaces are drawn from."""


def sample_surface(rng: np.random.Generator, category: str) -> SurfaceSpec:
    """A library material for a surface of ``category`` (a key of CATEGORY_FAMILIES).

    Example:
        >>> s = sample_surface(np.random.default_rng(0), "floor")
        >>> s.material.family in CATEGORY_FAMILIES["floor"], s.resolution, s.texels_per_m
        (True, 256, 256.0)
    """
    families = CATEGORY_FAMILIES[category]
    assert all(f in FAMILIES for f in families), families
    material = sample_material(rng, families=families, mix_fraction=0.0)
    return SurfaceSpec(material=material, resolution=SURFACE_RESOLUTION, texels_per_m=TEXELS_PER_METRE)
