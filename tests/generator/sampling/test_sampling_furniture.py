"""Furniture generators (generator.sampling.furniture): valid parts, attached parts, exact bounds, seeds.

Attachment is tested on the geometry itself: part i touches part j when a point of i's mesh (vertices and face
centres, generator.render.meshes) lies within 1e-6 m of j's solid (generator.spec.shapes.sdf, itself tested against the
meshes in test_shapes.py); every object's parts must form one connected group.
"""

from __future__ import annotations

import numpy as np
import pytest

from generator.render.meshes import part_mesh
from generator.sampling.furniture import CATEGORIES, make_item
from generator.sampling.roles import ROLES
from generator.spec.shapes import check_part, sdf

ALL = sorted(CATEGORIES) + ["curtains"]
SEEDS = range(3)


def _make(category: str, seed: int):
    kwargs = {"width": 1.8, "height": 2.3} if category == "curtains" else {}
    return make_item(np.random.default_rng(seed), category, **kwargs)


def _components(parts, tol=1e-6) -> list[set[int]]:
    pts = []
    for p in parts:
        m = part_mesh(p.shape, p.dims, p.profile)
        local = np.concatenate([m.vertices, m.face_centres()])
        pts.append(local @ p.T[:3, :3].T + p.T[:3, 3])
    n = len(parts)
    boxes = [p.aabb() for p in parts]
    adj = [[False] * n for _ in range(n)]
    for i in range(n):
        for j in range(n):
            # parts whose exact AABBs are apart by more than tol cannot touch
            near = np.all(boxes[i][0] <= boxes[j][1] + tol) and np.all(boxes[j][0] <= boxes[i][1] + tol)
            if i != j and near:
                q = (pts[i] - parts[j].T[:3, 3]) @ parts[j].T[:3, :3]
                if sdf(parts[j].shape, parts[j].dims, parts[j].profile, q).min() <= tol:
                    adj[i][j] = adj[j][i] = True
    seen: list[set[int]] = []
    for s in range(n):
        if any(s in c for c in seen):
            continue
        comp, stack = {s}, [s]
        while stack:
            k = stack.pop()
            for j in range(n):
                if adj[k][j] and j not in comp:
                    comp.add(j)
                    stack.append(j)
        seen.append(comp)
    return seen


@pytest.mark.parametrize("seed", [pytest.param(s, marks=pytest.mark.slow) if s else s for s in SEEDS])
@pytest.mark.parametrize("category", ALL)
def test_generator(category, seed):
    item = _make(category, seed)
    assert item.category == category
    assert len(item.parts) >= 2, "several parts, not a single primitive"
    assert any(p.shape in ("rbox", "lathe", "extrude") for p in item.parts), "bevels or profiles"
    for p in item.parts:
        assert check_part(p.shape, p.dims, p.profile) is None, (category, p)
        assert p.role.rstrip("0123456789") in ROLES
        R = p.T[:3, :3]
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
        assert np.linalg.det(R) > 0
    comps = _components(item.parts)
    assert len(comps) == 1, f"{category} seed {seed}: parts in {len(comps)} groups {comps}"
    lo, hi = item.aabb()
    # re-centred: footprint centred on x = y = 0, bottom at z = 0 (wall items: back at y = -depth/2)
    np.testing.assert_allclose([lo[0] + hi[0], lo[1] + hi[1], lo[2]], 0.0, atol=1e-12)
    for t in item.tops:
        assert lo[0] - 1e-9 <= t.x0 < t.x1 <= hi[0] + 1e-9 and lo[1] - 1e-9 <= t.y0 < t.y1 <= hi[1] + 1e-9
        assert 0 < t.z <= hi[2] + 1e-9 and t.clear > 0


@pytest.mark.parametrize("category", ALL)
def test_determinism(category):
    a, b, c = _make(category, 7), _make(category, 7), _make(category, 8)
    assert len(a.parts) == len(b.parts)
    for p, q in zip(a.parts, b.parts):
        assert p.shape == q.shape and p.dims == q.dims and p.profile == q.profile and np.array_equal(p.T, q.T)
    def params(item):
        return [(p.dims, p.profile, p.T.round(12).tolist()) for p in item.parts]

    assert params(a) != params(c)


def test_parts_detach_is_detected():
    """The attachment test can fail: a bed whose duvet (its last part, lying on the mattress) is lifted by 2 mm
    is two groups."""
    item = _make("bed", 0)
    duvet = item.parts[-1]
    T = duvet.T.copy()
    T[2, 3] += 0.002
    moved = [*item.parts[:-1], type(duvet)(duvet.shape, T, duvet.dims, duvet.profile, duvet.role)]
    assert len(_components(item.parts)) == 1 and len(_components(moved)) == 2
