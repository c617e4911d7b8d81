"""Part shapes of the scene model: their parameters, exact bounding boxes and signed distances (pure numpy).

Every part of a room object is one of these solids, given in the part's own frame (``T_world_part`` maps it to
the world, metres):

    ========== ======================= ======================================================================
    shape      dims                    solid (part frame)
    ========== ======================= ======================================================================
    box        (dx, dy, dz)            the box of full extents d, centred on the origin
    rbox       (dx, dy, dz, r)         that box with every edge and corner rounded to radius r: the points
                                       within r of the box of extents d - 2r (0 < r <= min(d) / 2)
    cylinder   (radius, height)        axis local z, centred
    sphere     (radius,)               centred
    plane      (sx, sy)                the rectangle in local z = 0, normal +z (no thickness, no inside)
    lathe      ()                      ``profile`` = a closed simple polygon of (r, z) vertices (r >= 0,
                                       counter-clockwise with r to the right and z up), rotated about local z:
                                       {(r cos a, r sin a, z) : (r, z) in the polygon}
    extrude    (height,)               ``profile`` = a closed simple polygon of (x, y) vertices,
                                       counter-clockwise seen from +z, times z in [-height/2, height/2]
    ========== ======================= ======================================================================

:func:`world_aabb` is exact for every shape (not a bound): the box of the rotated solid itself.
:func:`sdf` is the exact Euclidean signed distance (negative inside; the plane has no inside, its distance is
unsigned). Exactness: box, rbox, sphere and cylinder have closed forms; a lathe is a solid of revolution, so its
distance is the 2-D distance of (|p_xy|, z) to the polygon; an extrusion's is the 2-D polygon distance combined
with the slab |z| <= h/2.

Example:
    >>> import numpy as np
    >>> lo, hi = world_aabb("rbox", (1.0, 0.5, 0.2, 0.05), (), np.eye(4))
    >>> hi.tolist()
    [0.5, 0.25, 0.1]
    >>> float(sdf("lathe", (), ((0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)), np.array([[2.0, 0.0, 0.5]]))[0])
    1.0
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "PROFILE_SHAPES",
    "SHAPE_DIMS",
    "check_part",
    "local_aabb",
    "polygon_area",
    "polygon_is_simple",
    "polygon_sdf",
    "sdf",
    "world_aabb",
]

SHAPE_DIMS = {"box": 3, "rbox": 4, "cylinder": 2, "sphere": 1, "plane": 2, "lathe": 0, "extrude": 1}
"""Shape -> number of dims."""
PROFILE_SHAPES = ("lathe", "extrude")
"""Shapes that take a 2-D profile polygon (others take none)."""
MAX_PROFILE = 256
"""Most vertices of a profile polygon."""
_AREA_EPS = 1e-10
"""Smallest signed area (m^2) of a profile polygon: below it the polygon is degenerate or clockwise."""


# ------------------------------------------------------------------------------------------------ polygons
def polygon_area(poly) -> float:
    """Signed area of a closed polygon (V, 2) (shoelace): positive when counter-clockwise."""
    p = np.asarray(poly, dtype=np.float64)
    x, y = p[:, 0], p[:, 1]
    return float(0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def _segments_cross(a, b, c, d) -> bool:
    """Whether closed segments ab and cd share a point (orientation tests; collinear overlaps count)."""

    def orient(p, q, r):
        v = (q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0])
        return 0 if abs(v) < 1e-15 else (1 if v > 0 else -1)

    def on(p, q, r):  # r on segment pq, given collinear
        return (
            min(p[0], q[0]) - 1e-15 <= r[0] <= max(p[0], q[0]) + 1e-15
            and min(p[1], q[1]) - 1e-15 <= r[1] <= max(p[1], q[1]) + 1e-15
        )

    o1, o2, o3, o4 = orient(a, b, c), orient(a, b, d), orient(c, d, a), orient(c, d, b)
    if o1 != o2 and o3 != o4 and 0 not in (o1, o2, o3, o4):
        return True
    return (
        (o1 == 0 and on(a, b, c)) or (o2 == 0 and on(a, b, d)) or (o3 == 0 and on(c, d, a)) or (o4 == 0 and on(c, d, b))
    )


def polygon_is_simple(poly) -> bool:
    """Whether a closed polygon (V, 2) has distinct consecutive vertices and no two edges meet except
    consecutive edges at their shared vertex (O(V^2))."""
    p = [tuple(map(float, q)) for q in poly]
    n = len(p)
    if n < 3:
        return False
    edges = [(p[i], p[(i + 1) % n]) for i in range(n)]
    if any(a == b for a, b in edges):
        return False
    for i in range(n):
        for j in range(i + 1, n):
            if j == i + 1 or (i == 0 and j == n - 1):  # neighbours share one vertex: check they do not fold back
                a, b = edges[i]
                c, d = edges[j]
                shared, other_i, other_j = (b, a, d) if j == i + 1 else (a, b, c)
                u = (other_i[0] - shared[0], other_i[1] - shared[1])
                w = (other_j[0] - shared[0], other_j[1] - shared[1])
                cross = u[0] * w[1] - u[1] * w[0]
                if abs(cross) < 1e-15 and u[0] * w[0] + u[1] * w[1] > 0:
                    return False
                continue
            if _segments_cross(*edges[i], *edges[j]):
                return False
    return True


def polygon_sdf(poly, q) -> np.ndarray:
    """Signed distance (Q,) of 2-D points q (Q, 2) to a closed simple polygon (V, 2): negative inside.

    Distance: the smallest distance to an edge; sign: the even-odd crossing rule on a horizontal ray.
    """
    p = np.asarray(poly, dtype=np.float64)  # (V, 2)
    q = np.asarray(q, dtype=np.float64).reshape(-1, 2)  # (Q, 2)
    a, b = p, np.roll(p, -1, axis=0)  # edges a -> b, (V, 2)
    e = b - a  # (V, 2)
    w = q[:, None, :] - a[None]  # (Q, V, 2)
    t = np.clip(np.einsum("qvk,vk->qv", w, e) / np.maximum(np.einsum("vk,vk->v", e, e), 1e-300), 0.0, 1.0)
    d2 = np.sum((w - t[..., None] * e[None]) ** 2, axis=-1)  # (Q, V)
    dist = np.sqrt(d2.min(axis=1))
    ya, yb = a[None, :, 1], b[None, :, 1]
    qy = q[:, 1:2]
    straddle = (ya > qy) != (yb > qy)  # (Q, V)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_cross = a[None, :, 0] + (qy - ya) / (yb - ya) * e[None, :, 0]
    inside = np.sum(straddle & (q[:, 0:1] < x_cross), axis=1) % 2 == 1
    return np.where(inside, -dist, dist)


# ------------------------------------------------------------------------------------------------ validation
def check_part(shape: str, dims, profile) -> str | None:
    """What is wrong with a part's parameters (None: nothing), as 'field: expected ...' text."""
    if shape not in SHAPE_DIMS:
        return f"shape: expected one of {sorted(SHAPE_DIMS)}"
    n = SHAPE_DIMS[shape]
    if len(dims) != n or not all(math.isfinite(d) and d > 0 for d in dims):
        return f"dims: expected {n} positive numbers for a {shape}"
    if shape == "rbox" and not dims[3] <= min(dims[:3]) / 2 + 1e-12:
        return "dims: expected a bevel radius r <= min(dx, dy, dz) / 2 for an rbox"
    if shape not in PROFILE_SHAPES:
        return None if len(profile) == 0 else f"profile: expected no profile for a {shape}"
    if not 3 <= len(profile) <= MAX_PROFILE or any(len(v) != 2 for v in profile):
        return f"profile: expected 3..{MAX_PROFILE} (x, y) vertices for a {shape}"
    if shape == "lathe" and any(v[0] < 0 for v in profile):
        return "profile: expected r >= 0 at every vertex of a lathe profile"
    if polygon_area(profile) <= _AREA_EPS:
        return "profile: expected a counter-clockwise polygon of positive area"
    if not polygon_is_simple(profile):
        return "profile: expected a simple polygon (no edge crossing another)"
    return None


