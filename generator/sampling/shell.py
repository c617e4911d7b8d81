"""The room shell: wall frames, wall boxes around an opening, and the sampled door and window.

Walls, floor and ceiling are boxes ``WALL_THICKNESS`` thick outside the interior (x in [-sx/2, sx/2],
y in [-sy/2, sy/2], z in [0, sz]). Openings: a door (p 0.6; 0.8-1.0 x 1.9-2.1 m) and a window (p 0.5;
0.8-1.8 x 0.8-1.3 m, sill 0.8-1.0 m) on different walls; ``generator.spec`` defines their (u, v) frame.
"""

from __future__ import annotations

import numpy as np

from generator.materials import _r
from generator.sampling.geometry import pose_matrix
from generator.spec import OpeningSpec, PartSpec

__all__ = ["WALLS", "WALL_THICKNESS", "sample_openings", "wall_frame", "wall_parts"]

WALLS = ("x-", "x+", "y-", "y+")
WALL_THICKNESS = 0.1


def wall_frame(wall: str, size) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """(centre of the wall's interior face at floor level, u axis, inward normal, wall length) for a wall."""
    sx, sy, _ = size
    if wall == "x-":
        return np.array([-sx / 2, 0, 0]), np.array([0, 1.0, 0]), np.array([1.0, 0, 0]), sy
    if wall == "x+":
        return np.array([sx / 2, 0, 0]), np.array([0, 1.0, 0]), np.array([-1.0, 0, 0]), sy
    if wall == "y-":
        return np.array([0, -sy / 2, 0]), np.array([1.0, 0, 0]), np.array([0, 1.0, 0]), sx
    return np.array([0, sy / 2, 0]), np.array([1.0, 0, 0]), np.array([0, -1.0, 0]), sx


def wall_parts(wall: str, size, opening: OpeningSpec | None) -> list[PartSpec]:
    """Boxes of one wall (outside the interior), leaving the opening free. The x walls span the room's
    full y extent plus the corners; the y walls span only the interior x extent, so walls never overlap."""
    sz = size[2]
    t = WALL_THICKNESS
    origin, u_axis, n_in, length = wall_frame(wall, size)
    full = length + (2 * t if wall[0] == "x" else 0.0)
    centre_plane = origin - n_in * t / 2  # wall mid-plane, at floor level

    def box(u0, u1, v0, v1):
        c = centre_plane + u_axis * (u0 + u1) / 2 + np.array([0, 0, (v0 + v1) / 2])
        ext = np.abs(u_axis) * (u1 - u0) + np.abs(n_in) * t + np.array([0, 0, v1 - v0])
        return PartSpec(shape="box", T_world_part=pose_matrix(np.eye(3), c), dims=tuple(_r(e) for e in ext))

    if opening is None:
        return [box(-full / 2, full / 2, 0.0, sz)]
    (u, v), (w, h) = opening.center, opening.size
    ou0, ou1, ov0, ov1 = u - w / 2, u + w / 2, v - h / 2, v + h / 2
    parts = [box(-full / 2, ou0, 0.0, sz), box(ou1, full / 2, 0.0, sz)]
    if ov0 > 1e-9:
        parts.append(box(ou0, ou1, 0.0, ov0))
    if ov1 < sz - 1e-9:
        parts.append(box(ou0, ou1, ov1, sz))
    return parts


def sample_openings(rng: np.random.Generator, size) -> list[OpeningSpec]:
    """A door (p 0.6) and a window (p 0.5) on different, randomly chosen walls of a room of interior ``size``."""
    walls = list(rng.permutation(WALLS))
    out = []
    if rng.uniform() < 0.6:
        wall = walls.pop()
        length = size[1] if wall[0] == "x" else size[0]
        w, h = rng.uniform(0.8, 1.0), rng.uniform(1.9, 2.1)
        u = rng.uniform(-1, 1) * (length / 2 - w / 2 - 0.3)
        out.append(OpeningSpec(wall=wall, kind="door", center=(_r(u), _r(h / 2)), size=(_r(w), _r(h))))
    if rng.uniform() < 0.5:
        wall = walls.pop()
        length = size[1] if wall[0] == "x" else size[0]
        w, h = rng.uniform(0.8, min(1.8, length - 1.0)), rng.uniform(0.8, 1.3)
        sill = rng.uniform(0.8, 1.0)
        h = min(h, size[2] - 0.3 - sill)
        u = rng.uniform(-1, 1) * (length / 2 - w / 2 - 0.3)
        out.append(OpeningSpec(wall=wall, kind="window", center=(_r(u), _r(sill + h / 2)), size=(_r(w), _r(h))))
    return out
