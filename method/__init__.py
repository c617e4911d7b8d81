"""Torch reference implementation: geometry, ∇PointFusion, odometry, the BRDF, losses and networks.

The public names of DESIGN.md are importable from here; they load lazily so that ``import method``
stays cheap (house style §1).
"""

from __future__ import annotations

import importlib

_PUBLIC = {
    "RGBDImages": "method.structures.rgbdimages",
    "Pointclouds": "method.structures.pointclouds",
    "PointFusion": "method.fusion.pointfusion",
    "brdf": "method.material.brdf",
    "rendering_loss": "method.material.losses",
    "disentangled_rendering_loss": "method.material.losses",
    "integrated_rendering_loss": "method.material.losses",
    "check_shape": "method._check",
}

__all__ = sorted(_PUBLIC)


def __getattr__(name: str):
    if name in _PUBLIC:
        return getattr(importlib.import_module(_PUBLIC[name]), name)
    raise AttributeError(f"module 'method' has no attribute {name!r}")


def __dir__():
    return __all__
