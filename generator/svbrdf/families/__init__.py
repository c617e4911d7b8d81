"""The material families, one module each (library.py lists what a family module defines)."""

from __future__ import annotations

from types import ModuleType

from generator.svbrdf.families import (
    brick,
    brushed_metal,
    concrete,
    cork,
    fabric,
    leather,
    marble,
    plaster,
    plastic,
    rubber,
    terrazzo,
    tiles,
    wood,
    worn_metal,
)

__all__ = ["FAMILIES", "FAMILY_NAMES"]

FAMILIES: dict[str, ModuleType] = {
    m.NAME: m
    for m in (
        tiles,
        wood,
        fabric,
        leather,
        plaster,
        brushed_metal,
        worn_metal,
        marble,
        terrazzo,
        concrete,
        brick,
        plastic,
        cork,
        rubber,
    )
}
"""Family name -> module (NAME, Params, sample, sources, generate)."""

FAMILY_NAMES: tuple[str, ...] = tuple(FAMILIES)
"""Every family, in a fixed order (the flat sampler cycles through it)."""
