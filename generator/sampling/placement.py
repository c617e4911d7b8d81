"""Placing furniture in a room: the builder that accumulates objects and materials, and the placement rules.

Rules (metres; the room interior is x in [-sx/2, sx/2], y in [-sy/2, sy/2], z in [0, sz]):
    * nothing interpenetrates: the world AABBs of the parts of different objects, inflated by ``GAP``, are disjoint
      (exact AABBs of generator.spec.shapes), except that an item stands on its support's top (its bottom 2 GAP are not
      tested against the support surface it rests on) and hung items touch their wall;
    * against walls: the item's back (local -y) faces the wall, ``WALL_CLEAR`` from it (clear of the skirting);
      hung items touch the wall; nothing tall stands in front of a window (a keep-out from the sill up,
      ``WINDOW_KEEPOUT`` deep) or in a door's swing (``DOOR_KEEPOUT`` deep);
    * around tables: chairs face the table's sides, ``CHAIR_GAP`` from its edge; beside / facing: relative to a
      placed object;
    * on surfaces: an item's footprint lies inside a support top (``Top``) with ``TOP_MARGIN`` to spare and it
      fits under the clearance above;
    * paths left clear: the space an item needs in front (``Item.front``) is a keep-out, and every such front
      zone (and the door's) stays reachable on foot: in the floor grid (``GRID`` cells) of cells farther than
      ``PERSON_RADIUS`` from every part below ``PERSON_HEIGHT``, all access points lie in one connected region
      (``RoomBuilder.walkable``); a placement that would cut one off is refused.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import ndimage

from generator.sampling.furniture import Item
from generator.sampling.geometry import GAP, pose_matrix, rot_z
from generator.sampling.roles import material_for
from generator.sampling.shell import WALLS, wall_frame
from generator.spec import MaterialSpec, ObjectSpec, OpeningSpec, PartSpec, SurfaceSpec
from generator.spec.shapes import world_aabb
from generator.svbrdf.materials import _r

__all__ = [
    "DOOR_KEEPOUT",
    "GRID",
    "PERSON_RADIUS",
    "WALL_CLEAR",
    "RoomBuilder",
]

WALL_CLEAR = 0.02
"""Gap (m) between a wall and the back of furniture standing against it (the skirting is <= 14 mm thick)."""
DOOR_KEEPOUT = 1.0
"""Depth (m) kept free in front of a door."""
WINDOW_KEEPOUT = 0.5
"""Depth (m) in front of a window kept free from its sill height up."""
CHAIR_GAP = 0.06
"""Gap (m) between a chair's front and the table edge it faces."""
TOP_MARGIN = 0.02
"""Margin (m) between an item's footprint and the edge of the top it stands on."""
GRID = 0.05
"""Cell size (m) of the walkable floor grid."""
PERSON_RADIUS = 0.25
"""Radius (m) of a person walking through the room."""
PERSON_HEIGHT = 1.8
"""Parts whose bottom is above this height (m) do not block walking."""
_RUG_HEIGHT = 0.03
"""Parts whose top is below this height (m) (rugs) do not block walking."""


def _base_role(role: str) -> str:
    return role.rstrip("0123456789")


