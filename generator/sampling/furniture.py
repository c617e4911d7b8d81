"""Parametric, seeded furniture in its own frame: chairs, sofas, beds, shelves with books, lamps, plants ...

Each generator takes the scene's ``rng`` and returns an :class:`Item`: its parts in the object frame, each with a
material role (``sampling.roles``), the support surfaces it offers, and how it is placed. Object frame: z up,
the object stands on (or hangs with its back against) its support; local +y is its front (a wall-standing item
has its back at local y = -depth/2 against the wall), x its width; the footprint is centred on x = y = 0.
Parts touch or overlap the parts they are fixed to (tests/generator/sampling/test_sampling_furniture.py checks that
every object's parts form one connected group), and bevels/profiles are used wherever furniture has them.

Sizes are in metres, U = uniform; every generator states its ranges in its docstring. Categories by how they
are placed (``Item.mount``): "floor" (free-standing or against a wall), "wall" (hung on a wall, back at
y = -depth/2), "ceiling" (top at z = height), "top" (stands on a support surface), "opening" (door, window:
built by ``sampling.shell`` in the wall opening).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from generator.spec.shapes import world_aabb

__all__ = ["CATEGORIES", "Item", "LocalPart", "Top", "make_item"]


# ------------------------------------------------------------------------------------------------ data
@dataclass(frozen=True)
class LocalPart:
    """One part in the object frame: a generator.spec.shapes solid at T_obj_part (4, 4)."""

    shape: str
    T: np.ndarray
    dims: tuple[float, ...]
    profile: tuple[tuple[float, float], ...] = ()
    role: str = "wood"

    def aabb(self) -> tuple[np.ndarray, np.ndarray]:
        return world_aabb(self.shape, self.dims, self.profile, self.T)


@dataclass(frozen=True)
class Top:
    """A support surface in the object frame: the rectangle [x0, x1] x [y0, y1] at height z, free up to
    z + clear (m)."""

    x0: float
    x1: float
    y0: float
    y1: float
    z: float
    clear: float


@dataclass
class Item:
    category: str
    parts: list[LocalPart]
    mount: str
    """"floor" | "wall" | "ceiling" | "top" | "opening"."""
    tops: list[Top] = field(default_factory=list)
    front: float = 0.0
    """Depth (m) of the space in front (+y) that must stay free to use it (doors of a wardrobe, a bed's side)."""

    def aabb(self) -> tuple[np.ndarray, np.ndarray]:
        boxes = [p.aabb() for p in self.parts]
        return np.min([b[0] for b in boxes], axis=0), np.max([b[1] for b in boxes], axis=0)

    @property
    def size(self) -> np.ndarray:
        lo, hi = self.aabb()
        return hi - lo


# ------------------------------------------------------------------------------------------------ part helpers
def _T(R=None, t=(0.0, 0.0, 0.0)) -> np.ndarray:
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = R
    T[:3, 3] = t
    return T


def rot(axis: str, angle: float) -> np.ndarray:
    """Rotation (3, 3) by ``angle`` rad about the local axis "x" | "y" | "z"."""
    c, s = math.cos(angle), math.sin(angle)
    return {
        "x": np.array([[1, 0, 0], [0, c, -s], [0, s, c]]),
        "y": np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]),
        "z": np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]),
    }[axis].astype(np.float64)


_AXIS_TO_Z = {"z": None, "x": rot("y", math.pi / 2), "y": rot("x", -math.pi / 2)}


def box(c, d, role) -> LocalPart:
    return LocalPart("box", _T(None, c), tuple(float(x) for x in d), (), role)


def rbox(c, d, r, role, R=None) -> LocalPart:
    d = tuple(float(x) for x in d)
    return LocalPart("rbox", _T(R, c), (*d, float(min(r, min(d) / 2))), (), role)


def cyl(c, radius, h, role, axis="z") -> LocalPart:
    return LocalPart("cylinder", _T(_AXIS_TO_Z[axis], c), (float(radius), float(h)), (), role)


def sph(c, radius, role) -> LocalPart:
    return LocalPart("sphere", _T(None, c), (float(radius),), (), role)


def lathe(c, profile, role, R=None) -> LocalPart:
    return LocalPart("lathe", _T(R, c), (), tuple((float(r), float(z)) for r, z in profile), role)


def extrude(c, profile, h, role, R=None) -> LocalPart:
    return LocalPart("extrude", _T(R, c), (float(h),), tuple((float(x), float(y)) for x, y in profile), role)


def shell_profile(outer: list[tuple[float, float]], t: float) -> list[tuple[float, float]]:
    """Closed (r, z) profile of a thin-walled surface of revolution: the open polyline ``outer`` (from its
    bottom, r > 0) offset inwards by ``t`` along r and closed across the two ends (a lamp shade, a bowl wall).

    The returned polygon runs up the outer side and down the inner side (counter-clockwise in (r, z))."""
    inner = [(max(r - t, 1e-4), z) for r, z in outer]
    return outer + inner[::-1]


def vessel_profile(radii: list[float], heights: list[float], wall: float, bottom: float) -> list[tuple[float, float]]:
    """Closed (r, z) profile of an open vessel (pot, vase, cup, bowl): outer wall through (radii[i], heights[i])
    from (radii[0], 0) up to the rim, the rim, the inner wall ``wall`` thick, the inner bottom at z = ``bottom``,
    the axis (counter-clockwise in (r, z))."""
    outer = [(0.0, 0.0)] + list(zip(radii, heights))
    inner = [(max(r - wall, 1e-3), z) for r, z in zip(radii, heights)][::-1]
    inner = [(r, max(z, bottom)) for r, z in inner if z > bottom + 1e-6] + [(max(radii[0] - wall, 1e-3), bottom)]
    return outer + inner + [(0.0, bottom)]


def rounded_rect(w: float, d: float, r: float, steps: int = 4) -> list[tuple[float, float]]:
    """Counter-clockwise polygon of a w x d rectangle with corners rounded to radius r (``steps`` per corner)."""
    r = min(r, w / 2 - 1e-4, d / 2 - 1e-4)
    pts = []
    for cx, cy, a0 in (
        (w / 2 - r, -d / 2 + r, -90),
        (w / 2 - r, d / 2 - r, 0),
        (-w / 2 + r, d / 2 - r, 90),
        (-w / 2 + r, -d / 2 + r, 180),
    ):
        for k in range(steps + 1):
            a = math.radians(a0 + 90 * k / steps)
            pts.append((cx + r * math.cos(a), cy + r * math.sin(a)))
    return pts


def U(rng, lo, hi) -> float:
    return float(rng.uniform(lo, hi))


# ------------------------------------------------------------------------------------------------ seating
def chair(rng) -> Item:
    """Dining chair: seat U[.42, .5]^2 x U[.03, .05] at U[.43, .47], four square legs U[.03, .045] (wood),
    two rear posts, a backrest rail U[.1, .18] high; seat bevel 1 cm. Fabric seat pad with p 0.5."""
    w, d, t, h = U(rng, 0.42, 0.5), U(rng, 0.42, 0.5), U(rng, 0.03, 0.05), U(rng, 0.43, 0.47)
    leg, back_h, rail = U(rng, 0.03, 0.045), U(rng, 0.38, 0.5), U(rng, 0.1, 0.18)
    r = 0.01
    parts = [rbox((0, 0, h - t / 2), (w, d, t), r, "wood")]
    ix, iy = w / 2 - r - leg / 2, d / 2 - r - leg / 2
    for sx in (-1, 1):
        for sy in (-1, 1):
            parts.append(rbox((sx * ix, sy * iy, (h - t) / 2), (leg, leg, h - t), 0.004, "wood"))
        parts.append(rbox((sx * ix, -iy, h + back_h / 2), (leg, leg, back_h), 0.004, "wood"))
    parts.append(rbox((0, -iy, h + back_h - rail / 2), (2 * ix + leg, leg * 0.8, rail), 0.006, "wood"))
    if rng.uniform() < 0.5:
        parts.append(rbox((0, 0.01, h + 0.015), (w - 0.04, d - 0.06, 0.03), 0.012, "fabric"))
    return Item("chair", parts, "floor", front=0.3)


