"""Flat swatches: a square of a library material (``generator.svbrdf``), U[0.2, 1] m wide.

The material families are taken in turn (scene index mod the number of families), so every family has the same
number of swatches within one; a fraction ``FlatSettings.mix_fraction`` of them is a pairwise mix with a material
of another family (Deschaintre et al. 2018/2019's linear interpolation of maps).
"""

from __future__ import annotations

import numpy as np

from generator.sampling.scene import render_spec, with_passes
from generator.spec import FlatSceneSpec
from generator.svbrdf import FAMILY_NAMES, sample_material
from generator.svbrdf.materials import _r

__all__ = ["sample_flat_scene"]


def sample_flat_scene(defn, index: int, seed: int, rng: np.random.Generator) -> FlatSceneSpec:
    """Flat swatch ``index``: size U[0.2, 1] m, family FAMILY_NAMES[index % len(FAMILY_NAMES)], parameters (and
    the mix decision, partner and weight) from the scene's generator."""
    res = defn.flat.resolution
    size_m = _r(rng.uniform(0.2, 1.0))
    family = FAMILY_NAMES[index % len(FAMILY_NAMES)]
    material = sample_material(rng, family=family, mix_fraction=defn.flat.mix_fraction)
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
    )
    return with_passes(spec)
