"""Room assembly: the type, the shell, the fixtures, the furniture by recipe, lights and the handheld camera path.

Room layout (metres, world z up, interior x in [-sx/2, sx/2], y in [-sy/2, sy/2], z in [0, sz]):
    * type: ``ROOM_TYPES[index % 5]`` (bedroom, living room, office, kitchen, bathroom), so every 5 consecutive
      rooms hold every type; floor area U[``AREA[type]``] m^2, aspect U[1, 1.5], height U[2.5, 3.0];
    * shell objects, instances 1..6: floor, ceiling, walls x-, x+, y-, y+ (``sampling.shell``; a wall with an
      opening is made of up to four boxes around it); a door (when the room has >= 5 objects) and one window
      (two in living rooms with p 0.4) on different walls;
    * objects (n ~ U{min..max} of the definition, the shell not counted): first the window(s), the type's main
      piece, a lamp when the room is lit, the door, the skirting; then the type's ``RECIPES`` (category, placement
      rule, count, probability) in order, curtains at windows (p 0.6), then ``EXTRAS`` (small items on surfaces,
      pictures, plants; at most ``EXTRA_CAP`` of a category) until n objects stand or nothing more fits
      (``sampling.placement`` states the rules);
    * the schedule (so every dataset of >= 4 rooms exercises pass planning; ``LIGHTING``): index % 4 = 0: day,
      glazed windows, lamps on (glass + emitter); 1: day, open windows (no glass), lamps off (neither); 2: day,
      glazed, lamps off (glass only); 3: night, open windows, lamps on (emitter only). Daylight in 3 of 4 rooms,
      night scenes (lit by lamps and ceiling lights alone) in 1 of 4;
    * materials: the shell (floor, ceiling, walls) takes library materials (``sampling.surfaces``), furniture parts
      materials by role (``sampling.roles.material_for``: library families, constant glass, emissive bulbs);
    * lights: ``sampling.lights``; camera path: ``sampling.camera_path``.
"""

from __future__ import annotations

import math

import numpy as np

from generator.sampling.attempts import STEPS, Relaxation, SamplingFailure
from generator.sampling.camera_path import sample_camera
from generator.sampling.furniture import Item, make_item
from generator.sampling.geometry import pose_matrix
from generator.sampling.lights import sample_lights
from generator.sampling.placement import DOOR_KEEPOUT, WINDOW_KEEPOUT, RoomBuilder
from generator.sampling.scene import render_spec, with_passes
from generator.sampling.shell import (
    WALL_THICKNESS,
    WALLS,
    door_item,
    sample_openings,
    skirting_item,
    wall_frame,
    wall_parts,
    window_item,
)
from generator.sampling.surfaces import sample_surface
from generator.spec import ROOM_TYPES, BoxPart, RoomSceneSpec, RoomSpec
from generator.svbrdf.materials import _r

__all__ = ["AREA", "EXTRAS", "EXTRA_CAP", "LIGHTING", "RECIPES", "sample_room_scene"]

AREA = {
    "bedroom": (12.0, 18.0),
    "living_room": (18.0, 28.0),
    "office": (11.0, 18.0),
    "kitchen": (11.0, 17.0),
    "bathroom": (7.0, 11.0),
}
"""Floor area range (m^2) per room type."""

LIGHTING = {0: ("day", True, True), 1: ("day", False, False), 2: ("day", True, False), 3: ("night", False, True)}
"""index % 4 -> (time, glazed windows, lamps on)."""