def stool(rng) -> Item:
    """Stool: round seat (lathe, radius U[.15, .2]) at U[.45, .75], 4 legs (cylinders r 1.5 cm), a foot ring
    (lathe ring) at a third of the height."""
    rs, h = U(rng, 0.15, 0.2), U(rng, 0.45, 0.75)
    t = 0.04
    seat = lathe((0, 0, h - t), [(0, 0), (rs, 0), (rs, t * 0.6), (rs - 0.015, t), (0, t)], "wood")
    parts = [seat]
    lr = rs * 0.7
    for k in range(4):
        a = math.pi / 4 + k * math.pi / 2
        parts.append(cyl((lr * math.cos(a), lr * math.sin(a), (h - t) / 2), 0.015, h - t, "metal"))
    z = h / 3
    parts.append(
        lathe(
            (0, 0, z), [(lr - 0.012, -0.008), (lr + 0.012, -0.008), (lr + 0.012, 0.008), (lr - 0.012, 0.008)], "metal"
        )
    )
    return Item("stool", parts, "floor", front=0.2)


def _upholstered(rng, category: str, w: float, seats: int) -> Item:
    d, base_h, feet = U(rng, 0.8, 0.95), U(rng, 0.22, 0.3), U(rng, 0.06, 0.1)
    arm_w, back_t, back_h, cush = U(rng, 0.12, 0.22), U(rng, 0.15, 0.22), U(rng, 0.35, 0.5), U(rng, 0.12, 0.18)
    z0 = feet
    parts = [rbox((0, 0, z0 + base_h / 2), (w, d, base_h), 0.03, "fabric")]
    for sx in (-1, 1):
        for sy in (-1, 1):
            parts.append(cyl((sx * (w / 2 - 0.06), sy * (d / 2 - 0.06), feet / 2), 0.022, feet, "wood"))
        parts.append(rbox((sx * (w / 2 - arm_w / 2), 0, z0 + base_h + 0.12), (arm_w, d, 0.24), 0.05, "fabric"))
    parts.append(
        rbox((0, -d / 2 + back_t / 2, z0 + base_h + back_h / 2), (w - 2 * arm_w, back_t, back_h), 0.05, "fabric")
    )
    inner = w - 2 * arm_w
    cw = inner / seats
    for k in range(seats):
        x = -inner / 2 + cw * (k + 0.5)
        parts.append(
            rbox((x, back_t / 2, z0 + base_h + cush / 2), (cw - 0.01, d - back_t - 0.02, cush), 0.04, "fabric")
        )
    return Item(category, parts, "floor", front=0.5)


def armchair(rng) -> Item:
    """Armchair: upholstered base (U[.7, .9] wide, U[.8, .95] deep, U[.22, .3] high) on 4 wooden feet, two arms,
    a back and one seat cushion, all bevelled 3-5 cm."""
    return _upholstered(rng, "armchair", U(rng, 0.7, 0.9), 1)


def sofa(rng) -> Item:
    """Sofa: as the armchair, U[1.6, 2.4] wide with 2-3 seat cushions."""
    return _upholstered(rng, "sofa", U(rng, 1.6, 2.4), int(rng.integers(2, 4)))


def office_chair(rng) -> Item:
    """Office chair: 5-star base (arms 30 cm, casters r 2.5 cm), gas lift, seat U[.46, .52] at U[.45, .52], back
    U[.4, .55] high on a support bar; plastic, metal and fabric."""
    s, h, bh = U(rng, 0.46, 0.52), U(rng, 0.45, 0.52), U(rng, 0.4, 0.55)
    cr = 0.025
    parts = []
    for k in range(5):
        a = 2 * math.pi * k / 5
        parts.append(
            rbox(
                (0.14 * math.cos(a), 0.14 * math.sin(a), 2 * cr + 0.015),
                (0.3, 0.045, 0.03),
                0.01,
                "plastic",
                R=rot("z", a),
            )
        )
        parts.append(sph((0.27 * math.cos(a), 0.27 * math.sin(a), cr), cr, "plastic"))
    top = 2 * cr + 0.03
    parts.append(cyl((0, 0, (top + h - 0.06) / 2), 0.025, h - 0.06 - top + 0.01, "metal"))
    parts.append(rbox((0, 0, h - 0.035), (s, s, 0.07), 0.03, "fabric"))
    parts.append(rbox((0, -s / 2 + 0.03, h + 0.1), (0.06, 0.04, 0.24), 0.01, "plastic"))
    parts.append(rbox((0, -s / 2 + 0.02, h + 0.12 + bh / 2), (s * 0.9, 0.06, bh), 0.03, "fabric"))
    return Item("office_chair", parts, "floor", front=0.3)


# ------------------------------------------------------------------------------------------------ tables
def _legs(parts, w, d, h, leg, inset, role, turned: bool):
    for sx in (-1, 1):
        for sy in (-1, 1):
            c = (sx * (w / 2 - inset), sy * (d / 2 - inset))
            if turned:
                r = leg / 2
                prof = [(0, 0), (r * 0.7, 0), (r, h * 0.15), (r * 0.6, h * 0.5), (r * 0.8, h * 0.85), (r, h), (0, h)]
                parts.append(lathe((*c, 0), prof, role))
            else:
                parts.append(rbox((*c, h / 2), (leg, leg, h), 0.005, role))


def table(rng) -> Item:
    """Dining table: top U[1.1, 1.8] x U[.75, 1.0] x U[.03, .045] (rounded corners, extruded), legs 5-7 cm
    (square bevelled or turned lathes) under an apron 8 cm high; height U[.72, .78]."""
    w, d, t, h = U(rng, 1.1, 1.8), U(rng, 0.75, 1.0), U(rng, 0.03, 0.045), U(rng, 0.72, 0.78)
    leg, apron = U(rng, 0.05, 0.07), 0.08
    parts = [extrude((0, 0, h - t / 2), rounded_rect(w, d, U(rng, 0.01, 0.08)), t, "wood")]
    inset = 0.08
    _legs(parts, w, d, h - t, leg, inset, "wood", rng.uniform() < 0.4)
    for sy in (-1, 1):
        parts.append(box((0, sy * (d / 2 - inset), h - t - apron / 2), (w - 2 * inset, 0.02, apron), "wood"))
    for sx in (-1, 1):
        parts.append(box((sx * (w / 2 - inset), 0, h - t - apron / 2), (0.02, d - 2 * inset, apron), "wood"))
    tops = [Top(-w / 2, w / 2, -d / 2, d / 2, h, 0.6)]
    return Item("table", parts, "floor", tops=tops)


