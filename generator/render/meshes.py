"""Polygon meshes of the part shapes (pure numpy): vertices, faces, exact vertex normals, UVs in metres.

One builder per shape of ``generator.spec.shapes`` (same frames and parameters). Each returns a :class:`Mesh` whose
vertices lie on the analytic surface, whose per-vertex normals are the analytic surface normals there (vertices
are duplicated where the surface has a crease, so per-vertex normals suffice: the backend sets them as custom
normals and shades smoothly), and whose per-face-corner UVs are metres along the surface, **anchored to the world
origin**: ``origin`` (3,) is the world origin seen from the part, R^T t of T_world_part = [R t] (``uv_origin``), and
the UVs are taken of q = p + origin = R^T p_world, so that parts with the same rotation (the boxes of one wall, the
slats of a shelf) continue each other's texture across their common planes:

    * box, plane, extrude caps, cylinder caps: planar, u = q.t, v = q.b with (t, b) fixed per outward face normal
      and t x b = n (``PLANAR_AXES``: no face is mirrored, so a tangent-space normal map stays right-handed);
    * rbox: per face, the planar axes of that face, with the bevel unrolled (p's coordinate past the flat part's
      half extent a becomes +-(a + r theta), theta the bevel angle), then shifted by origin like a box face;
    * cylinder side and lathe: u = r phi (arc length at the vertex's radius r, azimuth phi from +x,
      unwrapped: a seam at phi = 0), v = q_z (cylinder) or the profile's arc length from its first vertex plus
      origin_z (lathe);
    * extrude sides: u = the perimeter's arc length from the first vertex, v = q_z;
    * sphere: u = r phi at the equator, v = r * latitude (stretched along u towards the poles; not shifted).

Faceting: curved surfaces are inscribed polygons with ``SEGMENTS`` steps per turn, so a point of a face lies
at most r (1 - cos(pi / SEGMENTS)) inside the analytic surface (0.21 % of r); rbox bevels use ``BEVEL_STEPS``
steps per quarter turn (at most r (1 - cos(pi / (4 BEVEL_STEPS))) = 0.77 % of r inside).

Example:
    >>> m = part_mesh("rbox", (1.0, 0.6, 0.4, 0.05), ())
    >>> m.vertices.min(axis=0).round(9).tolist(), m.vertices.max(axis=0).round(9).tolist()
    ([-0.5, -0.3, -0.2], [0.5, 0.3, 0.2])
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from generator.spec.shapes import SHAPE_DIMS

__all__ = ["BEVEL_STEPS", "PLANAR_AXES", "SEGMENTS", "Mesh", "part_mesh", "uv_origin"]

SEGMENTS = 48
"""Azimuth steps per full turn of cylinders, spheres and lathes."""
BEVEL_STEPS = 3
"""Steps per 45 degrees of an rbox bevel (a quarter turn has 2 * BEVEL_STEPS faces)."""

PLANAR_AXES = {
    (0, 1): ((0, 1, 0), (0, 0, 1)),  # +x: (y, z)
    (0, -1): ((0, -1, 0), (0, 0, 1)),  # -x: (-y, z)
    (1, 1): ((-1, 0, 0), (0, 0, 1)),  # +y: (-x, z)
    (1, -1): ((1, 0, 0), (0, 0, 1)),  # -y: (x, z)
    (2, 1): ((1, 0, 0), (0, 1, 0)),  # +z: (x, y)
    (2, -1): ((-1, 0, 0), (0, 1, 0)),  # -z: (-x, y)
}
"""(axis, sign) of an outward face normal -> the UV axes (t, b), t x b = n."""


@dataclass(frozen=True)
class Mesh:
    """A polygon mesh in the part frame (metres)."""

    vertices: np.ndarray
    """(V, 3) positions on the analytic surface."""
    normals: np.ndarray
    """(V, 3) unit outward normals of the analytic surface at the vertices."""
    faces: tuple[tuple[int, ...], ...]
    """Vertex indices per face, counter-clockwise seen from outside."""
    uvs: tuple[tuple[tuple[float, float], ...], ...]
    """Per face, one (u, v) in metres per corner, in the face's vertex order."""

    def face_centres(self) -> np.ndarray:
        """(F, 3) mean of each face's vertices."""
        return np.array([self.vertices[list(f)].mean(axis=0) for f in self.faces])


