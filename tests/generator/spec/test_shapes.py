"""Part shapes (generator.spec.shapes) and their meshes (generator.render.meshes) against analytic geometry.

References written here: volumes in closed form (box, rounded box, Pappus's theorem for lathes, area x height for
extrusions, cylinder, sphere), the faceting bound r (1 - cos(pi / N)) of an inscribed polygon, finite offsets
along the normal for the signed distance, and the divergence theorem for mesh volumes.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from generator.render.meshes import BEVEL_STEPS, SEGMENTS, part_mesh
from generator.spec.shapes import check_part, polygon_area, polygon_is_simple, polygon_sdf, sdf, world_aabb

VASE = ((0.0, 0.0), (0.08, 0.0), (0.1, 0.12), (0.05, 0.25), (0.06, 0.3), (0.054, 0.3), (0.044, 0.25),
        (0.094, 0.12), (0.074, 0.01), (0.0, 0.01))
SHADE = ((0.2, 0.0), (0.15, 0.25), (0.146, 0.25), (0.196, 0.0))  # a frustum shell off the axis
L_SHAPE = ((0.0, 0.0), (0.6, 0.0), (0.6, 0.2), (0.2, 0.2), (0.2, 0.5), (0.0, 0.5))
CASES = [
    ("box", (0.6, 0.4, 0.2), ()),
    ("rbox", (0.6, 0.4, 0.2, 0.05), ()),
    ("rbox", (0.3, 0.3, 0.1, 0.05), ()),  # r = half the thinnest extent: no flat side there
    ("cylinder", (0.1, 0.5), ()),
    ("sphere", (0.2,), ()),
    ("lathe", VASE, None),
    ("lathe", SHADE, None),
    ("extrude", (0.3,), L_SHAPE),
]


def _case(shape, a, b):
    return (shape, (), a) if shape == "lathe" else (shape, a, b)


def _rotation(rng) -> np.ndarray:
    q = rng.normal(size=4)
    w, x, y, z = q / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def _volume(shape, dims, profile) -> float:
    if shape == "box":
        return float(np.prod(dims))
    if shape == "rbox":
        a, b, c = (d - 2 * dims[3] for d in dims[:3])
        r = dims[3]
        # Steiner: inner box + slabs on the 6 faces + quarter cylinders on the 12 edges + the sphere at corners
        return a * b * c + 2 * r * (a * b + b * c + c * a) + math.pi * r * r * (a + b + c) + 4 / 3 * math.pi * r**3
    if shape == "cylinder":
        return math.pi * dims[0] ** 2 * dims[1]
    if shape == "sphere":
        return 4 / 3 * math.pi * dims[0] ** 3
    p = np.asarray(profile)
    area = polygon_area(p)
    if shape == "extrude":
        return area * dims[0]
    # Pappus: V = 2 pi A r_centroid; polygon centroid x = (1 / 6A) sum (x_i + x_j)(x_i y_j - x_j y_i)
    x, y = p[:, 0], p[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cx = np.sum((x + xn) * (x * yn - xn * y)) / (6 * area)
    return 2 * math.pi * area * cx


def _mesh_volume(m) -> float:
    """Divergence theorem over a fan triangulation of each face (faces counter-clockwise from outside)."""
    v = 0.0
    for f in m.faces:
        p = m.vertices[list(f)]
        for k in range(1, len(f) - 1):
            v += np.dot(p[0], np.cross(p[k], p[k + 1])) / 6
    return v


@pytest.mark.parametrize("shape,a,b", CASES)
class TestShapes:
    def test_valid(self, shape, a, b):
        assert check_part(*_case(shape, a, b)) is None

    def test_world_aabb_exact(self, shape, a, b):
        """The mesh (inscribed) lies inside the exact AABB and reaches it within the faceting bound, under random
        rotations; a wrong AABB formula (e.g. a bounding box of the rotated local AABB) fails the second check."""
        shape, dims, profile = _case(shape, a, b)
        m = part_mesh(shape, dims, profile)
        rmax = max(dims[:1] + tuple(r for r, _ in profile)) if shape in ("cylinder", "sphere", "lathe") else 0.0
        bevel = dims[3] if shape == "rbox" else 0.0
        # a direction's extreme lies within half an azimuth step of a vertex (on a sphere: half a step in azimuth
        # and half a step in latitude, so within sqrt(2) pi / SEGMENTS), within half a bevel step on an rbox
        turn = math.sqrt(2) * math.pi / SEGMENTS if shape == "sphere" else math.pi / SEGMENTS
        slack = rmax * (1 - math.cos(turn)) + bevel * (1 - math.cos(math.pi / (4 * BEVEL_STEPS)))
        rng = np.random.default_rng(3)
        for _ in range(20):
            T = np.eye(4)
            T[:3, :3], T[:3, 3] = _rotation(rng), rng.normal(size=3)
            lo, hi = world_aabb(shape, dims, profile, T)
            w = m.vertices @ T[:3, :3].T + T[:3, 3]
            assert np.all(w.min(0) >= lo - 1e-12) and np.all(w.max(0) <= hi + 1e-12)
            # the extremes of a surface of revolution can fall between the mesh's azimuth steps
            assert np.all(w.min(0) - lo <= slack + 1e-12) and np.all(hi - w.max(0) <= slack + 1e-12)

    def test_sdf_on_and_off_the_surface(self, shape, a, b):
        shape, dims, profile = _case(shape, a, b)
        m = part_mesh(shape, dims, profile)
        assert np.abs(sdf(shape, dims, profile, m.vertices)).max() < 1e-12
        eps = 1e-3  # small against every radius of curvature and wall thickness here (>= 4 mm)
        # out along the normal from a vertex the distance is eps (0 where a concave edge runs alongside);
        # in from a face centre (inside the inscribed faceting) the point is inside
        out = sdf(shape, dims, profile, m.vertices + eps * m.normals)
        assert np.median(np.abs(out - eps)) < 1e-9 and np.all(out > -1e-12), np.median(out)
        n_face = np.array([m.normals[list(f)].mean(0) for f in m.faces])
        n_face /= np.linalg.norm(n_face, axis=1, keepdims=True)
        small = np.array([len(f) <= 4 for f in m.faces])  # (an n-gon cap's vertex mean may lie outside it)
        inside = sdf(shape, dims, profile, (m.face_centres() - eps * n_face)[small])
        assert np.all(inside < 0), inside.max()

    def test_mesh_closed_outward_unit_normals(self, shape, a, b):
        shape, dims, profile = _case(shape, a, b)
        m = part_mesh(shape, dims, profile)
        np.testing.assert_allclose(np.linalg.norm(m.normals, axis=1), 1.0, atol=1e-12)
        edges: dict = {}
        for f in m.faces:
            p = m.vertices[list(f)]
            n_face = sum(np.cross(p[k] - p[0], p[k + 1] - p[0]) for k in range(1, len(f) - 1))
            if np.linalg.norm(n_face) > 1e-12:  # outward: agrees with the analytic normals at its corners
                assert np.all(m.normals[list(f)] @ n_face > 0), f
            for i in range(len(f)):
                key = tuple(np.round(m.vertices[f[i]], 9)), tuple(np.round(m.vertices[f[(i + 1) % len(f)]], 9))
                if key[0] != key[1]:
                    edges[key] = edges.get(key, 0) + 1
        for (p, q), k in edges.items():  # watertight: every directed edge once, and its reverse once
            assert k == 1 and edges.get((q, p)) == 1, (p, q)

    def test_volume(self, shape, a, b):
        """Mesh volume <= the analytic volume (inscribed), within the faceting bound."""
        shape, dims, profile = _case(shape, a, b)
        m = part_mesh(shape, dims, profile)
        want, got = _volume(shape, dims, profile), _mesh_volume(m)
        rel = {"box": 1e-12, "extrude": 1e-12}.get(shape, 2 * (1 - math.cos(math.pi / SEGMENTS)) + 0.01)
        assert want * (1 - rel) - 1e-15 <= got <= want * (1 + 1e-12), (want, got)

    def test_uvs_metric(self, shape, a, b):
        """UVs in metres: on planar faces of boxes, rboxes, cylinder caps and extrusions UV distances equal 3-D
        distances; along a lathe's profile v steps equal the profile's edge lengths; around curved faces the
        unrolled arc is at least the chord."""
        shape, dims, profile = _case(shape, a, b)
        m = part_mesh(shape, dims, profile)
        for f, uv in zip(m.faces, m.uvs):
            p, q = m.vertices[list(f)], np.asarray(uv)
            d3 = np.linalg.norm(p - np.roll(p, -1, axis=0), axis=1)
            d2 = np.linalg.norm(q - np.roll(q, -1, axis=0), axis=1)
            planar = np.allclose(m.normals[list(f)], m.normals[f[0]], atol=1e-12)
            if planar and shape != "lathe" and not (shape == "sphere"):
                np.testing.assert_allclose(d2, d3, atol=1e-9)
            else:
                assert np.all(d2 >= d3 - 1e-9)
        if shape == "lathe":
            steps = {round(abs(q1[1] - q0[1]), 9) for uv in m.uvs for q0, q1 in zip(uv, uv[1:] + uv[:1])} - {0.0}
            p = np.asarray(profile)
            lengths = {round(x, 9) for x in np.linalg.norm(np.roll(p, -1, axis=0) - p, axis=1)}
            assert steps <= lengths, steps - lengths


class TestPolygons:
    def test_sdf_square(self):
        sq = ((0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0))
        q = np.array([[0.5, 0.5], [2.0, 0.5], [2.0, 2.0], [0.5, 0.9]])
        np.testing.assert_allclose(polygon_sdf(sq, q), [-0.5, 1.0, math.sqrt(2), -0.1], atol=1e-12)

    def test_simple_and_orientation(self):
        assert polygon_is_simple(L_SHAPE) and polygon_area(L_SHAPE) > 0
        bowtie = ((0.0, 0.0), (1.0, 1.0), (1.0, 0.0), (0.0, 1.0))  # zero signed area: caught as not counter-clockwise
        assert not polygon_is_simple(bowtie)
        crossed = ((0.0, 0.0), (4.0, 0.0), (4.0, 3.0), (2.0, -1.0), (0.0, 3.0))  # positive area, an edge crossing
        assert polygon_area(crossed) > 0 and not polygon_is_simple(crossed)
        assert check_part("extrude", (0.1,), crossed) == "profile: expected a simple polygon (no edge crossing another)"
        assert "counter-clockwise" in check_part("extrude", (0.1,), L_SHAPE[::-1])
        assert "r >= 0" in check_part("lathe", (), ((-0.1, 0.0), (0.1, 0.0), (0.1, 0.1)))
        assert "bevel radius" in check_part("rbox", (0.1, 0.1, 0.1, 0.06), ())
        assert check_part("box", (0.1, 0.1, 0.1), L_SHAPE) == "profile: expected no profile for a box"


# UV axes (t, b) per outward normal of a planar face, t x b = n, written here from the contract of
# generator.render.meshes
_AXES = {(0, 1): ((0, 1, 0), (0, 0, 1)), (0, -1): ((0, -1, 0), (0, 0, 1)), (1, 1): ((-1, 0, 0), (0, 0, 1)),
         (1, -1): ((1, 0, 0), (0, 0, 1)), (2, 1): ((1, 0, 0), (0, 1, 0)), (2, -1): ((-1, 0, 0), (0, 1, 0))}


@pytest.mark.parametrize("shape,a,b", CASES)
def test_uvs_anchored_to_the_world_origin(shape, a, b):
    """UVs with origin o = R^T t (the world origin seen from the part) are those in the part frame shifted as the
    contract says: planar faces by (o.t, o.b) of their axes, cylinder and extrusion sides and lathes by o_z along v,
    spheres not at all."""
    shape, dims, profile = _case(shape, a, b)
    o = np.array([0.37, -1.21, 2.05])
    m0, m1 = part_mesh(shape, dims, profile), part_mesh(shape, dims, profile, o)
    assert m0.faces == m1.faces and np.array_equal(m0.vertices, m1.vertices)
    for f, uv0, uv1 in zip(m0.faces, m0.uvs, m1.uvs):
        n = m0.normals[list(f)]
        planar = np.allclose(n, n[0], atol=1e-12) and np.isclose(np.abs(n[0]).max(), 1.0)
        if shape == "sphere":
            shift = (0.0, 0.0)
        elif shape == "rbox" or (planar and shape != "lathe" and not (shape in ("cylinder", "extrude")
                                                                       and abs(n[0][2]) < 0.5)):
            # box-like faces; an rbox's bevel cells take the axes of the face grid they belong to (the dominant
            # component of their mean normal)
            mean = n.mean(axis=0)
            axis = int(np.argmax(np.abs(mean)))
            t, bb = _AXES[(axis, int(np.sign(mean[axis])))]
            shift = (o @ t, o @ bb)
        else:  # lathes, and cylinder / extrusion sides
            shift = (0.0, o[2])
        np.testing.assert_allclose(np.asarray(uv1) - np.asarray(uv0), np.broadcast_to(shift, (len(f), 2)),
                                   atol=1e-12)


@pytest.mark.parametrize("shape,dims", [("box", (0.5, 0.3, 0.4)), ("rbox", (0.5, 0.3, 0.4, 0.04))])
def test_uvs_continue_across_parts_of_one_rotation(shape, dims):
    """Two parts with the same rotation side by side (a wall's boxes, a shelf's slats): on their coplanar front faces
    (outward -y in the part frame) a vertex's UV is (R^T p_world).t, .b of those faces' axes, one function of the world
    point for both parts, computed here from the world vertices (R p + t), not from generator.render.meshes."""
    from generator.render.meshes import uv_origin

    R = _rotation(np.random.default_rng(3))
    t_a = np.array([0.4, -0.2, 1.1])
    t_b = t_a + R @ np.array([dims[0], 0.0, 0.0])  # abutting along the part's x axis
    t_ax, b_ax = (np.array(v, dtype=np.float64) for v in _AXES[(1, -1)])
    for t in (t_a, t_b):
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = R, t
        m = part_mesh(shape, dims, (), uv_origin(T))
        front = [(f, uv) for f, uv in zip(m.faces, m.uvs) if np.allclose(m.normals[list(f)], (0, -1, 0), atol=1e-12)]
        assert front
        for f, uv in front:
            p_world = m.vertices[list(f)] @ R.T + t
            q = p_world @ R  # R^T p_world
            np.testing.assert_allclose(uv, np.stack([q @ t_ax, q @ b_ax], -1), atol=1e-12)
