"""Spec kinds (generator.spec.kinds): one class per part shape, light type, material kind and texture type, read
from and written to exactly the JSON of scene.json (hand-written objects below), and their errors."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest

from generator.decode import decode
from generator.definition import load_definition
from generator.sampling import make_scene_spec
from generator.spec import (
    LIGHT_TYPES,
    MATERIAL_KINDS,
    PART_SHAPES,
    TEXTURE_TYPES,
    BoxPart,
    CheckerTexture,
    LathePart,
    LightSpec,
    MaterialSpec,
    PartSpec,
    RoomSceneSpec,
    SceneSpec,
    SpecError,
    SunLight,
    TextureSpec,
)
from generator.spec.passes import plan_passes

REPO = Path(__file__).resolve().parents[3]
TINY = load_definition(REPO / "manifests" / "tiny.toml")
I4 = [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]]
SQUARE = [[0.0, 0.0], [0.2, 0.0], [0.2, 0.3], [0.0, 0.3]]


def _at(x, y, z):
    return [[1.0, 0.0, 0.0, x], [0.0, 1.0, 0.0, y], [0.0, 0.0, 1.0, z], [0.0, 0.0, 0.0, 1.0]]


# the JSON of every kind as scene.json writes it (the fields a kind does not use hold their written constants)
PARTS = {
    "box": {"shape": "box", "T_world_part": _at(0.5, 0.5, 0.5), "dims": [0.2, 0.3, 0.4], "profile": [], "material": ""},
    "rbox": {"shape": "rbox", "T_world_part": _at(0.5, -0.5, 0.5), "dims": [0.2, 0.3, 0.4, 0.05], "profile": [],
             "material": "tex_checker"},
    "cylinder": {"shape": "cylinder", "T_world_part": _at(-0.5, 0.5, 0.5), "dims": [0.1, 0.4], "profile": [],
                 "material": ""},
    "sphere": {"shape": "sphere", "T_world_part": _at(-0.5, -0.5, 0.5), "dims": [0.15], "profile": [],
               "material": "tex_bands"},
    "plane": {"shape": "plane", "T_world_part": _at(0.0, 0.0, 1.0), "dims": [0.5, 0.5], "profile": [],
              "material": ""},
    "lathe": {"shape": "lathe", "T_world_part": _at(0.0, 0.5, 0.2), "dims": [], "profile": SQUARE,
              "material": "tex_sines"},
    "extrude": {"shape": "extrude", "T_world_part": _at(0.0, -0.5, 0.2), "dims": [0.1], "profile": SQUARE,
                "material": ""},
}
LIGHTS = {
    t: {"type": t, "T_world_light": _at(0.0, 0.0, 2.0), "size": 0.5, "power": 50.0, "color": [1.0, 0.9, 0.8],
        "visible": t == "point"}
    for t in ("area", "point", "sun")
}
TEXTURES = {
    "checker": {"type": "checker", "target": "both", "color_b": [0.1, 0.2, 0.3], "roughness_b": 0.9, "scale": 4.0,
                "wavevectors": [], "amplitudes": [], "phases": [0.1, 0.2, 0.3]},
    "bands": {"type": "bands", "target": "base_color", "color_b": [0.4, 0.2, 0.1], "roughness_b": 0.5, "scale": 0.0,
              "wavevectors": [[10.0, 0.0, 0.0], [0.0, 3.0, 1.0]], "amplitudes": [0.5, 1.5], "phases": [0.0, 1.0]},
    "sines": {"type": "sines", "target": "roughness", "color_b": [0.0, 0.0, 0.0], "roughness_b": 1.0, "scale": 0.0,
              "wavevectors": [[5.0, 1.0, 0.0], [0.0, 7.0, 2.0], [1.0, 1.0, 9.0]], "amplitudes": [0.1, 0.2, 0.3],
              "phases": [0.5, 1.5, 2.5]},
}


def _material(kind, texture=None, **changes):
    m = {"kind": kind, "base_color": [0.5, 0.4, 0.3], "metallic": 0.0, "roughness": 0.5, "ior": 1.5,
         "specular_ior_level": 0.5, "specular_tint": [1.0, 1.0, 1.0], "transmission": 0.0,
         "emission_color": [0.0, 0.0, 0.0], "emission_strength": 0.0, "texture": texture}
    return {**m, **changes}


MATERIALS = {
    "tex_checker": _material("dielectric", TEXTURES["checker"]),
    "tex_bands": _material("metal", TEXTURES["bands"], metallic=1.0),
    "tex_sines": _material("emissive", TEXTURES["sines"], emission_color=[1.0, 0.9, 0.8], emission_strength=5.0),
    "clear": _material("glass", transmission=1.0, ior=1.45),
}


def _json(d) -> str:
    return json.dumps(d, sort_keys=True, indent=1, allow_nan=False) + "\n"


def _every_kind_room() -> str:
    """scene.json of tiny's room 0 with one object of every part shape, a light of every type and materials of
    every kind (with every texture type), its passes planned: written by hand, not by the spec classes."""
    d = json.loads(make_scene_spec(TINY, "room", 0).to_json())
    d["materials"] = {**d["materials"], **MATERIALS}
    d["objects"].append({"instance": 99, "name": "kinds_99", "category": "kinds", "material": "clear", "support": 0,
                         "parts": list(PARTS.values())})
    d["lights"] = list(LIGHTS.values())
    plan = plan_passes(decode(RoomSceneSpec, d, where="kinds", error=SpecError))
    d["passes"], d["implied"] = plan.passes, plan.implied
    return _json(d)


class TestJSON:
    def test_registries_name_every_kind(self):
        assert sorted(PART_SHAPES) == sorted(PARTS)
        assert sorted(LIGHT_TYPES) == sorted(LIGHTS)
        assert sorted(TEXTURE_TYPES) == sorted(TEXTURES)
        assert sorted(MATERIAL_KINDS) == ["dielectric", "emissive", "glass", "metal"]
        names = {c.__name__ for r in (PART_SHAPES, LIGHT_TYPES, TEXTURE_TYPES, MATERIAL_KINDS) for c in r.values()}
        assert {"BoxPart", "RoundedBoxPart", "LathePart", "SunLight", "PointLight", "CheckerTexture",
                "SinesTexture", "GlassMaterial", "DielectricMaterial"} <= names

    @pytest.mark.parametrize(
        ("family", "cases"),
        [(PartSpec, PARTS), (LightSpec, LIGHTS), (TextureSpec, TEXTURES), (MaterialSpec, MATERIALS)],
    )
    def test_each_kind_round_trips_its_json(self, family, cases):
        for tag, d in cases.items():
            obj = family.from_json(d)
            assert type(obj) is family.REGISTRY[obj.tag] and obj.tag == d[family.TAG_FIELD], tag
            assert _json(obj.to_json()) == _json(d), tag

    def test_a_kind_carries_only_its_fields(self):
        assert [f.name for f in dataclasses.fields(BoxPart)] == ["T_world_part", "dims", "material"]
        assert [f.name for f in dataclasses.fields(LathePart)] == ["T_world_part", "profile", "material"]
        assert "wavevectors" not in {f.name for f in dataclasses.fields(CheckerTexture)}
        assert BoxPart.shape == "box" and BoxPart.profile == () and LathePart.dims == ()
        assert SunLight.type == "sun" and CheckerTexture.wavevectors == ()

    def test_every_kind_in_a_scene_keeps_its_bytes(self):
        text = _every_kind_room()
        spec = SceneSpec.from_json(text)
        assert spec.to_json() == text
        kinds = {type(p) for o in spec.objects for p in o.parts} | {type(light) for light in spec.lights}
        kinds |= {type(m) for m in spec.materials.values()} | {type(m.texture) for m in spec.materials.values()}
        for registry in (PART_SHAPES, LIGHT_TYPES, TEXTURE_TYPES, MATERIAL_KINDS):
            assert set(registry.values()) <= kinds

    def test_of_and_as_kind(self):
        part = PartSpec.of("lathe", T_world_part=tuple(map(tuple, I4)), dims=(), profile=tuple(map(tuple, SQUARE)))
        assert isinstance(part, LathePart) and part.material == ""
        glass = MaterialSpec.from_json(MATERIALS["tex_checker"]).as_kind("glass", transmission=1.0, texture=None)
        assert glass.kind == "glass" and glass.base_color == (0.5, 0.4, 0.3)


class TestErrors:
    def _room_error(self, where: tuple, value) -> SceneSpec:
        """Tiny's every-kind room with the value at ``where`` (a key path) replaced, read back."""
        d = json.loads(_every_kind_room())
        *path, last = where
        target = d
        for k in path:
            target = target[k]
        target[last] = value
        return SceneSpec.from_json(_json(d))

    def test_unknown_tag_names_the_known_ones(self):
        shapes = r"\['box', 'cylinder', 'extrude', 'lathe', 'plane', 'rbox', 'sphere'\]"
        at = r"^room_0000: objects\[\d+\]\.parts\[0\]\.shape"
        with pytest.raises(SpecError, match=rf"{at} = 'torus': expected one of {shapes}$"):
            self._room_error(("objects", -1, "parts", 0, "shape"), "torus")
        with pytest.raises(SpecError, match=r"^room_0000: lights\[1\]\.type = 'laser': expected one of \['area', "):
            self._room_error(("lights", 1, "type"), "laser")
        with pytest.raises(SpecError, match=r"^type = 'voronoi': expected one of \['bands', 'checker', 'sines'\]$"):
            TextureSpec.of("voronoi")

    def test_a_constant_must_keep_its_value(self):
        with pytest.raises(SpecError, match=r"objects\[\d+\]\.parts\[0\]\.profile = \[\[0\.0, 0\.0\].*: expected \(\) "
                                            r"for a box part shape$"):
            self._room_error(("objects", -1, "parts", 0, "profile"), SQUARE)
        with pytest.raises(SpecError, match=r"materials\.tex_checker\.texture\.wavevectors = \[\[1, 0, 0\]\]: "
                                            r"expected \(\) for a checker texture type$"):
            self._room_error(("materials", "tex_checker", "texture", "wavevectors"), [[1, 0, 0]])

    def test_field_errors_name_the_field_and_the_expectation(self):
        with pytest.raises(SpecError, match=r"^room_0000: objects\[\d+\]\.parts\[0\]\.dims = \(0\.2, 0\.3\): expected "
                                            r"3 positive numbers for a box$"):
            self._room_error(("objects", -1, "parts", 0, "dims"), [0.2, 0.3])
        with pytest.raises(SpecError, match=r"^room_0000: lights\[0\]\.power = -1\.0: expected > 0$"):
            self._room_error(("lights", 0, "power"), -1.0)
        with pytest.raises(SpecError, match=r"materials\.clear\.transmission = 0\.0: expected > 0 for glass$"):
            self._room_error(("materials", "clear", "transmission"), 0.0)
        with pytest.raises(SpecError, match=r"materials\.tex_sines\.texture\.amplitudes = \(\): expected 1\.\.4 terms"):
            self._room_error(("materials", "tex_sines", "texture", "amplitudes"), [])
        with pytest.raises(SpecError, match=r"^dims = \(1\.0,\): expected 3 positive numbers for a box$"):
            BoxPart(tuple(map(tuple, I4)), (1.0,))

    def test_a_family_is_not_a_kind(self):
        with pytest.raises(TypeError, match="MaterialSpec is a material kind family, not a kind"):
            MaterialSpec(**{k: v for k, v in MaterialSpec.from_json(MATERIALS["clear"]).__dict__.items()})
