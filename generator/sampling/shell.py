"""The room shell: wall frames, wall boxes around an opening, and the sampled door and window.

Walls, floor and ceiling are boxes ``WALL_THICKNESS`` thick outside the interior (x in [-sx/2, sx/2],
y in [-sy/2, sy/2], z in [0, sz]). Openings: a door and windows on different walls (``sample_openings``);
``generator.spec`` defines their (u, v) frame. Fixtures built from them: the door (leaf, jambs, architraves,
handle), the windows (frame, sill, glass) and the skirting boards, as furniture Items in world coordinates.
"""

from __future__ import annotations

import numpy as np

from generator.sampling.geometry import pose_matrix
from generator.spec import BoxPart, OpeningSpec, PartSpec
from generator.svbrdf.materials import _r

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
        return BoxPart(T_world_part=pose_matrix(np.eye(3), c), dims=tuple(_r(e) for e in ext))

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


def sample_openings(rng: np.random.Generator, size, *, door: bool, windows: int) -> list[OpeningSpec]:
    """A door (0.8-1.0 x 1.9-2.1 m, when ``door``) and ``windows`` windows (0.8-1.8 x 0.8-1.4 m, sill 0.75-1.0 m)
    on different, randomly chosen walls of a room of interior ``size``; each at least 0.35 m from the corners."""
    walls = list(rng.permutation(WALLS))
    out = []
    if door:
        wall = walls.pop()
        length = size[1] if wall[0] == "x" else size[0]
        w, h = rng.uniform(0.8, 1.0), rng.uniform(1.9, min(2.1, size[2] - 0.3))
        u = rng.uniform(-1, 1) * (length / 2 - w / 2 - 0.35)
        out.append(OpeningSpec(wall=wall, kind="door", center=(_r(u), _r(h / 2)), size=(_r(w), _r(h))))
    for _ in range(min(windows, len(walls))):
        wall = walls.pop()
        length = size[1] if wall[0] == "x" else size[0]
        w, h = rng.uniform(0.8, min(1.8, length - 1.0)), rng.uniform(0.8, 1.4)
        sill = rng.uniform(0.75, 1.0)
        h = min(h, size[2] - 0.3 - sill)
        u = rng.uniform(-1, 1) * (length / 2 - w / 2 - 0.35)
        out.append(OpeningSpec(wall=wall, kind="window", center=(_r(u), _r(sill + h / 2)), size=(_r(w), _r(h))))
    return out


# ------------------------------------------------------------------------------------------------ fixtures
def _wall_T(wall: str, size, u: float, n: float, z: float) -> np.ndarray:
    """T_world_obj of a fixture frame on ``wall``: local x along the wall's u axis, local y along the inward
    normal, z up; origin at (u, offset n from the interior face, height z)."""
    origin, u_axis, n_in, _ = wall_frame(wall, size)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2] = u_axis, n_in, (0.0, 0.0, 1.0)
    if np.linalg.det(T[:3, :3]) < 0:  # keep it a rotation: flip x (the fixtures are symmetric in u)
        T[:3, 0] = -u_axis
    T[:3, 3] = origin + u_axis * u + n_in * n + np.array([0.0, 0.0, z])
    return T


def door_item(rng: np.random.Generator, opening: OpeningSpec, size):
    """A door in its opening: leaf (bevelled, 4 cm, in the wall's mid-plane, 5 mm clear of the jambs), two jambs
    and a head lining the reveal (protruding 2 cm into the room), architraves around it on the room side (6 cm
    wide, 1.5 cm proud), a rose and a lever handle. Returns (Item in world coordinates, identity pose)."""
    from generator.sampling.furniture import Item, box, cyl, rbox

    t = WALL_THICKNESS
    (u, _), (w, h) = opening.center, opening.size
    T = _wall_T(opening.wall, size, u, 0.0, 0.0)
    j = 0.02
    leaf_w, leaf_h = w - 2 * j - 0.01, h - j - 0.01
    parts = [rbox((0, -t / 2, 0.005 + leaf_h / 2), (leaf_w, 0.04, leaf_h), 0.006, "paint")]
    for sx in (-1, 1):
        parts.append(box((sx * (w / 2 - j / 2), -t / 2 + 0.01, h / 2), (j, t + 0.02, h), "wood"))
        parts.append(rbox((sx * (w / 2 + 0.03), 0.0075, (h + 0.06) / 2), (0.06, 0.015, h + 0.06), 0.004, "wood"))
    parts.append(box((0, -t / 2 + 0.01, h - j / 2), (w - 2 * j, t + 0.02, j), "wood"))
    parts.append(rbox((0, 0.0075, h + 0.03), (w, 0.015, 0.06), 0.004, "wood"))
    side = 1 if rng.uniform() < 0.5 else -1
    hx = side * (leaf_w / 2 - 0.07)
    y_face = -t / 2 + 0.02
    parts.append(cyl((hx, y_face + 0.005, 1.0), 0.025, 0.01, "metal", axis="y"))
    parts.append(cyl((hx, y_face + 0.01 + 0.025, 1.0), 0.009, 0.05, "metal", axis="y"))
    parts.append(rbox((hx - side * 0.055, y_face + 0.06 - 0.01, 1.0), (0.13, 0.02, 0.02), 0.008, "metal"))
    return Item("door", [_moved(p, T) for p in parts], "opening"), np.eye(4)


