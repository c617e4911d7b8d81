"""Pass planning: a pass is present only when the scene makes it informative; every absent pass has its
implied value. Specs are edited by hand (dataclasses.replace) to hit each rule."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from dataformat import ALL_PASSES
from generator.definition import load_definition
from generator.sampling import make_scene_spec
from generator.spec import DielectricMaterial, SpecError
from generator.spec.passes import plan_passes

REPO = Path(__file__).resolve().parents[3]
TINY = load_definition(REPO / "manifests" / "tiny.toml")
ALWAYS = ["rgb", "depth", "normal", "diffuse", "specular", "roughness", "instance"]


PLASTER = DielectricMaterial(
    base_color=(0.7, 0.7, 0.7), metallic=0.0, roughness=0.8, ior=1.5, specular_ior_level=0.5,
    specular_tint=(1.0, 1.0, 1.0), transmission=0.0, emission_color=(0.0, 0.0, 0.0), emission_strength=0.0,
    texture=None,
)


def _plain_room(*, constant=True):
    """Room 1 of tiny (no glass, no emitter by the index schedule); ``constant``: its library surfaces replaced by
    one constant dielectric (IOR 1.5), so edits of single materials hit the rules below."""
    spec = make_scene_spec(TINY, "room", 1)
    assert not spec.materials and spec.surfaces  # every surface is a library material
    if constant:
        spec = dataclasses.replace(spec, materials={k: PLASTER for k in spec.surfaces}, surfaces={})
    return spec


def _with_material(spec, obj_index, **changes):
    key = spec.objects[obj_index].material
    mats = dict(spec.materials)
    kind = changes.pop("kind", mats[key].kind)
    mats[key] = mats[key].as_kind(kind, **changes)
    return dataclasses.replace(spec, materials=mats)


class TestRoomPlan:
    def test_plain(self):
        plan = plan_passes(_plain_room())
        assert plan.passes == ALWAYS
        assert plan.implied == {"ior": 1.5, "emitter": 0.0}
        # library surfaces: their IOR varies per texel, so no single implied ior
        plan = plan_passes(_plain_room(constant=False))
        assert plan.passes == ALWAYS and plan.implied == {"ior": None, "emitter": 0.0}

    def test_glass_adds_ior(self):
        spec = _with_material(_plain_room(), 7, transmission=1.0, kind="glass", specular_ior_level=0.5)
        plan = plan_passes(spec)
        assert "ior" in plan.passes and "emitter" not in plan.passes and plan.implied == {"emitter": 0.0}

    def test_emissive_adds_emitter(self):
        spec = _with_material(_plain_room(), 8, emission_strength=5.0, emission_color=(1.0, 1.0, 1.0))
        plan = plan_passes(spec)
        assert "emitter" in plan.passes and plan.implied == {"ior": 1.5}
        # black emission colour emits nothing
        black = _with_material(_plain_room(), 8, emission_strength=5.0, emission_color=(0.0, 0.0, 0.0))
        assert "emitter" not in plan_passes(black).passes

    def test_visible_light_adds_emitter(self):
        spec = _plain_room()
        lights = (dataclasses.replace(spec.lights[0], visible=True),) + spec.lights[1:]
        assert "emitter" in plan_passes(dataclasses.replace(spec, lights=lights)).passes

    def test_unused_material_ignored(self):
        spec = _plain_room()
        mats = dict(spec.materials)
        glass = dataclasses.replace(
            next(iter(mats.values())), transmission=1.0, emission_strength=3.0, emission_color=(1.0, 1.0, 1.0)
        )
        mats["unused"] = glass
        assert plan_passes(dataclasses.replace(spec, materials=mats)).passes == ALWAYS

    def test_mixed_ior_implies_none(self):
        spec = _with_material(_plain_room(), 7, ior=1.6)
        assert plan_passes(spec).implied["ior"] is None

    def test_implied_covers_absent(self):
        for i in range(TINY.rooms.count):
            plan = plan_passes(make_scene_spec(TINY, "room", i))
            assert set(plan.passes) | set(plan.implied) == set(ALL_PASSES)
            assert not set(plan.passes) & set(plan.implied)
            assert plan.passes == [p for p in ALL_PASSES if p in plan.passes]  # canonical order

    def test_spec_carries_plan(self):
        spec = _with_material(_plain_room(), 7, transmission=1.0, kind="glass", specular_ior_level=0.5)
        with pytest.raises(SpecError, match="expected the planned passes"):
            spec.validate()  # edited material, stale passes


class TestFlatPlan:
    def test_flat(self):
        spec = make_scene_spec(TINY, "flat", 0)
        plan = plan_passes(spec)
        assert plan.passes == ["normal", "diffuse", "specular", "roughness"]
        # a library material's IOR varies per texel: no single implied ior
        assert plan.implied == {"rgb": None, "depth": None, "ior": None, "emitter": 0.0, "instance": 1.0}

    def test_unknown_family(self):
        spec = dataclasses.replace(make_scene_spec(TINY, "flat", 0), family="cave")
        with pytest.raises(ValueError, match="family = 'cave'"):
            plan_passes(spec)
