"""The scene as data: frozen, JSON-serialisable specs and the conventions they are written in (pure Python, no bpy).

- :mod:`generator.spec.scene` — :class:`SceneSpec` (rooms and flat swatches) and every part of it, ``scene.json``;
- :mod:`generator.spec.camera` — the OpenCV camera conventions, intrinsics from lens and sensor;
- :mod:`generator.spec.shapes` — the part shapes: parameters, exact bounding boxes, signed distances;
- :mod:`generator.spec.passes` — pass planning: which passes a scene renders, the value implied where one is left out.

A spec is made by :mod:`generator.sampling`, rendered by :mod:`generator.render`, written by
:mod:`generator.pipeline`.
"""

from generator.spec.scene import (
    LIGHT_TYPES,
    PART_SHAPES,
    ROOM_TYPES,
    TEXTURE_TYPES,
    CameraSpec,
    FlatSceneSpec,
    LightSpec,
    MaterialSpec,
    ObjectSpec,
    OpeningSpec,
    PartSpec,
    RenderSpec,
    RoomSceneSpec,
    RoomSpec,
    SamplingSpec,
    SceneSpec,
    SkySpec,
    SpecError,
    SurfaceSpec,
    TextureSpec,
    WorldSpec,
    scene_seed,
)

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
