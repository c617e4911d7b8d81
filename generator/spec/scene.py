"""Scene specs: the seeded, JSON-serialisable description of one scene (pure Python, no bpy).

``generator.sampling.make_scene_spec(defn, family, index)`` samples a :class:`RoomSceneSpec` or a
:class:`FlatSceneSpec` from one ``np.random.Generator`` seeded by :func:`scene_seed` (sha256 of
``"{seed}/{family}/{index}"``, never Python's ``hash()``), so the same definition gives the same specs byte
for byte (``to_json``: sorted keys, floats rounded to 1e-9 when sampled). ``SceneSpec.from_json`` parses and
validates; every error names the scene, the field path and the bad value.

Conventions (world frame, metres):
    * world z up, floor at z = 0; the room interior spans x in [-sx/2, sx/2], y in [-sy/2, sy/2], z in [0, sz].
    * 4x4 matrices are row-major nested lists, ``T_a_b`` maps points in frame b to frame a (rigid: R orthonormal,
      det +1, last row 0 0 0 1).
    * parts, in their own frame (``T_world_part``): the shapes of ``generator.spec.shapes`` (box, rbox = bevelled box,
      cylinder, sphere, plane, lathe = surface of revolution of a 2-D profile, extrude = extruded 2-D polygon),
      with their ``dims`` and ``profile``; exact AABBs and signed distances there. A part's ``material`` names its
      own material ("" = the object's).
    * procedural textures are evaluated at ``p_obj`` = the point in the frame of the part it lies on
      (``T_world_part^-1 p_world``; Blender: Texture Coordinate "Object" of that part's object), see materials.py.
    * camera poses ``T_world_cam`` are OpenCV camera-to-world (x right, y down, z forward). Intrinsics:
      ``CameraSpec.K(width, height)``: fx = fy = lens_mm / sensor_width_mm * W, cx = W/2 - 0.5, cy = H/2 - 0.5.
      The poses are every ``stride``-th pose of a handheld path sampled at ``path_rate_hz``: stored frame i is at
      time i * stride / path_rate_hz seconds.
    * lights (Blender's light frame): area lights are squares of side ``size`` emitting along local -z; point
      lights are spheres of radius ``size``; the sun shines along its local -z, ``size`` = angular diameter (rad),
      ``power`` = irradiance (W/m^2); area/point ``power`` in W. ``visible`` false: lights are not seen by
      camera rays (Cycles ray visibility camera off), so they are not emitters in the ``emitter`` pass.
    * wall openings: ``center`` = (u, v) on the wall, u horizontal from the wall's centre (along +y for walls
      x-/x+, along +x for walls y-/y+), v height above the floor; ``size`` = (width, height). The wall parts
      already leave the opening free (no booleans needed).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import re
from dataclasses import dataclass
from typing import Any

from generator.decode import Checker, decode
from generator.spec.camera import intrinsics
from generator.spec.passes import plan_passes
from generator.spec.shapes import SHAPE_DIMS, check_part
from generator.svbrdf import FAMILIES, LibraryMaterial

__all__ = [
    "LIGHT_TYPES",
    "PART_SHAPES",
    "ROOM_TYPES",
    "TEXTURE_TYPES",
    "CameraSpec",
    "FlatSceneSpec",
    "LightSpec",
    "MaterialSpec",
    "ObjectSpec",
    "OpeningSpec",
    "PartSpec",
    "RenderSpec",
    "RoomSceneSpec",
    "RoomSpec",
    "SamplingSpec",
    "SceneSpec",
    "SkySpec",
    "SpecError",
    "SurfaceSpec",
    "TextureSpec",
    "WorldSpec",
    "scene_seed",
]

Vec3 = tuple[float, float, float]
Mat4 = tuple[tuple[float, ...], ...]

PART_SHAPES = dict(SHAPE_DIMS)
"""Part shapes -> number of ``dims`` (generator.spec.shapes: frames, meaning, bounds). A backend builds each."""
LIGHT_TYPES = ("area", "point", "sun")
"""Light types (Blender's light frame; see the module docstring for ``size`` and ``power``)."""
TEXTURE_TYPES = ("checker", "bands", "sines")
"""Closed-form procedural textures (formulas in generator.svbrdf.materials)."""

class SpecError(ValueError):
    """A scene spec is invalid; the message names the scene, the field path, the value and what was expected."""


# ------------------------------------------------------------------------------------------------ dataclasses
@dataclass(frozen=True)
class RenderSpec:
    width: int
    height: int
    samples: int
    """Beauty samples per pixel."""
    denoise: bool
    max_bounces: int
    label_samples: int
    """Label pass samples (1)."""
    cycles_seed: int
    """Cycles' seed for this scene, in [0, 2**31 - 1) (derived from the scene seed)."""


@dataclass(frozen=True)
class TextureSpec:
    """Closed-form procedural texture (evaluated by materials.texture_value; see there for the formulas)."""

    type: str
    """"checker" | "bands" | "sines"."""
    target: str
    """"base_color" | "roughness" | "both"."""
    color_b: Vec3
    """Linear RGB mixed in at v = 1."""
    roughness_b: float
    """Roughness mixed in at v = 1."""
    scale: float
    """checker: cells per metre; 0 for the other types."""
    wavevectors: tuple[Vec3, ...]
    """bands: (k0, k1), sines: (k_0..k_{K-1}), rad/m; checker: ()."""
    amplitudes: tuple[float, ...]
    """bands: (A0, A1) (A1 in rad), sines: A_k; checker: ()."""
    phases: tuple[float, ...]
    """checker: (phi_x, phi_y, phi_z) in cells; bands: (phi0, phi1); sines: phi_k (rad)."""


@dataclass(frozen=True)
class MaterialSpec:
    """Principled BSDF inputs (Blender 4.x/5.0); the exported passes follow materials.evaluate_material."""

    kind: str
    """"dielectric" | "metal" | "glass" | "emissive"."""
    base_color: Vec3
    metallic: float
    roughness: float
    ior: float
    specular_ior_level: float
    specular_tint: Vec3
    transmission: float
    emission_color: Vec3
    emission_strength: float
    texture: TextureSpec | None


@dataclass(frozen=True)
class SurfaceSpec:
    """A library material (generator.svbrdf) on room surfaces, as image textures of ``resolution``^2 texels mapped
    at ``texels_per_m`` texels per metre along the surface (the mesh's UVs are metres; the maps repeat, they tile)."""

    material: LibraryMaterial
    resolution: int
    """Texels per side of its maps."""
    texels_per_m: float
    """Texel density on the surface: one map repeat spans resolution / texels_per_m metres."""


@dataclass(frozen=True)
class OpeningSpec:
    wall: str
    """"x-" | "x+" | "y-" | "y+"."""
    kind: str
    """"door" | "window"."""
    center: tuple[float, float]
    size: tuple[float, float]


ROOM_TYPES = ("bedroom", "living_room", "office", "kitchen", "bathroom")


@dataclass(frozen=True)
class RoomSpec:
    size: Vec3
    """Interior extents (sx, sy, sz), m."""
    wall_thickness: float
    """Walls, floor and ceiling are boxes this thick, outside the interior."""
    openings: tuple[OpeningSpec, ...]
    type: str = "bedroom"
    """One of ROOM_TYPES (what the furniture recipe was)."""


@dataclass(frozen=True)
class PartSpec:
    shape: str
    """A shape of generator.spec.shapes: "box" | "rbox" | "cylinder" | "sphere" | "plane" | "lathe" | "extrude"."""
    T_world_part: Mat4
    dims: tuple[float, ...]
    profile: tuple[tuple[float, float], ...] = ()
    """lathe: (r, z) vertices; extrude: (x, y) vertices (counter-clockwise, closed); () for the other shapes."""
    material: str = ""
    """Key into RoomSceneSpec.materials; "" = the material of the object."""


@dataclass(frozen=True)
class ObjectSpec:
    instance: int
    """Value of the instance pass (>= 1, unique); 0 is background."""
    name: str
    category: str
    """"floor" | "ceiling" | "wall" for the shell, else a furniture category of generator.sampling.furniture."""
    material: str
    """Key into RoomSceneSpec.materials (constant or closed-form materials: glass, emitters) or
    RoomSceneSpec.surfaces (library materials): the material of parts whose own ``material`` is ""."""
    support: int
    """Instance of the object this one rests on or hangs from (the floor, a table, a shelf, a wall, the ceiling
    (instance 2)); 0 for the room shell."""
    parts: tuple[PartSpec, ...]


@dataclass(frozen=True)
class LightSpec:
    type: str
    """"area" | "point" | "sun"."""
    T_world_light: Mat4
    size: float
    power: float
    color: Vec3
    visible: bool


@dataclass(frozen=True)
class SkySpec:
    """Daylight: Blender's physical sky texture (sky type ``MULTIPLE_SCATTERING``, Blender 5.0) without its sun
    disc; the sun is a separate sun light of the scene shining from the same direction."""

    time_of_day: float
    """Local solar time (hours), the seeded quantity the sun position follows from."""
    latitude_deg: float
    day_of_year: int
    north_azimuth: float
    """Direction of north in the world x-y plane (rad, counter-clockwise from +x)."""
    sun_elevation: float
    """Sun elevation above the horizon (rad) at that time, latitude and day (generator.sampling.lights.sun_position)."""
    sun_azimuth: float
    """Direction towards the sun in the world x-y plane (rad, counter-clockwise from +x)."""
    air_density: float
    aerosol_density: float
    ozone_density: float
    strength: float
    """Multiplier of the sky's radiance (Background strength)."""


@dataclass(frozen=True)
class WorldSpec:
    color: Vec3
    """Background (world) emission colour, linear RGB, where there is no sky (night, or a windowless room)."""
    strength: float
    sky: SkySpec | None = None
    """Daylight sky (replaces color/strength as the background); None: the uniform background."""


@dataclass(frozen=True)
class CameraSpec:
    lens_mm: float
    sensor_width_mm: float
    """Sensor fit horizontal: fx = lens_mm / sensor_width_mm * width (pixels)."""
    T_world_cam: tuple[Mat4, ...]
    """One OpenCV camera-to-world pose per stored frame."""
    path_rate_hz: float = 30.0
    """Sampling rate of the handheld camera path the poses come from (Hz)."""
    stride: int = 1
    """The dataset stores every stride-th pose of that path: frame i is at time i * stride / path_rate_hz (s)."""

    def K(self, width: int, height: int) -> list[list[float]]:
        """3x3 OpenCV intrinsics (pixel centres at integer coordinates, DESIGN.md):
        ``generator.spec.camera.intrinsics``."""
        return intrinsics(self.lens_mm, self.sensor_width_mm, width, height).tolist()


@dataclass(frozen=True)
class SamplingSpec:
    """How a room was sampled when its first attempt failed (``generator.sampling.attempts``)."""

    attempt: int
    """Attempt number over all steps (0 = the first; a first attempt records no SamplingSpec)."""
    sub_seed: int
    """Seed of that attempt's ``np.random.Generator`` (``attempts.sub_seed(seed, attempt)``; the scene's
    ``seed`` for attempt 0)."""
    step: int
    """Relaxation step (index into ``attempts.STEPS``; 0 = the definition as given)."""
    relaxation: str
    """The step's name (``attempts.STEPS[step].name``)."""


@dataclass(frozen=True)
class SceneSpec:
    family: str
    scene_id: str
    seed: int
    render: RenderSpec
    passes: tuple[str, ...]
    """Passes present in this scene's frames (order of ALL_PASSES)."""
    implied: dict[str, float | None]
    """Absent pass -> the value it would hold everywhere (None: not defined for this scene)."""

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def to_json(self) -> str:
        """Byte-stable JSON: sorted keys, one-space indent, no NaN."""
        return json.dumps(self.to_dict(), sort_keys=True, indent=1, allow_nan=False) + "\n"

    @classmethod
    def from_json(cls, text: str) -> SceneSpec:
        """Parse and validate a spec written by ``to_json`` (returns a RoomSceneSpec or FlatSceneSpec)."""
        try:
            data = json.loads(text)
        except json.JSONDecodeError as e:
            raise SpecError(f"scene spec: not valid JSON: {e}") from e
        return cls.from_dict(data)

    @classmethod
    def from_dict(cls, data: Any) -> SceneSpec:
        if not isinstance(data, dict):
            raise SpecError(f"scene spec: got {type(data).__name__}, expected a JSON object")
        family = data.get("family")
        target = {"room": RoomSceneSpec, "flat": FlatSceneSpec}.get(family)
        if target is None:
            raise SpecError(f"scene spec: family = {family!r}: expected 'room' or 'flat'")
        where = str(data.get("scene_id", "scene spec"))
        spec = decode(target, data, where=where, error=SpecError)
        spec.validate()
        return spec

    def validate(self) -> None:
        """Check ranges and cross-references; raises SpecError naming the field and value."""
        v = _Validator(self.scene_id)
        v.check("family", self.family, self.family in ("room", "flat"), "'room' or 'flat'")
        v.check(
            "scene_id", self.scene_id, re.fullmatch(rf"{self.family}_\d{{4,}}", self.scene_id), f"'{self.family}_NNNN'"
        )
        v.check("seed", self.seed, 0 <= self.seed < 2**63, "an integer in [0, 2**63)")
        r = self.render
        v.check("render.width", r.width, 16 <= r.width <= 8192, "16..8192")
        v.check("render.height", r.height, 16 <= r.height <= 8192, "16..8192")
        v.check("render.samples", r.samples, r.samples >= 1, ">= 1")
        v.check("render.max_bounces", r.max_bounces, 0 <= r.max_bounces <= 128, "0..128")
        v.check("render.label_samples", r.label_samples, r.label_samples == 1, "1")
        v.check("render.cycles_seed", r.cycles_seed, 0 <= r.cycles_seed < 2**31 - 1, "[0, 2**31 - 1)")
        self._validate_family(v)
        plan = plan_passes(self)
        v.check("passes", list(self.passes), list(self.passes) == plan.passes, f"the planned passes {plan.passes}")
        v.check("implied", self.implied, self.implied == plan.implied, f"the planned implied values {plan.implied}")

    def _validate_family(self, v: _Validator) -> None:
        raise NotImplementedError


@dataclass(frozen=True)
class RoomSceneSpec(SceneSpec):
    room: RoomSpec
    objects: tuple[ObjectSpec, ...]
    """Room shell (floor, walls, ceiling) first, then furniture and items."""
    materials: dict[str, MaterialSpec]
    lights: tuple[LightSpec, ...]
    world: WorldSpec
    camera: CameraSpec
    surfaces: dict[str, SurfaceSpec] = dataclasses.field(default_factory=dict)
    """Library materials of the room's surfaces, keyed like ``materials`` (the two key sets are disjoint)."""
    sampling: SamplingSpec | None = None
    """The retry / relaxation that produced the room; None (left out of the JSON): the first attempt, from the
    scene's seed, with the definition as given."""

    @property
    def num_frames(self) -> int:
        return len(self.camera.T_world_cam)

    def to_dict(self) -> dict[str, Any]:
        d = super().to_dict()
        if d["sampling"] is None:  # left out, so rooms planned at their first attempt keep their bytes
            del d["sampling"]
        return d

    def _validate_family(self, v: _Validator) -> None:
        sx, sy, sz = self.room.size
        v.check("room.size", self.room.size, all(1.0 <= s <= 100.0 for s in self.room.size), "3 extents in [1, 100] m")
        v.check("room.wall_thickness", self.room.wall_thickness, 0 < self.room.wall_thickness <= 1, "(0, 1] m")
        for i, o in enumerate(self.room.openings):
            p = f"room.openings[{i}]"
            v.check(f"{p}.wall", o.wall, o.wall in ("x-", "x+", "y-", "y+"), "'x-', 'x+', 'y-' or 'y+'")
            v.check(f"{p}.kind", o.kind, o.kind in ("door", "window"), "'door' or 'window'")
            length = sy if o.wall[0] == "x" else sx
            (u, h), (w, hh) = o.center, o.size
            eps = 1e-6  # sampled values are rounded to 1e-9
            inside = w > 0 and hh > 0 and abs(u) + w / 2 <= length / 2 and h - hh / 2 >= -eps and h + hh / 2 <= sz
            v.check(f"{p}.size", o.size, inside, "an opening inside its wall")
        for key, m in self.materials.items():
            _validate_material(v, f"materials.{key}", m)
        for key, srf in self.surfaces.items():
            p = f"surfaces.{key}"
            v.check(p, key, key not in self.materials, "a key not also in materials")
            v.check(f"{p}.resolution", srf.resolution, 8 <= srf.resolution <= 8192, "8..8192")
            v.check(f"{p}.texels_per_m", srf.texels_per_m, 1.0 <= srf.texels_per_m <= 1e5, "[1, 1e5]")
            _validate_library_material(v, f"{p}.material", srf.material)
        seen: set[int] = set()
        v.check("room.type", self.room.type, self.room.type in ROOM_TYPES, f"one of {list(ROOM_TYPES)}")
        for i, obj in enumerate(self.objects):
            p = f"objects[{i}]"
            v.check(
                f"{p}.instance", obj.instance, obj.instance >= 1 and obj.instance not in seen, "a unique integer >= 1"
            )
            seen.add(obj.instance)
            v.check(f"{p}.category", obj.category, re.fullmatch(r"[a-z_]+", obj.category), "a lower-case name")
            known = obj.material in self.materials or obj.material in self.surfaces
            v.check(f"{p}.material", obj.material, known, "a key of materials or surfaces")
            v.check(f"{p}.parts", len(obj.parts), len(obj.parts) >= 1, "at least one part")
            for j, part in enumerate(obj.parts):
                _validate_part(v, f"{p}.parts[{j}]", part)
                ok = part.material == "" or part.material in self.materials or part.material in self.surfaces
                v.check(f"{p}.parts[{j}].material", part.material, ok, "'' or a key of materials or surfaces")
        for i, obj in enumerate(self.objects):
            v.check(f"objects[{i}].support", obj.support, obj.support == 0 or obj.support in seen, "0 or an instance")
        for i, light in enumerate(self.lights):
            p = f"lights[{i}]"
            v.check(f"{p}.type", light.type, light.type in LIGHT_TYPES, f"one of {list(LIGHT_TYPES)}")
            v.rigid(f"{p}.T_world_light", light.T_world_light)
            v.check(f"{p}.size", light.size, light.size > 0, "> 0")
            v.check(f"{p}.power", light.power, light.power > 0, "> 0")
            v.unit_rgb(f"{p}.color", light.color)
        v.unit_rgb("world.color", self.world.color)
        v.check("world.strength", self.world.strength, self.world.strength >= 0, ">= 0")
        sky = self.world.sky
        if sky is not None:
            v.check("world.sky.time_of_day", sky.time_of_day, 0 <= sky.time_of_day <= 24, "[0, 24] h")
            v.check("world.sky.latitude_deg", sky.latitude_deg, -90 <= sky.latitude_deg <= 90, "[-90, 90]")
            v.check("world.sky.day_of_year", sky.day_of_year, 1 <= sky.day_of_year <= 366, "1..366")
            v.check("world.sky.sun_elevation", sky.sun_elevation, 0 < sky.sun_elevation < 1.5708, "(0, pi/2) rad")
            for name in ("air_density", "aerosol_density", "ozone_density"):
                val = getattr(sky, name)
                v.check(f"world.sky.{name}", val, 0 <= val <= 10, "[0, 10]")
            v.check("world.sky.strength", sky.strength, sky.strength > 0, "> 0")
        c = self.camera
        v.check("camera.lens_mm", c.lens_mm, 1 <= c.lens_mm <= 500, "1..500 mm")
        v.check("camera.sensor_width_mm", c.sensor_width_mm, 1 <= c.sensor_width_mm <= 100, "1..100 mm")
        v.check("camera.T_world_cam", len(c.T_world_cam), len(c.T_world_cam) >= 1, "at least one pose")
        v.check("camera.path_rate_hz", c.path_rate_hz, 0 < c.path_rate_hz <= 1000, "(0, 1000] Hz")
        v.check("camera.stride", c.stride, c.stride >= 1, "an integer >= 1")
        sm = self.sampling
        if sm is not None:
            v.check("sampling.attempt", sm.attempt, sm.attempt >= 1, "an integer >= 1 (attempt 0 records none)")
            v.check("sampling.sub_seed", sm.sub_seed, 0 <= sm.sub_seed < 2**63, "an integer in [0, 2**63)")
            v.check("sampling.step", sm.step, sm.step >= 0, "an integer >= 0")
        for i, T in enumerate(c.T_world_cam):
            v.rigid(f"camera.T_world_cam[{i}]", T)


@dataclass(frozen=True)
class FlatSceneSpec(SceneSpec):
    resolution: int
    """Maps are resolution x resolution pixels (one texel of the material's maps per pixel)."""
    size_m: float
    """Side of the square swatch in metres; pixel (col, row) centre is at swatch coordinates
    x = (col + 0.5) / resolution * size_m - size_m / 2, y = (row + 0.5) / resolution * size_m - size_m / 2, z = 0."""
    material: LibraryMaterial
    """A material of the SVBRDF library (generator.svbrdf): its maps at ``resolution`` are the swatch's maps, and
    the normal comes from their height (swatch frame: x along columns, y along rows, z out of the surface)."""

    def _validate_family(self, v: _Validator) -> None:
        v.check("resolution", self.resolution, 16 <= self.resolution <= 8192, "16..8192")
        v.check("render.width", self.render.width, self.render.width == self.resolution, "== resolution")
        v.check("render.height", self.render.height, self.render.height == self.resolution, "== resolution")
        v.check("size_m", self.size_m, 0.01 <= self.size_m <= 10, "0.01..10 m")
        _validate_library_material(v, "material", self.material)


# ------------------------------------------------------------------------------------------------ validation
class _Validator(Checker):
    """generator.decode's Checker raising SpecError, with the spec's colour and rigid-transform checks."""

    def __init__(self, where: str):
        super().__init__(where, SpecError)

    def unit_rgb(self, field: str, rgb: tuple) -> None:
        self.check(field, rgb, len(rgb) == 3 and all(0.0 <= c <= 1.0 for c in rgb), "3 values in [0, 1]")

    def rigid(self, field: str, T: Mat4) -> None:
        ok = len(T) == 4 and all(len(row) == 4 for row in T)
        self.check(field, T, ok, "a 4x4 matrix")
        R = [row[:3] for row in T[:3]]
        ortho = all(
            abs(sum(R[k][i] * R[k][j] for k in range(3)) - (1.0 if i == j else 0.0)) < 1e-6
            for i in range(3)
            for j in range(3)
        )
        det = (
            R[0][0] * (R[1][1] * R[2][2] - R[1][2] * R[2][1])
            - R[0][1] * (R[1][0] * R[2][2] - R[1][2] * R[2][0])
            + R[0][2] * (R[1][0] * R[2][1] - R[1][1] * R[2][0])
        )
        self.check(
            field,
            T,
            ortho and det > 0 and list(T[3]) == [0.0, 0.0, 0.0, 1.0],
            "a rigid transform (R orthonormal, det +1, last row 0 0 0 1)",
        )


def _validate_part(v: _Validator, p: str, part: PartSpec) -> None:
    problem = check_part(part.shape, part.dims, part.profile)
    if problem is not None:
        field, expected = problem.split(": ", 1)
        v.check(f"{p}.{field}", getattr(part, field), False, expected.removeprefix("expected "))
    v.rigid(f"{p}.T_world_part", part.T_world_part)


def _validate_material(v: _Validator, p: str, m: MaterialSpec) -> None:
    v.check(
        f"{p}.kind",
        m.kind,
        m.kind in ("dielectric", "metal", "glass", "emissive"),
        "'dielectric', 'metal', 'glass' or 'emissive'",
    )
    v.unit_rgb(f"{p}.base_color", m.base_color)
    v.check(f"{p}.metallic", m.metallic, 0 <= m.metallic <= 1, "[0, 1]")
    v.check(f"{p}.roughness", m.roughness, 0 <= m.roughness <= 1, "[0, 1]")
    v.check(f"{p}.ior", m.ior, 1.0 <= m.ior <= 3.0, "[1, 3]")
    v.check(f"{p}.specular_ior_level", m.specular_ior_level, 0 <= m.specular_ior_level <= 1, "[0, 1]")
    v.unit_rgb(f"{p}.specular_tint", m.specular_tint)
    v.check(f"{p}.transmission", m.transmission, 0 <= m.transmission <= 1, "[0, 1]")
    if m.transmission > 0:
        # one F0 formula for the whole material: Cycles' transmission lobe ignores IOR Level (materials.py)
        v.check(
            f"{p}.specular_ior_level", m.specular_ior_level, m.specular_ior_level == 0.5, "0.5 when transmission > 0"
        )
    v.unit_rgb(f"{p}.emission_color", m.emission_color)
    v.check(f"{p}.emission_strength", m.emission_strength, 0 <= m.emission_strength <= 1e4, "[0, 1e4]")
    t = m.texture
    if t is None:
        return
    q = f"{p}.texture"
    v.check(f"{q}.type", t.type, t.type in TEXTURE_TYPES, f"one of {list(TEXTURE_TYPES)}")
    v.check(
        f"{q}.target", t.target, t.target in ("base_color", "roughness", "both"), "'base_color', 'roughness' or 'both'"
    )
    v.unit_rgb(f"{q}.color_b", t.color_b)
    v.check(f"{q}.roughness_b", t.roughness_b, 0 <= t.roughness_b <= 1, "[0, 1]")
    if t.type == "checker":
        ok = t.scale > 0 and not t.wavevectors and not t.amplitudes and len(t.phases) == 3
        v.check(f"{q}.scale", t.scale, ok, "scale > 0, 3 phases, no wavevectors/amplitudes for a checker")
    elif t.type == "bands":
        ok = len(t.wavevectors) == 2 and len(t.amplitudes) == 2 and len(t.phases) == 2 and t.scale == 0
        v.check(f"{q}.wavevectors", t.wavevectors, ok, "2 wavevectors, 2 amplitudes, 2 phases for bands")
    else:
        k = len(t.amplitudes)
        ok = 1 <= k <= 4 and len(t.wavevectors) == k and len(t.phases) == k and t.scale == 0
        v.check(f"{q}.amplitudes", t.amplitudes, ok, "1..4 terms with as many wavevectors and phases for sines")


def _validate_library_material(v: _Validator, p: str, m: LibraryMaterial) -> None:
    """A library material built in code (parsed ones are checked by LibraryMaterial.from_dict): known family,
    its Params type, and the source its parameters name; the same for a mix partner."""
    v.check(f"{p}.family", m.family, m.family in FAMILIES, f"one of {sorted(FAMILIES)}")
    fam = FAMILIES[m.family]
    v.check(f"{p}.params", type(m.params).__name__, isinstance(m.params, fam.Params), f"{m.family}.Params")
    v.check(f"{p}.source", m.source, tuple(m.source) == fam.sources(m.params), f"{fam.sources(m.params)}")
    if m.mix is not None:
        v.check(f"{p}.mix.weight", m.mix.weight, 0.0 <= m.mix.weight <= 1.0, "[0, 1]")
        v.check(f"{p}.mix.other.mix", m.mix.other.mix, m.mix.other.mix is None, "null (no nested mix)")
        _validate_library_material(v, f"{p}.mix.other", m.mix.other)


# ------------------------------------------------------------------------------------------------ seeds
def scene_seed(dataset_seed: int, family: str, index: int) -> int:
    """Stable 63-bit scene seed: the first 8 bytes of sha256("{dataset_seed}/{family}/{index}"), >> 1."""
    digest = hashlib.sha256(f"{dataset_seed}/{family}/{index}".encode()).digest()
    return int.from_bytes(digest[:8], "big") >> 1
