"""A scene spec → a Blender scene: objects (one mesh per part), lights, cameras, the world.

:func:`build_scene` is a ``functools.singledispatch`` over the scene family (``RoomSceneSpec``,
``FlatSceneSpec``); the kinds of a spec dispatch on their class — light types through the
``functools.singledispatch`` :func:`light_data` (one function per light class), part shapes through
``generator.render.meshes.part_mesh``; material graphs are :mod:`generator.render.blender.materials`'. An unknown
family or kind is a clear error naming it. Library materials (``generator.svbrdf``: flat swatches, room surfaces)
are looked up through every mesh's UV layer in metres (``uv_metres``). Name mappings (spec → bpy) live in one table
each: ``_LIGHT_FIELDS`` (light fields → bpy light data) here, ``materials._PRINCIPLED_INPUTS`` and ``channels.AOVS``.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from generator.render.blender import bpy, mathutils
from generator.render.blender.channels import add_aovs, set_exr_output
from generator.render.blender.materials import UV_LAYER, build_library_material, build_material
from generator.render.meshes import part_mesh, uv_origin
from generator.spec import (
    AreaLight,
    FlatSceneSpec,
    LightSpec,
    PartSpec,
    PlanePart,
    PointLight,
    RoomSceneSpec,
    SceneSpec,
    SunLight,
)
from generator.spec.camera import blender_matrix_world
from generator.svbrdf import generate_maps


# ----------------------------------------------------------------------------------------------------
# Scene reset and the world
# ----------------------------------------------------------------------------------------------------
def new_scene(width: int, height: int):
    """Empty the Blender session and return a Cycles scene of the given size (pixels)."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    scene.render.resolution_x = int(width)
    scene.render.resolution_y = int(height)
    scene.render.resolution_percentage = 100
    scene.render.pixel_aspect_x = scene.render.pixel_aspect_y = 1.0
    scene.render.film_transparent = False
    scene.view_settings.view_transform = "Standard"  # Combined is scene-linear regardless; keep it explicit
    scene.cycles.use_adaptive_sampling = False
    # keep Cycles' synced geometry and BVH between renders (only the camera and render settings change between
    # a room's renders); furnished rooms hold hundreds of part objects, whose sync dominated every render
    scene.render.use_persistent_data = True
    scene.cycles.use_animated_seed = False
    set_exr_output(scene)
    scene.world = bpy.data.worlds.new("world")
    set_world(scene, (0.0, 0.0, 0.0), 0.0)
    return scene


def set_world(scene, color, strength: float) -> None:
    """Uniform background (environment) of linear ``color`` × ``strength``; black by default."""
    bg = scene.world.node_tree.nodes["Background"]
    bg.inputs["Color"].default_value = (*[float(c) for c in color], 1.0)
    bg.inputs["Strength"].default_value = float(strength)
    scene.world.color = tuple(float(c) for c in color)


SKY_MAP_RESOLUTION = 256
"""Width (texels) of the world importance map of a sky (the map is that by half). The sky without its disc is smooth
(the sun is a sun light), so 256 samples it as well as Blender's automatic 1024: on a sunlit default room at 160×120
and 16 spp the mean beauty moved within the noise, and the map's build, paid on the scene's first render and on
every frame, became a small part of both (bpy 5.0.1)."""


def set_sky(scene, sky) -> None:
    """Background = Blender 5.0's physical sky (``MULTIPLE_SCATTERING``) without its sun disc (the sun is a sun
    light of the scene), sun at ``sky.sun_elevation`` / ``sky.sun_azimuth`` (``_SKY_ROTATION``), times
    ``sky.strength``."""
    tree = scene.world.node_tree
    bg = tree.nodes["Background"]
    node = tree.nodes.new("ShaderNodeTexSky")
    node.sky_type = "MULTIPLE_SCATTERING"
    node.sun_disc = False
    node.sun_elevation = float(sky.sun_elevation)
    node.sun_rotation = _SKY_ROTATION(float(sky.sun_azimuth))
    node.air_density = float(sky.air_density)
    node.aerosol_density = float(sky.aerosol_density)
    node.ozone_density = float(sky.ozone_density)
    tree.links.new(bg.inputs["Color"], node.outputs["Color"])
    bg.inputs["Strength"].default_value = float(sky.strength)
    # the importance map Cycles samples the world by: SKY_MAP_RESOLUTION instead of Blender's automatic 1024
    scene.world.cycles.sampling_method = "MANUAL"
    scene.world.cycles.sample_map_resolution = SKY_MAP_RESOLUTION


def _SKY_ROTATION(azimuth: float) -> float:
    """Blender's sky ``sun_rotation`` for a sun at world azimuth ``azimuth`` (rad, counter-clockwise from +x):
    pi/2 - azimuth (measured on bpy 5.0.1: a camera looking along +x sees the sky brightest at rotation 90 deg,
    one looking along +y at rotation 0; test_blender_room.py::test_sky_sun_direction checks it)."""
    return math.pi / 2 - azimuth


