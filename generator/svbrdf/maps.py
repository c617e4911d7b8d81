"""SVBRDF maps: the per-texel layer the families write (Principled inputs + height) and the maps derived from it.

Layout: (H, W[, C]) arrays, row i along v (image rows), column j along u (image columns), texel centres at
((j + 0.5) / W, (i + 0.5) / H) in map units (noise.grid). Colours are linear Rec.709 (measured.py).

A family writes a :class:`Layer` (float64):
    height h (map units: a fraction of the map's width; metres = h * the map's extent in metres),
    base_color (H, W, 3), metallic (H, W) in [0, 1], f0_dielectric (H, W) (the dielectric part's F0, from a
    measured IOR), roughness (H, W).
:func:`finish` turns it into :class:`SVBRDFMaps` (float32), with the maps of DESIGN.md:
    normal   = normalize(-dh/du, -dh/dv, 1)  (swatch frame: x along columns, y along rows, z out of the surface;
               periodic central differences, noise.height_gradient; scale-free because u, v and h share units)
    diffuse  = base_color * (1 - metallic)
    specular = (1 - metallic) * f0_dielectric + metallic * base_color      (F0 per channel)
    roughness, metallic, base_color, f0_dielectric as given.
These are the Principled BSDF's conventions (generator/svbrdf/materials.py): Blender realises a texel with Base Color,
Metallic, Roughness and a dielectric F0 (IOR Level), and the exported passes are the formulas above.
Clamps (stated here, applied once in finish): base_color, metallic, f0_dielectric to [0, 1], roughness to
[ROUGHNESS_MIN, 1] (a GGX lobe narrower than a texel cannot be rendered or recovered; published code floors R at
1e-3). The derived maps are computed in float32 from the float32 inputs, in the order written above, so a renderer
that evaluates the same float32 operations reproduces them exactly.

Mixing (Deschaintre et al. 2018/2019's "randomised linear interpolation of material property maps"): the layers
of two materials are blended texel-wise, L = (1 - w) L_a + w L_b, for every field including the height, and the
normal and the derived maps are recomputed from the blended layer (so they stay consistent with it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from generator.svbrdf.noise import height_gradient

__all__ = ["ROUGHNESS_MIN", "Layer", "SVBRDFMaps", "finish", "mix_layers", "normal_from_height"]

ROUGHNESS_MIN = 0.02
"""Roughness floor of every map (GGX alpha >= 4e-4)."""


@dataclass(frozen=True, eq=False)
class Layer:
    """Per-texel Principled inputs and height, float64, as a family writes them (module docstring)."""

    height: np.ndarray
    """(H, W) map units."""
    base_color: np.ndarray
    """(H, W, 3) linear Rec.709."""
    metallic: np.ndarray
    """(H, W)."""
    f0_dielectric: np.ndarray
    """(H, W) F0 of the dielectric part, ((ior - 1) / (ior + 1))^2."""
    roughness: np.ndarray
    """(H, W)."""


@dataclass(frozen=True, eq=False)
class SVBRDFMaps:
    """One material's maps, float32, (H, W[, C]) (module docstring)."""

    height: np.ndarray
    """(H, W) map units (a fraction of the map's width)."""
    normal: np.ndarray
    """(H, W, 3) unit tangent-space normals (x along columns, y along rows, z out of the surface)."""
    diffuse: np.ndarray
    """(H, W, 3) diffuse albedo D in [0, 1]."""
    specular: np.ndarray
    """(H, W, 3) specular albedo S = F0 in [0, 1]."""
    roughness: np.ndarray
    """(H, W) in [ROUGHNESS_MIN, 1]."""
    metallic: np.ndarray
    """(H, W) in [0, 1]."""
    base_color: np.ndarray
    """(H, W, 3) Principled Base Color."""
    f0_dielectric: np.ndarray
    """(H, W) Principled dielectric F0 (IOR Level = f0 / 0.08 at IOR 1.5)."""

    def as_dict(self) -> dict[str, np.ndarray]:
        """The four maps of the flat family (DESIGN.md): normal (H,W,3), diffuse (H,W,3), roughness (H,W,1),
        specular (H,W,3)."""
        return {
            "normal": self.normal,
            "diffuse": self.diffuse,
            "roughness": self.roughness[..., None],
            "specular": self.specular,
        }


def normal_from_height(height: np.ndarray) -> np.ndarray:
    """Unit normals (H, W, 3) float64 of a periodic height field (map units): normalize(-dh/du, -dh/dv, 1).

    Example:
        >>> u = (np.arange(8) + 0.5) / 8
        >>> h = np.tile(0.01 * u, (8, 1))          # a ramp along u; the wrap column is a cliff
        >>> bool(np.allclose(normal_from_height(h)[0, 3], np.array([-0.01, 0.0, 1.0]) / np.sqrt(1.0001)))  # slope .01
        True
    """
    gu, gv = height_gradient(height)
    n = np.stack([-gu, -gv, np.ones_like(gu)], axis=-1)
    return n / np.linalg.norm(n, axis=-1, keepdims=True)


def mix_layers(a: Layer, b: Layer, w: float) -> Layer:
    """Texel-wise (1 - w) a + w b of every field (w in [0, 1] is the weight of b)."""
    lerp = lambda x, y: (1.0 - w) * x + w * y
    return Layer(
        height=lerp(a.height, b.height),
        base_color=lerp(a.base_color, b.base_color),
        metallic=lerp(a.metallic, b.metallic),
        f0_dielectric=lerp(a.f0_dielectric, b.f0_dielectric),
        roughness=lerp(a.roughness, b.roughness),
    )


def finish(layer: Layer) -> SVBRDFMaps:
    """Clamp the layer (module docstring), derive normal, diffuse and specular; float32 maps."""
    f32 = np.float32
    base = np.clip(layer.base_color, 0.0, 1.0).astype(f32)
    metal = np.clip(layer.metallic, 0.0, 1.0).astype(f32)
    f0 = np.clip(layer.f0_dielectric, 0.0, 1.0).astype(f32)
    rough = np.clip(layer.roughness, ROUGHNESS_MIN, 1.0).astype(f32)
    one_m = (f32(1.0) - metal)[..., None]  # (H, W, 1)
    diffuse = base * one_m
    specular = one_m * f0[..., None] + metal[..., None] * base
    normal = normal_from_height(layer.height).astype(f32)
    return SVBRDFMaps(
        height=layer.height.astype(f32),
        normal=normal,
        diffuse=diffuse,
        specular=specular,
        roughness=rough,
        metallic=metal,
        base_color=base,
        f0_dielectric=f0,
    )
