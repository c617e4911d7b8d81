"""Retries and relaxations: what ``make_scene_spec`` does when sampling a room fails.

Sampling a room can fail in two ways: furnishing it places fewer objects than the definition's minimum
(``rooms.objects[0]``), or no camera path passes the checks of ``camera_path.LIMITS``. Either raises
:class:`SamplingFailure`, and the room is sampled again, whole (shell, furniture, lights and path), by the next
attempt. Attempts run in :data:`STEPS`, :data:`RETRIES` per step, each step relaxing the one before it:

    0. "as defined": the definition as given;
    1. "fewest objects": the object count is the definition's minimum (more floor left to walk, fewer
       crowded placements);
    2. "larger room, whole recipe": the floor area range of the room type scaled by ``ROOMY_AREA``, every piece
       of the type's recipe tried (the optional pieces are the tops small items stand on: a bathroom without its
       nightstand has none) and ``ROOMY_MISSES`` failed draws of small items allowed instead of 40;
    3. "slower walk, one object in view": the walking speed U[0.15, 0.3] m/s instead of U[0.25, 0.5] (a shorter
       path for the same frames), and every stored frame needs 1 furniture object in view instead of 3.

Attempt ``a`` (counted over all steps from 0) uses step ``a // RETRIES`` and a generator seeded by
``sub_seed(seed, a)``; attempt 0 is seeded by the scene's seed itself, so a room that samples at its first
attempt is the room the scene seed always gave. A room from a later attempt records the attempt in its spec
(``RoomSceneSpec.sampling``, in scene.json). Everything is derived from the scene's seed: the same definition
gives the same rooms, byte for byte.

What no step can meet is refused when the definition is loaded (``generator.definition``: the object minimum
and the path length); tests/generator/sampling/test_sampling_sweep.py plans tiny and default for seeds 0-199, every room
of full and scan, and definitions at the limits.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

from generator.spec import SpecError

__all__ = ["RETRIES", "ROOMY_AREA", "ROOMY_MISSES", "STEPS", "Relaxation", "SamplingFailure", "sub_seed"]


class SamplingFailure(SpecError):
    """One attempt at sampling a room failed (too few objects placed, or no camera path); the next one runs."""


@dataclass(frozen=True)
class Relaxation:
    """The settings of one relaxation step (the defaults are the unrelaxed sampler's)."""

    name: str
    fewest_objects: bool = False
    """The object count is the definition's minimum instead of U{min..max}."""
    area_scale: float = 1.0
    """Factor on both ends of the room type's floor area range (``room.AREA``)."""
    whole_recipe: bool = False
    """Every piece of the room type's recipe (``room.RECIPES``) is tried, not each with its probability (the
    optional pieces are the supports small items stand on)."""
    extra_misses: int = 40
    """Failed draws of extras (small items, pictures, plants) allowed before furnishing stops."""
    walk_speed: tuple[float, float] = (0.25, 0.5)
    """Range (m/s) of the walking speed on the straight."""
    min_objects: int = 3
    """Furniture objects every stored frame must see (``camera_path.PathLimits.min_objects``)."""


RETRIES = 6
"""Attempts per relaxation step."""
ROOMY_AREA = 1.4
"""Factor on the floor area range in the "larger room" step."""
ROOMY_MISSES = 160
"""Failed draws of extras allowed in the "larger room" step."""
STEPS = (
    Relaxation("as defined"),
    Relaxation("fewest objects", fewest_objects=True),
    Relaxation(
        "larger room, whole recipe",
        fewest_objects=True,
        area_scale=ROOMY_AREA,
        whole_recipe=True,
        extra_misses=ROOMY_MISSES,
    ),
    Relaxation(
        "slower walk, one object in view",
        fewest_objects=True,
        area_scale=ROOMY_AREA,
        whole_recipe=True,
        extra_misses=ROOMY_MISSES,
        walk_speed=(0.15, 0.3),
        min_objects=1,
    ),
)
"""The relaxation steps, in the order they are tried (module docstring)."""


def sub_seed(seed: int, attempt: int) -> int:
    """Seed of attempt ``attempt`` of a scene whose seed is ``seed``: the seed itself for attempt 0, else the first
    8 bytes of sha256("{seed}/attempt/{attempt}") >> 1 (63 bits, as ``generator.spec.scene_seed``).

    Example:
        >>> sub_seed(7, 0)
        7
        >>> sub_seed(7, 1) == sub_seed(7, 1) != sub_seed(7, 2)
        True
    """
    if attempt == 0:
        return seed
    digest = hashlib.sha256(f"{seed}/attempt/{attempt}".encode()).digest()
    return int.from_bytes(digest[:8], "big") >> 1