# ----------------------------------------------------------------------------------------------------
# Geometry: one mesh per part (generator.render.meshes: vertices in the part frame, exact normals, UVs in metres)
# ----------------------------------------------------------------------------------------------------
# Every part's mesh is generator.render.meshes.part_mesh of its shape (vertices in the part frame, faces, exact vertex
# normals, per-corner UVs in metres). Its ``origin`` (3,) is the world origin seen from the part, R^T t of
# T_world_part = [R t] (generator.render.meshes.uv_origin): every shape's UVs are anchored to it (planar faces take
# (p_part + origin) = R^T p_world on their axes), so that the boxes of one wall, or the slats of a shelf, continue
# each other's texture. A new shape is a part class (generator.spec.objects), its parameters in
# generator.spec.shapes and a builder in generator.render.meshes, with the same contract.


def uv_metres(mesh, uvs) -> None:
    """Give ``mesh`` the UV layer UV_LAYER from per-face corner UVs in metres (the one place every mesh's UVs
    enter Blender; faces in the order of ``mesh.polygons``, corners in each face's vertex order)."""
    layer = mesh.uv_layers.new(name=UV_LAYER)
    flat = [c for face in uvs for corner in face for c in corner]
    if len(flat) != 2 * len(mesh.loops):
        raise ValueError(f"{mesh.name}: {len(flat) // 2} UV corners for {len(mesh.loops)} face corners")
    layer.data.foreach_set("uv", flat)


def add_part(name: str, part: PartSpec, material, instance: int, *, shadow: bool = True):
    """Link a mesh object for one spec part (shape, dims, profile, T_world_part) with ``pass_index = instance``:
    the shape's ``part_mesh``, its analytic vertex normals as custom normals (smooth shading; creases are
    separate vertices in the mesh, so the normals stay exact there) and its UV layer in metres anchored to the world
    origin (``uv_metres``).

    ``shadow`` False: the part does not block shadow rays (Cycles ray visibility); build_room passes it for
    transmissive parts (glass), so sun and sky light reach the room through window panes, while camera, label
    and reflection rays see the glass as it is."""
    m = part_mesh(part.shape, part.dims, part.profile, uv_origin(part.T_world_part))
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata(m.vertices.tolist(), [], [list(f) for f in m.faces])
    mesh.polygons.foreach_set("use_smooth", [True] * len(m.faces))
    mesh.update()
    mesh.normals_split_custom_set_from_vertices(m.normals.tolist())
    uv_metres(mesh, m.uvs)
    mesh.materials.append(material)
    obj = bpy.data.objects.new(name, mesh)
    obj.matrix_world = _matrix(part.T_world_part)
    obj.pass_index = int(instance)
    obj.visible_shadow = bool(shadow)
    bpy.context.scene.collection.objects.link(obj)
    return obj


def _matrix(rows):
    return mathutils.Matrix([[float(x) for x in r] for r in np.asarray(rows, dtype=np.float64).reshape(4, 4)])


# ----------------------------------------------------------------------------------------------------
# Lights and camera
# ----------------------------------------------------------------------------------------------------
@functools.singledispatch
def light_data(light: LightSpec, name: str):
    """The bpy light data of the Blender type matching the light's class, its ``size`` set (the size means
    something different per light class); one registered function per class."""
    raise ValueError(f"{name}: no Blender light for a {type(light).__name__} (known: {_known(light_data)})")


#: Spec light field -> bpy light data attribute, for the fields every light type shares.
_LIGHT_FIELDS = {"power": "energy", "color": "color"}


def _known(dispatch) -> list[str]:
    return sorted(c.__name__ for c in dispatch.registry if c is not object)


@light_data.register
def _area(light: AreaLight, name: str):
    data = bpy.data.lights.new(name, "AREA")
    data.shape = "SQUARE"
    data.size = float(light.size)  # side of the square
    return data


@light_data.register
def _point(light: PointLight, name: str):
    data = bpy.data.lights.new(name, "POINT")
    data.shadow_soft_size = float(light.size)  # spec size is the sphere's radius
    return data


@light_data.register
def _sun(light: SunLight, name: str):
    data = bpy.data.lights.new(name, "SUN")
    data.angle = float(light.size)  # spec size is the angular diameter (radians) for suns
    return data


def add_light(name: str, light: LightSpec):
    """Link a light (area: square of side ``size`` emitting along its local −z; point: sphere of radius
    ``size``; sun: shining along its local −z, ``size`` = angular diameter in rad). ``power`` is Blender's
    energy (W; irradiance in W/m² for suns). Camera rays see it only when ``visible``."""
    data = light_data(light, name)
    for field, attr in _LIGHT_FIELDS.items():
        val = getattr(light, field)
        setattr(data, attr, tuple(float(c) for c in val) if isinstance(val, tuple) else float(val))
    obj = bpy.data.objects.new(name, data)
    obj.matrix_world = _matrix(light.T_world_light)
    obj.visible_camera = bool(light.visible)
    bpy.context.scene.collection.objects.link(obj)
    return obj


