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
from types import SimpleNamespace

import numpy as np
import pytest

from generator.definition import load_definition
from generator.sampling import make_scene_spec
from generator.spec import LIGHT_TYPES, PART_SHAPES, TEXTURE_TYPES, PartSpec, SceneSpec, SpecError

pytestmark = [
    pytest.mark.blender,
    pytest.mark.skipif(importlib.util.find_spec("bpy") is None, reason="bpy not installed"),
]

REPO = Path(__file__).resolve().parents[3]
TINY = load_definition(REPO / "manifests" / "tiny.toml")
I4 = tuple(tuple(float(i == j) for j in range(4)) for i in range(4))


@pytest.fixture(scope="module")
def bb():
    """The names of the Blender renderer these tests use (generator.render.blender; importing it needs bpy)."""
    from generator.render import meshes
    from generator.render.blender import materials, scene

    return SimpleNamespace(
        MESH_BUILDERS=meshes._BUILDERS, light_data=scene.light_data, texture_factor=materials.texture_factor,
        new_scene=scene.new_scene,
        add_part=scene.add_part, add_light=scene.add_light, build_material=materials.build_material,
        build_scene=scene.build_scene,
    )


def test_backend_covers_the_model(bb):
    # every kind class of the model has a builder, and the backend builds no class the model lacks
    assert {c for c in bb.light_data.registry if c is not object} == set(LIGHT_TYPES.values())
    assert {c for c in bb.texture_factor.registry if c is not object} == set(TEXTURE_TYPES.values())
    assert set(bb.MESH_BUILDERS) == set(PART_SHAPES)


def test_unknown_kinds_are_clear_errors(bb):
    # the model names no unknown kind (generator.spec.kinds), and a class without a builder is named
    with pytest.raises(SpecError, match=r"^shape = 'torus': expected one of \['box', "):
        PartSpec.of("torus", T_world_part=I4, dims=(1.0, 0.2))
    bb.new_scene(16, 16)
    with pytest.raises(ValueError, match=r"^light\.0: no Blender light for a SimpleNamespace \(known: \['AreaLight', "):
        bb.add_light("light.0", SimpleNamespace())
    spec = make_scene_spec(TINY, "room", 0)
    key = min(spec.materials)
    untyped = SimpleNamespace(**{**vars(spec.materials[key]), "texture": SimpleNamespace()})
    with pytest.raises(ValueError, match=r"no node graph for a SimpleNamespace"):
        bb.build_material(key, untyped, spec.passes)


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
            assert b.pass_index == obj.instance and b.active_material.name == (part.material or obj.material)
            T = np.asarray(part.T_world_part)
            v = _world_vertices(b)
            local = (v - T[:3, 3]) @ T[:3, :3]  # (V, 3) back in the part frame
            if part.shape == "box":  # the 8 corners (+-dx/2, +-dy/2, +-dz/2)
                assert np.allclose(np.abs(local), np.asarray(part.dims) / 2, atol=1e-5)
            elif part.shape == "sphere":  # every vertex on the sphere of radius r
                assert np.allclose(np.linalg.norm(local, axis=1), part.dims[0], atol=1e-5)
            elif part.shape == "cylinder":  # on the circle of radius r or the axis (the caps' fan centres), z = +-h/2
                rho = np.linalg.norm(local[:, :2], axis=1)
                assert np.all((np.abs(rho - part.dims[0]) < 1e-5) | (rho < 1e-5))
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
    # library surfaces: image textures looked up with Closest interpolation through the "UVMap" layer
    for key in spec.surfaces:
        nodes = bpy.data.materials[key].node_tree.nodes
        images = [n for n in nodes if n.type == "TEX_IMAGE"]
        assert len(images) == 3 and all(n.interpolation == "Closest" and n.extension == "REPEAT" for n in images)
        assert all(n.image.colorspace_settings.name == "Non-Color" and n.image.is_float for n in images)
        assert [n.uv_map for n in nodes if n.type == "UVMAP"] == ["UVMap"]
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
    images = [n for n in plane.active_material.node_tree.nodes if n.type == "TEX_IMAGE"]
    assert {n.image.size[0] for n in images} == {spec.resolution} and len(images) == 3


def _uvs(obj) -> np.ndarray:
    """(loops, 2) UVs of a mesh object's UVMap layer."""
    layer = obj.data.uv_layers["UVMap"]
    out = np.zeros(2 * len(obj.data.loops))
    layer.data.foreach_get("uv", out)
    return out.reshape(-1, 2)


