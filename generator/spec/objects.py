"""The objects of a room (:class:`ObjectSpec`), each made of parts (:class:`PartSpec`): solids of
``generator.spec.shapes`` placed by ``T_world_part``."""

from __future__ import annotations

from dataclasses import dataclass

from generator.spec.base import Mat4, Validator
from generator.spec.shapes import SHAPE_DIMS, check_part

__all__ = ["PART_SHAPES", "ObjectSpec", "PartSpec", "validate_part"]

PART_SHAPES = dict(SHAPE_DIMS)
"""Part shapes -> number of ``dims`` (generator.spec.shapes: frames, meaning, bounds). A backend builds each."""


@dataclass(frozen=True)
class PartSpec:
    shape: str
    """A shape of generator.spec.shapes: "box" | "rbox" | "cylinder" | "sphere" | "plane" | "lathe" | "extrude"."""
    T_world_part: Mat4
    dims: tuple[float, ...]
    profile: tuple[tuple[float, float], ...] = ()
    """lathe: (r, z) vertices; extrude: (x, y) vertices (counter-clockwise, closed); () for the other shapes."""
    material: str = ""
    """Key into RoomSceneSpec.materials; "" = the material of the object."""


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


def validate_part(v: Validator, p: str, part: PartSpec) -> None:
    problem = check_part(part.shape, part.dims, part.profile)
    if problem is not None:
        field, expected = problem.split(": ", 1)
        v.check(f"{p}.{field}", getattr(part, field), False, expected.removeprefix("expected "))
    v.rigid(f"{p}.T_world_part", part.T_world_part)
