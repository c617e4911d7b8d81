"""Geometry helpers shared by the samplers: rigid matrices, world AABBs of parts and objects, overlap tests.

Conventions are those of ``generator.spec`` (world z up, metres, ``T_world_part`` maps part points to the
world). Matrix entries are rounded to 1e-9 (``generator.svbrdf.materials._r``) so that the JSON is byte-stable.
"""

from __future__ import annotations

import math

import numpy as np

from generator.spec import ObjectSpec, PartSpec
from generator.spec.base import Mat4
from generator.spec.shapes import world_aabb
from generator.svbrdf.materials import _r

__all__ = ["GAP", "object_aabb", "overlap", "part_aabb", "pose_matrix", "rot_z"]

GAP = 0.005
"""Clearance (m) between the AABBs of different objects (and between objects and walls)."""


def pose_matrix(R: np.ndarray, t) -> Mat4:
    """Row-major 4x4 rigid transform (rotation R (3, 3), translation t (3,)), entries rounded to 1e-9."""
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = t
    return tuple(tuple(_r(v) for v in row) for row in T)


def rot_z(yaw: float) -> np.ndarray:
    """Rotation (3, 3) by ``yaw`` radians about world +z."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def part_aabb(part: PartSpec) -> tuple[np.ndarray, np.ndarray]:
    """Exact world AABB (lo (3,), hi (3,)) of a part, any shape (generator.spec.shapes.world_aabb)."""
    return world_aabb(part.shape, part.dims, part.profile, part.T_world_part)


def object_aabb(obj: ObjectSpec) -> tuple[np.ndarray, np.ndarray]:
    """World AABB (lo (3,), hi (3,)) of the union of an object's parts."""
    boxes = [part_aabb(p) for p in obj.parts]
    return np.min([b[0] for b in boxes], axis=0), np.max([b[1] for b in boxes], axis=0)


def overlap(a, b, gap: float = 0.0) -> bool:
    """Whether AABBs a = (lo, hi) and b intersect once b is inflated by ``gap`` (m) on every side."""
    return bool(np.all(a[0] < b[1] + gap) and np.all(b[0] < a[1] + gap))
