"""The objects of a room (:class:`ObjectSpec`), each made of parts: one frozen dataclass per part shape
(:class:`BoxPart`, :class:`RoundedBoxPart`, :class:`CylinderPart`, :class:`SpherePart`, :class:`PlanePart`,
:class:`LathePart`, :class:`ExtrudePart`; the family :class:`PartSpec`), solids of ``generator.spec.shapes``
placed by ``T_world_part``.

A part's JSON object always has ``shape``, ``T_world_part``, ``dims``, ``profile`` and ``material``
(``generator.spec.kinds``): a shape without a profile writes ``profile: []``, the lathe writes ``dims: []``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from generator.spec.base import Mat4, Validator
from generator.spec.kinds import Kind
from generator.spec.shapes import check_part

__all__ = [
    "PART_SHAPES",
    "BoxPart",
    "CylinderPart",
    "ExtrudePart",
    "LathePart",
    "ObjectSpec",
    "PartSpec",
    "PlanePart",
    "RoundedBoxPart",
    "SpherePart",
]


class PartSpec(Kind, tag_field="shape", fields=("T_world_part", "dims", "profile", "material"), what="part shape"):
    """A part: one solid of generator.spec.shapes (``shape`` is its tag there), placed by ``T_world_part``.

    Every kind has ``T_world_part``, ``dims`` and ``profile`` (a field or a class constant) and ``material``:
    the key into RoomSceneSpec.materials or .surfaces, "" = the material of the object.
    """

    shape: ClassVar[str]
    T_world_part: Mat4
    dims: tuple[float, ...]
    profile: tuple[tuple[float, float], ...]
    material: str

    def validate(self, v: Validator) -> None:
        problem = check_part(self.shape, self.dims, self.profile)
        if problem is not None:
            field, expected = problem.split(": ", 1)
            v.check(field, getattr(self, field), False, expected.removeprefix("expected "))
        v.rigid("T_world_part", self.T_world_part)


@dataclass(frozen=True)
class BoxPart(PartSpec, tag="box"):
    T_world_part: Mat4
    dims: tuple[float, ...]
    """(dx, dy, dz): full extents, centred."""
    material: str = ""
    profile: ClassVar[tuple] = ()


@dataclass(frozen=True)
class RoundedBoxPart(PartSpec, tag="rbox"):
    T_world_part: Mat4
    dims: tuple[float, ...]
    """(dx, dy, dz, r): the box of extents d with every edge and corner rounded to radius r <= min(d) / 2."""
    material: str = ""
    profile: ClassVar[tuple] = ()


@dataclass(frozen=True)
class CylinderPart(PartSpec, tag="cylinder"):
    T_world_part: Mat4
    dims: tuple[float, ...]
    """(radius, height): axis local z, centred."""
    material: str = ""
    profile: ClassVar[tuple] = ()


@dataclass(frozen=True)
class SpherePart(PartSpec, tag="sphere"):
    T_world_part: Mat4
    dims: tuple[float, ...]
    """(radius,): centred."""
    material: str = ""
    profile: ClassVar[tuple] = ()


@dataclass(frozen=True)
class PlanePart(PartSpec, tag="plane"):
    T_world_part: Mat4
    dims: tuple[float, ...]
    """(sx, sy): the rectangle in local z = 0, normal +z."""
    material: str = ""
    profile: ClassVar[tuple] = ()


@dataclass(frozen=True)
class LathePart(PartSpec, tag="lathe"):
    T_world_part: Mat4
    profile: tuple[tuple[float, float], ...]
    """(r, z) vertices of a closed simple polygon (r >= 0, counter-clockwise), rotated about local z."""
    material: str = ""
    dims: ClassVar[tuple] = ()


@dataclass(frozen=True)
class ExtrudePart(PartSpec, tag="extrude"):
    T_world_part: Mat4
    dims: tuple[float, ...]
    """(height,): the profile times z in [-height/2, height/2]."""
    profile: tuple[tuple[float, float], ...]
    """(x, y) vertices of a closed simple polygon, counter-clockwise seen from +z."""
    material: str = ""


PART_SHAPES = PartSpec.REGISTRY
"""Part shape -> its class (generator.spec.shapes: frames, meaning, bounds). A backend builds each."""


@dataclass(frozen=True)
class ObjectSpec:
    instance: int
    """Value of the instance pass (>= 1, unique); 0 is background."""
    name: str
    category: str
    """"floor" | "ceiling" | "wall" for the shell, else a furniture category of generator.sampling.furniture."""
    material: str
    """Key into RoomSceneSpec.materials (constant or closed-form materials: glass, emitters) or
    RoomSceneSpec.surfaces (library materials): the material of parts whose own ``material`` is ""."""
    support: int
    """Instance of the object this one rests on or hangs from (the floor, a table, a shelf, a wall, the ceiling
    (instance 2)); 0 for the room shell."""
    parts: tuple[PartSpec, ...]
