"""The typed Blender backend in-process (no render): dispatch by family / part shape / light type, clear errors
for unknown ones, and the spec → bpy name mappings read back from the bpy objects it builds.

Expected values come from the spec (typed in or sampled) and formulas written here (box corners, sphere radius),
never from the backend's own tables.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

from generator.definition import load_definition
from generator.sampling import make_scene_spec
from generator.spec import LIGHT_TYPES, NORMAL_TYPES, PART_SHAPES, TEXTURE_TYPES, LightSpec, PartSpec, SceneSpec

pytestmark = [
    pytest.mark.blender,
    pytest.mark.skipif(importlib.util.find_spec("bpy") is None, reason="bpy not installed"),
]

REPO = Path(__file__).resolve().parents[2]
TINY = load_definition(REPO / "manifests" / "tiny.toml")
I4 = tuple(tuple(float(i == j) for j in range(4)) for i in range(4))


@pytest.fixture(scope="module")
def bb():
    from generator import blender_backend

    return blender_backend


def test_backend_covers_the_model(bb):
    # every tag the spec validation accepts has a builder, and the backend knows no tag the model rejects
    assert set(bb.PART_MESHES.table) == set(PART_SHAPES)
    assert set(bb.LIGHTS.table) == set(LIGHT_TYPES)
    assert set(bb.TEXTURES.table) == set(TEXTURE_TYPES)
    assert set(bb.NORMALS.table) == set(NORMAL_TYPES)


def test_unknown_tags_are_clear_errors(bb):
    bb.new_scene(16, 16)
    with pytest.raises(ValueError, match=r"^table_07\.0: unknown part shape 'torus' \(expected one of \['box', "):
        bb.add_part("table_07.0", PartSpec(shape="torus", T_world_part=I4, dims=(1.0, 0.2)), None, 7)
    laser = LightSpec(type="laser", T_world_light=I4, size=0.1, power=1.0, color=(1.0, 1.0, 1.0), visible=False)
    with pytest.raises(ValueError, match=r"^light\.0: unknown light type 'laser' \(expected one of \['area', "):
        bb.add_light("light.0", laser)
    spec = make_scene_spec(TINY, "room", 0)
    key = min(spec.materials)
    m = spec.materials[key]
    tex = dataclasses.replace(m.texture or _any_texture(), type="voronoi")
    with pytest.raises(ValueError, match=rf"materials\.{key}\.texture: unknown material texture type 'voronoi'"):
        bb.build_material(key, dataclasses.replace(m, texture=tex), spec.passes)
    flat = make_scene_spec(TINY, "flat", 0)
    with pytest.raises(ValueError, match="unknown swatch normal type 'waves'"):
        bb.build_material("s", flat.material, flat.passes, normal=dataclasses.replace(flat.normal, type="waves"))


def _any_texture():
    for i in range(TINY.flat.count):
        t = make_scene_spec(TINY, "flat", i).material.texture
        if t is not None:
            return t
    raise AssertionError("no textured swatch in tiny")


def test_unknown_family_is_a_clear_error(bb):
    spec = make_scene_spec(TINY, "room", 0)
    base = SceneSpec(**{f.name: getattr(spec, f.name) for f in dataclasses.fields(SceneSpec)})  # no family builder
    with pytest.raises(TypeError, match="no Blender builder for a SceneSpec"):
        bb.build_scene(base)


def _world_vertices(obj) -> np.ndarray:
    M = np.array(obj.matrix_world)
    v = np.array([tuple(p.co) for p in obj.data.vertices])  # (V, 3) in the part frame
    return v @ M[:3, :3].T + M[:3, 3]


def test_room_built_from_the_typed_spec(bb):
    import bpy

    spec = make_scene_spec(TINY, "room", 0)  # glass + emitter by the sampler's schedule (index % 4 == 0)
    scene, cam = bb.build_scene(spec)
    assert scene.render.resolution_x == spec.render.width and scene.render.resolution_y == spec.render.height
    assert cam.data.lens == pytest.approx(spec.camera.lens_mm) and cam.data.sensor_fit == "HORIZONTAL"
    n_parts = sum(len(o.parts) for o in spec.objects)
    meshes = [o for o in bpy.data.objects if o.type == "MESH"]
    assert len(meshes) == n_parts
    for obj in spec.objects:
        for i, part in enumerate(obj.parts):
            b = bpy.data.objects[f"{obj.name}.{i}"]
            assert b.pass_index == obj.instance and b.active_material.name == obj.material
            T = np.asarray(part.T_world_part)
            v = _world_vertices(b)
            local = (v - T[:3, 3]) @ T[:3, :3]  # (V, 3) back in the part frame
            if part.shape == "box":  # the 8 corners (+-dx/2, +-dy/2, +-dz/2)
                assert np.allclose(np.abs(local), np.asarray(part.dims) / 2, atol=1e-5)
            elif part.shape == "sphere":  # every vertex on the sphere of radius r
                assert np.allclose(np.linalg.norm(local, axis=1), part.dims[0], atol=1e-5)
            elif part.shape == "cylinder":  # on the circle of radius r, at z = +-h/2
                assert np.allclose(np.linalg.norm(local[:, :2], axis=1), part.dims[0], atol=1e-5)
                assert np.allclose(np.abs(local[:, 2]), part.dims[1] / 2, atol=1e-5)
    # lights: Blender type, energy, colour and the per-type meaning of ``size`` (the spec module's docstring)
    size_attr = {"area": "size", "point": "shadow_soft_size", "sun": "angle"}
    blender_type = {"area": "AREA", "point": "POINT", "sun": "SUN"}
    for i, light in enumerate(spec.lights):
        b = bpy.data.objects[f"light.{i}"]
        assert b.data.type == blender_type[light.type]
        assert getattr(b.data, size_attr[light.type]) == pytest.approx(light.size, rel=1e-6)
        assert b.data.energy == pytest.approx(light.power, rel=1e-6)
        assert tuple(b.data.color) == pytest.approx(light.color, rel=1e-6)
        assert b.visible_camera == light.visible
        assert np.allclose(np.array(b.matrix_world), np.asarray(light.T_world_light), atol=1e-6)
    # materials: Principled BSDF inputs as the spec gives them (Blender 5.0 input names written here)
    inputs = {"metallic": "Metallic", "ior": "IOR", "transmission": "Transmission Weight",
              "emission_strength": "Emission Strength", "specular_ior_level": "Specular IOR Level"}
    for key, m in spec.materials.items():
        bsdf = bpy.data.materials[key].node_tree.nodes["Principled BSDF"]
        assert bsdf.distribution == "GGX"
        for field, name in inputs.items():
            assert bsdf.inputs[name].default_value == pytest.approx(getattr(m, field), rel=1e-6), (key, field)
        assert tuple(bsdf.inputs["Emission Color"].default_value)[:3] == pytest.approx(m.emission_color, rel=1e-6)
    # AOVs: the planned passes only (room normals come from Cycles' Normal pass, not an AOV)
    aovs = {a.name for a in scene.view_layers["ViewLayer"].aovs}
    assert aovs == {p for p in spec.passes if p in ("diffuse", "specular", "roughness", "ior", "emitter")}
    assert "ior" in aovs and "emitter" in aovs


def test_flat_built_from_the_typed_spec(bb):
    import bpy

    spec = make_scene_spec(TINY, "flat", 0)
    scene, cam = bb.build_scene(spec)
    assert scene.render.resolution_x == scene.render.resolution_y == spec.resolution
    assert cam.data.type == "ORTHO" and cam.data.ortho_scale == pytest.approx(spec.size_m)
    (plane,) = [o for o in bpy.data.objects if o.type == "MESH"]
    v = _world_vertices(plane)
    assert np.allclose(np.abs(v[:, :2]), spec.size_m / 2, atol=1e-6) and np.allclose(v[:, 2], 0.0)
    assert plane.pass_index == 1
    assert {a.name for a in scene.view_layers["ViewLayer"].aovs} == set(spec.passes)
    assert not math.isnan(plane.active_material.node_tree.nodes["Principled BSDF"].inputs["IOR"].default_value)