# ------------------------------------------------------------------------------------------------ bounds
def local_aabb(shape: str, dims, profile) -> tuple[np.ndarray, np.ndarray]:
    """AABB (lo (3,), hi (3,)) of the solid in its own frame."""
    d = np.asarray(dims, dtype=np.float64)
    if shape in ("box", "rbox"):
        h = d[:3] / 2
    elif shape == "cylinder":
        h = np.array([d[0], d[0], d[1] / 2])
    elif shape == "sphere":
        h = np.full(3, d[0])
    elif shape == "plane":
        h = np.array([d[0] / 2, d[1] / 2, 0.0])
    elif shape == "lathe":
        p = np.asarray(profile, dtype=np.float64)
        rmax = p[:, 0].max()
        return np.array([-rmax, -rmax, p[:, 1].min()]), np.array([rmax, rmax, p[:, 1].max()])
    elif shape == "extrude":
        p = np.asarray(profile, dtype=np.float64)
        return np.array([*p.min(axis=0), -d[0] / 2]), np.array([*p.max(axis=0), d[0] / 2])
    else:
        raise ValueError(f"part shape = {shape!r}: expected one of {sorted(SHAPE_DIMS)}")
    return -h, h


def world_aabb(shape: str, dims, profile, T_world_part) -> tuple[np.ndarray, np.ndarray]:
    """Exact world AABB (lo (3,), hi (3,)) of a part: the bounding box of the transformed solid itself.

    box: t +- |R| h; rbox: t +- (|R| (h - r) + r) (a box swept by a sphere); sphere: t +- r; cylinder and lathe:
    a circle of radius r at height z about the unit axis a = R e_z spans a_i z +- r sqrt(1 - a_i^2) along world
    axis i, which is linear in (r, z) along a profile edge, so the extremes lie at profile vertices (a cylinder is
    the lathe of a rectangle); plane and extrude: the transformed vertices (polytopes).
    """
    T = np.asarray(T_world_part, dtype=np.float64)
    R, t = T[:3, :3], T[:3, 3]
    d = np.asarray(dims, dtype=np.float64)
    if shape == "box":
        ext = np.abs(R) @ (d / 2)
    elif shape == "rbox":
        ext = np.abs(R) @ (d[:3] / 2 - d[3]) + d[3]
    elif shape == "sphere":
        ext = np.full(3, d[0])
    elif shape == "plane":
        ext = np.abs(R) @ np.array([d[0] / 2, d[1] / 2, 0.0])
    elif shape in ("cylinder", "lathe"):
        if shape == "cylinder":
            prof = np.array([[0.0, -d[1] / 2], [d[0], -d[1] / 2], [d[0], d[1] / 2], [0.0, d[1] / 2]])
        else:
            prof = np.asarray(profile, dtype=np.float64)
        a = R[:, 2]
        s = np.sqrt(np.clip(1.0 - a * a, 0.0, 1.0))  # (3,)
        hi = (prof[:, 1:2] * a[None] + prof[:, 0:1] * s[None]).max(axis=0)  # (V, 3) -> (3,)
        lo = (prof[:, 1:2] * a[None] - prof[:, 0:1] * s[None]).min(axis=0)
        return t + lo, t + hi
    elif shape == "extrude":
        p = np.asarray(profile, dtype=np.float64)
        h = d[0] / 2
        verts = np.concatenate([np.c_[p, np.full(len(p), -h)], np.c_[p, np.full(len(p), h)]])  # (2V, 3)
        w = verts @ R.T + t
        return w.min(axis=0), w.max(axis=0)
    else:
        raise ValueError(f"part shape = {shape!r}: expected one of {sorted(SHAPE_DIMS)}")
    return t - ext, t + ext


