"""The room shell of a room spec: interior size, wall thickness, type, and the openings in its walls."""

from __future__ import annotations

from dataclasses import dataclass

from generator.spec.base import Vec3

__all__ = ["ROOM_TYPES", "OpeningSpec", "RoomSpec"]

ROOM_TYPES = ("bedroom", "living_room", "office", "kitchen", "bathroom")


@dataclass(frozen=True)
class OpeningSpec:
    wall: str
    """"x-" | "x+" | "y-" | "y+"."""
    kind: str
    """"door" | "window"."""
    center: tuple[float, float]
    size: tuple[float, float]


@dataclass(frozen=True)
class RoomSpec:
    size: Vec3
    """Interior extents (sx, sy, sz), m."""
    wall_thickness: float
    """Walls, floor and ceiling are boxes this thick, outside the interior."""
    openings: tuple[OpeningSpec, ...]
    type: str = "bedroom"
    """One of ROOM_TYPES (what the furniture recipe was)."""
