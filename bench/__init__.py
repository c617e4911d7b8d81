"""Benchmark harness: metrics, tracks, tables. ``bench.ssim`` is the public SSIM of DESIGN.md."""

from __future__ import annotations

import importlib

_PUBLIC = {"ssim": "bench.metrics.ssim"}
__all__ = sorted(_PUBLIC)


def __getattr__(name: str):
    if name in _PUBLIC:
        return getattr(importlib.import_module(_PUBLIC[name]), name)
    raise AttributeError(f"module 'bench' has no attribute {name!r}")