class _Builder:
    def __init__(self):
        self.v: list = []
        self.n: list = []
        self.f: list = []
        self.uv: list = []

    def vert(self, p, n) -> int:
        x, y, z = (float(c) for c in n)
        length = math.sqrt(x * x + y * y + z * z)
        self.v.append(tuple(float(c) for c in p))
        self.n.append((x / length, y / length, z / length))
        return len(self.v) - 1

    def verts(self, p: np.ndarray, n: np.ndarray) -> np.ndarray:
        """Append (..., 3) positions with (..., 3) normals (normalised here); their indices, shaped (...)."""
        shape = np.shape(p)[:-1]
        p, n = np.asarray(p, dtype=np.float64).reshape(-1, 3), np.asarray(n, dtype=np.float64).reshape(-1, 3)
        start = len(self.v)
        self.v.extend(map(tuple, p.tolist()))
        self.n.extend(map(tuple, (n / np.sqrt((n * n).sum(axis=1, keepdims=True))).tolist()))
        return np.arange(start, len(self.v)).reshape(shape)

    def face(self, idx, uvs) -> None:
        self.f.append(tuple(int(i) for i in idx))
        self.uv.append(tuple((float(u), float(v)) for u, v in uvs))

    def mesh(self) -> Mesh:
        return Mesh(np.array(self.v), np.array(self.n), tuple(self.f), tuple(self.uv))


def _planar_uvs(p: np.ndarray, normal_axis: int, sign: int, origin) -> np.ndarray:
    """(..., 2) metres of (..., 3) part-frame points on a planar face: :func:`_planar_uv` of each."""
    t, b = PLANAR_AXES[(normal_axis, sign)]
    q = np.asarray(p, dtype=np.float64) + origin
    return np.stack([q @ np.asarray(t, dtype=np.float64), q @ np.asarray(b, dtype=np.float64)], axis=-1)


def _planar_uv(p, normal_axis: int, sign: int, origin) -> tuple[float, float]:
    """(u, v) metres of part-frame point p on a planar face with outward normal sign * e_axis: (p + origin) on the
    face's axes (``PLANAR_AXES``)."""
    t, b = PLANAR_AXES[(normal_axis, sign)]
    q = np.asarray(p, dtype=np.float64) + origin
    return float(np.dot(q, t)), float(np.dot(q, b))


