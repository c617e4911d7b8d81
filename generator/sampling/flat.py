"""Flat swatches: a square of material U[0.2, 1] m wide with a procedural normal (``generator.materials``)."""

from __future__ import annotations

import dataclasses

import numpy as np

from generator.materials import _r, sample_material, sample_normal
from generator.sampling.scene import render_spec, with_passes
from generator.spec import FlatSceneSpec, MaterialSpec

__all__ = ["sample_flat_scene"]


def _fit_swatch_checker(rng, material: MaterialSpec, res: int, size_m: float) -> MaterialSpec:
    """Resample a checker's x/y phases until every pixel centre is >= 1e-3 cells from a cell boundary, so a
    float32 evaluation (Blender) picks the same cell as numpy at every pixel centre."""
    tex = material.texture
    if tex is None or tex.type != "checker":
        return material
    c = (np.arange(res) + 0.5) / res * size_m - size_m / 2  # pixel-centre coordinates along x and y
    for _ in range(1000):
        phases = rng.uniform(0.1, 0.9, size=3)
        frac = [np.mod(tex.scale * c + phases[a], 1.0) for a in range(2)]
        if all(np.all((f >= 1e-3) & (f <= 1 - 1e-3)) for f in frac):
            return dataclasses.replace(material, texture=dataclasses.replace(tex, phases=tuple(_r(x) for x in phases)))
    return dataclasses.replace(material, texture=None)


def sample_flat_scene(defn, index: int, seed: int, rng: np.random.Generator) -> FlatSceneSpec:
    """Flat swatch: size U[0.2, 1] m, dielectric (p 0.7) or metal, textured with p 0.8, normal from sample_normal."""
    res = defn.flat.resolution
    size_m = _r(rng.uniform(0.2, 1.0))
    kind = "dielectric" if rng.uniform() < 0.7 else "metal"
    material = _fit_swatch_checker(rng, sample_material(rng, kind, textured=rng.uniform() < 0.8), res, size_m)
    normal = sample_normal(rng, size_m)
    spec = FlatSceneSpec(
        family="flat",
        scene_id=f"flat_{index:04d}",
        seed=seed,
        render=render_spec(defn.render, seed, res, res),
        passes=(),
        implied={},
        resolution=res,
        size_m=size_m,
        material=material,
        normal=normal,
    )
    return with_passes(spec)
