"""Test reference for where a world point lies on an object's parts, and the UV the backend's contract gives it.

Written here from the contract stated in generator.render.meshes (not from its code): UVs in metres along the surface,
anchored to the world origin seen from the part, o = R^T t of T_world_part = [R t], with q = p_part + o:

    plane, box faces, cylinder / extrusion caps   (q.t, q.b) of the face's axes (``AXES``)
    rbox                                          per face (the dominant axis of p - clamp(p, -a, a)) the box-face
                                                  rule, the bevel unrolled: a coordinate past the flat half extent a
                                                  becomes +-(a + r theta), theta the bevel angle
    cylinder side                                 (r theta, q_z), theta = atan2(y, x) in [0, 2 pi)
    sphere                                        (r theta, r latitude)
    lathe                                         (rho theta, o_z + the profile's arc length to the nearest point)
    extrusion side                                (the perimeter's arc length to the nearest point, q_z)

Which part a point is on: the part of the object with the smallest |signed distance| (generator.spec.shapes.sdf, exact;
tested against meshes in test_shapes.py).
"""

from __future__ import annotations

import numpy as np

# UV axes (t, b) per outward normal (axis, sign) of a planar face, t x b = n
AXES = {
    (0, 1): ((0, 1, 0), (0, 0, 1)),
    (0, -1): ((0, -1, 0), (0, 0, 1)),
    (1, 1): ((-1, 0, 0), (0, 0, 1)),
    (1, -1): ((1, 0, 0), (0, 0, 1)),
    (2, 1): ((1, 0, 0), (0, 1, 0)),
    (2, -1): ((-1, 0, 0), (0, 1, 0)),
}
_CAP_EPS = 1e-4
"""m: a point this close to a cap plane (and inside its outline) is on the cap."""


def part_points(part, points_world):
    """(N, 3) part-frame coordinates of world points (N, 3)."""
    T = np.asarray(part.T_world_part, dtype=np.float64)
    return (np.asarray(points_world, dtype=np.float64) - T[:3, 3]) @ T[:3, :3]


def part_distances(obj, points_world) -> np.ndarray:
    """(P, N) |signed distance| of world points to each of the object's P parts."""
    from generator.spec.shapes import sdf

    return np.stack([np.abs(sdf(p.shape, p.dims, p.profile, part_points(p, points_world))) for p in obj.parts])


def nearest_part(obj, points_world):
    """(part index (N,), margin (N,)): the part nearest each point, and the second-smallest minus the smallest
    distance (small where two parts meet: there the faceting, <= 0.8 % of a radius, may put a pixel on the other)."""
    d = part_distances(obj, points_world)
    idx = np.argmin(d, axis=0)
    srt = np.sort(d, axis=0)
    margin = srt[1] - srt[0] if len(d) > 1 else np.full(d.shape[1], np.inf)
    return idx, margin


def _planar(q, axis, sign):
    t, b = (np.asarray(v, dtype=np.float64) for v in AXES[(int(axis), int(sign))])
    return np.stack([q @ t, q @ b], axis=-1)


def _per_face(q, axis, sign):
    """(N, 2) planar UVs of q with per-point face (axis (N,), sign (N,))."""
    out = np.zeros((len(q), 2))
    for a in range(3):
        for s in (-1, 1):
            sel = (axis == a) & (sign == s)
            out[sel] = _planar(q[sel], a, s)
    return out


def _polyline(poly, q2, closed=True):
    """(arc length from vertex 0 to the nearest point, distance) of 2-D points q2 (N, 2) to a polygon (V, 2)."""
    a = np.asarray(poly, dtype=np.float64)
    b = np.roll(a, -1, axis=0)
    e = b - a
    lengths = np.linalg.norm(e, axis=1)
    start = np.concatenate([[0.0], np.cumsum(lengths)[:-1]])
    w = q2[:, None, :] - a[None]  # (N, V, 2)
    t = np.clip(np.einsum("nvk,vk->nv", w, e) / np.maximum(lengths**2, 1e-300), 0.0, 1.0)
    dist = np.linalg.norm(w - t[..., None] * e[None], axis=-1)  # (N, V)
    k = np.argmin(dist, axis=1)
    rows = np.arange(len(q2))
    return start[k] + t[rows, k] * lengths[k], dist[rows, k]


