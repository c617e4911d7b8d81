"""Samplers of room and flat scenes (pure numpy): ``make_scene_spec`` and the pieces it is made of.

Every sampler takes the one ``rng: np.random.Generator`` of the scene; nothing else is random. Sampled floats
are rounded to 1e-9 (``generator.svbrdf.materials._r``) so the JSON is byte-stable.

Modules: ``attempts`` (retries from sub-seeds and relaxation steps when a room fails), ``shell`` (walls,
openings), ``furniture`` (tables, shelves, floor objects, small items, in their own frame), ``placement`` (the
room builder: support and collision rules), ``lights``, ``camera_path``, ``room`` (the assembly of one room),
``flat`` (swatches), ``geometry`` (AABBs, rigid matrices), ``scene`` (render settings and planned passes of a
sampled spec).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from generator.sampling.attempts import RETRIES, STEPS, SamplingFailure, sub_seed
from generator.sampling.flat import sample_flat_scene
from generator.sampling.geometry import object_aabb, part_aabb
from generator.sampling.room import sample_room_scene
from generator.sampling.shell import WALLS
from generator.spec import SamplingSpec, SceneSpec, SpecError, scene_seed

__all__ = ["WALLS", "make_scene_spec", "object_aabb", "part_aabb", "sample_flat_scene", "sample_room_scene"]


def make_scene_spec(defn, family: str, index: int) -> SceneSpec:
    """Sample the spec of scene ``index`` of ``family`` ("room" | "flat") of a DatasetDefinition.

    One ``np.random.Generator(PCG64(scene_seed(...)))`` is passed to every sampler (numpy is pinned: the
    Generator's streams are stable within a numpy version). A room whose sampling fails is sampled again from
    sub-seeds of its seed, then with relaxed settings (``generator.sampling.attempts``: bounded, deterministic,
    recorded in the spec's ``sampling``). The result is validated before it is returned.

    Raises:
        SpecError: the family is absent from the definition or the index is out of range; or (never for a
            definition that ``generator.definition`` accepts and the seed sweep covers) every attempt failed.
    """
    settings = {"room": defn.rooms, "flat": defn.flat}.get(family)
    if settings is None:
        raise SpecError(f"{defn.name}: family = {family!r}: expected one of the definition's families")
    if not 0 <= index < settings.count:
        raise SpecError(f"{defn.name}: {family} index = {index!r}: expected 0 <= index < {settings.count}")
    seed = scene_seed(defn.seed, family, index)
    if family == "room":
        spec = _sample_room(defn, index, seed)
    else:
        spec = sample_flat_scene(defn, index, seed, np.random.Generator(np.random.PCG64(seed)))
    spec.validate()
    return spec


def _sample_room(defn, index: int, seed: int):
    """The room from the first attempt of ``attempts.STEPS`` x ``attempts.RETRIES`` that succeeds."""
    failures = []
    for attempt in range(len(STEPS) * RETRIES):
        step = attempt // RETRIES
        seed_a = sub_seed(seed, attempt)
        try:
            spec = sample_room_scene(defn, index, seed, np.random.Generator(np.random.PCG64(seed_a)), STEPS[step])
        except SamplingFailure as e:
            failures.append(str(e))
            continue
        if attempt == 0:
            return spec
        return dataclasses.replace(spec, sampling=SamplingSpec(attempt, seed_a, step, STEPS[step].name))
    raise SpecError(
        f"room_{index:04d}: no attempt of {len(STEPS)} relaxation steps x {RETRIES} sub-seeds sampled a room "
        f"(rooms.objects = {list(defn.rooms.objects)}, rooms.frames = {defn.rooms.frames}; last: {failures[-1]})"
    )
