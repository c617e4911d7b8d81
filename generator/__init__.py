"""Seeded procedural indoor scenes and flat swatches, rendered by Blender (bpy) with exact material passes.

``generator.definition``, ``generator.spec``, ``generator.materials`` and ``generator.passes`` are pure
Python; only ``generator.blender_backend`` imports bpy, and only inside a worker process.
"""

from generator.definition import DatasetDefinition, DefinitionError, load_definition, scene_ids
from generator.sampling import make_scene_spec
from generator.spec import SceneSpec

__version__ = "0.1.0"
__all__ = ["DatasetDefinition", "DefinitionError", "SceneSpec", "load_definition", "make_scene_spec", "scene_ids"]