# ------------------------------------------------------------------------------------------------ builders
def _rbox(dims, profile, origin) -> Mesh:
    """Six face grids of the rounded box; vertex p = c + r n with c = clamp(q, -a, a), n = (q - c)/|q - c| for a
    grid point q on the outer box of half extents h = a + r. Grid lines on a face run at +-a and, on the bevel,
    at +-(a + r tan theta_j), theta_j = j 45deg / BEVEL_STEPS, so bevel steps are equal in angle and the grid
    lines of neighbouring faces meet at 45 degrees exactly (at q = +-h, computed the same way on both faces)."""
    h = np.asarray(dims[:3], dtype=np.float64) / 2
    r = float(dims[3])
    a = h - r
    k = BEVEL_STEPS
    tans = [math.tan(math.radians(45.0 * j / k)) for j in range(1, k)]

    def axis_values(i: int) -> list[float]:
        pos = [a[i]] + [a[i] + r * t for t in tans] + [h[i]]
        return [-x for x in reversed(pos)] + pos if a[i] > 0 else [-x for x in reversed(pos[1:])] + [0.0] + pos[1:]

    def unroll(x: list[float], i: int) -> np.ndarray:
        x = np.asarray(x)
        excess = np.abs(x) - a[i]
        return np.where(excess <= 0, x, np.copysign(a[i] + r * np.arctan2(np.maximum(excess, 0.0), r), x))

    b = _Builder()
    for axis in range(3):
        for sign in (1, -1):
            u_ax, v_ax = [i for i in range(3) if i != axis]
            us, vs = axis_values(u_ax), axis_values(v_ax)
            q = np.zeros((len(us), len(vs), 3))  # the grid points on the outer box's face
            q[..., axis] = sign * h[axis]
            q[..., u_ax], q[..., v_ax] = np.meshgrid(us, vs, indexing="ij")
            c = np.clip(q, -a, a)
            n = q - c
            ids = b.verts(c + r * n / np.linalg.norm(n, axis=-1, keepdims=True), n).tolist()
            g = np.zeros_like(q)  # the unrolled grid points, on the face's planar axes
            g[..., u_ax], g[..., v_ax] = np.meshgrid(unroll(us, u_ax), unroll(vs, v_ax), indexing="ij")
            uv = _planar_uvs(g, axis, sign, origin).tolist()
            # (u_ax, v_ax) is counter-clockwise seen from +axis when (axis, u_ax, v_ax) is cyclic
            flip = (sign > 0) != ((u_ax - axis) % 3 == 1)
            for iu in range(len(us) - 1):
                for iv in range(len(vs) - 1):
                    corners = [(iu, iv), (iu + 1, iv), (iu + 1, iv + 1), (iu, iv + 1)]
                    if flip:
                        corners = corners[::-1]
                    b.face([ids[i][j] for i, j in corners], [uv[i][j] for i, j in corners])
    return b.mesh()


def _box(dims, profile, origin) -> Mesh:
    h = np.asarray(dims, dtype=np.float64) / 2
    b = _Builder()
    for axis in range(3):
        for sign in (1, -1):
            u_ax, v_ax = [i for i in range(3) if i != axis]
            n = np.zeros(3)
            n[axis] = sign
            corners = []
            for su, sv in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                p = np.zeros(3)
                p[axis], p[u_ax], p[v_ax] = sign * h[axis], su * h[u_ax], sv * h[v_ax]
                corners.append(p)
            if (sign > 0) != ((u_ax - axis) % 3 == 1):
                corners = corners[::-1]
            ids = [b.vert(p, n) for p in corners]
            b.face(ids, [_planar_uv(p, axis, sign, origin) for p in corners])
    return b.mesh()


def _plane(dims, profile, origin) -> Mesh:
    sx, sy = dims[0] / 2, dims[1] / 2
    b = _Builder()
    corners = [(-sx, -sy, 0.0), (sx, -sy, 0.0), (sx, sy, 0.0), (-sx, sy, 0.0)]
    ids = [b.vert(p, (0, 0, 1)) for p in corners]
    b.face(ids, [_planar_uv(p, 2, 1, origin) for p in corners])
    return b.mesh()


