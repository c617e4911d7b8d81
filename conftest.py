"""Root conftest: the docstring examples of the packages run as tests (``pytest --doctest-modules``).

``torch`` and ``np`` are in every example's namespace (kornia's conftest does the same), so an example
shows the call, not its imports.

Where Blender's ``bpy`` cannot be imported, the modules of ``generator/render/blender/`` that import it are not
collected (``--doctest-modules`` imports every module; those fail without bpy): the package ``__init__`` and
``channels`` (pure conversions) still are. bpy is imported only when one of them is about to be collected.
"""

import functools
from pathlib import Path

import numpy as np
import pytest
import torch

_BLENDER = Path(__file__).resolve().parent / "generator" / "render" / "blender"
_WITHOUT_BPY = ("__init__.py", "channels.py")
"""The modules of generator/render/blender/ that import without bpy."""


@functools.cache
def _bpy_importable() -> bool:
    try:
        import bpy  # noqa: F401
    except ImportError:
        return False
    return True


def pytest_ignore_collect(collection_path: Path, config):
    """Skip the bpy-only modules of generator/render/blender/ where bpy cannot be imported (None: pytest decides)."""
    path = collection_path.resolve()
    if path.parent == _BLENDER and path.suffix == ".py" and path.name not in _WITHOUT_BPY:
        return True if not _bpy_importable() else None
    return None


@pytest.fixture(autouse=True)
def _doctest_namespace(doctest_namespace):
    doctest_namespace["torch"] = torch
    doctest_namespace["np"] = np