def coffee_table(rng) -> Item:
    """Coffee table: top U[.8, 1.2] x U[.45, .7] x 3 cm at U[.38, .46] (bevelled), a lower shelf, 4 legs."""
    w, d, h, t = U(rng, 0.8, 1.2), U(rng, 0.45, 0.7), U(rng, 0.38, 0.46), 0.03
    parts = [rbox((0, 0, h - t / 2), (w, d, t), 0.01, "wood")]
    _legs(parts, w, d, h - t, 0.045, 0.05, "wood", False)
    parts.append(box((0, 0, 0.1), (w - 0.1, d - 0.1, 0.02), "wood"))  # its corners in the legs
    return Item("coffee_table", parts, "floor", tops=[Top(-w / 2, w / 2, -d / 2, d / 2, h, 0.5)])


def side_table(rng) -> Item:
    """Round side table: top disc (lathe, radius U[.2, .3], 2.5 cm, rounded edge) at U[.5, .62] on a turned
    pedestal and a base disc."""
    r, h = U(rng, 0.2, 0.3), U(rng, 0.5, 0.62)
    parts = [lathe((0, 0, h - 0.025), [(0, 0), (r - 0.01, 0), (r, 0.0125), (r - 0.01, 0.025), (0, 0.025)], "wood")]
    parts.append(
        lathe(
            (0, 0, 0),
            [(0, 0), (r * 0.7, 0), (r * 0.7, 0.02), (0.03, 0.05), (0.02, h * 0.5), (0.035, h - 0.025), (0, h - 0.025)],
            "wood",
        )
    )
    return Item("side_table", parts, "floor", tops=[Top(-r * 0.7, r * 0.7, -r * 0.7, r * 0.7, h, 0.5)])


def desk(rng) -> Item:
    """Desk: top U[1.1, 1.6] x U[.6, .75] x 3 cm at U[.72, .76]; a drawer pedestal (3 drawers with bar handles)
    on one side, a side panel on the other, a modesty panel at the back. Front (+y) needs 0.7 m for the chair."""
    w, d, h, t = U(rng, 1.1, 1.6), U(rng, 0.6, 0.75), U(rng, 0.72, 0.76), 0.03
    side = 1 if rng.uniform() < 0.5 else -1
    parts = [rbox((0, 0, h - t / 2), (w, d, t), 0.008, "wood")]
    pw = 0.4
    px = side * (w / 2 - pw / 2)
    parts.append(box((px, 0, (h - t) / 2), (pw, d - 0.04, h - t), "wood"))
    dh = (h - t - 0.06) / 3
    for k in range(3):
        z = 0.04 + dh * (k + 0.5)
        parts.append(rbox((px, (d - 0.04) / 2 + 0.009, z), (pw - 0.02, 0.018, dh - 0.012), 0.003, "wood"))
        parts.append(rbox((px, (d - 0.04) / 2 + 0.018 + 0.012, z + dh * 0.25), (0.12, 0.024, 0.014), 0.005, "metal"))
    parts.append(box((-side * (w / 2 - 0.012), 0, (h - t) / 2), (0.024, d - 0.04, h - t), "wood"))
    # modesty panel between the side panel and the pedestal
    parts.append(
        box(
            (side * (0.024 - pw) / 2, -d / 2 + 0.04, (h - t) / 2 + 0.15), (w - pw - 0.024, 0.018, (h - t) - 0.3), "wood"
        )
    )
    return Item("desk", parts, "floor", tops=[Top(-w / 2, w / 2, -d / 2, d / 2, h, 0.7)], front=0.7)


# ------------------------------------------------------------------------------------------------ bedroom
def bed(rng) -> Item:
    """Bed: frame U[.9, 1.8] wide x U[1.95, 2.15] long x .25 on 4 legs U[.08, .15], mattress U[.18, .25]
    (bevel 6 cm), headboard U[.9, 1.2] high at the back (-y), 1-2 pillows, a duvet over 70 % of the mattress."""
    w, length = (U(rng, 0.9, 1.0) if rng.uniform() < 0.35 else U(rng, 1.4, 1.8)), U(rng, 1.95, 2.15)
    legs, fh, mh, hb = U(rng, 0.08, 0.15), 0.25, U(rng, 0.18, 0.25), U(rng, 0.9, 1.2)
    hb_t = 0.06
    y0 = -length / 2 + hb_t
    parts = [rbox((0, hb_t / 2, legs + fh / 2), (w, length - hb_t, fh), 0.02, "wood")]
    for sx in (-1, 1):
        for sy in (-1, 1):
            parts.append(
                rbox(
                    (sx * (w / 2 - 0.05), hb_t / 2 + sy * ((length - hb_t) / 2 - 0.05), legs / 2),
                    (0.06, 0.06, legs),
                    0.005,
                    "wood",
                )
            )
    parts.append(rbox((0, -length / 2 + hb_t / 2, hb / 2), (w, hb_t, hb), 0.02, "wood"))
    top = legs + fh
    parts.append(rbox((0, hb_t / 2, top + mh / 2), (w - 0.04, length - hb_t - 0.04, mh), 0.06, "fabric"))
    mt = top + mh
    n_p = 1 if w < 1.2 else 2
    pw = (w - 0.1) / n_p
    for k in range(n_p):
        parts.append(
            rbox((-w / 2 + 0.05 + pw * (k + 0.5), y0 + 0.22, mt + 0.06), (pw - 0.04, 0.38, 0.12), 0.05, "fabric")
        )
    dl = 0.7 * (length - hb_t)
    parts.append(rbox((0, length / 2 - dl / 2 - 0.01, mt + 0.02), (w + 0.02, dl, 0.04), 0.02, "fabric"))
    return Item("bed", parts, "floor", front=0.5)


def nightstand(rng) -> Item:
    """Nightstand: body U[.4, .55] x U[.35, .42] x U[.42, .55] (bevel 1 cm) on 4 legs 6 cm, 1-2 drawers with
    knobs."""
    w, d, h, legs = U(rng, 0.4, 0.55), U(rng, 0.35, 0.42), U(rng, 0.42, 0.55), 0.06
    parts = [rbox((0, 0, legs + (h - legs) / 2), (w, d, h - legs), 0.01, "wood")]
    _legs(parts, w, d, legs, 0.03, 0.04, "wood", False)
    n = int(rng.integers(1, 3))
    dh = (h - legs - 0.04) / n
    for k in range(n):
        z = legs + 0.02 + dh * (k + 0.5)
        parts.append(rbox((0, d / 2 + 0.008, z), (w - 0.04, 0.016, dh - 0.012), 0.004, "wood"))
        parts.append(sph((0, d / 2 + 0.016 + 0.012, z), 0.013, "metal"))
    return Item("nightstand", parts, "floor", tops=[Top(-w / 2, w / 2, -d / 2, d / 2, h, 0.6)], front=0.3)


def _carcass(parts, w, d, h, plinth, t, role):
    """A cabinet carcass: plinth, body (bevelled), returns the body's front face y and its z range."""
    parts.append(box((0, -0.02, plinth / 2), (w - 0.04, d - 0.06, plinth), role))
    parts.append(rbox((0, 0, plinth + (h - plinth) / 2), (w, d, h - plinth), t, role))
    return d / 2, plinth, h


def dresser(rng) -> Item:
    """Dresser / chest of drawers: U[.8, 1.4] x U[.42, .5] x U[.75, 1.0] on a 8 cm plinth, 3-4 drawer fronts with
    bar handles. Front needs 0.6 m."""
    w, d, h = U(rng, 0.8, 1.4), U(rng, 0.42, 0.5), U(rng, 0.75, 1.0)
    parts: list[LocalPart] = []
    fy, z0, z1 = _carcass(parts, w, d, h, 0.08, 0.01, "wood")
    n = int(rng.integers(3, 5))
    dh = (z1 - z0 - 0.03) / n
    for k in range(n):
        z = z0 + 0.015 + dh * (k + 0.5)
        parts.append(rbox((0, fy + 0.009, z), (w - 0.04, 0.018, dh - 0.012), 0.004, "wood"))
        parts.append(rbox((0, fy + 0.018 + 0.01, z), (min(0.25, w * 0.3), 0.02, 0.016), 0.006, "metal"))
    return Item("dresser", parts, "floor", tops=[Top(-w / 2, w / 2, -d / 2, d / 2, h, 0.6)], front=0.6)