def _revolve(b: _Builder, prof: np.ndarray, closed: bool, v0: float = 0.0) -> None:
    """Surface of revolution of the profile polyline prof (V, 2) of (r, z) about z: one band of quads per edge
    (triangles where an end lies on the axis; edges on the axis are skipped), each band with its own vertices
    (profile corners are creases), normals (n_r cos phi, n_r sin phi, n_z) from the edge's outward normal
    (dz, -dr)/|d| (counter-clockwise profile), UVs (r phi, v0 + arc length)."""
    n = SEGMENTS
    phis = [2 * math.pi * j / n for j in range(n + 1)]
    edges = len(prof) if closed else len(prof) - 1
    s = float(v0)
    for e in range(edges):
        (r0, z0), (r1, z1) = prof[e], prof[(e + 1) % len(prof)]
        length = math.hypot(r1 - r0, z1 - z0)
        s0, s = s, s + length
        if r0 == 0.0 and r1 == 0.0:
            continue
        nr, nz = (z1 - z0) / length, -(r1 - r0) / length

        def ring(r, z, phis_, nr=nr, nz=nz):
            cos, sin = np.array([math.cos(p) for p in phis_]), np.array([math.sin(p) for p in phis_])
            p = np.stack([r * cos, r * sin, np.full_like(cos, z)], axis=-1)
            return b.verts(p, np.stack([nr * cos, nr * sin, np.full_like(cos, nz)], axis=-1)).tolist()

        mids = [(phis[j] + phis[j + 1]) / 2 for j in range(n)]
        if r0 == 0.0:  # apex at the start: one vertex per segment (its own normal), triangles
            apex, far = ring(0.0, z0, mids), ring(r1, z1, phis[:n])
            for j in range(n):
                b.face((apex[j], far[(j + 1) % n], far[j]), ((0.0, s0), (r1 * phis[j + 1], s), (r1 * phis[j], s)))
        elif r1 == 0.0:  # apex at the end
            near, apex = ring(r0, z0, phis[:n]), ring(0.0, z1, mids)
            for j in range(n):
                b.face((near[j], near[(j + 1) % n], apex[j]), ((r0 * phis[j], s0), (r0 * phis[j + 1], s0), (0.0, s)))
        else:
            near, far = ring(r0, z0, phis[:n]), ring(r1, z1, phis[:n])
            for j in range(n):
                jn = (j + 1) % n
                b.face(
                    (near[j], near[jn], far[jn], far[j]),
                    ((r0 * phis[j], s0), (r0 * phis[j + 1], s0), (r1 * phis[j + 1], s), (r1 * phis[j], s)),
                )


def _lathe(dims, profile, origin) -> Mesh:
    b = _Builder()
    _revolve(b, np.asarray(profile, dtype=np.float64), closed=True, v0=float(origin[2]))
    return b.mesh()


def _cylinder(dims, profile, origin) -> Mesh:
    """The lathe of the rectangle (0, -h/2) (r, -h/2) (r, h/2) (0, h/2): side v = z + origin_z (not the profile's
    arc length), caps planar."""
    r, hh = float(dims[0]), float(dims[1]) / 2
    b = _Builder()
    _revolve(b, np.array([[0.0, -hh], [r, -hh], [r, hh], [0.0, hh]]), closed=True)
    m = b.mesh()
    caps = {sign: _planar_uvs(m.vertices, 2, sign, origin).tolist() for sign in (1, -1)}
    z, nz, oz = m.vertices[:, 2].tolist(), m.normals[:, 2].tolist(), float(origin[2])
    uvs = []
    for face, uv in zip(m.faces, m.uvs):
        if abs(nz[face[0]]) > 0.5:  # caps: planar
            planar = caps[1 if nz[face[0]] > 0 else -1]
            uvs.append(tuple(tuple(planar[i]) for i in face))
        else:
            uvs.append(tuple((u, z[i] + oz) for (u, _), i in zip(uv, face)))
    return Mesh(m.vertices, m.normals, m.faces, tuple(uvs))


