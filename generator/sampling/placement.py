"""Placing objects in a room: the builder that accumulates objects and materials, floor and top placement.

Objects rest on their support (bottom z = the support's top z, footprint inside the top) and their world
AABBs (inflated by ``GAP``) do not intersect; keep-out boxes (the space in front of a door) stay free.
Support surfaces (``RoomBuilder.tops``) are table tops and shelf boards.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from generator.materials import _r, sample_material
from generator.sampling.geometry import GAP, object_aabb, overlap, pose_matrix, rot_z
from generator.sampling.shell import WALLS, wall_frame
from generator.spec import MaterialSpec, ObjectSpec, PartSpec

__all__ = ["RoomBuilder", "add_panel", "fit_checker", "parts_at", "place_floor", "place_on_top"]


class RoomBuilder:
    """Accumulates objects and materials of one room; tracks AABBs for placement."""

    def __init__(self, rng: np.random.Generator, size):
        self.rng = rng
        self.size = np.asarray(size, dtype=np.float64)
        self.objects: list[ObjectSpec] = []
        self.materials: dict[str, MaterialSpec] = {}
        self.keepout: list[tuple[np.ndarray, np.ndarray]] = []
        self.tops: list[dict] = []  # support surfaces: {"instance", "lo", "hi" (x-y), "z", "clear" (height)}

    @property
    def next_instance(self) -> int:
        return len(self.objects) + 1

    def add(self, category, parts, material, support, key=None) -> ObjectSpec:
        inst = self.next_instance
        key = key or f"m{inst:02d}_{category}"
        if key not in self.materials:
            self.materials[key] = fit_checker(self.rng, material, parts)
        obj = ObjectSpec(
            instance=inst,
            name=f"{category}_{inst:02d}",
            category=category,
            material=key,
            support=support,
            parts=tuple(parts),
        )
        self.objects.append(obj)
        return obj

    def content(self) -> list[ObjectSpec]:
        return [o for o in self.objects if o.category not in ("floor", "ceiling", "wall", "pane")]

    def free(self, box, ignore=()) -> bool:
        lo, hi = box
        inner_lo = np.array([-self.size[0] / 2 + GAP, -self.size[1] / 2 + GAP, 0.0])  # objects touch the floor
        inner_hi = self.size - np.array([self.size[0] / 2, self.size[1] / 2, 0.0]) - GAP
        if np.any(lo < inner_lo - 1e-9) or np.any(hi > inner_hi + 1e-9):
            return False
        if any(overlap(box, k) for k in self.keepout):
            return False
        return not any(overlap(box, object_aabb(o), GAP) for o in self.content() if o.instance not in ignore)


def parts_at(local_parts, R, t) -> list[PartSpec]:
    """local_parts: (shape, centre_obj (3,), dims) in the object frame -> world parts for T_world_obj = (R, t)."""
    out = []
    for shape, c, dims in local_parts:
        out.append(
            PartSpec(shape=shape, T_world_part=pose_matrix(R, R @ np.asarray(c) + t), dims=tuple(_r(d) for d in dims))
        )
    return out


def footprint(dims, yaw):
    """Half extents (2,) in x, y of a (w, d, h) footprint turned by ``yaw`` about z."""
    c, s = abs(math.cos(yaw)), abs(math.sin(yaw))
    return np.array([c * dims[0] + s * dims[1], s * dims[0] + c * dims[1]]) / 2


def place_floor(b: RoomBuilder, rng, local, dims, yaw_mode, tries=200):
    """Try to place an object on the floor; yaw_mode "any" | "axis" | "wall". Returns (R, t) or None."""
    sx, sy, _ = b.size
    for _ in range(tries):
        if yaw_mode == "wall":
            wall = WALLS[int(rng.integers(4))]
            origin, u_axis, n_in, length = wall_frame(wall, b.size)
            yaw = math.atan2(n_in[1], n_in[0]) - math.pi / 2  # local +y (front) along the inward normal
            half = footprint(dims, yaw)
            depth = dims[1] / 2 + GAP * 2
            u = rng.uniform(-1, 1) * max(length / 2 - dims[0] / 2 - 2 * GAP, 0.0)
            t = origin + u_axis * u + n_in * depth
        else:
            yaw = rng.uniform(0, 2 * math.pi) if yaw_mode == "any" else (math.pi / 2) * int(rng.integers(2))
            half = footprint(dims, yaw)
            t = np.array(
                [
                    rng.uniform(-sx / 2 + half[0], sx / 2 - half[0]) if sx / 2 > half[0] else 0.0,
                    rng.uniform(-sy / 2 + half[1], sy / 2 - half[1]) if sy / 2 > half[1] else 0.0,
                    0.0,
                ]
            )
        t[2] = 0.0
        R = rot_z(yaw)
        box = (np.array([t[0] - half[0], t[1] - half[1], 0.0]), np.array([t[0] + half[0], t[1] + half[1], dims[2]]))
        if b.free(box):
            return R, t
    return None


def place_on_top(b: RoomBuilder, rng, dims, tries=100):
    """Place a small item on a support top; returns (R, t, support instance) or None."""
    if not b.tops:
        return None
    for _ in range(tries):
        top = b.tops[int(rng.integers(len(b.tops)))]
        yaw = rng.uniform(0, 2 * math.pi)
        half = footprint(dims, yaw)
        lo, hi = top["lo"] + half + 0.02, top["hi"] - half - 0.02
        if np.any(lo > hi) or dims[2] > top["clear"]:
            continue
        xy = rng.uniform(lo, hi)
        t = np.array([xy[0], xy[1], top["z"]])
        box = (
            np.array([xy[0] - half[0], xy[1] - half[1], top["z"]]),
            np.array([xy[0] + half[0], xy[1] + half[1], top["z"] + dims[2]]),
        )
        if b.free(box, ignore=(top["instance"],)):
            return rot_z(yaw), t, top["instance"]
    return None


def add_panel(b: RoomBuilder, rng) -> bool:
    """Add an emissive panel (0.4-1 m square-ish, 2 cm thick) touching the ceiling, clear of other objects."""
    sx, sy, sz = b.size
    for _ in range(50):
        w, d = rng.uniform(0.4, 1.0, size=2)
        c = np.array(
            [
                rng.uniform(-sx / 2 + w / 2 + 0.2, sx / 2 - w / 2 - 0.2),
                rng.uniform(-sy / 2 + d / 2 + 0.2, sy / 2 - d / 2 - 0.2),
                sz - 0.01,
            ]
        )
        box = (c - [w / 2, d / 2, 0.01], c + [w / 2, d / 2, 0.01 - 2 * GAP])  # touches the ceiling
        if b.free(box):
            b.add(
                "panel",
                [PartSpec("box", pose_matrix(np.eye(3), c), (_r(w), _r(d), 0.02))],
                sample_material(rng, "emissive"),
                2,
            )
            return True
    return False


def fit_checker(rng, material, parts):
    """Resample a checker's phases until no planar face of the parts lies within 0.05 cells of a cell
    boundary (numpy and Blender would pick different cells there); objects with > 2 parts get no checker."""
    tex = material.texture
    if tex is None or tex.type != "checker":
        return material
    if len(parts) > 2:
        return dataclasses.replace(material, texture=None)
    faces = [[], [], []]
    for p in parts:
        if p.shape == "box":
            for a in range(3):
                faces[a] += [p.dims[a] / 2, -p.dims[a] / 2]
        elif p.shape == "cylinder":
            faces[2] += [p.dims[1] / 2, -p.dims[1] / 2]
        elif p.shape == "plane":
            faces[2] += [0.0]
    for _ in range(100):
        phases = rng.uniform(0.1, 0.9, size=3)
        ok = all(0.05 <= (tex.scale * c + phases[a]) % 1.0 <= 0.95 for a in range(3) for c in faces[a])
        if ok:
            return dataclasses.replace(material, texture=dataclasses.replace(tex, phases=tuple(_r(x) for x in phases)))
    return dataclasses.replace(material, texture=None)
