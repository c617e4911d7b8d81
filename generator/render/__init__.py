"""Rendering a scene spec: the interface (:mod:`generator.render.base`) and its Blender implementation
(:mod:`generator.render.blender`, the only code that imports bpy).

``Renderer.open(spec, device=...)`` builds a scene; its ``beauty(frame)`` and ``labels(frame)`` return
``{channel: (H, W) float32}`` in the dataset's channel names (``dataformat.PASS_CHANNELS``).
``generator.pipeline.worker`` is the process loop around it.
"""

from generator.render.base import Channels, OpenScene, Renderer, frame_seed

__all__ = ["Channels", "OpenScene", "Renderer", "frame_seed"]
