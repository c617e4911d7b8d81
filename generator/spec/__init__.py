"""The scene as data: frozen, JSON-serialisable specs and the conventions they are written in (pure Python, no bpy).

- :mod:`generator.spec.scene` — :class:`SceneSpec` (rooms and flat swatches): ``scene.json``, its validation, seeds;
- :mod:`generator.spec.room`, :mod:`generator.spec.objects`, :mod:`generator.spec.materials`,
  :mod:`generator.spec.lights` — the room shell, its objects and their parts, materials, lights and world;
  parts, lights, materials and textures are one frozen dataclass per kind (``BoxPart``, ``SunLight``,
  ``GlassMaterial``, ``CheckerTexture`` …), dispatched on the class;
- :mod:`generator.spec.kinds` — :class:`~generator.spec.kinds.Kind`, the base of those families: the registry from
  the JSON tag to the class, ``from_json``/``to_json`` that keep the JSON of ``scene.json`` byte for byte;
- :mod:`generator.spec.camera` — :class:`CameraSpec`, the OpenCV camera conventions, intrinsics from lens and sensor;
- :mod:`generator.spec.base` — the shared vocabulary: ``Vec3``, ``Mat4``, :class:`SpecError`, the validator;
- :mod:`generator.spec.shapes` — the part shapes: parameters, exact bounding boxes, signed distances;
- :mod:`generator.spec.passes` — pass planning: which passes a scene renders, the value implied where one is left out.

A spec is made by :mod:`generator.sampling`, rendered by :mod:`generator.render`, written by
:mod:`generator.pipeline`.
"""

from generator.spec.base import SpecError
from generator.spec.camera import CameraSpec
from generator.spec.lights import LIGHT_TYPES, AreaLight, LightSpec, PointLight, SkySpec, SunLight, WorldSpec
from generator.spec.materials import (
    MATERIAL_KINDS,
    TEXTURE_TYPES,
    BandsTexture,
    CheckerTexture,
    DielectricMaterial,
    EmissiveMaterial,
    GlassMaterial,
    MaterialSpec,
    MetalMaterial,
    SinesTexture,
    SurfaceSpec,
    TextureSpec,
)
from generator.spec.objects import (
    PART_SHAPES,
    BoxPart,
    CylinderPart,
    ExtrudePart,
    LathePart,
    ObjectSpec,
    PartSpec,
    PlanePart,
    RoundedBoxPart,
    SpherePart,
)
from generator.spec.room import ROOM_TYPES, OpeningSpec, RoomSpec
from generator.spec.scene import FlatSceneSpec, RenderSpec, RoomSceneSpec, SamplingSpec, SceneSpec, scene_seed

__all__ = [
    "LIGHT_TYPES",
    "MATERIAL_KINDS",
    "PART_SHAPES",
    "ROOM_TYPES",
    "TEXTURE_TYPES",
    "AreaLight",
    "BandsTexture",
    "BoxPart",
    "CameraSpec",
    "CheckerTexture",
    "CylinderPart",
    "DielectricMaterial",
    "EmissiveMaterial",
    "ExtrudePart",
    "FlatSceneSpec",
    "GlassMaterial",
    "LathePart",
    "LightSpec",
    "MaterialSpec",
    "MetalMaterial",
    "ObjectSpec",
    "OpeningSpec",
    "PartSpec",
    "PlanePart",
    "PointLight",
    "RenderSpec",
    "RoomSceneSpec",
    "RoomSpec",
    "RoundedBoxPart",
    "SamplingSpec",
    "SceneSpec",
    "SinesTexture",
    "SkySpec",
    "SpecError",
    "SpherePart",
    "SunLight",
    "SurfaceSpec",
    "TextureSpec",
    "WorldSpec",
    "scene_seed",
]
