"""Samplers of room and flat scenes (pure numpy): ``make_scene_spec`` and the pieces it is made of.

Every sampler takes the one ``rng: np.random.Generator`` of the scene; nothing else is random. Sampled floats
are rounded to 1e-9 (``generator.materials._r``) so the JSON is byte-stable.

Modules: ``shell`` (walls, openings), ``furniture`` (tables, shelves, floor objects, small items, in their own
frame), ``placement`` (the room builder: support and collision rules), ``lights``, ``camera_path``, ``room`` (the
assembly of one room), ``flat`` (swatches), ``geometry`` (AABBs, rigid matrices), ``scene`` (render settings and
planned passes of a sampled spec).
"""

from __future__ import annotations

import numpy as np

from generator.sampling.flat import sample_flat_scene
from generator.sampling.geometry import object_aabb, part_aabb
from generator.sampling.room import sample_room_scene
from generator.sampling.shell import WALLS
from generator.spec import SceneSpec, SpecError, scene_seed

__all__ = ["WALLS", "make_scene_spec", "object_aabb", "part_aabb", "sample_flat_scene", "sample_room_scene"]


def make_scene_spec(defn, family: str, index: int) -> SceneSpec:
    """Sample the spec of scene ``index`` of ``family`` ("room" | "flat") of a DatasetDefinition.

    One ``np.random.Generator(PCG64(scene_seed(...)))`` is passed to every sampler (numpy is pinned: the
    Generator's streams are stable within a numpy version). The result is validated before it is returned.

    Raises:
        SpecError: the family is absent from the definition or the index is out of range.
    """
    settings = {"room": defn.rooms, "flat": defn.flat}.get(family)
    if settings is None:
        raise SpecError(f"{defn.name}: family = {family!r}: expected one of the definition's families")
    if not 0 <= index < settings.count:
        raise SpecError(f"{defn.name}: {family} index = {index!r}: expected 0 <= index < {settings.count}")
    seed = scene_seed(defn.seed, family, index)
    rng = np.random.Generator(np.random.PCG64(seed))
    if family == "room":
        spec = sample_room_scene(defn, index, seed, rng)
    else:
        spec = sample_flat_scene(defn, index, seed, rng)
    spec.validate()
    return spec