def wardrobe(rng) -> Item:
    """Wardrobe: U[.8, 2.0] x U[.55, .62] x U[1.9, 2.25] on a plinth, 2-3 doors (one a mirror with p 0.3) with
    vertical bar handles, a cornice. Front needs 0.7 m."""
    w, d, h = U(rng, 0.8, 2.0), U(rng, 0.55, 0.62), U(rng, 1.9, 2.25)
    parts: list[LocalPart] = []
    fy, z0, z1 = _carcass(parts, w, d, h - 0.05, 0.08, 0.008, "wood")
    parts.append(rbox((0, 0.01, h - 0.025), (w + 0.02, d + 0.02, 0.05), 0.01, "wood"))
    n = 2 if w < 1.3 else 3
    dw = (w - 0.02) / n
    mirror = rng.uniform() < 0.3
    for k in range(n):
        x = -w / 2 + 0.01 + dw * (k + 0.5)
        parts.append(rbox((x, fy + 0.01, (z0 + z1) / 2), (dw - 0.008, 0.02, z1 - z0 - 0.02), 0.004, "wood"))
        if mirror and k == 0:
            parts.append(box((x, fy + 0.02 + 0.002, (z0 + z1) / 2), (dw - 0.1, 0.004, (z1 - z0) * 0.8), "mirror"))
        hx = x + (dw / 2 - 0.05) * (1 if k % 2 == 0 else -1)
        parts.append(rbox((hx, fy + 0.02 + 0.015, (z0 + z1) / 2), (0.018, 0.03, 0.3), 0.008, "metal"))
    return Item("wardrobe", parts, "floor", front=0.7)


def bookshelf(rng) -> Item:
    """Bookshelf with books: U[.6, 1.2] x U[.28, .38] x U[1.2, 2.0], 2 cm sides/top/bottom, a back panel, 3-5
    boards; every compartment holds a row of books (parts, 2-5 cm thick, 65-95 % of the compartment high, 4
    colours); 60 % of the rows end short of the side, leaving a gap."""
    w, d, h, t = U(rng, 0.6, 1.2), U(rng, 0.28, 0.38), U(rng, 1.2, 2.0), 0.02
    parts = [box((-w / 2 + t / 2, 0, h / 2), (t, d, h), "wood"), box((w / 2 - t / 2, 0, h / 2), (t, d, h), "wood")]
    parts.append(box((0, -d / 2 + 0.005, h / 2), (w - 2 * t, 0.01, h), "wood"))
    n = int(rng.integers(3, 6))
    zs = [0.06 + k * (h - 0.06 - t) / n for k in range(n + 1)]  # board bottoms; the last one is the top
    for z in zs:
        parts.append(box((0, 0.005, z + t / 2), (w - 2 * t, d - 0.01, t), "wood"))
    parts.append(box((0, 0.0, 0.03), (w - 2 * t, d - 0.04, 0.06), "wood"))
    for k in range(n):
        z, z_next = zs[k] + t, zs[k + 1]
        x = -w / 2 + t + 0.005
        end = w / 2 - t - 0.005 - (rng.uniform(0.0, 0.3) * (w - 2 * t) if rng.uniform() < 0.6 else 0.0)
        i = 0
        while True:
            bw = U(rng, 0.02, 0.05)
            if x + bw > end:
                break
            bh = U(rng, 0.65, 0.95) * (z_next - z - 0.005)
            bd = U(rng, 0.7, 0.9) * (d - 0.02)
            parts.append(rbox((x + bw / 2, -d / 2 + 0.01 + bd / 2, z + bh / 2), (bw, bd, bh), 0.002, f"paper{i % 4}"))
            x += bw + (0.0005 if rng.uniform() < 0.8 else U(rng, 0.01, 0.04))
            i += 1
    tops = [Top(-w / 2, w / 2, -d / 2, d / 2, h, 0.4)]
    return Item("bookshelf", parts, "floor", tops=tops, front=0.4)


# ------------------------------------------------------------------------------------------------ living room
def tv_stand(rng) -> Item:
    """TV stand: low cabinet U[1.2, 1.8] x U[.38, .45] x U[.42, .55] on 4 legs 10 cm, 2 doors, an open shelf."""
    w, d, h, legs = U(rng, 1.2, 1.8), U(rng, 0.38, 0.45), U(rng, 0.42, 0.55), 0.1
    parts = [rbox((0, 0, legs + (h - legs) / 2), (w, d, h - legs), 0.01, "wood")]
    _legs(parts, w, d, legs, 0.035, 0.05, "metal", False)
    for sx in (-1, 1):
        parts.append(
            rbox(
                (sx * w / 4, d / 2 + 0.008, legs + (h - legs) / 2),
                (w / 2 - 0.02, 0.016, h - legs - 0.03),
                0.004,
                "wood",
            )
        )
        parts.append(
            rbox((sx * 0.04, d / 2 + 0.016 + 0.01, legs + (h - legs) * 0.7), (0.016, 0.02, 0.12), 0.006, "metal")
        )
    return Item("tv_stand", parts, "floor", tops=[Top(-w / 2, w / 2, -d / 2, d / 2, h, 1.0)], front=0.5)


def _screen(rng, category, w, foot_d) -> Item:
    hs, t = w * 9 / 16, U(rng, 0.03, 0.05)
    neck_h = U(rng, 0.06, 0.14)
    parts = [rbox((0, -0.02, 0.01), (w * 0.35, foot_d, 0.02), 0.008, "plastic")]
    # the neck reaches up behind the panel to its middle (face contact with the panel's back)
    parts.append(rbox((0, -0.02, 0.02 + (neck_h + hs / 2) / 2), (0.05, 0.025, neck_h + hs / 2), 0.006, "plastic"))
    zc = 0.02 + neck_h + hs / 2
    parts.append(rbox((0, -0.02 + 0.0125 + t / 2, zc), (w, t, hs), 0.008, "plastic"))
    parts.append(box((0, -0.02 + 0.0125 + t + 0.001, zc), (w - 0.02, 0.002, hs - 0.02), "screen"))
    return Item(category, parts, "top")


def tv(rng) -> Item:
    """Television: a 16:9 panel U[.8, 1.3] wide, 3-5 cm deep, a screen face, a neck and a foot."""
    return _screen(rng, "tv", U(rng, 0.8, 1.3), 0.22)


def monitor(rng) -> Item:
    """Computer monitor: a 16:9 panel U[.45, .65] wide on a neck and a foot."""
    return _screen(rng, "monitor", U(rng, 0.45, 0.65), 0.18)


def rug(rng) -> Item:
    """Rug: U[1.2, 2.4] x U[.8, 1.7] x 1.2 cm (bevel 5 mm), a raised pattern panel 2 mm, fringes at both ends."""
    w, d, t = U(rng, 1.2, 2.4), U(rng, 0.8, 1.7), 0.012
    parts = [rbox((0, 0, t / 2), (w, d, t), 0.005, "fabric")]
    parts.append(box((0, 0, t + 0.001), (w * U(rng, 0.5, 0.8), d * U(rng, 0.5, 0.8), 0.002), "canvas"))
    for sx in (-1, 1):  # overlapping the rug's rounded end
        parts.append(box((sx * (w / 2 + 0.015), 0, 0.002), (0.05, d - 0.04, 0.004), "fabric"))
    return Item("rug", parts, "floor")