def add_camera(scene, lens_mm: float, sensor_width_mm: float, *, clip=(0.01, 1000.0)):
    """Perspective camera, ``sensor_fit='HORIZONTAL'``, no shift (matches generator.spec.camera.intrinsics)."""
    data = bpy.data.cameras.new("camera")
    data.type = "PERSP"
    data.sensor_fit = "HORIZONTAL"
    data.sensor_width = float(sensor_width_mm)
    data.lens = float(lens_mm)
    data.shift_x = data.shift_y = 0.0
    data.clip_start, data.clip_end = clip
    obj = bpy.data.objects.new("camera", data)
    scene.collection.objects.link(obj)
    scene.camera = obj
    return obj


def add_ortho_camera(scene, size_m: float, height_m: float = 1.0):
    """Orthographic camera looking down −z at the origin from ``height_m``, image width = ``size_m`` metres.

    Image columns run along world +x, rows along world −y.
    """
    data = bpy.data.cameras.new("camera")
    data.type = "ORTHO"
    data.sensor_fit = "HORIZONTAL"
    data.ortho_scale = float(size_m)
    data.clip_start, data.clip_end = 0.01, 10.0 * height_m
    obj = bpy.data.objects.new("camera", data)
    obj.location = (0.0, 0.0, float(height_m))
    scene.collection.objects.link(obj)
    scene.camera = obj
    return obj


def set_camera_pose(camera, T_world_cam) -> None:
    """Place the camera at the OpenCV camera-to-world pose ``T_world_cam`` (4, 4)."""
    camera.matrix_world = _matrix(blender_matrix_world(np.asarray(T_world_cam, dtype=np.float64).reshape(4, 4)))


# ----------------------------------------------------------------------------------------------------
# Whole scenes: one builder per scene family
# ----------------------------------------------------------------------------------------------------
@functools.singledispatch
def build_scene(spec: SceneSpec):
    """Build a validated scene spec in a fresh Blender session; returns ``(scene, camera)``.

    Dispatches on the spec's type (one builder per family). Builders read ``spec.passes`` to decide which
    AOVs to create, so a caller that renders other passes than the plan hands in
    ``dataclasses.replace(spec, passes=...)``.
    """
    raise TypeError(f"no Blender builder for a {type(spec).__name__} (known: RoomSceneSpec, FlatSceneSpec)")


@build_scene.register
def build_room(spec: RoomSceneSpec):
    """Room: every object's parts with their materials, the lights, the world, a perspective camera.

    Library surfaces (``spec.surfaces``): their maps (``generate_maps(material, resolution)``) as image textures at
    their texel density, normals through tangent-space normal maps."""
    r = spec.render
    scene = new_scene(r.width, r.height)
    passes = tuple(p for p in spec.passes if p != "normal")  # room normals: Cycles' Normal pass
    add_aovs(scene, list(passes))
    mats = {key: build_material(key, m, spec.passes) for key, m in sorted(spec.materials.items())}
    for key, srf in sorted(spec.surfaces.items()):
        maps = generate_maps(srf.material, srf.resolution)
        mats[key] = build_library_material(key, maps, passes, texels_per_m=srf.texels_per_m)
    for obj in spec.objects:
        for i, part in enumerate(obj.parts):
            key = part.material or obj.material
            glass = key in spec.materials and spec.materials[key].transmission > 0
            add_part(f"{obj.name}.{i}", part, mats[key], obj.instance, shadow=not glass)
    for i, light in enumerate(spec.lights):
        add_light(f"light.{i}", light)
    if spec.world.sky is not None:
        set_sky(scene, spec.world.sky)
    else:
        set_world(scene, spec.world.color, spec.world.strength)
    cam = add_camera(scene, spec.camera.lens_mm, spec.camera.sensor_width_mm)
    return scene, cam


@build_scene.register
def build_flat(spec: FlatSceneSpec):
    """Flat swatch: a ``size_m`` square plane at z = 0 (identity frame = swatch frame) carrying its library
    material's maps (``generate_maps(material, resolution)``) at one texel per pixel, and an orthographic camera
    above it.

    The plane's UVs are (x, y) in metres; texture coordinates x / size_m + 1/2 put texel (row, col) under pixel
    centre (col, row) of the swatch frame. Blender's image has its top row at +y; the worker flips rows so that row r
    lies at ``y = (r + 0.5)/resolution·size_m − size_m/2`` (the spec's convention).
    """
    scene = new_scene(spec.resolution, spec.resolution)
    add_aovs(scene, list(spec.passes))
    size = float(spec.size_m)
    maps = generate_maps(spec.material, spec.resolution)
    mat = build_library_material(
        "swatch", maps, spec.passes, texels_per_m=spec.resolution / size, offset=(0.5, 0.5), world_normal=True
    )
    identity = tuple(tuple(float(i == j) for j in range(4)) for i in range(4))
    add_part("swatch", PlanePart(T_world_part=identity, dims=(size, size)), mat, 1)
    cam = add_ortho_camera(scene, size)
    return scene, cam
