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

from generator.decode import decode
from generator.spec.base import SpecError, Validator
from generator.spec.camera import CameraSpec
from generator.spec.kinds import to_plain
from generator.spec.lights import LightSpec, WorldSpec
from generator.spec.materials import MaterialSpec, SurfaceSpec, validate_library_material
from generator.spec.objects import ObjectSpec
from generator.spec.passes import plan_passes
from generator.spec.room import ROOM_TYPES, RoomSpec
from generator.svbrdf import LibraryMaterial

__all__ = ["FlatSceneSpec", "RenderSpec", "RoomSceneSpec", "SamplingSpec", "SceneSpec", "scene_seed"]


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
        return to_plain(self)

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
        v = Validator(self.scene_id)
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

    def _validate_family(self, v: Validator) -> None:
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

    def _validate_family(self, v: Validator) -> None:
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
        for key, srf in self.surfaces.items():
            p = f"surfaces.{key}"
            v.check(p, key, key not in self.materials, "a key not also in materials")
            v.check(f"{p}.resolution", srf.resolution, 8 <= srf.resolution <= 8192, "8..8192")
            v.check(f"{p}.texels_per_m", srf.texels_per_m, 1.0 <= srf.texels_per_m <= 1e5, "[1, 1e5]")
            validate_library_material(v, f"{p}.material", srf.material)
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
                ok = part.material == "" or part.material in self.materials or part.material in self.surfaces
                v.check(f"{p}.parts[{j}].material", part.material, ok, "'' or a key of materials or surfaces")
        for i, obj in enumerate(self.objects):
            v.check(f"objects[{i}].support", obj.support, obj.support == 0 or obj.support in seen, "0 or an instance")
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

    def _validate_family(self, v: Validator) -> None:
        v.check("resolution", self.resolution, 16 <= self.resolution <= 8192, "16..8192")
        v.check("render.width", self.render.width, self.render.width == self.resolution, "== resolution")
        v.check("render.height", self.render.height, self.render.height == self.resolution, "== resolution")
        v.check("size_m", self.size_m, 0.01 <= self.size_m <= 10, "0.01..10 m")
        validate_library_material(v, "material", self.material)


# ------------------------------------------------------------------------------------------------ validation


# ------------------------------------------------------------------------------------------------ seeds
def scene_seed(dataset_seed: int, family: str, index: int) -> int:
    """Stable 63-bit scene seed: the first 8 bytes of sha256("{dataset_seed}/{family}/{index}"), >> 1."""
    digest = hashlib.sha256(f"{dataset_seed}/{family}/{index}".encode()).digest()
    return int.from_bytes(digest[:8], "big") >> 1