class RoomBuilder:
    """Accumulates the objects and materials of one room and the geometry the placement rules test against."""

    def __init__(self, rng: np.random.Generator, size, openings: tuple[OpeningSpec, ...] = (), *, lit=False):
        self.rng = rng
        self.size = np.asarray(size, dtype=np.float64)
        self.openings = tuple(openings)
        self.lit = lit
        """Lamps are on (their bulbs emit)."""
        self.objects: list[ObjectSpec] = []
        self.materials: dict[str, MaterialSpec] = {}
        self.surfaces: dict[str, SurfaceSpec] = {}
        """Library materials (generator.svbrdf), keyed like ``materials``."""
        self.items: dict[int, tuple[Item, np.ndarray]] = {}
        """instance -> (item, T_world_obj (4, 4)) of placed furniture."""
        self.keepout: list[tuple[np.ndarray, np.ndarray]] = []
        self.access: list[np.ndarray] = []
        """Points (x, y) that must stay reachable on foot (door, front zones)."""
        self._lo = np.zeros((0, 3))
        self._hi = np.zeros((0, 3))
        self._owner = np.zeros(0, dtype=int)
        self.tops: list[dict] = []
        """Support surfaces: {"instance", "lo" (2,), "hi" (2,), "z", "clear"} (world, axis-aligned)."""

    # ------------------------------------------------------------------------------------------ objects
    @property
    def next_instance(self) -> int:
        return len(self.objects) + 1

    def add(self, category: str, parts: list[PartSpec], material: MaterialSpec, support: int, key=None) -> ObjectSpec:
        """Add an object whose parts all wear ``material`` (the room shell)."""
        inst = self.next_instance
        key = key or f"m{inst:02d}_{category}"
        if isinstance(material, SurfaceSpec):
            self.surfaces.setdefault(key, material)
        else:
            self.materials.setdefault(key, material)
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

    def add_item(self, item: Item, T_world_obj: np.ndarray, support: int, shared: dict | None = None) -> ObjectSpec:
        """Add a placed item: one material per role (``sampling.roles.material_for``), or the keys in ``shared``
        (role -> material key, e.g. the chairs of one table), which is updated with this item's keys."""
        inst = self.next_instance
        keys: dict[str, str] = {}
        for p in item.parts:
            if p.role in keys:
                continue
            if shared is not None and p.role in shared:
                keys[p.role] = shared[p.role]
                continue
            key = f"m{inst:02d}_{p.role}"
            m = material_for(self.rng, _base_role(p.role), lit=self.lit)
            (self.surfaces if isinstance(m, SurfaceSpec) else self.materials)[key] = m
            keys[p.role] = key
        if shared is not None:
            shared.update(keys)
        main = keys[item.parts[0].role]
        parts = []
        for p in item.parts:
            T = T_world_obj @ p.T
            k = keys[p.role]
            parts.append(
                PartSpec.of(
                    p.shape,
                    T_world_part=pose_matrix(T[:3, :3], T[:3, 3]),
                    dims=tuple(_r(d) for d in p.dims),
                    profile=tuple((_r(a), _r(b)) for a, b in p.profile),
                    material="" if k == main else k,
                )
            )
        obj = ObjectSpec(
            instance=inst,
            name=f"{item.category}_{inst:02d}",
            category=item.category,
            material=main,
            support=support,
            parts=tuple(parts),
        )
        self.objects.append(obj)
        self.items[inst] = (item, T_world_obj)
        lo, hi = zip(*(world_aabb(p.shape, p.dims, p.profile, p.T_world_part) for p in parts))
        self._lo = np.concatenate([self._lo, np.array(lo)])
        self._hi = np.concatenate([self._hi, np.array(hi)])
        self._owner = np.concatenate([self._owner, np.full(len(parts), inst)])
        yaw_axis = abs(T_world_obj[0, 1]) < 1e-9 or abs(T_world_obj[0, 0]) < 1e-9
        for t in item.tops:
            if not yaw_axis:
                break
            corners = np.array([[t.x0, t.y0, t.z, 1], [t.x1, t.y1, t.z, 1]]) @ T_world_obj.T
            self.tops.append(
                {
                    "instance": inst,
                    "lo": corners[:, :2].min(0),
                    "hi": corners[:, :2].max(0),
                    "z": float(corners[0, 2]),
                    "clear": float(min(t.clear, self.size[2] - t.z - 0.3)),
                }
            )
        return obj

    def content(self) -> list[ObjectSpec]:
        return [o for o in self.objects if o.category not in ("floor", "ceiling", "wall")]

    # ------------------------------------------------------------------------------------------ tests
    def world_boxes(self, item: Item, T_world_obj: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(P, 3) lo and hi of the item's part AABBs at pose T_world_obj."""
        boxes = [world_aabb(p.shape, p.dims, p.profile, T_world_obj @ p.T) for p in item.parts]
        return np.array([b[0] for b in boxes]), np.array([b[1] for b in boxes])

    def free(self, lo: np.ndarray, hi: np.ndarray, *, wall_touch: bool = False, keepout: bool = True) -> bool:
        """Whether part boxes (P, 3) lie inside the room and clear (by GAP) of every placed part and keep-out."""
        half = self.size[:2] / 2
        slack = 1e-9 if wall_touch else -GAP
        if np.any(lo[:, :2] < -half - slack) or np.any(hi[:, :2] > half + slack):
            return False
        if np.any(lo[:, 2] < -1e-9) or np.any(hi[:, 2] > self.size[2] + 1e-9):
            return False
        if len(self._lo):
            a = (lo[:, None, :] < self._hi[None] + GAP) & (self._lo[None] < hi[:, None, :] + GAP)  # (P, Q, 3)
            if np.any(a.all(axis=-1)):
                return False
        if keepout:
            for klo, khi in self.keepout:
                if np.any(np.all((lo < khi) & (klo < hi), axis=-1)):
                    return False
        return True

    def walkable(self, extra_lo=None, extra_hi=None) -> np.ndarray:
        """(nx, ny) bool grid of floor cells (centres at -sx/2 + GRID (i + 1/2), ...) a person can stand on:
        farther than PERSON_RADIUS from the walls and from every part that blocks walking (bottom below
        PERSON_HEIGHT, top above rug height); ``extra_*``: part boxes of a tentative item."""
        sx, sy = self.size[:2]
        nx, ny = int(sx / GRID), int(sy / GRID)
        xs = -sx / 2 + GRID * (np.arange(nx) + 0.5)
        ys = -sy / 2 + GRID * (np.arange(ny) + 0.5)
        ok = (np.abs(xs)[:, None] < sx / 2 - PERSON_RADIUS) & (np.abs(ys)[None] < sy / 2 - PERSON_RADIUS)
        lo, hi = self._lo, self._hi
        if extra_lo is not None:
            lo, hi = np.concatenate([lo, extra_lo]), np.concatenate([hi, extra_hi])
        block = (lo[:, 2] < PERSON_HEIGHT) & (hi[:, 2] > _RUG_HEIGHT)
        for a, b in zip(lo[block], hi[block]):
            dx = np.maximum(np.maximum(a[0] - xs, xs - b[0]), 0.0)
            dy = np.maximum(np.maximum(a[1] - ys, ys - b[1]), 0.0)
            ok &= np.hypot(dx[:, None], dy[None]) > PERSON_RADIUS
        return ok

    def _cell(self, xy) -> tuple[int, int]:
        sx, sy = self.size[:2]
        i = int(np.clip((xy[0] + sx / 2) / GRID, 0, int(sx / GRID) - 1))
        j = int(np.clip((xy[1] + sy / 2) / GRID, 0, int(sy / GRID) - 1))
        return i, j

    def reachable(self, extra_lo=None, extra_hi=None, extra_access=()) -> bool:
        """Whether every access point has a walkable cell within 0.4 m and all of them are in one region."""
        grid = self.walkable(extra_lo, extra_hi)
        labels, _ = ndimage.label(grid)
        regions = set()
        for xy in [*self.access, *extra_access]:
            i, j = self._cell(xy)
            r = int(round(0.4 / GRID))
            win = labels[max(i - r, 0) : i + r + 1, max(j - r, 0) : j + r + 1]
            found = np.unique(win[win > 0])
            if len(found) == 0:
                return False
            regions.add(tuple(found.tolist()))
        if len(regions) <= 1:
            return True
        common = set.intersection(*(set(r) for r in regions))
        return bool(common)

    # ------------------------------------------------------------------------------------------ placement
    def _front_zone(self, item: Item, T: np.ndarray):
        if item.front <= 0:
            return None, None
        lo, hi = item.aabb()
        c = T @ np.array([0.0, hi[1] + item.front / 2, 0.0, 1.0])
        ext = np.abs(T[:3, :3]) @ np.array([(hi[0] - lo[0]) / 2, item.front / 2, 0.0])
        zone = (np.array([c[0] - ext[0], c[1] - ext[1], 0.0]), np.array([c[0] + ext[0], c[1] + ext[1], 1.0]))
        return zone, c[:2]

    def try_floor(self, item: Item, T: np.ndarray, *, wall_touch: bool = False) -> bool:
        """Place ``item`` standing on the floor at T_world_obj if the rules allow it (returns whether it did)."""
        lo, hi = self.world_boxes(item, T)
        if not self.free(lo, hi, wall_touch=wall_touch):
            return False
        zone, access = self._front_zone(item, T)
        if zone is not None:
            if self.free_zone(zone) is False or not self.inside_xy(zone):
                return False
        blocks = (lo[:, 2] < PERSON_HEIGHT) & (hi[:, 2] > _RUG_HEIGHT)
        if blocks.any() and not self.reachable(lo, hi, () if access is None else (access,)):
            return False
        self.add_item(item, T, 1)
        if zone is not None:
            self.keepout.append(zone)
            self.access.append(access)
        return True

    def free_zone(self, zone) -> bool:
        lo, hi = zone
        if not len(self._lo):
            return True
        return not np.any(np.all((self._lo < hi) & (lo < self._hi), axis=-1))

    def inside_xy(self, zone) -> bool:
        half = self.size[:2] / 2
        return bool(np.all(zone[0][:2] >= -half) and np.all(zone[1][:2] <= half))

    def wall_pose(self, item: Item, wall: str, u: float, z: float = 0.0, clear: float = WALL_CLEAR) -> np.ndarray:
        """T_world_obj with the item's back (local -y) against ``wall`` at offset u along it, bottom at z."""
        origin, u_axis, n_in, _ = wall_frame(wall, self.size)
        yaw = math.atan2(n_in[1], n_in[0]) - math.pi / 2
        depth = item.size[1]
        t = origin + u_axis * u + n_in * (depth / 2 + clear)
        t[2] = z
        return _pose(yaw, t)

    def place_wall(self, item: Item, walls=WALLS, tries: int = 60, u_range=None) -> int | None:
        """Stand a floor item against one of ``walls``; returns its instance or None."""
        w = item.size[0]
        for _ in range(tries):
            wall = walls[int(self.rng.integers(len(walls)))]
            length = self.size[1] if wall[0] == "x" else self.size[0]
            span = length / 2 - w / 2 - WALL_CLEAR
            if span < 0:
                continue
            lo_u, hi_u = (-span, span) if u_range is None else (max(-span, u_range[0]), min(span, u_range[1]))
            if lo_u > hi_u:
                continue
            u = float(self.rng.uniform(lo_u, hi_u))
            T = self.wall_pose(item, wall, u)
            if self.try_floor(item, T):
                return self.next_instance - 1
        return None

    def place_free(self, item: Item, tries: int = 80, near=None, radius=None, any_yaw=False) -> int | None:
        """Stand a floor item anywhere (yaw a multiple of 90 deg, or any yaw), optionally within ``radius`` of
        ``near`` (x, y)."""
        sx, sy = self.size[:2]
        for _ in range(tries):
            yaw = float(self.rng.uniform(0, 2 * math.pi)) if any_yaw else (math.pi / 2) * int(self.rng.integers(4))
            if near is None:
                xy = self.rng.uniform(-0.5, 0.5, size=2) * np.array([sx, sy])
            else:
                a = self.rng.uniform(0, 2 * math.pi)
                xy = np.asarray(near) + self.rng.uniform(0, radius) * np.array([math.cos(a), math.sin(a)])
            T = _pose(yaw, (xy[0], xy[1], 0.0))
            if self.try_floor(item, T):
                return self.next_instance - 1
        return None

    def place_around(self, item_fn, table_inst: int, count: int, shared: dict) -> list[int]:
        """Chairs (``item_fn()`` -> Item) facing the sides of table ``table_inst``, CHAIR_GAP from its edge."""
        titem, T = self.items[table_inst]
        lo, hi = titem.aabb()
        slots = []
        for side, (nx, ny) in enumerate(((0, -1), (0, 1), (-1, 0), (1, 0))):
            along = hi[0] - lo[0] if nx == 0 else hi[1] - lo[1]
            n_side = max(1, int(along / 0.6))
            for k in range(n_side):
                off = (k + 0.5) / n_side * along - along / 2
                slots.append((side, nx, ny, off))
        order = self.rng.permutation(len(slots))
        placed = []
        for idx in order:
            if len(placed) >= count:
                break
            _, nx, ny, off = slots[idx]
            chair = item_fn()
            d = chair.size[1]
            if nx == 0:
                c_local = np.array([off, (hi[1] if ny > 0 else lo[1]) + ny * (CHAIR_GAP + d / 2), 0.0])
            else:
                c_local = np.array([(hi[0] if nx > 0 else lo[0]) + nx * (CHAIR_GAP + d / 2), off, 0.0])
            c = T @ np.array([*c_local, 1.0])
            facing = T[:3, :3] @ np.array([-nx, -ny, 0.0])  # the chair's front (+y) towards the table
            yaw = math.atan2(facing[1], facing[0]) - math.pi / 2
            Tc = _pose(yaw, (c[0], c[1], 0.0))
            lo_b, hi_b = self.world_boxes(chair, Tc)
            if self.free(lo_b, hi_b) and self.reachable(lo_b, hi_b):
                self.add_item(chair, Tc, 1, shared)
                placed.append(self.next_instance - 1)
        return placed

    def place_relative(self, item: Item, anchor_inst: int, mode: str, tries: int = 30) -> int | None:
        """``mode`` "beside": against the same wall as the anchor, left or right of it; "facing": in front of it
        (its +y side), facing it, 0.3-0.7 m away."""
        aitem, T = self.items[anchor_inst]
        alo, ahi = aitem.aabb()
        for _ in range(tries):
            if mode == "beside":
                side = 1 if self.rng.uniform() < 0.5 else -1
                x = (ahi[0] if side > 0 else alo[0]) + side * (item.size[0] / 2 + self.rng.uniform(0.02, 0.1))
                local = np.array([x, alo[1] + item.size[1] / 2, 0.0])
                Ti = T @ _pose(0.0, local)
            else:
                dist = self.rng.uniform(0.3, 0.7)
                local = np.array([self.rng.uniform(-0.1, 0.1), ahi[1] + dist + item.size[1] / 2, 0.0])
                Ti = T @ _pose(math.pi, local)
            Ti[2, 3] = 0.0
            if self.try_floor(item, Ti):
                return self.next_instance - 1
        return None

    def place_on_top(self, item: Item, prefer=(), tries: int = 40, shared=None) -> int | None:
        """Stand a small item on a support top (the tops of categories ``prefer`` first); any yaw."""
        if not self.tops:
            return None
        cats = {o.instance: o.category for o in self.objects}
        pool = [t for t in self.tops if cats[t["instance"]] in prefer] or self.tops
        h = item.size[2]
        for _ in range(tries):
            top = pool[int(self.rng.integers(len(pool)))]
            if h > top["clear"]:
                continue
            yaw = float(self.rng.uniform(0, 2 * math.pi))
            lo0, hi0 = self.world_boxes(item, _pose(yaw, (0.0, 0.0, 0.0)))
            flo, fhi = lo0.min(0)[:2], hi0.max(0)[:2]
            lo_xy, hi_xy = top["lo"] - flo + TOP_MARGIN, top["hi"] - fhi - TOP_MARGIN
            if np.any(lo_xy > hi_xy):
                continue
            xy = self.rng.uniform(lo_xy, hi_xy)
            T = _pose(yaw, (xy[0], xy[1], top["z"]))
            shift = np.array([xy[0], xy[1], top["z"]])
            lo, hi = lo0 + shift, hi0 + shift  # the boxes at yaw, translated
            lo_t = lo.copy()
            lo_t[:, 2] = np.maximum(lo[:, 2], top["z"] + 2 * GAP)  # the bottom rests on the top
            if self.free(lo_t, hi, keepout=False):
                self.add_item(item, T, top["instance"], shared)
                return self.next_instance - 1
        return None

    def place_hung(
        self, item: Item, z_range, walls=WALLS, tries: int = 60, u=None, wall=None, keepout=True
    ) -> int | None:
        """Hang a wall item (back touching the wall) with its bottom at a height in z_range; not over an opening
        (``keepout`` False: curtains, which hang beside their window, ignore keep-outs and openings)."""
        for _ in range(tries):
            wl = wall or walls[int(self.rng.integers(len(walls)))]
            length = self.size[1] if wl[0] == "x" else self.size[0]
            span = length / 2 - item.size[0] / 2 - 0.05
            if span < 0 or z_range[0] > z_range[1]:
                continue
            uu = float(self.rng.uniform(-span, span)) if u is None else float(u)
            z = float(self.rng.uniform(*z_range))
            T = self.wall_pose(item, wl, uu, z, clear=0.0)
            lo, hi = self.world_boxes(item, T)
            if keepout and self._over_opening(wl, uu, item.size[0], z, z + item.size[2]):
                continue
            if self.free(lo, hi, wall_touch=True, keepout=keepout):
                self.add_item(item, T, _WALL_INSTANCE[wl])
                return self.next_instance - 1
        return None

    def _over_opening(self, wall, u, w, z0, z1) -> bool:
        for o in self.openings:
            if o.wall != wall:
                continue
            (ou, ov), (ow, oh) = o.center, o.size
            if abs(u - ou) < (w + ow) / 2 + 0.1 and z0 < ov + oh / 2 + 0.1 and z1 > ov - oh / 2 - 0.1:
                return True
        return False


_WALL_INSTANCE = {"x-": 3, "x+": 4, "y-": 5, "y+": 6}
"""Instances of the four walls (the shell is built first: floor 1, ceiling 2, walls 3-6 in WALLS order)."""


def _pose(yaw: float, t) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = rot_z(yaw)
    T[:3, 3] = t
    return T