# (category, rule, count lo, count hi, probability); rules: "main" / "wall" (against a wall; "main" prefers the
# longest wall), "free", "corner" (free, near a wall corner), "beside:<category>", "facing:<category>",
# "around:<category>" (chairs round a table), "on:<category,...>", "hang" (on a wall), "above:<category>"
# (hung above it), "ceiling".
RECIPES = {
    "bedroom": [
        ("bed", "main", 1, 1, 1.0),
        ("nightstand", "beside:bed", 1, 2, 0.9),
        ("table_lamp", "on:nightstand", 1, 2, 0.8),
        ("wardrobe", "wall", 1, 1, 0.8),
        ("dresser", "wall", 1, 1, 0.6),
        ("desk", "wall", 1, 1, 0.3),
        ("office_chair", "facing:desk", 1, 1, 1.0),
        ("rug", "free", 1, 1, 0.6),
        ("armchair", "corner", 1, 1, 0.3),
        ("bookshelf", "wall", 1, 1, 0.4),
        ("floor_lamp", "corner", 1, 1, 0.3),
        ("plant", "corner", 1, 1, 0.5),
        ("mirror", "hang", 1, 1, 0.4),
    ],
    "living_room": [
        ("sofa", "main", 1, 1, 1.0),
        ("coffee_table", "facing:sofa", 1, 1, 0.9),
        ("side_table", "beside:sofa", 1, 1, 0.6),
        ("table_lamp", "on:side_table", 1, 1, 0.7),
        ("tv_stand", "wall", 1, 1, 0.8),
        ("tv", "on:tv_stand", 1, 1, 1.0),
        ("armchair", "free", 1, 2, 0.8),
        ("bookshelf", "wall", 1, 2, 0.7),
        ("rug", "free", 1, 1, 0.6),
        ("table", "free", 1, 1, 0.4),
        ("chair", "around:table", 2, 4, 1.0),
        ("floor_lamp", "corner", 1, 1, 0.5),
        ("plant", "corner", 1, 2, 0.7),
        ("dresser", "wall", 1, 1, 0.3),
    ],
    "office": [
        ("desk", "main", 1, 1, 1.0),
        ("office_chair", "facing:desk", 1, 1, 1.0),
        ("monitor", "on:desk", 1, 2, 0.9),
        ("laptop", "on:desk", 1, 1, 0.4),
        ("table_lamp", "on:desk", 1, 1, 0.6),
        ("desk", "wall", 1, 1, 0.4),
        ("office_chair", "facing:desk", 1, 1, 0.7),
        ("bookshelf", "wall", 1, 2, 0.9),
        ("dresser", "wall", 1, 1, 0.4),
        ("armchair", "corner", 1, 1, 0.3),
        ("side_table", "beside:armchair", 1, 1, 0.5),
        ("plant", "corner", 1, 2, 0.6),
        ("floor_lamp", "corner", 1, 1, 0.3),
        ("rug", "free", 1, 1, 0.3),
    ],
    "kitchen": [
        ("kitchen_counter", "main", 1, 1, 1.0),
        ("fridge", "beside:kitchen_counter", 1, 1, 0.9),
        ("wall_cabinet", "above:kitchen_counter", 1, 2, 0.9),
        ("table", "free", 1, 1, 0.9),
        ("chair", "around:table", 2, 4, 0.8),
        ("stool", "free", 1, 2, 0.3),
        ("kitchen_counter", "wall", 1, 1, 0.3),
        ("dresser", "wall", 1, 1, 0.3),
        ("plant", "corner", 1, 1, 0.4),
        ("rug", "free", 1, 1, 0.2),
    ],
    "bathroom": [
        ("bathtub", "main", 1, 1, 1.0),
        ("vanity", "wall", 1, 1, 1.0),
        ("mirror", "above:vanity", 1, 1, 0.9),
        ("toilet", "wall", 1, 1, 0.9),
        ("nightstand", "wall", 1, 1, 0.7),
        ("wall_cabinet", "hang", 1, 1, 0.5),
        ("rug", "free", 1, 1, 0.6),
        ("plant", "corner", 1, 1, 0.4),
        ("stool", "free", 1, 1, 0.3),
    ],
}
"""The furniture recipe of each room type, in placement order."""

