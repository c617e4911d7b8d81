"""Pass planning: which passes a scene renders, and the value implied where one is left out (DESIGN.md).

Rules (the universe is ``dataformat.ALL_PASSES``):
    * room scenes always render rgb, depth, normal, diffuse, specular, roughness, instance;
    * a material is used when some part of some object wears it (the part's own material, or its object's);
    * ``ior`` only when some used material transmits (transmission > 0); otherwise implied
      ior = the IOR input shared by every material of the scene (None if they differ, or if some surface carries a
      library material, whose IOR varies per texel: then the F0 in ``specular`` is all there is);
    * ``emitter`` only when some object's material emits (emission_strength > 0 and a non-black colour) or a
      light is visible to camera rays; otherwise implied emitter = 0;
    * flat swatches render only normal, diffuse, roughness, specular; implied: ior = None (a library material's
      IOR varies per texel: the F0 in ``specular`` is all there is), emitter = 0, instance = 1 (the whole swatch
      is one surface), rgb = depth = None (no beauty, no geometry).
"""

from __future__ import annotations

from dataclasses import dataclass

from dataformat import ALL_PASSES, MAP_NAMES

__all__ = ["FLAT_PASSES", "ROOM_ALWAYS", "PassPlan", "emits", "plan_passes"]

ROOM_ALWAYS = ("rgb", "depth", "normal", "diffuse", "specular", "roughness", "instance")
FLAT_PASSES = MAP_NAMES
"""A flat swatch stores the four material maps."""


@dataclass(frozen=True)
class PassPlan:
    passes: list[str]
    """Present passes in ALL_PASSES order."""
    implied: dict[str, float | None]
    """Every absent pass -> its implied constant (None: undefined for this scene)."""


def emits(emission_strength: float, emission_color) -> bool:
    """Whether a material emits light (the one rule behind the ``emitter`` pass and its planning)."""
    return emission_strength > 0 and max(emission_color) > 0


def plan_passes(spec) -> PassPlan:
    """Plan the passes of a RoomSceneSpec or FlatSceneSpec (duck-typed on ``spec.family``)."""
    if spec.family == "flat":
        present = set(FLAT_PASSES)
        implied = {"rgb": None, "depth": None, "ior": None, "emitter": 0.0, "instance": 1.0}
    elif spec.family == "room":
        keys = {part.material or o.material for o in spec.objects for part in o.parts}
        used = [spec.materials[k] for k in sorted(keys) if k in spec.materials]
        present = set(ROOM_ALWAYS)
        implied = {}
        if any(m.transmission > 0 for m in used):
            present.add("ior")
        else:
            iors = {m.ior for m in used}
            textured = any(k in spec.surfaces for k in keys)
            implied["ior"] = iors.pop() if len(iors) == 1 and not textured else None
        visible_light = any(light.visible for light in spec.lights)
        if visible_light or any(emits(m.emission_strength, m.emission_color) for m in used):
            present.add("emitter")
        else:
            implied["emitter"] = 0.0
    else:
        raise ValueError(f"{spec.scene_id}: family = {spec.family!r}: expected 'room' or 'flat'")
    passes = [p for p in ALL_PASSES if p in present]
    assert set(implied) == set(ALL_PASSES) - present, (implied, present)
    return PassPlan(passes=passes, implied=implied)