# ------------------------------------------------------------------------------------------------ lamps
def _lamp_head(parts, z_socket, shade_r, shade_h, top_r):
    """Socket + bulb (r 3 cm) at z_socket, a conical shade (shell 4 mm) around the bulb held by a rod up the axis
    and 3 spokes that end inside the shade's wall."""
    parts.append(cyl((0, 0, z_socket + 0.02), 0.015, 0.04, "metal"))
    parts.append(sph((0, 0, z_socket + 0.04 + 0.03), 0.03, "bulb"))
    zb = z_socket + 0.04 + 0.03 - shade_h * 0.55
    parts.append(lathe((0, 0, zb), shell_profile([(shade_r, 0.0), (top_r, shade_h)], 0.004), "shade"))
    zs = zb + shade_h * 0.95
    parts.append(cyl((0, 0, (z_socket + 0.04 + zs) / 2), 0.004, zs - z_socket - 0.04 + 0.003, "metal"))
    rr = (shade_r + (top_r - shade_r) * 0.95) - 0.002  # between the shade's inner and outer surface
    for k in range(3):
        a = 2 * math.pi * k / 3 + 0.3
        c = (rr / 2 * math.cos(a), rr / 2 * math.sin(a), zs)
        parts.append(LocalPart("cylinder", _T(rot("z", a) @ _AXIS_TO_Z["x"], c), (0.003, rr), (), "metal"))


def floor_lamp(rng) -> Item:
    """Floor lamp: base disc (lathe, r U[.14, .2]), stem U[1.3, 1.6] (r 1.2 cm), socket, bulb (r 3 cm), a
    conical shade (r U[.18, .25] at the bottom, .7-.9 of it at the top, U[.22, .3] high) on 3 spokes."""
    rb, hs = U(rng, 0.14, 0.2), U(rng, 1.3, 1.6)
    parts = [lathe((0, 0, 0), [(0, 0), (rb, 0), (rb, 0.015), (rb * 0.6, 0.03), (0, 0.03)], "metal")]
    parts.append(cyl((0, 0, 0.03 + hs / 2), 0.012, hs, "metal"))
    sr = U(rng, 0.18, 0.25)
    _lamp_head(parts, 0.03 + hs, sr, U(rng, 0.22, 0.3), sr * U(rng, 0.7, 0.9))
    return Item("floor_lamp", parts, "floor")


def table_lamp(rng) -> Item:
    """Table lamp: a turned base (lathe, r U[.05, .09], U[.15, .3] high), socket, bulb, a shade (r U[.12, .18],
    U[.15, .22] high) on 3 spokes."""
    rb, hb = U(rng, 0.05, 0.09), U(rng, 0.15, 0.3)
    prof = [(0, 0), (rb, 0), (rb, 0.02), (rb * 1.2, hb * 0.4), (rb * 0.5, hb * 0.85), (0.012, hb), (0, hb)]
    parts = [lathe((0, 0, 0), prof, "ceramic")]
    sr = U(rng, 0.12, 0.18)
    _lamp_head(parts, hb, sr, U(rng, 0.15, 0.22), sr * U(rng, 0.65, 0.9))
    return Item("table_lamp", parts, "top")


def ceiling_lamp(rng) -> Item:
    """Pendant: canopy (cylinder r 6 cm) at the ceiling, a cord U[.3, .8], socket, bulb, a dome shade (lathe
    shell, r U[.15, .3]). Object frame: z = 0 at the bottom of the shade's rim; the top of the canopy is at the
    item's height (it hangs from the ceiling)."""
    cord, sr = U(rng, 0.3, 0.8), U(rng, 0.15, 0.3)
    dome = [(sr * math.cos(a), sr * 0.9 * math.sin(a)) for a in np.linspace(0.0, math.pi / 2 * 0.92, 7)]
    hole_r, zc = dome[-1]  # the dome's top opening and its height
    parts = [lathe((0, 0, 0), shell_profile(dome, 0.004), "shade")]
    parts.append(cyl((0, 0, zc - 0.02 + 0.025), hole_r - 0.002, 0.05, "metal"))  # overlaps the opening's rim
    parts.append(sph((0, 0, zc - 0.02 - 0.03 + 0.005), 0.03, "bulb"))
    parts.append(cyl((0, 0, zc + 0.025 + cord / 2), 0.004, cord + 0.01, "metal"))
    parts.append(cyl((0, 0, zc + 0.03 + cord + 0.0125), 0.06, 0.025, "metal"))
    return Item("ceiling_lamp", parts, "ceiling")


# ------------------------------------------------------------------------------------------------ walls
def picture(rng) -> Item:
    """Picture frame: U[.3, .9] x U[.3, .7], frame bars 2-5 cm wide and 2-3 cm deep (bevelled), a canvas and a
    backing. Hung on a wall (back at y = -depth/2)."""
    w, h, bw, bd = U(rng, 0.3, 0.9), U(rng, 0.3, 0.7), U(rng, 0.02, 0.05), U(rng, 0.02, 0.03)
    y = -bd / 2
    parts = [box((0, y + 0.0025, h / 2), (w - bw, 0.005, h - bw), "wood")]
    parts.append(box((0, y + 0.0055, h / 2), (w - 2 * bw + 0.004, 0.001, h - 2 * bw + 0.004), "canvas"))
    parts += [rbox((0, 0, bw / 2), (w, bd, bw), 0.004, "wood"), rbox((0, 0, h - bw / 2), (w, bd, bw), 0.004, "wood")]
    parts += [rbox((sx * (w / 2 - bw / 2), 0, h / 2), (bw, bd, h - 2 * bw + 0.002), 0.004, "wood") for sx in (-1, 1)]
    return Item("picture", parts, "wall")


def mirror(rng) -> Item:
    """Wall mirror: U[.4, .8] x U[.5, 1.0], a rounded backing plate (extruded, 2 cm), a 5 mm silver mirror held by
    two clips."""
    w, h = U(rng, 0.4, 0.8), U(rng, 0.5, 1.0)
    plate = rounded_rect(w, h, U(rng, 0.02, 0.15))
    up = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])  # profile (x, y) -> (x, z); extrusion along -y
    parts = [extrude((0, -0.01, h / 2), plate, 0.02, "wood", R=up)]
    parts.append(extrude((0, 0.0025, h / 2), rounded_rect(w - 0.05, h - 0.05, 0.01), 0.005, "mirror", R=up))
    parts += [box((0, 0.004, h / 2 + sz * (h - 0.05) / 2), (0.04, 0.008, 0.03), "metal") for sz in (-1, 1)]
    return Item("mirror", parts, "wall")


def wall_cabinet(rng) -> Item:
    """Kitchen wall cabinet: U[.6, 1.2] x .33 x U[.6, .75] (bevel 8 mm), 2 doors with bar handles at the bottom."""
    w, d, h = U(rng, 0.6, 1.2), 0.33, U(rng, 0.6, 0.75)
    parts = [rbox((0, 0, h / 2), (w, d, h), 0.008, "wood")]
    for sx in (-1, 1):
        parts.append(rbox((sx * w / 4, d / 2 + 0.009, h / 2), (w / 2 - 0.008, 0.018, h - 0.01), 0.004, "wood"))
        parts.append(rbox((sx * 0.05, d / 2 + 0.018 + 0.01, 0.08), (0.016, 0.02, 0.1), 0.006, "metal"))
    return Item("wall_cabinet", parts, "wall")