_SMALL = ["books", "vase", "bowl", "cup", "bottle", "candle", "storage_box", "plant_small"]
EXTRAS = {
    "bedroom": _SMALL + ["books", "picture", "picture"],
    "living_room": _SMALL + ["books", "books", "picture", "picture", "vase"],
    "office": _SMALL + ["books", "books", "picture", "storage_box"],
    "kitchen": _SMALL + ["bowl", "bottle", "cup", "cup", "picture"],
    "bathroom": _SMALL + ["bottle", "candle", "storage_box", "picture"],
}
"""Categories drawn (uniformly, with repeats) to fill a room up to its object count."""
EXTRA_CAP = 4
"""At most this many objects of one category come from the extras."""
_MAIN_FIRST = 1
"""Index in a recipe after which the lamp of a lit room is placed (after the main piece)."""


def _room_size(rng, rtype: str, area_scale: float = 1.0) -> np.ndarray:
    lo, hi = AREA[rtype]
    area, aspect = rng.uniform(lo * area_scale, hi * area_scale), rng.uniform(1.0, 1.5)
    sx = math.sqrt(area * aspect)
    size = np.array([sx, area / sx, rng.uniform(2.5, 3.0)])
    if rng.uniform() < 0.5:
        size[:2] = size[1::-1]
    return np.array([_r(s) for s in size])


class _Filler:
    """Runs recipe steps on a builder until the object budget is spent."""

    def __init__(self, b: RoomBuilder, rng, budget: int, want_glass: bool):
        self.b, self.rng, self.budget, self.want_glass = b, rng, budget, want_glass
        self.last: dict[str, int] = {}
        self.placed = 0

    @property
    def full(self) -> bool:
        return self.placed >= self.budget

    def _item(self, cat: str) -> Item:
        return make_item(self.rng, cat, glass=self.want_glass) if cat == "bottle" else make_item(self.rng, cat)

    def step(self, cat: str, rule: str, count: int) -> int:
        b = self.b
        n = 0
        shared: dict = {}
        for _ in range(count):
            if self.full:
                break
            inst = None
            if rule.startswith("around:"):
                anchor = self.last.get(rule.split(":")[1])
                if anchor is None:
                    return n
                got = b.place_around(lambda: self._item(cat), anchor, min(count, self.budget - self.placed), shared)
                self.placed += len(got)
                if got:
                    self.last[cat] = got[-1]
                return len(got)
            item = self._item(cat)
            if rule in ("main", "wall"):
                walls = _walls_by_length(b) if rule == "main" else WALLS
                inst = b.place_wall(item, walls=walls[:2] if rule == "main" else walls)
            elif rule == "free":
                inst = b.place_free(item, any_yaw=cat in ("office_chair", "stool", "plant"))
            elif rule == "corner":
                corner = np.array([self.rng.choice([-1, 1]), self.rng.choice([-1, 1])]) * (b.size[:2] / 2 - 0.45)
                inst = b.place_free(item, near=corner, radius=0.5, any_yaw=True)
            elif rule.startswith(("beside:", "facing:")):
                mode, anchor_cat = rule.split(":")
                anchor = self.last.get(anchor_cat)
                if anchor is None:
                    return n
                inst = b.place_relative(item, anchor, mode)
            elif rule.startswith("on:"):
                inst = b.place_on_top(item, prefer=tuple(rule.split(":")[1].split(",")), shared=shared)
            elif rule == "hang":
                inst = b.place_hung(item, (1.1, min(1.7, b.size[2] - 0.3 - item.size[2])))
            elif rule.startswith("above:"):
                anchor = self.last.get(rule.split(":")[1])
                if anchor is None:
                    return n
                inst = self._above(item, anchor)
            elif rule == "ceiling":
                inst = self._ceiling(item)
            else:
                raise ValueError(f"recipe rule {rule!r}")
            if inst is not None:
                n += 1
                self.placed += 1
                self.last[cat] = inst
        return n

    def _above(self, item: Item, anchor: int) -> int | None:
        b = self.b
        aitem, T = b.items[anchor]
        alo, ahi = b.world_boxes(aitem, T)
        top = float(ahi[:, 2].max())
        n_in = T[:3, 1]
        wall = next(w for w in WALLS if np.allclose(wall_frame(w, b.size)[2], n_in, atol=1e-6))
        _, u_axis, _, _ = wall_frame(wall, b.size)
        u = float(np.dot(T[:3, 3], u_axis)) + float(self.rng.uniform(-0.2, 0.2))
        z_lo = top + (0.45 if aitem.category == "kitchen_counter" else 0.25)
        return b.place_hung(item, (z_lo, min(z_lo + 0.2, b.size[2] - 0.05 - item.size[2])), u=u, wall=wall)

    def _ceiling(self, item: Item) -> int | None:
        b = self.b
        h = item.size[2]
        for _ in range(40):
            xy = self.rng.uniform(-0.2, 0.2, size=2) * b.size[:2]
            T = np.eye(4)
            T[:3, 3] = (xy[0], xy[1], b.size[2] - h)
            lo, hi = b.world_boxes(item, T)
            if b.free(lo, hi):
                b.add_item(item, T, 2)
                return b.next_instance - 1
        return None