# ------------------------------------------------------------------------------------------------ distances
def _box_sdf(p: np.ndarray, h: np.ndarray) -> np.ndarray:
    q = np.abs(p) - h
    return np.linalg.norm(np.maximum(q, 0.0), axis=-1) + np.minimum(q.max(axis=-1), 0.0)


def _slab_combine(d2: np.ndarray, dz: np.ndarray) -> np.ndarray:
    """Exact distance to (2-D region) x (slab), from the 2-D signed distance d2 and |z| - h/2."""
    q = np.stack([d2, dz], axis=-1)
    return np.linalg.norm(np.maximum(q, 0.0), axis=-1) + np.minimum(q.max(axis=-1), 0.0)


def sdf(shape: str, dims, profile, p_part) -> np.ndarray:
    """Signed distance (N,) of points p_part (N, 3) in the part frame to the part's solid (m; < 0 inside).

    The plane's distance is unsigned (it bounds nothing).
    """
    p = np.asarray(p_part, dtype=np.float64).reshape(-1, 3)
    d = np.asarray(dims, dtype=np.float64)
    if shape == "box":
        return _box_sdf(p, d / 2)
    if shape == "rbox":
        return _box_sdf(p, d[:3] / 2 - d[3]) - d[3]
    if shape == "sphere":
        return np.linalg.norm(p, axis=-1) - d[0]
    if shape == "cylinder":
        return _slab_combine(np.linalg.norm(p[:, :2], axis=-1) - d[0], np.abs(p[:, 2]) - d[1] / 2)
    if shape == "plane":
        q = np.stack([np.abs(p[:, 0]) - d[0] / 2, np.abs(p[:, 1]) - d[1] / 2], axis=-1)
        return np.hypot(np.linalg.norm(np.maximum(q, 0.0), axis=-1), p[:, 2])
    if shape == "lathe":
        return polygon_sdf(profile, np.stack([np.linalg.norm(p[:, :2], axis=-1), p[:, 2]], axis=-1))
    if shape == "extrude":
        return _slab_combine(polygon_sdf(profile, p[:, :2]), np.abs(p[:, 2]) - d[0] / 2)
    raise ValueError(f"part shape = {shape!r}: expected one of {sorted(SHAPE_DIMS)}")