def curtains(rng, width: float, height: float) -> Item:
    """Curtains beside a window: a rod (cylinder r 1.2 cm, ``width`` long) with 2 finials and 2 brackets, two
    pleated panels (extruded wavy polygons, 25-40 % of the width each, 2-4 cm pleats) from the rod down to 1 cm
    above the floor. Object frame: z = 0 at the panels' bottom (1 cm above the floor), back (wall) at
    y = -depth/2; ``height`` = the rod's height above the panels' bottom."""
    depth = U(rng, 0.1, 0.14)
    ry = -depth / 2 + 0.08
    parts = [cyl((0, ry, height), 0.012, width, "metal", axis="x")]
    parts += [sph((sx * (width / 2 + 0.02), ry, height), 0.025, "metal") for sx in (-1, 1)]
    parts += [
        box((sx * (width / 2 - 0.05), (-depth / 2 + ry) / 2, height), (0.02, ry + depth / 2, 0.02), "metal")
        for sx in (-1, 1)
    ]
    pw = width * U(rng, 0.25, 0.4)
    amp, period = U(rng, 0.015, 0.025), U(rng, 0.06, 0.1)
    n = max(4, int(pw / period * 6))
    xs = np.linspace(-pw / 2, pw / 2, n)
    wave = amp * np.sin(2 * math.pi * (xs + pw / 2) / period)
    t = 0.006
    prof = [(x, w - t / 2) for x, w in zip(xs, wave)] + [(x, w + t / 2) for x, w in zip(xs[::-1], wave[::-1])]
    for sx in (-1, 1):
        cx = sx * (width / 2 - pw / 2 - 0.03)
        parts.append(extrude((cx, ry, height / 2), prof, height, "fabric"))
    return Item("curtains", parts, "wall")


# ------------------------------------------------------------------------------------------------ kitchen, bath
def kitchen_counter(rng) -> Item:
    """Kitchen counter with a sink: base cabinets U[1.4, 2.6] x .6 x .86 (plinth 10 cm, doors with handles), a
    3 cm stone top with a cut-out, a steel basin (5 plates) under it, a faucet (base, column, arched spout of
    cylinders, lever); a cooktop (4 burner discs) with p 0.5. Front needs 0.9 m."""
    w, d, h = U(rng, 1.4, 2.6), 0.6, 0.86
    parts: list[LocalPart] = []
    fy, z0, z1 = _carcass(parts, w, d, h - 0.03, 0.1, 0.005, "wood")
    n = max(2, int(w / 0.6))
    dw = (w - 0.01) / n
    for k in range(n):
        x = -w / 2 + 0.005 + dw * (k + 0.5)
        parts.append(rbox((x, fy + 0.009, (z0 + z1) / 2), (dw - 0.006, 0.018, z1 - z0 - 0.01), 0.003, "wood"))
        parts.append(rbox((x, fy + 0.018 + 0.01, z1 - 0.06), (0.14, 0.02, 0.016), 0.006, "metal"))
    # top with a sink hole (sw x sd) centred at sx0
    sw, sd, t = U(rng, 0.45, 0.6), 0.4, 0.03
    sx0 = U(rng, -w / 2 + sw / 2 + 0.15, w / 2 - sw / 2 - 0.15) if w > sw + 0.35 else 0.0
    zt = h - t / 2
    dd = d + 0.02
    yc = 0.01
    parts.append(box(((-w / 2 + sx0 - sw / 2) / 2, yc, zt), (sx0 - sw / 2 + w / 2, dd, t), "stone"))
    parts.append(box(((w / 2 + sx0 + sw / 2) / 2, yc, zt), (w / 2 - sx0 - sw / 2, dd, t), "stone"))
    y_front, y_back = yc + dd / 2, yc - dd / 2
    hole_y0, hole_y1 = yc - sd / 2 + 0.03, yc + sd / 2 + 0.03
    parts.append(box((sx0, (hole_y1 + y_front) / 2, zt), (sw, y_front - hole_y1, t), "stone"))
    parts.append(box((sx0, (y_back + hole_y0) / 2, zt), (sw, hole_y0 - y_back, t), "stone"))
    bd, st = 0.18, 0.003
    zb = h - t - bd
    parts.append(box((sx0, (hole_y0 + hole_y1) / 2, zb + st / 2), (sw, sd, st), "chrome"))
    for sxs in (-1, 1):
        parts.append(
            box(
                (sx0 + sxs * (sw / 2 - st / 2), (hole_y0 + hole_y1) / 2, zb + bd / 2 + 0.015),
                (st, sd, bd + 0.03),
                "chrome",
            )
        )
    for y in (hole_y0 + st / 2, hole_y1 - st / 2):
        parts.append(box((sx0, y, zb + bd / 2 + 0.015), (sw, st, bd + 0.03), "chrome"))
    fy0 = (y_back + hole_y0) / 2
    parts.append(cyl((sx0, fy0, h + 0.01), 0.025, 0.02, "chrome"))
    col = U(rng, 0.22, 0.32)
    parts.append(cyl((sx0, fy0, h + 0.02 + col / 2), 0.012, col, "chrome"))
    reach = (hole_y0 + hole_y1) / 2 - fy0
    parts.append(cyl((sx0, fy0 + reach / 2, h + 0.02 + col), 0.012, reach + 0.012, "chrome", axis="y"))
    parts.append(cyl((sx0, fy0 + reach, h + 0.02 + col - 0.04), 0.012, 0.08, "chrome"))
    parts.append(rbox((sx0 + 0.03, fy0, h + 0.06), (0.06, 0.012, 0.012), 0.005, "chrome"))
    tops = []
    left_w = sx0 - sw / 2 + w / 2
    right_w = w / 2 - sx0 - sw / 2
    cook = rng.uniform() < 0.5 and max(left_w, right_w) > 0.65
    if cook:  # on the wider side, which then offers no support surface
        cx = (-w / 2 + sx0 - sw / 2) / 2 if left_w > right_w else (w / 2 + sx0 + sw / 2) / 2
        for bx in (-0.13, 0.13):
            for by in (-0.12, 0.12):
                parts.append(cyl((cx + bx, yc + by, h + 0.004), U(rng, 0.06, 0.1), 0.008, "metal"))
    if left_w > 0.3 and not (cook and left_w > right_w):
        tops.append(Top(-w / 2, sx0 - sw / 2 - 0.02, y_back, y_front, h, 0.5))
    if right_w > 0.3 and not (cook and right_w >= left_w):
        tops.append(Top(sx0 + sw / 2 + 0.02, w / 2, y_back, y_front, h, 0.5))
    return Item("kitchen_counter", parts, "floor", tops=tops, front=0.9)


def fridge(rng) -> Item:
    """Fridge: body U[.6, .7] x .65 x U[1.75, 1.95] (bevel 2 cm), freezer and fridge doors, two bar handles on
    stand-offs."""
    w, d, h = U(rng, 0.6, 0.7), 0.65, U(rng, 1.75, 1.95)
    parts = [rbox((0, 0, h / 2), (w, d, h), 0.02, "plastic")]
    hf = h * U(rng, 0.3, 0.38)
    for z0, z1 in ((0.02, h - hf - 0.005), (h - hf + 0.005, h - 0.02)):
        parts.append(rbox((0, d / 2 + 0.015, (z0 + z1) / 2), (w - 0.01, 0.03, z1 - z0), 0.01, "plastic"))
        zc = z1 - 0.2 if z0 < 0.5 else z0 + 0.15
        hx = w / 2 - 0.06
        for dz in (-0.1, 0.1):
            parts.append(box((hx, d / 2 + 0.03 + 0.015, zc + dz), (0.015, 0.03, 0.015), "chrome"))
        parts.append(rbox((hx, d / 2 + 0.06 + 0.01, zc), (0.02, 0.02, 0.26), 0.008, "chrome"))
    return Item("fridge", parts, "floor", front=0.8)


