"""Seeded procedural indoor scenes and flat swatches, rendered by Blender (bpy) with exact material passes.

The scene model and its validation are ``generator.spec`` (read through the one typed decoder,
``generator.decode``, which also reads dataset definitions, ``generator.definition``); ``generator.sampling``
samples specs (``make_scene_spec``); ``generator.spec.passes`` plans the passes. All of these are pure Python.
Only ``generator.render.blender`` imports bpy (behind the renderer interface ``generator.render``), and only in a
worker process: ``generator.pipeline.worker.render_scene`` is the render entry point, run once per scene by
``python -m generator.pipeline.worker SCENE_DIR`` (bpy's state leaks from scene to scene).
"""

from generator.definition import DatasetDefinition, DefinitionError, load_definition, scene_ids
from generator.sampling import make_scene_spec
from generator.spec import SceneSpec

__version__ = "0.1.0"
__all__ = ["DatasetDefinition", "DefinitionError", "SceneSpec", "load_definition", "make_scene_spec", "scene_ids"]