def surface_uv(part, p):
    """(uv (N, 2) metres, curved (N,) bool) of part-frame points p (N, 3) on ``part`` (module docstring); curved:
    the mesh is faceted there (its UVs are interpolated across facets, so the texel may be a neighbour's)."""
    T = np.asarray(part.T_world_part, dtype=np.float64)
    o = T[:3, :3].T @ T[:3, 3]
    d = np.asarray(part.dims, dtype=np.float64)
    q = p + o
    n = len(p)
    theta = np.mod(np.arctan2(p[:, 1], p[:, 0]), 2 * np.pi)
    if part.shape == "plane":
        return _planar(q, 2, 1), np.zeros(n, bool)
    if part.shape == "box":
        axis = np.argmax(np.abs(p) / (d / 2), axis=-1)
        sign = np.sign(p[np.arange(n), axis]).astype(int)
        return _per_face(q, axis, sign), np.zeros(n, bool)
    if part.shape == "rbox":
        r = d[3]
        a = d[:3] / 2 - r
        nvec = p - np.clip(p, -a, a)
        axis = np.argmax(np.abs(nvec), axis=-1)
        rows = np.arange(n)
        sign = np.sign(nvec[rows, axis]).astype(int)
        g = p.copy()
        bevel = np.zeros(n, bool)
        for i in range(3):
            past = (np.abs(p[:, i]) > a[i]) & (axis != i)
            ang = np.arctan2(np.abs(nvec[:, i]), np.abs(nvec[rows, axis]))
            g[:, i] = np.where(past, np.sign(p[:, i]) * (a[i] + r * ang), p[:, i])
            bevel |= past
        return _per_face(g + o, axis, sign), bevel
    if part.shape == "cylinder":
        r, h = d[0], d[1] / 2
        cap = (np.abs(np.abs(p[:, 2]) - h) < _CAP_EPS) & (np.linalg.norm(p[:, :2], axis=-1) < r - _CAP_EPS)
        uv = np.stack([r * theta, q[:, 2]], axis=-1)
        for s in (-1, 1):
            sel = cap & (np.sign(p[:, 2]) == s)
            uv[sel] = _planar(q[sel], 2, s)
        return uv, ~cap
    if part.shape == "sphere":
        r = d[0]
        lat = np.arcsin(np.clip(p[:, 2] / np.linalg.norm(p, axis=-1), -1.0, 1.0))
        return np.stack([r * theta, r * lat], axis=-1), np.ones(n, bool)
    if part.shape == "lathe":
        rho = np.linalg.norm(p[:, :2], axis=-1)
        s, _ = _polyline(part.profile, np.stack([rho, p[:, 2]], axis=-1))
        return np.stack([rho * theta, o[2] + s], axis=-1), np.ones(n, bool)
    if part.shape == "extrude":
        from generator.spec.shapes import polygon_sdf

        h = d[0] / 2
        cap = (np.abs(np.abs(p[:, 2]) - h) < _CAP_EPS) & (polygon_sdf(part.profile, p[:, :2]) < -_CAP_EPS)
        s, _ = _polyline(part.profile, p[:, :2])
        uv = np.stack([s, q[:, 2]], axis=-1)
        for sgn in (-1, 1):
            sel = cap & (np.sign(p[:, 2]) == sgn)
            uv[sel] = _planar(q[sel], 2, sgn)
        return uv, np.zeros(n, bool)
    raise ValueError(f"no UV reference for part shape {part.shape!r}")


def texel_match(surface, uv, got):
    """(exact (N,), near (N,)) whether the passes ``got`` (N, 7: diffuse RGB, specular RGB, roughness) equal the
    library maps at the texel under uv (Closest: row floor(v * texels_per_m) mod n, column floor(u * texels_per_m)
    mod n), or at one of the 3 x 3 texels around it."""
    from generator.svbrdf import generate_maps

    maps = generate_maps(surface.material, surface.resolution)
    n = surface.resolution
    col = np.floor(uv[:, 0] * surface.texels_per_m).astype(int)
    row = np.floor(uv[:, 1] * surface.texels_per_m).astype(int)
    table = np.concatenate([maps.diffuse, maps.specular, maps.roughness[..., None]], axis=-1)  # (n, n, 7)
    exact = np.all(table[row % n, col % n] == got, axis=-1)
    near = exact.copy()
    for dr in (-1, 0, 1):
        for dc in (-1, 0, 1):
            near |= np.all(table[(row + dr) % n, (col + dc) % n] == got, axis=-1)
    return exact, near