def window_item(rng: np.random.Generator, opening: OpeningSpec, size, glazed: bool):
    """A window in its opening: a frame of 4 bevelled bars (5 cm, 7 cm deep, in the wall's mid-plane), a mullion
    with p 0.5, 8 mm glass panes between the bars when ``glazed`` (else the window stands open: no panes), a sill
    slab on the reveal's bottom protruding 4 cm into the room. Returns (Item in world coordinates, identity)."""
    from generator.sampling.furniture import Item, box, rbox

    t = WALL_THICKNESS
    (u, v), (w, h) = opening.center, opening.size
    z0 = v - h / 2
    T = _wall_T(opening.wall, size, u, 0.0, z0)
    b, dp = 0.05, 0.07
    y = -t / 2
    parts = [rbox((sx * (w / 2 - b / 2), y, h / 2), (b, dp, h), 0.006, "paint") for sx in (-1, 1)]
    parts += [rbox((0, y, sz * (h / 2 - b / 2) + h / 2), (w - 2 * b + 0.004, dp, b), 0.006, "paint") for sz in (-1, 1)]
    mullion = rng.uniform() < 0.5 and w > 0.9
    if mullion:
        parts.append(rbox((0, y, h / 2), (b * 0.8, dp, h - 2 * b + 0.004), 0.005, "paint"))
    parts.append(rbox((0, (y + dp / 2 + 0.04) / 2, 0.01), (w, 0.04 - y - dp / 2, 0.02), 0.004, "paint"))
    if glazed:
        inner_w = w - 2 * b
        spans = [(-inner_w / 2, -b * 0.4), (b * 0.4, inner_w / 2)] if mullion else [(-inner_w / 2, inner_w / 2)]
        for x0, x1 in spans:
            parts.append(box(((x0 + x1) / 2, y, h / 2), (x1 - x0 + 0.01, 0.008, h - 2 * b + 0.01), "glass"))
    return Item("window", [_moved(p, T) for p in parts], "opening"), np.eye(4)


def skirting_item(rng: np.random.Generator, size, openings):
    """Skirting boards along the four walls: an extruded profile (12 mm thick, U[.06, .1] high, a 6 mm chamfer
    on top) per wall segment, stopping 7 cm beside a door opening (its architrave); the y walls' boards butt
    against the x walls' boards. Returns (Item in world coordinates, identity)."""
    from generator.sampling.furniture import Item, LocalPart

    th, hh, c = 0.012, float(rng.uniform(0.06, 0.1)), 0.006
    prof = ((0.0, 0.0), (th, 0.0), (th, hh - c), (th - c, hh), (0.0, hh))
    parts = []
    for wall in WALLS:
        origin, u_axis, n_in, length = wall_frame(wall, size)
        lo, hi = (-length / 2, length / 2) if wall[0] == "x" else (-length / 2 + th, length / 2 - th)
        cuts = [
            (o.center[0] - o.size[0] / 2 - 0.07, o.center[0] + o.size[0] / 2 + 0.07)
            for o in openings
            if o.wall == wall and o.kind == "door"
        ]
        segs = [(lo, hi)]
        for a, b in cuts:
            segs = [s for seg in segs for s in ((seg[0], min(seg[1], a)), (max(seg[0], b), seg[1]))]
        for a, b in segs:
            if b - a < 0.05:
                continue
            R = np.stack([n_in, [0.0, 0.0, 1.0], np.cross(n_in, [0.0, 0.0, 1.0])], axis=1)
            T = np.eye(4)
            T[:3, :3] = R
            T[:3, 3] = origin + u_axis * (a + b) / 2
            parts.append(LocalPart("extrude", T, (float(b - a),), prof, "paint"))
    return Item("skirting", parts, "floor"), np.eye(4)


def _moved(p, T):
    from generator.sampling.furniture import LocalPart

    return LocalPart(p.shape, T @ p.T, p.dims, p.profile, p.role)
