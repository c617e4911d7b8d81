"""Samplers of room and flat scenes: room shell, object placement, lights, camera path (pure numpy).

Every function takes the one ``rng: np.random.Generator`` of the scene (spec.make_scene_spec); nothing else is
random. Sampled floats are rounded to 1e-9 (materials._r) so the JSON is byte-stable.

Room layout (metres, world z up, interior x in [-sx/2, sx/2], y in [-sy/2, sy/2], z in [0, sz]):
    * size: floor area U[10, 16] + 2 n_objects m^2, aspect U[1, 1.6] (long side along x or y), height U[2.5, 3.2];
    * shell objects, instances 1..6: floor, ceiling, walls x-, x+, y-, y+ (boxes ``wall_thickness`` thick,
      outside the interior; a wall with an opening is made of up to four boxes around it);
    * openings: a door (p 0.6; 0.8-1.0 x 1.9-2.1 m) and a window (p 0.5; 0.8-1.8 x 0.8-1.3 m, sill
      0.8-1.0 m) on different walls;
    * furniture and items (n in the definition's [min, max]): one or two supports when n >= 3 (tables, shelves; tables
      free-standing with yaw 0 or 90 deg, shelves against a wall), floor objects (cabinets, boxes, cylinders,
      spheres; boxes/cylinders with any yaw) and small items on support tops or the floor. Objects rest on their
      support (bottom z = the support's top z, footprint inside the top) and their world AABBs (inflated by
      5 mm) do not intersect; the space in front of a door (1 m deep) stays free. Support surfaces are table tops
      and every shelf board (items inside a compartment fit under the board above, 2 cm clearance);
    * glass and emitters follow the scene index so every dataset of >= 2 rooms has scenes with and without
      them (pass planning is exercised): index % 4 = 0: glass + emitter, 1: neither, 2: glass only,
      3: emitter only. Glass: a window pane if there is a window, else a glass item; emitter: an emissive
      ceiling panel or an emissive lamp item;
    * lights (never visible to camera rays): 1-2 ceiling area lights, a point light (p 0.5), and a sun through
      the window (p 0.7 when there is one); the world background is a dim grey, or sky blue with a window.
Camera path (``frames`` poses): positions on an elliptical arc (after 100 failed tries, every other try sweeps back
and forth along an arc of <= 1.5 m with a (1 - cos) easing, for small rooms) at eye height (1.2-1.6 m, +-5 cm bob)
around a point between the room centre and the content's centroid (axis ratio <= 2), 3-7 cm per frame, second
differences <= 2 cm; the camera looks at a target moving with a smoothstep between
the centres of up to ``2 + frames // 30`` objects. Accepted only if every pose is >= 0.3 m inside the walls,
>= 0.25 m outside every object's AABB, within 55 deg of horizontal, turns <= 8 deg per frame, and the optical
axis hits an object's AABB in >= 60 % of frames (otherwise resampled, then the target motion is reduced).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from generator.materials import _r, _rgb, sample_material, sample_normal
from generator.spec import (
    CameraSpec,
    FlatSceneSpec,
    LightSpec,
    ObjectSpec,
    OpeningSpec,
    PartSpec,
    RenderSpec,
    RoomSceneSpec,
    RoomSpec,
    SpecError,
    WorldSpec,
)

__all__ = ["WALLS", "object_aabb", "part_aabb", "sample_flat_scene", "sample_room_scene"]

WALLS = ("x-", "x+", "y-", "y+")
WALL_THICKNESS = 0.1
GAP = 0.005
"""Clearance (m) between the AABBs of different objects (and between objects and walls)."""
CAMERA_WALL_MARGIN = 0.3
CAMERA_OBJECT_MARGIN = 0.25
MAX_TURN_DEG = 8.0
MAX_PITCH_DEG = 55.0
MIN_AXIS_HIT_FRACTION = 0.6
MAX_ACCEL = 0.02
"""Largest second difference |c[i+1] - 2 c[i] + c[i-1]| of camera positions (m): the path is smooth."""


# ------------------------------------------------------------------------------------------------ geometry
def _mat(R: np.ndarray, t) -> tuple[tuple[float, ...], ...]:
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = t
    return tuple(tuple(_r(v) for v in row) for row in T)


def _rot_z(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def part_aabb(part: PartSpec) -> tuple[np.ndarray, np.ndarray]:
    """World AABB (lo (3,), hi (3,)) of a part (exact for boxes and spheres; cylinders via their bounding box)."""
    T = np.asarray(part.T_world_part)
    if part.shape == "sphere":
        r = part.dims[0]
        return T[:3, 3] - r, T[:3, 3] + r
    if part.shape == "box":
        half = np.asarray(part.dims) / 2
    elif part.shape == "cylinder":
        half = np.array([part.dims[0], part.dims[0], part.dims[1] / 2])
    else:  # plane
        half = np.array([part.dims[0] / 2, part.dims[1] / 2, 0.0])
    ext = np.abs(T[:3, :3]) @ half
    return T[:3, 3] - ext, T[:3, 3] + ext


def object_aabb(obj: ObjectSpec) -> tuple[np.ndarray, np.ndarray]:
    boxes = [part_aabb(p) for p in obj.parts]
    return np.min([b[0] for b in boxes], axis=0), np.max([b[1] for b in boxes], axis=0)


def _overlap(a, b, gap: float = 0.0) -> bool:
    return bool(np.all(a[0] < b[1] + gap) and np.all(b[0] < a[1] + gap))


# ------------------------------------------------------------------------------------------------ shell
def _wall_frame(wall: str, size) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """(centre of the wall's interior face at floor level, u axis, inward normal, wall length) for a wall."""
    sx, sy, _ = size
    if wall == "x-":
        return np.array([-sx / 2, 0, 0]), np.array([0, 1.0, 0]), np.array([1.0, 0, 0]), sy
    if wall == "x+":
        return np.array([sx / 2, 0, 0]), np.array([0, 1.0, 0]), np.array([-1.0, 0, 0]), sy
    if wall == "y-":
        return np.array([0, -sy / 2, 0]), np.array([1.0, 0, 0]), np.array([0, 1.0, 0]), sx
    return np.array([0, sy / 2, 0]), np.array([1.0, 0, 0]), np.array([0, -1.0, 0]), sx


def _wall_parts(wall: str, size, opening: OpeningSpec | None) -> list[PartSpec]:
    """Boxes of one wall (outside the interior), leaving the opening free. The x walls span the room's
    full y extent plus the corners; the y walls span only the interior x extent, so walls never overlap."""
    sz = size[2]
    t = WALL_THICKNESS
    origin, u_axis, n_in, length = _wall_frame(wall, size)
    full = length + (2 * t if wall[0] == "x" else 0.0)
    centre_plane = origin - n_in * t / 2  # wall mid-plane, at floor level

    def box(u0, u1, v0, v1):
        c = centre_plane + u_axis * (u0 + u1) / 2 + np.array([0, 0, (v0 + v1) / 2])
        ext = np.abs(u_axis) * (u1 - u0) + np.abs(n_in) * t + np.array([0, 0, v1 - v0])
        return PartSpec(shape="box", T_world_part=_mat(np.eye(3), c), dims=tuple(_r(e) for e in ext))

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


def _sample_openings(rng, size) -> list[OpeningSpec]:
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


# ------------------------------------------------------------------------------------------------ furniture
class _Builder:
    """Accumulates objects and materials of one room; tracks AABBs for placement."""

    def __init__(self, rng, size):
        self.rng = rng
        self.size = np.asarray(size, dtype=np.float64)
        self.objects: list[ObjectSpec] = []
        self.materials: dict = {}
        self.keepout: list[tuple[np.ndarray, np.ndarray]] = []
        self.tops: list[dict] = []  # support surfaces: {"instance", "lo", "hi" (x-y), "z", "clear" (height)}

    @property
    def next_instance(self) -> int:
        return len(self.objects) + 1

    def add(self, category, parts, material, support, key=None) -> ObjectSpec:
        inst = self.next_instance
        key = key or f"m{inst:02d}_{category}"
        if key not in self.materials:
            self.materials[key] = _fit_checker(self.rng, material, parts)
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
        if any(_overlap(box, k) for k in self.keepout):
            return False
        return not any(_overlap(box, object_aabb(o), GAP) for o in self.content() if o.instance not in ignore)


def _parts_at(local_parts, R, t) -> list[PartSpec]:
    """local_parts: (shape, centre_obj (3,), dims) in the object frame -> world parts for T_world_obj = (R, t)."""
    out = []
    for shape, c, dims in local_parts:
        out.append(PartSpec(shape=shape, T_world_part=_mat(R, R @ np.asarray(c) + t), dims=tuple(_r(d) for d in dims)))
    return out


def _table(rng):
    w, d, h = rng.uniform(0.8, 1.6), rng.uniform(0.6, 1.0), rng.uniform(0.7, 0.8)
    top, leg = 0.04, 0.05
    parts = [("box", (0, 0, h - top / 2), (w, d, top))]
    for sx in (-1, 1):
        for sy in (-1, 1):
            parts.append(("box", (sx * (w / 2 - leg), sy * (d / 2 - leg), (h - top) / 2), (leg, leg, h - top)))
    return parts, (w, d, h), "table"


def _shelf(rng):
    """Shelf unit: local x = width, local -y = its back (against the wall), front towards +y."""
    w, d, h = rng.uniform(0.6, 1.2), rng.uniform(0.3, 0.45), rng.uniform(1.0, 1.9)
    side, board = 0.03, 0.03
    parts = [("box", (-w / 2 + side / 2, 0, h / 2), (side, d, h)), ("box", (w / 2 - side / 2, 0, h / 2), (side, d, h))]
    n_boards = int(rng.integers(2, 5))
    for k in range(n_boards):
        z = board / 2 + k * (h - board) / (n_boards - 1)
        parts.append(("box", (0, 0, z), (w - 2 * side, d, board)))
    return parts, (w, d, h), "shelf"


def _floor_item(rng, kind):
    if kind == "cabinet":
        w, d, h = rng.uniform(0.4, 1.2), rng.uniform(0.4, 0.6), rng.uniform(0.5, 1.0)
        return [("box", (0, 0, h / 2), (w, d, h))], (w, d, h), "cabinet"
    if kind == "box":
        w, d, h = rng.uniform(0.25, 0.6, size=3)
        return [("box", (0, 0, h / 2), (w, d, h))], (w, d, h), "box"
    if kind == "cylinder":
        r, h = rng.uniform(0.12, 0.3), rng.uniform(0.4, 0.9)
        return [("cylinder", (0, 0, h / 2), (r, h))], (2 * r, 2 * r, h), "cylinder"
    r = rng.uniform(0.1, 0.3)
    return [("sphere", (0, 0, r), (r,))], (2 * r, 2 * r, 2 * r), "sphere"


def _small_item(rng, kind):
    if kind == "box":
        w, d, h = rng.uniform(0.08, 0.3, size=3)
        return [("box", (0, 0, h / 2), (w, d, h))], (w, d, h), "box"
    if kind in ("cylinder", "glass"):
        r, h = rng.uniform(0.03, 0.1), rng.uniform(0.08, 0.35)
        return [("cylinder", (0, 0, h / 2), (r, h))], (2 * r, 2 * r, h), kind
    if kind == "lamp":
        r_base, h_stem, r_bulb = rng.uniform(0.05, 0.08), rng.uniform(0.15, 0.3), rng.uniform(0.06, 0.1)
        parts = [("cylinder", (0, 0, h_stem / 2), (r_base, h_stem)), ("sphere", (0, 0, h_stem + r_bulb), (r_bulb,))]
        return parts, (2 * r_bulb, 2 * r_bulb, h_stem + 2 * r_bulb), "lamp"
    r = rng.uniform(0.04, 0.12)
    return [("sphere", (0, 0, r), (r,))], (2 * r, 2 * r, 2 * r), "sphere"


def _footprint(dims, yaw):
    c, s = abs(math.cos(yaw)), abs(math.sin(yaw))
    return np.array([c * dims[0] + s * dims[1], s * dims[0] + c * dims[1]]) / 2


def _place_floor(b: _Builder, rng, local, dims, yaw_mode, tries=200):
    """Try to place an object on the floor; yaw_mode "any" | "axis" | "wall". Returns (R, t) or None."""
    sx, sy, _ = b.size
    for _ in range(tries):
        if yaw_mode == "wall":
            wall = WALLS[int(rng.integers(4))]
            origin, u_axis, n_in, length = _wall_frame(wall, b.size)
            yaw = math.atan2(n_in[1], n_in[0]) - math.pi / 2  # local +y (front) along the inward normal
            half = _footprint(dims, yaw)
            depth = dims[1] / 2 + GAP * 2
            u = rng.uniform(-1, 1) * max(length / 2 - dims[0] / 2 - 2 * GAP, 0.0)
            t = origin + u_axis * u + n_in * depth
        else:
            yaw = rng.uniform(0, 2 * math.pi) if yaw_mode == "any" else (math.pi / 2) * int(rng.integers(2))
            half = _footprint(dims, yaw)
            t = np.array(
                [
                    rng.uniform(-sx / 2 + half[0], sx / 2 - half[0]) if sx / 2 > half[0] else 0.0,
                    rng.uniform(-sy / 2 + half[1], sy / 2 - half[1]) if sy / 2 > half[1] else 0.0,
                    0.0,
                ]
            )
        t[2] = 0.0
        R = _rot_z(yaw)
        box = (np.array([t[0] - half[0], t[1] - half[1], 0.0]), np.array([t[0] + half[0], t[1] + half[1], dims[2]]))
        if b.free(box):
            return R, t
    return None


def _place_on_top(b: _Builder, rng, dims, tries=100):
    """Place a small item on a support top; returns (R, t, support instance) or None."""
    if not b.tops:
        return None
    for _ in range(tries):
        top = b.tops[int(rng.integers(len(b.tops)))]
        yaw = rng.uniform(0, 2 * math.pi)
        half = _footprint(dims, yaw)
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
            return _rot_z(yaw), t, top["instance"]
    return None


def _fit_checker(rng, material, parts):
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


# ------------------------------------------------------------------------------------------------ room scene
def sample_room_scene(defn, index: int, seed: int, rng: np.random.Generator) -> RoomSceneSpec:
    """Sample room scene ``index`` (see the module docstring for the layout rules)."""
    settings = defn.rooms
    n_min, n_max = settings.objects
    n_obj = int(rng.integers(n_min, n_max + 1))
    want_glass = index % 4 in (0, 2)
    want_emitter = index % 4 in (0, 3)
    area, aspect = rng.uniform(10.0, 16.0) + 2.0 * n_obj, rng.uniform(1.0, 1.6)
    sx = math.sqrt(area * aspect)
    size = np.array([sx, area / sx, rng.uniform(2.5, 3.2)])
    if rng.uniform() < 0.5:
        size[:2] = size[1::-1]
    size = np.array([_r(s) for s in size])
    openings = _sample_openings(rng, size)
    window = next((o for o in openings if o.kind == "window"), None)
    b = _Builder(rng, size)

    # shell: floor, ceiling, walls
    sx, sy, sz = size
    t = WALL_THICKNESS
    floor_mat = sample_material(rng, "dielectric", textured=rng.uniform() < 0.6)
    b.add(
        "floor", [PartSpec("box", _mat(np.eye(3), (0, 0, -t / 2)), (_r(sx + 2 * t), _r(sy + 2 * t), t))], floor_mat, 0
    )
    ceil_mat = sample_material(rng, "dielectric", textured=False)
    b.add(
        "ceiling",
        [PartSpec("box", _mat(np.eye(3), (0, 0, sz + t / 2)), (_r(sx + 2 * t), _r(sy + 2 * t), t))],
        ceil_mat,
        0,
    )
    wall_parts = {w: _wall_parts(w, size, next((o for o in openings if o.wall == w), None)) for w in WALLS}
    wall_mat = _fit_checker(rng, sample_material(rng, "dielectric"), [p for ps in wall_parts.values() for p in ps])
    for wall in WALLS:
        b.add("wall", wall_parts[wall], wall_mat, 0, key="walls")
    floor_inst = 1
    for o in openings:
        if o.kind == "door":  # keep 1 m in front of the door free
            origin, u_axis, n_in, _ = _wall_frame(o.wall, size)
            c = origin + u_axis * o.center[0] + n_in * 0.5
            half = np.abs(u_axis) * (o.size[0] / 2 + 0.1) + np.abs(n_in) * 0.5
            b.keepout.append((np.array([*(c - half)[:2], 0.0]), np.array([*(c + half)[:2], sz])))

    # glass pane in the window
    glass_done = False
    if want_glass and window is not None:
        origin, u_axis, n_in, _ = _wall_frame(window.wall, size)
        c = origin - n_in * t / 2 + u_axis * window.center[0] + np.array([0, 0, window.center[1]])
        ext = np.abs(u_axis) * window.size[0] + np.abs(n_in) * 0.01 + np.array([0, 0, window.size[1]])
        b.add(
            "pane", [PartSpec("box", _mat(np.eye(3), c), tuple(_r(e) for e in ext))], sample_material(rng, "glass"), 0
        )
        glass_done = True

    # emissive ceiling panel (an emitter; not counted among the objects)
    emitter_done = want_emitter and rng.uniform() < 0.6 and _add_panel(b, rng)

    # supports
    n_sup = int(rng.integers(1, min(2, n_obj // 3) + 1)) if n_obj >= 3 else 0
    placed = 0
    for _ in range(n_sup):
        local, dims, cat = _table(rng) if rng.uniform() < 0.55 else _shelf(rng)
        pose = _place_floor(b, rng, local, dims, "axis" if cat == "table" else "wall")
        if pose is None:
            continue
        R, tt = pose
        kind = "metal" if rng.uniform() < 0.2 else "dielectric"
        obj = b.add(cat, _parts_at(local, R, tt), sample_material(rng, kind), floor_inst)
        # support surfaces: the table top; every shelf board (the compartments up to the next board, the top board)
        surfaces = obj.parts[:1] if cat == "table" else obj.parts[2:]
        boxes = sorted((part_aabb(p) for p in surfaces), key=lambda bx: bx[1][2])
        for k, (lo, hi) in enumerate(boxes):
            above = boxes[k + 1][0][2] if k + 1 < len(boxes) else None
            clear = (above - hi[2] - 0.02) if above is not None else min(0.5, sz - hi[2] - 0.3)
            if clear > 0.05:
                b.tops.append(
                    {
                        "instance": obj.instance,
                        "lo": lo[:2].copy(),
                        "hi": hi[:2].copy(),
                        "z": float(hi[2]),
                        "clear": float(clear),
                    }
                )
        placed += 1

    # remaining objects: small items on tops or floor objects; lamp / glass items when still needed
    specials = []
    if want_glass and not glass_done:
        specials.append("glass")
    if want_emitter and not emitter_done:
        specials.append("lamp")
    attempts = 0
    while placed < n_obj and attempts < 10 * n_max:
        attempts += 1
        special = specials[0] if specials else None
        on_top = special is not None or (b.tops and rng.uniform() < 0.6)
        if on_top and (b.tops or special):
            kind = special or ("box", "cylinder", "sphere")[int(rng.integers(3))]
            local, dims, cat = _small_item(rng, kind)
            pose = _place_on_top(b, rng, dims)
            if pose is None:  # no room on a top: specials go on the floor
                fp = _place_floor(b, rng, local, dims, "any")
                pose = None if fp is None else (*fp, floor_inst)
        else:
            kind = ("cabinet", "box", "cylinder", "sphere")[int(rng.choice(4, p=[0.25, 0.3, 0.25, 0.2]))]
            local, dims, cat = _floor_item(rng, kind)
            fp = _place_floor(b, rng, local, dims, "axis" if kind == "cabinet" else "any")
            pose = None if fp is None else (*fp, floor_inst)
        if pose is None:
            continue
        R, tt, support = pose
        if cat == "glass":
            mat = sample_material(rng, "glass")
        elif cat == "lamp":
            mat = sample_material(rng, "emissive")
        else:
            mat = sample_material(rng, "metal" if rng.uniform() < 0.25 else "dielectric")
        b.add(cat, _parts_at(local, R, tt), mat, support)
        if special:
            specials.pop(0)
        placed += 1
    if specials == ["lamp"] and _add_panel(b, rng):  # no slot left for a lamp: a ceiling panel emits instead
        specials = []
    if placed < n_min or specials:
        raise SpecError(f"room_{index:04d}: could only place {placed} of {n_obj} objects (specials left: {specials})")

    lights, world = _sample_lights(rng, b, window)
    camera = _sample_camera(rng, b, settings.frames, index)
    render = _render_spec(defn.render, seed, defn.render.width, defn.render.height)
    spec = RoomSceneSpec(
        family="room",
        scene_id=f"room_{index:04d}",
        seed=seed,
        render=render,
        passes=(),
        implied={},
        room=RoomSpec(size=tuple(float(s) for s in size), wall_thickness=WALL_THICKNESS, openings=tuple(openings)),
        objects=tuple(b.objects),
        materials=dict(sorted(b.materials.items())),
        lights=tuple(lights),
        world=world,
        camera=camera,
    )
    return _with_passes(spec)


def _add_panel(b: _Builder, rng) -> bool:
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
                [PartSpec("box", _mat(np.eye(3), c), (_r(w), _r(d), 0.02))],
                sample_material(rng, "emissive"),
                2,
            )
            return True
    return False


def _with_passes(spec):
    from generator.passes import plan_passes

    plan = plan_passes(spec)
    return dataclasses.replace(spec, passes=tuple(plan.passes), implied=plan.implied)


def _render_spec(r, seed, width, height) -> RenderSpec:
    return RenderSpec(
        width=width,
        height=height,
        samples=r.samples,
        denoise=r.denoise,
        max_bounces=r.max_bounces,
        label_samples=r.label_samples,
        cycles_seed=seed % (2**31 - 1),
    )


def _look_rotation(forward: np.ndarray) -> np.ndarray:
    """OpenCV camera-to-world rotation: columns x right, y down, z forward (world z up, no roll)."""
    f = forward / np.linalg.norm(forward)
    right = np.cross(f, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    down = np.cross(f, right)
    return np.stack([right, down, f], axis=1)


def _sample_lights(rng, b: _Builder, window):
    sx, sy, sz = b.size
    lights = []
    for _ in range(int(rng.integers(1, 3))):
        pos = (rng.uniform(-sx / 3, sx / 3), rng.uniform(-sy / 3, sy / 3), sz - 0.05)
        lights.append(
            LightSpec(
                type="area",
                T_world_light=_mat(np.eye(3), pos),
                size=_r(rng.uniform(0.5, 1.2)),
                power=_r(rng.uniform(50, 170)),  # W; linear rgb median ~0.1-0.9 in rooms
                color=_rgb(1 - rng.uniform(0, 0.15, size=3)),
                visible=False,
            )
        )
    if rng.uniform() < 0.5:
        for _ in range(50):
            pos = np.array(
                [
                    rng.uniform(-sx / 2 + 0.4, sx / 2 - 0.4),
                    rng.uniform(-sy / 2 + 0.4, sy / 2 - 0.4),
                    rng.uniform(1.9, sz - 0.3),
                ]
            )
            if all(not _overlap((pos - 0.2, pos + 0.2), object_aabb(o)) for o in b.content()):
                lights.append(
                    LightSpec(
                        type="point",
                        T_world_light=_mat(np.eye(3), pos),
                        size=_r(rng.uniform(0.03, 0.1)),
                        power=_r(rng.uniform(25, 100)),  # W
                        color=_rgb(1 - rng.uniform(0, 0.2, size=3)),
                        visible=False,
                    )
                )
                break
    if window is not None and rng.uniform() < 0.7:
        _, _, n_in, _ = _wall_frame(window.wall, b.size)
        elev, az = math.radians(rng.uniform(20, 50)), math.radians(rng.uniform(-30, 30))
        horiz = _rot_z(az) @ n_in
        travel = horiz * math.cos(elev) - np.array([0, 0, math.sin(elev)])  # direction the light travels
        z = -travel / np.linalg.norm(travel)  # the sun's local +z points back towards the sun
        x = np.cross([0.0, 0.0, 1.0], z)
        x /= np.linalg.norm(x)
        R = np.stack([x, np.cross(z, x), z], axis=1)
        lights.append(
            LightSpec(
                type="sun",
                T_world_light=_mat(R, (0, 0, sz + 1)),
                size=_r(rng.uniform(0.01, 0.05)),
                power=_r(rng.uniform(1, 2.5)),  # W/m^2 (sun strength)
                color=_rgb([1.0, 0.95, 0.9]),
                visible=False,
            )
        )
        world = WorldSpec(color=_rgb([0.45, 0.6, 1.0]), strength=_r(rng.uniform(0.5, 1.5)))
    else:
        world = WorldSpec(color=_rgb([0.8, 0.8, 0.8]), strength=_r(rng.uniform(0.02, 0.1)))
    return lights, world


# ------------------------------------------------------------------------------------------------ camera
def _ray_hits_box(o, d, lo, hi) -> bool:
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / d
        t0, t1 = (lo - o) * inv, (hi - o) * inv
    tmin = np.nanmax(np.minimum(t0, t1))
    tmax = np.nanmin(np.maximum(t0, t1))
    return bool(tmax >= max(tmin, 0.0))


def _camera_ok(positions, forwards, boxes, size) -> bool:
    sx, sy, sz = size
    if (
        len(positions) >= 3
        and np.linalg.norm(positions[2:] - 2 * positions[1:-1] + positions[:-2], axis=1).max() > MAX_ACCEL
    ):
        return False
    m = CAMERA_WALL_MARGIN
    if np.any(np.abs(positions[:, 0]) > sx / 2 - m) or np.any(np.abs(positions[:, 1]) > sy / 2 - m):
        return False
    if np.any(positions[:, 2] < m) or np.any(positions[:, 2] > sz - m):
        return False
    for lo, hi in boxes:
        inside = np.all((positions > lo - CAMERA_OBJECT_MARGIN) & (positions < hi + CAMERA_OBJECT_MARGIN), axis=1)
        if inside.any():
            return False
    f = forwards / np.linalg.norm(forwards, axis=1, keepdims=True)
    if np.any(np.degrees(np.arcsin(np.abs(f[:, 2]))) > MAX_PITCH_DEG):
        return False
    if len(f) > 1:
        R = np.stack([_look_rotation(v) for v in f])
        cos = np.clip((np.einsum("nij,nij->n", R[1:], R[:-1]) - 1) / 2, -1, 1)  # trace(R_a^T R_b)
        if np.degrees(np.arccos(cos)).max() > MAX_TURN_DEG:
            return False
    hits = [any(_ray_hits_box(p, v, lo, hi) for lo, hi in boxes) for p, v in zip(positions, f)]
    return np.mean(hits) >= MIN_AXIS_HIT_FRACTION


def _sample_camera(rng, b: _Builder, frames: int, index: int) -> CameraSpec:
    sx, sy = b.size[0], b.size[1]
    content = b.content()
    targets_all = [object_aabb(o) for o in content if o.category != "panel"]
    boxes = [object_aabb(o) for o in content]
    centres = np.array([(lo + hi) / 2 for lo, hi in targets_all])
    lens = _r(rng.uniform(18.0, 24.0))
    n_anchor = min(len(centres), 2 + frames // 30)
    mean_xy = centres[:, :2].mean(axis=0)
    for attempt in range(400):
        shrink = [1.0, 0.5, 0.25, 0.0][min(attempt // 100, 3)]
        w = rng.uniform(0.2, 0.6)  # pull the path towards the content
        centre = (1 - w) * np.array([rng.uniform(-0.15, 0.15) * sx, rng.uniform(-0.15, 0.15) * sy]) + w * mean_xy
        ax = rng.uniform(0.1, 0.3) * sx
        ay = float(np.clip(rng.uniform(0.1, 0.3) * sy, 0.5 * ax, 2.0 * ax))
        eye = rng.uniform(1.2, 1.6)
        step = rng.uniform(0.03, 0.07) / max((ax + ay) / 2, 0.05)
        theta0 = rng.uniform(0, 2 * math.pi)
        direction = 1 if rng.uniform() < 0.5 else -1
        if attempt >= 100 and attempt % 2:
            # sweep: back and forth along an arc of <= 1.5 m, eased (1 - cos), anywhere in the room; for small
            # rooms where a loop around the content would pass over it
            centre = np.array([rng.uniform(-0.3, 0.3) * sx, rng.uniform(-0.3, 0.3) * sy])
            period = max(frames, 40)
            arc = min(1.5 / max(ax, ay), step * period / math.pi)  # max speed = arc * pi / period = step
            theta = theta0 + direction * arc * (1 - np.cos(2 * math.pi * np.arange(frames) / period)) / 2
        else:
            theta = theta0 + direction * step * np.arange(frames)
        pos = np.stack(
            [
                centre[0] + ax * np.cos(theta),
                centre[1] + ay * np.sin(theta),
                eye + 0.05 * np.sin(2 * math.pi * np.arange(frames) / max(frames, 40)),
            ],
            axis=1,
        )
        order = rng.permutation(len(centres))[:n_anchor]
        anchors = centres[order]
        s = np.linspace(0.0, 1.0, frames) * (len(anchors) - 1) * shrink
        k = np.minimum(np.floor(s).astype(int), len(anchors) - 2) if len(anchors) > 1 else np.zeros(frames, int)
        if len(anchors) > 1:
            u = s - k
            u = u * u * (3 - 2 * u)  # smoothstep
            target = anchors[k] + u[:, None] * (anchors[k + 1] - anchors[k])
        else:
            target = np.repeat(anchors[:1], frames, axis=0)
        forwards = target - pos
        if np.any(np.linalg.norm(forwards[:, :2], axis=1) < 0.8):
            continue
        if _camera_ok(pos, forwards, boxes, b.size):
            poses = tuple(_mat(_look_rotation(f), p) for f, p in zip(forwards, pos))
            return CameraSpec(lens_mm=lens, sensor_width_mm=36.0, T_world_cam=poses)
    raise SpecError(f"room_{index:04d}: no collision-free camera path found")


# ------------------------------------------------------------------------------------------------ flat scene
def _fit_swatch_checker(rng, material, res: int, size_m: float):
    """Resample a checker's x/y phases until every pixel centre is >= 1e-3 cells from a cell boundary, so a
    float32 evaluation (Blender) picks the same cell as numpy at every pixel centre."""
    tex = material.texture
    if tex is None or tex.type != "checker":
        return material
    c = (np.arange(res) + 0.5) / res * size_m - size_m / 2  # pixel-centre coordinates along x and y
    for _ in range(1000):
        phases = rng.uniform(0.1, 0.9, size=3)
        frac = [np.mod(tex.scale * c + phases[a], 1.0) for a in range(2)]
        if all(np.all((f >= 1e-3) & (f <= 1 - 1e-3)) for f in frac):
            return dataclasses.replace(material, texture=dataclasses.replace(tex, phases=tuple(_r(x) for x in phases)))
    return dataclasses.replace(material, texture=None)


def sample_flat_scene(defn, index: int, seed: int, rng: np.random.Generator) -> FlatSceneSpec:
    """Flat swatch: size U[0.2, 1] m, dielectric (p 0.7) or metal, textured with p 0.8, normal from sample_normal."""
    res = defn.flat.resolution
    size_m = _r(rng.uniform(0.2, 1.0))
    kind = "dielectric" if rng.uniform() < 0.7 else "metal"
    material = _fit_swatch_checker(rng, sample_material(rng, kind, textured=rng.uniform() < 0.8), res, size_m)
    normal = sample_normal(rng, size_m)
    spec = FlatSceneSpec(
        family="flat",
        scene_id=f"flat_{index:04d}",
        seed=seed,
        render=_render_spec(defn.render, seed, res, res),
        passes=(),
        implied={},
        resolution=res,
        size_m=size_m,
        material=material,
        normal=normal,
    )
    return _with_passes(spec)