def toilet(rng) -> Item:
    """Toilet: a pedestal and a bowl (lathes, ceramic), a seat ring (lathe), a back block carrying the tank and its
    lid (bevelled boxes), a flush button."""
    rb = U(rng, 0.18, 0.21)
    parts = [lathe((0, 0.06, 0), [(0, 0), (0.13, 0), (0.1, 0.25), (0, 0.25)], "ceramic")]
    parts.append(lathe((0, 0.06, 0.22), vessel_profile([0.1, rb, rb], [0.0, 0.14, 0.18], 0.02, 0.05), "ceramic"))
    parts.append(
        lathe((0, 0.06, 0.4), [(rb - 0.07, 0), (rb + 0.005, 0), (rb + 0.005, 0.02), (rb - 0.07, 0.02)], "plastic")
    )
    parts.append(rbox((0, -0.17, 0.2), (0.3, 0.22, 0.4), 0.03, "ceramic"))  # back block, touching the pedestal
    parts.append(rbox((0, -0.19, 0.59), (0.4, 0.18, 0.38), 0.03, "ceramic"))  # tank on the block
    parts.append(rbox((0, -0.19, 0.79), (0.42, 0.19, 0.02), 0.008, "ceramic"))  # tank lid
    parts.append(cyl((0, -0.19, 0.805), 0.02, 0.01, "chrome"))
    return Item("toilet", parts, "floor", front=0.5)


def bathtub(rng) -> Item:
    """Bathtub: outer shell U[1.5, 1.8] x U[.7, .8] x .55 of 5 bevelled slabs (floor, 4 walls 6 cm), a faucet
    (column and spout) at one end. Front needs 0.6 m."""
    L, W, H, t = U(rng, 1.5, 1.8), U(rng, 0.7, 0.8), 0.55, 0.06
    parts = [rbox((0, 0, 0.05), (L, W, 0.1), 0.02, "ceramic")]
    parts += [rbox((sx * (L / 2 - t / 2), 0, H / 2), (t, W, H), 0.02, "ceramic") for sx in (-1, 1)]
    parts += [rbox((0, sy * (W / 2 - t / 2), H / 2), (L - 2 * t + 0.02, t, H), 0.02, "ceramic") for sy in (-1, 1)]
    parts.append(cyl((L / 2 - t / 2, 0, H + 0.1), 0.015, 0.2, "chrome"))
    parts.append(cyl((L / 2 - t / 2 - 0.06, 0, H + 0.2), 0.012, 0.12, "chrome", axis="x"))
    return Item("bathtub", parts, "floor", front=0.6)


def vanity(rng) -> Item:
    """Bathroom vanity: cabinet U[.6, 1.0] x .46 x .8 (2 doors, knobs), a stone top, a vessel sink (lathe bowl),
    a faucet column with spout."""
    w, d, h = U(rng, 0.6, 1.0), 0.46, 0.8
    parts: list[LocalPart] = []
    fy, z0, z1 = _carcass(parts, w, d, h - 0.03, 0.08, 0.005, "wood")
    for sx in (-1, 1):
        parts.append(
            rbox((sx * w / 4, fy + 0.009, (z0 + z1) / 2), (w / 2 - 0.008, 0.018, z1 - z0 - 0.01), 0.003, "wood")
        )
        parts.append(sph((sx * 0.04, fy + 0.018 + 0.01, z1 - 0.08), 0.012, "metal"))
    parts.append(rbox((0, 0.005, h - 0.015), (w + 0.01, d + 0.01, 0.03), 0.005, "stone"))
    rb = U(rng, 0.16, 0.2)
    parts.append(lathe((0, 0.03, h), vessel_profile([rb * 0.5, rb, rb], [0.0, 0.08, 0.14], 0.01, 0.01), "ceramic"))
    yf = 0.03 - rb - 0.04
    parts.append(cyl((0, yf, h + 0.1), 0.012, 0.2, "chrome"))
    parts.append(cyl((0, yf + 0.05, h + 0.19), 0.01, 0.1, "chrome", axis="y"))
    return Item("vanity", parts, "floor", tops=[], front=0.6)


# ------------------------------------------------------------------------------------------------ plants, items
def plant(rng, small: bool = False) -> Item:
    """Plant in a pot: a pot (lathe vessel, r U[.15, .22], U[.25, .4] high; small: r U[.05, .08]), soil, a stem,
    3-5 foliage spheres around its top."""
    if small:
        rp, hp, hst = U(rng, 0.05, 0.08), U(rng, 0.08, 0.14), U(rng, 0.12, 0.2)
    else:
        rp, hp, hst = U(rng, 0.15, 0.22), U(rng, 0.25, 0.4), U(rng, 0.4, 0.9)
    parts = [
        lathe(
            (0, 0, 0), vessel_profile([rp * 0.75, rp, rp * 1.05], [0.0, hp * 0.9, hp], rp * 0.08, hp * 0.1), "ceramic"
        )
    ]
    zs = hp * 0.85
    parts.append(cyl((0, 0, hp * 0.8), rp * 0.92, hp * 0.1, "soil"))  # a disc reaching into the wall
    parts.append(cyl((0, 0, zs + hst / 2), max(0.006, rp * 0.06), hst, "plant"))
    rf = max(rp * 1.1, hst * 0.35)
    top = zs + hst
    n = int(rng.integers(3, 6))
    parts.append(sph((0, 0, top), rf, "plant"))
    for k in range(n - 1):
        a = 2 * math.pi * k / (n - 1) + rng.uniform(0, 0.5)
        rr = rf * U(rng, 0.55, 0.8)
        parts.append(sph((rf * 0.8 * math.cos(a), rf * 0.8 * math.sin(a), top - rf * U(rng, 0.0, 0.5)), rr, "plant"))
    return Item("plant_small" if small else "plant", parts, "top" if small else "floor")


def books(rng) -> Item:
    """A stack of 2-5 books (bevelled boxes U[.14, .26] x U[.2, .32] x U[.015, .05]), each a little turned."""
    parts = []
    z = 0.0
    for i in range(int(rng.integers(2, 6))):
        w, d, t = U(rng, 0.14, 0.26), U(rng, 0.2, 0.32), U(rng, 0.015, 0.05)
        parts.append(rbox((0, 0, z + t / 2), (w, d, t), 0.003, f"paper{i % 4}", R=rot("z", U(rng, -0.2, 0.2))))
        z += t
    return Item("books", parts, "top")


