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
    * parts, in their own frame (``T_world_part``): ``box`` centred at the origin, ``dims`` = full extents
      (dx, dy, dz); ``cylinder`` axis along local z, centred, ``dims`` = (radius, height); ``sphere`` centred,
      ``dims`` = (radius,); ``plane`` in local z = 0 with normal +z, centred, ``dims`` = (sx, sy).
    * procedural textures are evaluated at ``p_obj`` = the point in the frame of the part it lies on
      (``T_world_part^-1 p_world``; Blender: Texture Coordinate "Object" of that part's object), see materials.py.
    * camera poses ``T_world_cam`` are OpenCV camera-to-world (x right, y down, z forward). Intrinsics:
      ``CameraSpec.K(width, height)``: fx = fy = lens_mm / sensor_width_mm * W, cx = W/2 - 0.5, cy = H/2 - 0.5.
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

from generator.camera import intrinsics
from generator.decode import Checker, decode
from generator.passes import plan_passes

__all__ = [
    "LIGHT_TYPES",
    "NORMAL_TYPES",
    "PART_SHAPES",
    "TEXTURE_TYPES",
    "CameraSpec",
    "FlatSceneSpec",
    "LightSpec",
    "MaterialSpec",
    "NormalSpec",
    "ObjectSpec",
    "OpeningSpec",
    "PartSpec",
    "RenderSpec",
    "RoomSceneSpec",
    "RoomSpec",
    "SceneSpec",
    "SpecError",
    "TextureSpec",
    "WorldSpec",
    "scene_seed",
]

Vec3 = tuple[float, float, float]
Mat4 = tuple[tuple[float, ...], ...]

PART_SHAPES = {"box": 3, "cylinder": 2, "sphere": 1, "plane": 2}
"""Part shapes -> number of ``dims`` (frames and meaning in the module docstring). A backend builds each."""
LIGHT_TYPES = ("area", "point", "sun")
"""Light types (Blender's light frame; see the module docstring for ``size`` and ``power``)."""
TEXTURE_TYPES = ("checker", "bands", "sines")
"""Closed-form procedural textures (formulas in generator.materials)."""
NORMAL_TYPES = ("flat", "bumps", "tiles")
"""Flat-swatch normal perturbations (formulas in generator.materials)."""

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
class OpeningSpec:
    wall: str
    """"x-" | "x+" | "y-" | "y+"."""
    kind: str
    """"door" | "window"."""
    center: tuple[float, float]
    size: tuple[float, float]


@dataclass(frozen=True)
class RoomSpec:
    size: Vec3
    """Interior extents (sx, sy, sz), m."""
    wall_thickness: float
    """Walls, floor and ceiling are boxes this thick, outside the interior."""
    openings: tuple[OpeningSpec, ...]


@dataclass(frozen=True)
class PartSpec:
    shape: str
    T_world_part: Mat4
    dims: tuple[float, ...]


@dataclass(frozen=True)
class ObjectSpec:
    instance: int
    """Value of the instance pass (>= 1, unique); 0 is background."""
    name: str
    category: str
    """"floor" | "ceiling" | "wall" | "table" | "shelf" | "cabinet" | "box" | "cylinder" | "sphere" | "glass" |
    "lamp" | "panel" | "pane"."""
    material: str
    """Key into RoomSceneSpec.materials."""
    support: int
    """Instance of the object this one rests on (the floor, a table, a shelf); 0 for the room shell and window
    panes; ceiling panels hang from the ceiling (its instance, 2)."""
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
class WorldSpec:
    color: Vec3
    """Background (world) emission colour, linear RGB: seen through openings, lights the room dimly."""
    strength: float


@dataclass(frozen=True)
class CameraSpec:
    lens_mm: float
    sensor_width_mm: float
    """Sensor fit horizontal: fx = lens_mm / sensor_width_mm * width (pixels)."""
    T_world_cam: tuple[Mat4, ...]
    """One OpenCV camera-to-world pose per frame."""

    def K(self, width: int, height: int) -> list[list[float]]:
        """3x3 OpenCV intrinsics (pixel centres at integer coordinates, DESIGN.md): ``generator.camera.intrinsics``."""
        return intrinsics(self.lens_mm, self.sensor_width_mm, width, height).tolist()


@dataclass(frozen=True)
class NormalSpec:
    """Procedural normal perturbation of a flat swatch (materials.evaluate_normal gives the formulas)."""

    type: str
    """"flat" | "bumps" | "tiles"."""
    amplitudes: tuple[float, ...]
    """bumps: height amplitudes a_k (m)."""
    wavevectors: tuple[tuple[float, float], ...]
    """bumps: (kx, ky) in rad/m per term."""
    phases: tuple[float, ...]
    """bumps: phi_k (rad)."""
    tile_size: float
    """tiles: period P (m); 0 otherwise."""
    bevel_width: float
    """tiles: bevel width b (m), < P/2; 0 otherwise."""
    bevel_height: float
    """tiles: height H (m) of a tile above its grout line; 0 otherwise."""
    offset: tuple[float, float]
    """tiles: grid offset (o_x, o_y) in tiles."""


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

    @property
    def num_frames(self) -> int:
        return len(self.camera.T_world_cam)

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
        seen: set[int] = set()
        for i, obj in enumerate(self.objects):
            p = f"objects[{i}]"
            v.check(
                f"{p}.instance", obj.instance, obj.instance >= 1 and obj.instance not in seen, "a unique integer >= 1"
            )
            seen.add(obj.instance)
            v.check(f"{p}.material", obj.material, obj.material in self.materials, "a key of materials")
            v.check(f"{p}.parts", len(obj.parts), len(obj.parts) >= 1, "at least one part")
            for j, part in enumerate(obj.parts):
                _validate_part(v, f"{p}.parts[{j}]", part)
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
        c = self.camera
        v.check("camera.lens_mm", c.lens_mm, 1 <= c.lens_mm <= 500, "1..500 mm")
        v.check("camera.sensor_width_mm", c.sensor_width_mm, 1 <= c.sensor_width_mm <= 100, "1..100 mm")
        v.check("camera.T_world_cam", len(c.T_world_cam), len(c.T_world_cam) >= 1, "at least one pose")
        for i, T in enumerate(c.T_world_cam):
            v.rigid(f"camera.T_world_cam[{i}]", T)


@dataclass(frozen=True)
class FlatSceneSpec(SceneSpec):
    resolution: int
    """Maps are resolution x resolution pixels."""
    size_m: float
    """Side of the square swatch in metres; pixel (col, row) centre is at swatch coordinates
    x = (col + 0.5) / resolution * size_m - size_m / 2, y = (row + 0.5) / resolution * size_m - size_m / 2, z = 0."""
    material: MaterialSpec
    normal: NormalSpec

    def _validate_family(self, v: _Validator) -> None:
        v.check("resolution", self.resolution, 16 <= self.resolution <= 8192, "16..8192")
        v.check("render.width", self.render.width, self.render.width == self.resolution, "== resolution")
        v.check("render.height", self.render.height, self.render.height == self.resolution, "== resolution")
        v.check("size_m", self.size_m, 0.01 <= self.size_m <= 10, "0.01..10 m")
        _validate_material(v, "material", self.material)
        v.check(
            "material.kind",
            self.material.kind,
            self.material.kind in ("dielectric", "metal"),
            "'dielectric' or 'metal'",
        )
        n = self.normal
        v.check("normal.type", n.type, n.type in NORMAL_TYPES, f"one of {list(NORMAL_TYPES)}")
        if n.type == "bumps":
            k = len(n.amplitudes)
            ok = 1 <= k <= 8 and len(n.wavevectors) == k and len(n.phases) == k
            v.check("normal.amplitudes", n.amplitudes, ok, "1..8 terms with as many wavevectors and phases")
        if n.type == "tiles":
            ok = n.tile_size > 0 and 0 < n.bevel_width < n.tile_size / 2 and n.bevel_height > 0
            v.check(
                "normal.tile_size", n.tile_size, ok, "tile_size > 0, 0 < bevel_width < tile_size/2, bevel_height > 0"
            )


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
    v.check(f"{p}.shape", part.shape, part.shape in PART_SHAPES, f"one of {sorted(PART_SHAPES)}")
    n = PART_SHAPES[part.shape]
    v.check(
        f"{p}.dims",
        part.dims,
        len(part.dims) == n and all(d > 0 for d in part.dims),
        f"{n} positive numbers for a {part.shape}",
    )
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


# ------------------------------------------------------------------------------------------------ seeds
def scene_seed(dataset_seed: int, family: str, index: int) -> int:
    """Stable 63-bit scene seed: the first 8 bytes of sha256("{dataset_seed}/{family}/{index}"), >> 1."""
    digest = hashlib.sha256(f"{dataset_seed}/{family}/{index}".encode()).digest()
    return int.from_bytes(digest[:8], "big") >> 1