def _walls_by_length(b: RoomBuilder) -> tuple[str, ...]:
    """Walls, longest first, walls without openings before walls with one."""
    busy = {o.wall for o in b.openings}
    return tuple(sorted(WALLS, key=lambda w: (w in busy, -(b.size[1] if w[0] == "x" else b.size[0]), w)))


def _shell(b: RoomBuilder, rng, size, openings) -> None:
    sx, sy, sz = size
    t = WALL_THICKNESS
    floor_mat = sample_surface(rng, "floor")
    floor_part = BoxPart(pose_matrix(np.eye(3), (0, 0, -t / 2)), (_r(sx + 2 * t), _r(sy + 2 * t), t))
    b.add("floor", [floor_part], floor_mat, 0)
    ceiling = BoxPart(pose_matrix(np.eye(3), (0, 0, sz + t / 2)), (_r(sx + 2 * t), _r(sy + 2 * t), t))
    b.add("ceiling", [ceiling], sample_surface(rng, "ceiling"), 0)
    walls = {w: wall_parts(w, size, next((o for o in openings if o.wall == w), None)) for w in WALLS}
    wall_mat = sample_surface(rng, "wall")
    for wall in WALLS:
        b.add("wall", walls[wall], wall_mat, 0, key="walls")


def _keepouts(b: RoomBuilder, openings) -> None:
    sz = b.size[2]
    for o in openings:
        origin, u_axis, n_in, _ = wall_frame(o.wall, b.size)
        depth = DOOR_KEEPOUT if o.kind == "door" else WINDOW_KEEPOUT
        c = origin + u_axis * o.center[0] + n_in * depth / 2
        half = np.abs(u_axis) * (o.size[0] / 2 + 0.1) + np.abs(n_in) * depth / 2
        z0 = 0.0 if o.kind == "door" else o.center[1] - o.size[1] / 2 - 0.05
        b.keepout.append((np.array([*(c - half)[:2], z0]), np.array([*(c + half)[:2], sz])))
        if o.kind == "door":
            b.access.append((origin + u_axis * o.center[0] + n_in * 0.6)[:2])