def vase(rng) -> Item:
    """Vase with flowers: a lathe vase (r U[.04, .08], U[.15, .3] high), 3 stems (cylinders) and blossoms."""
    r, h = U(rng, 0.04, 0.08), U(rng, 0.15, 0.3)
    parts = [
        lathe(
            (0, 0, 0),
            vessel_profile([r * 0.7, r, r * 0.5, r * 0.6], [0.0, h * 0.4, h * 0.85, h], 0.006, 0.01),
            "ceramic",
        )
    ]
    for k in range(3):
        a = 2 * math.pi * k / 3
        L = U(rng, 0.1, 0.2)
        x, y = 0.01 * math.cos(a), 0.01 * math.sin(a)
        parts.append(cyl((x, y, 0.01 + (h + L - 0.01) / 2), 0.003, h + L - 0.01, "plant"))  # from the inner bottom
        parts.append(sph((x, y, h + L + 0.015), U(rng, 0.015, 0.03), "fabric"))
    return Item("vase", parts, "top")


def bowl(rng) -> Item:
    """Fruit bowl: a lathe bowl (r U[.1, .16]) with 2-4 fruits (spheres) on its bottom."""
    r = U(rng, 0.1, 0.16)
    h = r * 0.45
    parts = [lathe((0, 0, 0), vessel_profile([r * 0.45, r * 0.85, r], [0.0, h * 0.6, h], 0.006, 0.01), "ceramic")]
    for k in range(int(rng.integers(2, 5))):
        fr = U(rng, 0.03, 0.04)
        a = 2 * math.pi * k / 4 + 0.4
        rr = min(r * 0.45 - 0.006 - fr * 0.2, 0.04)
        parts.append(sph((rr * math.cos(a) * 0.6, rr * math.sin(a) * 0.6, 0.01 + fr), fr, "plastic"))
    return Item("bowl", parts, "top")


def cup(rng) -> Item:
    """Cup on a saucer: saucer (lathe, r 7 cm), cup (lathe vessel r U[.035, .045]), a handle (bevelled box)."""
    rc = U(rng, 0.035, 0.045)
    parts = [
        lathe((0, 0, 0), [(0, 0), (0.05, 0), (0.07, 0.012), (0.068, 0.015), (0.045, 0.006), (0, 0.006)], "ceramic")
    ]
    parts.append(lathe((0, 0, 0.006), vessel_profile([rc * 0.8, rc, rc], [0.0, 0.03, 0.08], 0.004, 0.006), "ceramic"))
    parts.append(rbox((rc + 0.008, 0, 0.05), (0.02, 0.008, 0.045), 0.003, "ceramic"))
    return Item("cup", parts, "top")


def bottle(rng, glass: bool = False) -> Item:
    """Bottle: body (lathe, r U[.03, .045], U[.2, .3] high) and cap; glass when the room has glass, else
    ceramic."""
    r, h = U(rng, 0.03, 0.045), U(rng, 0.2, 0.3)
    prof = [(0, 0), (r, 0), (r, h * 0.6), (0.012, h * 0.8), (0.012, h), (0, h)]
    parts = [lathe((0, 0, 0), prof, "glass" if glass else "ceramic")]
    parts.append(cyl((0, 0, h + 0.01), 0.014, 0.02, "metal"))
    return Item("bottle", parts, "top")


def laptop(rng) -> Item:
    """Laptop, open: base U[.3, .36] x U[.21, .25] x 1.8 cm, a keyboard inset, a 6 mm lid at U[100, 115] deg."""
    w, d = U(rng, 0.3, 0.36), U(rng, 0.21, 0.25)
    parts = [rbox((0, 0, 0.009), (w, d, 0.018), 0.004, "metal")]
    parts.append(box((0, 0.02, 0.0185), (w - 0.04, d * 0.45, 0.001), "plastic"))
    ang = math.radians(U(rng, 10, 25))
    lid = rbox((0, 0, d / 2), (w, 0.006, d), 0.002, "metal", R=rot("x", ang))  # tilted back (towards -y)
    lid_T = lid.T.copy()
    lid_T[:3, 3] = (0, -d / 2 + 0.003 - math.sin(ang) * d / 2, 0.018 + math.cos(ang) * d / 2 - 0.002)
    parts.append(LocalPart("rbox", lid_T, lid.dims, (), "metal"))
    return Item("laptop", parts, "top")


def candle(rng) -> Item:
    """Candle in a holder: holder (lathe, r 4 cm), candle (cylinder r 1-1.5 cm, 8-20 cm)."""
    h, r = U(rng, 0.08, 0.2), U(rng, 0.01, 0.015)
    parts = [lathe((0, 0, 0), [(0, 0), (0.04, 0), (0.04, 0.008), (0.018, 0.02), (0.018, 0.035), (0, 0.035)], "metal")]
    parts.append(cyl((0, 0, 0.035 + h / 2), r, h, "ceramic"))
    return Item("candle", parts, "top")


def storage_box(rng) -> Item:
    """Storage box with a lid: body U[.2, .4] x U[.15, .3] x U[.1, .25] (bevel 5 mm), lid 1.5 cm, a knob."""
    w, d, h = U(rng, 0.2, 0.4), U(rng, 0.15, 0.3), U(rng, 0.1, 0.25)
    parts = [
        rbox((0, 0, h / 2), (w, d, h), 0.005, "paper0"),
        rbox((0, 0, h + 0.0075), (w + 0.006, d + 0.006, 0.015), 0.004, "paper1"),
    ]
    parts.append(sph((0, 0, h + 0.015 + 0.008), 0.01, "metal"))
    return Item("storage_box", parts, "top")


# ------------------------------------------------------------------------------------------------ registry
CATEGORIES: dict[str, Callable[..., Item]] = {
    "chair": chair,
    "stool": stool,
    "armchair": armchair,
    "sofa": sofa,
    "office_chair": office_chair,
    "table": table,
    "coffee_table": coffee_table,
    "side_table": side_table,
    "desk": desk,
    "bed": bed,
    "nightstand": nightstand,
    "dresser": dresser,
    "wardrobe": wardrobe,
    "bookshelf": bookshelf,
    "tv_stand": tv_stand,
    "tv": tv,
    "monitor": monitor,
    "rug": rug,
    "floor_lamp": floor_lamp,
    "table_lamp": table_lamp,
    "ceiling_lamp": ceiling_lamp,
    "picture": picture,
    "mirror": mirror,
    "wall_cabinet": wall_cabinet,
    "kitchen_counter": kitchen_counter,
    "fridge": fridge,
    "toilet": toilet,
    "bathtub": bathtub,
    "vanity": vanity,
    "plant": plant,
    "plant_small": lambda rng: plant(rng, small=True),
    "books": books,
    "vase": vase,
    "bowl": bowl,
    "cup": cup,
    "bottle": bottle,
    "laptop": laptop,
    "candle": candle,
    "storage_box": storage_box,
}
"""Category -> generator(rng, ...) -> Item (curtains, door, window and skirting are built by the shell and
placement code from the room's openings)."""


def make_item(rng: np.random.Generator, category: str, **kwargs) -> Item:
    """The Item of ``category`` (keys of CATEGORIES, or "curtains"), re-centred so that its local AABB is centred
    on x = y = 0 with its bottom at z = 0 (wall items: its back at y = -depth/2)."""
    gen = curtains if category == "curtains" else CATEGORIES[category]
    item = gen(rng, **kwargs)
    lo, hi = item.aabb()
    shift = np.array([-(lo[0] + hi[0]) / 2, -(lo[1] + hi[1]) / 2, -lo[2]])
    if np.allclose(shift, 0.0, atol=1e-12):
        return item
    S = _T(None, shift)
    item.parts = [LocalPart(p.shape, S @ p.T, p.dims, p.profile, p.role) for p in item.parts]
    item.tops = [
        Top(t.x0 + shift[0], t.x1 + shift[0], t.y0 + shift[1], t.y1 + shift[1], t.z + shift[2], t.clear)
        for t in item.tops
    ]
    return item