def _sphere(dims, profile, origin) -> Mesh:
    r = float(dims[0])
    n, m = SEGMENTS, SEGMENTS // 2
    b = _Builder()
    lat = [math.pi * j / m - math.pi / 2 for j in range(m + 1)]
    phis = [2 * math.pi * i / n for i in range(n + 1)]

    cos, sin = np.array([math.cos(p) for p in phis[:n]]), np.array([math.sin(p) for p in phis[:n]])

    def ring(j):
        c, s = math.cos(lat[j]), math.sin(lat[j])
        p = np.stack([r * c * cos, r * c * sin, np.full_like(cos, r * s)], axis=-1)
        return b.verts(p, p).tolist()

    rings = {j: ring(j) for j in range(1, m)}
    for i in range(n):
        mid = (phis[i] + phis[i + 1]) / 2
        south = b.vert((0, 0, -r), (0, 0, -1))
        b.face(
            (south, rings[1][(i + 1) % n], rings[1][i]),
            ((r * mid, r * lat[0]), (r * phis[i + 1], r * lat[1]), (r * phis[i], r * lat[1])),
        )
        north = b.vert((0, 0, r), (0, 0, 1))
        b.face(
            (rings[m - 1][i], rings[m - 1][(i + 1) % n], north),
            ((r * phis[i], r * lat[m - 1]), (r * phis[i + 1], r * lat[m - 1]), (r * mid, r * lat[m])),
        )
        for j in range(1, m - 1):
            b.face(
                (rings[j][i], rings[j][(i + 1) % n], rings[j + 1][(i + 1) % n], rings[j + 1][i]),
                (
                    (r * phis[i], r * lat[j]),
                    (r * phis[i + 1], r * lat[j]),
                    (r * phis[i + 1], r * lat[j + 1]),
                    (r * phis[i], r * lat[j + 1]),
                ),
            )
    return b.mesh()


def _extrude(dims, profile, origin) -> Mesh:
    """Caps (one n-gon each, planar UVs) and one quad per polygon edge (its own vertices: flat sides)."""
    p = np.asarray(profile, dtype=np.float64)
    h = float(dims[0]) / 2
    V = len(p)
    b = _Builder()
    top = [b.vert((x, y, h), (0, 0, 1)) for x, y in p]
    b.face(top, [_planar_uv((x, y, h), 2, 1, origin) for x, y in p])
    bottom = [b.vert((x, y, -h), (0, 0, -1)) for x, y in p]
    b.face(bottom[::-1], [_planar_uv((x, y, -h), 2, -1, origin) for x, y in p[::-1]])
    s = 0.0
    for i in range(V):
        (x0, y0), (x1, y1) = p[i], p[(i + 1) % V]
        length = math.hypot(x1 - x0, y1 - y0)
        n = ((y1 - y0) / length, -(x1 - x0) / length, 0.0)
        ids = [b.vert((x0, y0, -h), n), b.vert((x1, y1, -h), n), b.vert((x1, y1, h), n), b.vert((x0, y0, h), n)]
        z0, z1 = -h + float(origin[2]), h + float(origin[2])
        b.face(ids, ((s, z0), (s + length, z0), (s + length, z1), (s, z1)))
        s += length
    return b.mesh()


_BUILDERS = {
    "box": _box,
    "rbox": _rbox,
    "cylinder": _cylinder,
    "sphere": _sphere,
    "plane": _plane,
    "lathe": _lathe,
    "extrude": _extrude,
}
assert set(_BUILDERS) == set(SHAPE_DIMS)


def part_mesh(shape: str, dims, profile, origin=(0.0, 0.0, 0.0)) -> Mesh:
    """The mesh of a part shape (``generator.spec.shapes`` parameters) in the part frame (module docstring).

    ``origin`` (3,): the world origin seen from the part, R^T t of its T_world_part = [R t] (``uv_origin``), to
    which the UVs are anchored; the default (0, 0, 0) gives UVs in the part's own frame.
    """
    try:
        builder = _BUILDERS[shape]
    except KeyError:
        raise ValueError(f"part shape = {shape!r}: expected one of {sorted(_BUILDERS)}") from None
    return builder(tuple(float(d) for d in dims), profile, np.asarray(origin, dtype=np.float64).reshape(3))


def uv_origin(T_world_part) -> np.ndarray:
    """The world origin seen from a part, R^T t (3,) of T_world_part = [R t] (4, 4): the anchor of its UVs
    (p_part + R^T t = R^T p_world).

    Example:
        >>> uv_origin(((1, 0, 0, 2.0), (0, 0, -1, 0.5), (0, 1, 0, 1.0), (0, 0, 0, 1))).tolist()
        [2.0, 1.0, -0.5]
    """
    T = np.asarray(T_world_part, dtype=np.float64).reshape(4, 4)
    return T[:3, :3].T @ T[:3, 3]