def sample_room_scene(
    defn, index: int, seed: int, rng: np.random.Generator, relax: Relaxation = STEPS[0]
) -> RoomSceneSpec:
    """Sample room scene ``index`` (see the module docstring for the layout rules) with the relaxation ``relax``
    (``sampling.attempts``; the default is the definition as given).

    Raises:
        SamplingFailure: fewer than the definition's minimum of objects fit, or no camera path passed the checks.
    """
    settings = defn.rooms
    n_min, n_max = settings.objects
    n_obj = int(rng.integers(n_min, n_max + 1))
    if relax.fewest_objects:
        n_obj = n_min
    rtype = ROOM_TYPES[index % len(ROOM_TYPES)]
    time, want_glass, lit = LIGHTING[index % 4]
    size = _room_size(rng, rtype, relax.area_scale)
    windows = 2 if rtype == "living_room" and rng.uniform() < 0.4 else 1
    openings = sample_openings(rng, size, door=n_obj >= 5, windows=windows)
    b = RoomBuilder(rng, size, tuple(openings), lit=lit)
    _shell(b, rng, size, openings)
    _keepouts(b, openings)
    f = _Filler(b, rng, n_obj, want_glass)

    for o in openings:  # the windows first: they carry the room's glass
        if o.kind == "window" and not f.full:
            item, T = window_item(rng, o, size, glazed=want_glass)
            b.add_item(item, T, _wall_of(o))
            f.placed += 1
    recipe = RECIPES[rtype]
    for cat, rule, lo, hi, _p in recipe[:_MAIN_FIRST]:
        f.step(cat, rule, int(rng.integers(lo, hi + 1)))
    if lit and not f.full:  # a lit room's lamp (its bulb emits)
        f.step("ceiling_lamp", "ceiling", 1)
    for o in openings:
        if o.kind == "door" and not f.full:
            item, T = door_item(rng, o, size)
            b.add_item(item, T, _wall_of(o))
            f.placed += 1
    if not f.full:
        item, T = skirting_item(rng, size, openings)
        b.add_item(item, T, 1)
        f.placed += 1
    for o in openings:
        if o.kind == "window" and not f.full and rng.uniform() < 0.6:
            _curtains(b, rng, o)
            f.placed += b.objects[-1].category == "curtains"
    if not lit and not f.full and rng.uniform() < 0.7:
        f.step("ceiling_lamp", "ceiling", 1)
    for cat, rule, lo, hi, p in recipe[_MAIN_FIRST:]:
        if f.full:
            break
        if rng.uniform() < (1.0 if relax.whole_recipe else p):
            f.step(cat, rule, int(rng.integers(lo, hi + 1)))
    extras = EXTRAS[rtype]
    misses = 0
    while not f.full and misses < relax.extra_misses:
        cat = extras[int(rng.integers(len(extras)))]
        if sum(o.category == cat for o in b.objects) >= EXTRA_CAP:
            misses += 1
            continue
        rule = "hang" if cat == "picture" else ("corner" if cat == "plant" else "on:" + ",".join(_TOPS))
        misses += f.step(cat, rule, 1) == 0
    placed = len(b.content())
    if placed < n_min:
        raise SamplingFailure(f"room_{index:04d}: could only place {placed} of {n_obj} objects (at least {n_min})")

    lights, world = sample_lights(rng, b, time == "night")
    camera = sample_camera(rng, b, settings, index, walk_speed=relax.walk_speed, min_objects=relax.min_objects)
    render = render_spec(defn.render, seed, defn.render.width, defn.render.height)
    spec = RoomSceneSpec(
        family="room",
        scene_id=f"room_{index:04d}",
        seed=seed,
        render=render,
        passes=(),
        implied={},
        room=RoomSpec(
            size=tuple(float(s) for s in size), wall_thickness=WALL_THICKNESS, openings=tuple(openings), type=rtype
        ),
        objects=tuple(b.objects),
        materials=dict(sorted(b.materials.items())),
        surfaces=dict(sorted(b.surfaces.items())),
        lights=tuple(lights),
        world=world,
        camera=camera,
    )
    return with_passes(spec)


_TOPS = (
    "table",
    "coffee_table",
    "side_table",
    "desk",
    "nightstand",
    "dresser",
    "bookshelf",
    "tv_stand",
    "kitchen_counter",
)


def _wall_of(o) -> int:
    return {"x-": 3, "x+": 4, "y-": 5, "y+": 6}[o.wall]


def _curtains(b: RoomBuilder, rng, o) -> None:
    (u, v), (w, h) = o.center, o.size
    top = v + h / 2
    rod = min(top + rng.uniform(0.08, 0.15), b.size[2] - 0.05)
    width = w + 2 * rng.uniform(0.15, 0.3)
    item = make_item(rng, "curtains", width=width, height=rod - 0.01)
    b.place_hung(item, (0.01, 0.01), u=u, wall=o.wall, tries=1, keepout=False)
