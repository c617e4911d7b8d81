"""The Blender (Cycles) implementation of :class:`generator.render.Renderer`, and the one place bpy is imported.

``from generator.render.blender import bpy, mathutils`` imports Blender's Python module on first use, through
:func:`import_bpy` (a fix-it message when bpy is missing), so that the pure conversions of :mod:`.channels` import
without it. Split by concern:

* :mod:`.scene` — objects (one mesh per part), lights, cameras, the world; ``build_scene`` by the spec's family,
* :mod:`.materials` — the shader node graphs (spec materials, library materials), their AOVs,
* :mod:`.channels` — the Shader AOVs and Cycles passes, Blender's channel names → the dataset's
  (``dataformat.PASS_CHANNELS``), the EXR read-back of a render,
* :mod:`.renderer` — render settings (beauty, labels), the Cycles device, and :class:`BlenderRenderer`
  (``generator.render.blender.renderer``), which the worker asks for frames.

Nothing here is ground truth: the worker exports poses, intrinsics and pass layout from the spec and only takes
*pixels* from Blender.
"""

from __future__ import annotations

from types import ModuleType


def import_bpy() -> tuple[ModuleType, ModuleType]:
    """``(bpy, mathutils)``, or an ImportError that says how to install bpy."""
    try:
        import bpy
        import mathutils  # ships with bpy
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError(
            "generator.render.blender needs Blender's Python module bpy 5.0.1 (built against numpy 1.x). "
            "Install it with `make setup`, or `.venv/bin/pip install bpy==5.0.1 numpy==1.26.4` "
            f"(Python 3.11 only). Original error: {e}"
        ) from e
    return bpy, mathutils


def __getattr__(name: str):
    """``bpy`` and ``mathutils``, imported on first access (PEP 562)."""
    if name in ("bpy", "mathutils"):
        bpy, mathutils = import_bpy()
        globals().update(bpy=bpy, mathutils=mathutils)
        return globals()[name]
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