def test_uvs_are_metres_along_the_surface(bb):
    """Every shape's UV layer spans the surface's lengths in metres (formulas written here): a box face's UV
    extents are its two side lengths, a cylinder side's u runs over the circumference 2 pi r and v over the height
    (from z + origin_z), a sphere's v over the meridian pi r; the UVs of a box's, an rbox's flat centre and an
    extrusion's top face are their corners plus origin = R^T t (the world origin seen from the part) projected on the
    face axes, as are an extrusion's side v and a lathe's v offset (origin_z)."""
    import bpy

    bb.new_scene(16, 16)
    R = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # 90 deg about z
    t = np.array([1.0, 2.0, 0.5])
    T = tuple(tuple(float(x) for x in row) for row in np.block([[R, t[:, None]], [np.zeros((1, 3)), np.ones((1, 1))]]))
    dims = {"box": (0.4, 0.6, 0.8), "cylinder": (0.3, 0.5), "sphere": (0.25,), "plane": (1.5, 0.5),
            "rbox": (0.4, 0.6, 0.8, 0.05), "extrude": (0.2,), "lathe": ()}
    profiles = {"extrude": ((0.0, 0.0), (0.3, 0.0), (0.3, 0.1), (0.0, 0.4)), "lathe": ((0.0, 0.0), (0.2, 0.0),
                                                                                      (0.1, 0.3), (0.0, 0.3))}
    origin = R.T @ t  # the world origin seen from the part
    for shape, d in dims.items():
        part = PartSpec.of(shape, T_world_part=T, dims=d, profile=profiles.get(shape, ()))
        obj = bb.add_part(shape, part, bpy.data.materials.new(shape), 1)
        uv = _uvs(obj)
        loops = np.array([lp.vertex_index for lp in obj.data.loops])
        polys = [list(range(p.loop_start, p.loop_start + p.loop_total)) for p in obj.data.polygons]
        ext = [np.ptp(uv[idx], axis=0) for idx in polys]
        if shape == "box":
            sides = sorted(tuple(sorted(np.round(e, 6))) for e in ext)
            assert sides == sorted([(0.4, 0.6), (0.4, 0.6), (0.4, 0.8), (0.4, 0.8), (0.6, 0.8), (0.6, 0.8)])
        local = np.array([tuple(v.co) for v in obj.data.vertices])
        if shape in ("box", "rbox", "extrude"):  # the +z face (all corners at the top): (x, y) + origin
            top_z = {"box": 0.4, "rbox": 0.4, "extrude": 0.1}[shape]
            tops = [idx for idx in polys if np.allclose(local[loops[idx], 2], top_z)]
            assert tops
            for top in tops:
                assert np.allclose(uv[top], (local[loops[top]] + origin)[:, :2], atol=1e-6)
        if shape == "box":
            sides = sorted(tuple(sorted(np.round(e, 6))) for e in ext)
            assert sides == sorted([(0.4, 0.6), (0.4, 0.6), (0.4, 0.8), (0.4, 0.8), (0.6, 0.8), (0.6, 0.8)])
        elif shape == "plane":
            assert np.allclose(ext[0], (1.5, 0.5), atol=1e-6)
        elif shape == "cylinder":  # side faces: every corner on the circle
            side = np.concatenate([idx for idx in polys
                                   if np.allclose(np.linalg.norm(local[loops[idx], :2], axis=1), 0.3, atol=1e-6)])
            assert np.ptp(uv[side, 0]) == pytest.approx(2 * math.pi * 0.3, rel=1e-6)
            assert np.allclose(uv[side, 1], local[loops[side], 2] + origin[2], atol=1e-6)
        elif shape == "extrude":  # sides (corners at both z): v = z + origin_z
            side = np.concatenate([idx for idx in polys if np.ptp(local[loops[idx], 2]) > 0.1])
            assert np.allclose(uv[side, 1], local[loops[side], 2] + origin[2], atol=1e-6)
        elif shape == "lathe":  # v = the profile's arc length + origin_z: from origin_z to the perimeter's length
            perimeter = 0.2 + math.hypot(0.1, 0.3) + 0.1 + 0.3
            assert uv[:, 1].min() == pytest.approx(origin[2], abs=1e-6)
            assert uv[:, 1].max() == pytest.approx(origin[2] + perimeter - 0.3, abs=1e-5)  # the axis edge is skipped
        elif shape == "sphere":
            assert np.ptp(uv[:, 1]) == pytest.approx(math.pi * 0.25, rel=1e-6)
            assert np.ptp(uv[:, 0]) == pytest.approx(2 * math.pi * 0.25, rel=1e-6)
