"""Seeded procedural indoor scenes and flat swatches, rendered by Blender (bpy) with exact material passes.

``generator.spec`` and ``generator.definition`` are pure Python; only ``generator.blender_backend``
imports bpy, and only inside a worker process.
"""

__version__ = "0.1.0"
