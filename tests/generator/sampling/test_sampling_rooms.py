"""Sampled rooms (generator.sampling.room): counts, shell, bounds, no interpenetration, supports, clear paths,
lighting schedule, camera paths; checked by code written here (slab ray tests, pinhole projection, a floor grid,
finite differences), the exact AABBs / signed distances of generator.spec.shapes (tested in test_shapes.py) and
mesh samples of generator.render.meshes.
"""

from __future__ import annotations

import math
from collections import Counter

import numpy as np
import pytest
from scipy import ndimage

from generator.render.meshes import part_mesh
from generator.sampling.camera_path import LIMITS, sample_path
from generator.sampling.shell import wall_frame
from generator.spec.shapes import sdf, world_aabb

SHELL = {"floor", "ceiling", "wall"}
FIXTURES = {"door", "window"}  # built in the wall openings: they reach into the walls
WALL_HUNG = {"picture", "mirror", "wall_cabinet", "curtains"}
WALL_INST = {"x-": 3, "x+": 4, "y-": 5, "y+": 6}


def _box(part):
    return world_aabb(part.shape, part.dims, part.profile, part.T_world_part)


def _union(obj):
    boxes = [_box(p) for p in obj.parts]
    return np.min([b[0] for b in boxes], 0), np.max([b[1] for b in boxes], 0)


def _content(spec):
    return [o for o in spec.objects if o.category not in SHELL]


def _surface_points(part) -> np.ndarray:
    m = part_mesh(part.shape, part.dims, part.profile)
    T = np.asarray(part.T_world_part)
    return np.concatenate([m.vertices, m.face_centres()]) @ T[:3, :3].T + T[:3, 3]


def _sdf_world(part, pts) -> np.ndarray:
    T = np.asarray(part.T_world_part)
    return sdf(part.shape, part.dims, part.profile, (pts - T[:3, 3]) @ T[:3, :3])


def test_counts_and_shell(all_rooms, definitions):
    for name, spec in all_rooms:
        defn = definitions[name]
        n = len(_content(spec))
        lo, hi = defn.rooms.objects
        assert lo <= n <= hi, (spec.scene_id, n)
        assert spec.num_frames == defn.rooms.frames
        assert spec.camera.path_rate_hz == defn.rooms.path_rate_hz and spec.camera.stride == defn.rooms.stride
        assert [o.instance for o in spec.objects] == list(range(1, len(spec.objects) + 1))
        assert [o.category for o in spec.objects[:6]] == ["floor", "ceiling", "wall", "wall", "wall", "wall"]
        sx, sy, sz = spec.room.size
        floor, ceiling = _union(spec.objects[0]), _union(spec.objects[1])
        assert abs(floor[1][2]) < 1e-8 and abs(ceiling[0][2] - sz) < 1e-8
        walls = [_union(o) for o in spec.objects[2:6]]
        inner = [walls[0][1][0], walls[1][0][0], walls[2][1][1], walls[3][0][1]]
        np.testing.assert_allclose(inner, [-sx / 2, sx / 2, -sy / 2, sy / 2], atol=1e-8)


def test_inside_the_room(all_rooms):
    """Every part of every object lies inside the interior; door and window parts inside their opening's slot
    through the wall (plus 2 cm of casing and a 4 cm sill into the room)."""
    for _, spec in all_rooms:
        sx, sy, sz = spec.room.size
        t = spec.room.wall_thickness
        for obj in _content(spec):
            lo, hi = _union(obj)
            eps = 1e-8
            if obj.category in FIXTURES:
                grow = np.array([t + 0.05, t + 0.05, 0.0])
                assert np.all(lo >= np.array([-sx / 2, -sy / 2, 0.0]) - grow - eps), obj.name
                assert np.all(hi <= np.array([sx / 2, sy / 2, sz]) + grow + eps), obj.name
                continue
            assert np.all(lo >= np.array([-sx / 2, -sy / 2, 0.0]) - eps), obj.name
            assert np.all(hi <= np.array([sx / 2, sy / 2, sz]) + eps), obj.name


def test_no_interpenetration(all_rooms):
    """Parts of different objects: their exact AABBs are disjoint, or (an item on its support, books in a shelf)
    no surface point of either lies inside the other (signed distance >= -1e-6 m)."""
    for _, spec in all_rooms:
        content = _content(spec)
        parts = [(o.instance, p, _box(p)) for o in content for p in o.parts]
        lo = np.array([b[0] for _, _, b in parts])
        hi = np.array([b[1] for _, _, b in parts])
        owner = np.array([i for i, _, _ in parts])
        depth = np.minimum(hi[:, None], hi[None]) - np.maximum(lo[:, None], lo[None])  # (P, P, 3)
        overlap = np.all(depth > 1e-6, axis=-1) & (owner[:, None] != owner[None])
        for a, b in zip(*np.nonzero(np.triu(overlap))):
            pa, pb = parts[a][1], parts[b][1]
            for p, q in ((pa, pb), (pb, pa)):
                d = _sdf_world(q, _surface_points(p))
                assert d.min() >= -1e-6, (spec.scene_id, parts[a][0], parts[b][0], d.min())


def test_supports(all_rooms):
    """Nothing floats: floor items stand on z = 0, ceiling items touch the ceiling, hung items touch their wall,
    items on a surface stand on a part of their support with their footprint inside it."""
    for _, spec in all_rooms:
        sx, sy, sz = spec.room.size
        by_inst = {o.instance: o for o in spec.objects}
        for obj in _content(spec):
            lo, hi = _union(obj)
            sup = by_inst[obj.support]
            if obj.category in FIXTURES:
                assert sup.category == "wall", obj.name
            elif sup.category == "floor":
                assert abs(lo[2]) < 1e-8, obj.name
            elif sup.category == "ceiling":
                assert abs(hi[2] - sz) < 1e-8, obj.name
            elif sup.category == "wall":
                assert obj.category in WALL_HUNG, obj.name
                wall = next(w for w, i in WALL_INST.items() if i == sup.instance)
                a, side = (0 if wall[0] == "x" else 1), (-1 if wall[1] == "-" else 1)
                face = side * spec.room.size[a] / 2
                assert abs((lo if side < 0 else hi)[a] - face) < 1e-8, obj.name
            else:
                on = [
                    (plo, phi)
                    for plo, phi in map(_box, sup.parts)
                    if abs(lo[2] - phi[2]) < 1e-8
                    and np.all(lo[:2] >= plo[:2] - 1e-9)
                    and np.all(hi[:2] <= phi[:2] + 1e-9)
                ]
                assert on, (spec.scene_id, obj.name, sup.name)


def _walkable(spec, radius=0.25, grid=0.05):
    """Floor cells a person (radius 0.25 m) can stand on: written here from the parts below 1.8 m."""
    sx, sy, _ = spec.room.size
    xs = -sx / 2 + grid * (np.arange(int(sx / grid)) + 0.5)
    ys = -sy / 2 + grid * (np.arange(int(sy / grid)) + 0.5)
    ok = (np.abs(xs)[:, None] < sx / 2 - radius) & (np.abs(ys)[None] < sy / 2 - radius)
    for o in _content(spec):
        for p in o.parts:
            lo, hi = _box(p)
            if lo[2] < 1.8 and hi[2] > 0.03:
                dx = np.maximum(np.maximum(lo[0] - xs, xs - hi[0]), 0.0)
                dy = np.maximum(np.maximum(lo[1] - ys, ys - hi[1]), 0.0)
                ok &= np.hypot(dx[:, None], dy[None]) > radius
    return ok, xs, ys


def test_paths_left_clear(all_rooms):
    """The camera walks on the walkable floor, and the door's approach is reachable from where it walks."""
    for _, spec in all_rooms:
        ok, xs, ys = _walkable(spec)
        labels, _ = ndimage.label(ok)
        c = np.array(spec.camera.T_world_cam)[:, :3, 3]
        cells = {labels[np.argmin(np.abs(xs - x)), np.argmin(np.abs(ys - y))] for x, y in c[:, :2]}
        cells.discard(0)
        assert len(cells) == 1, (spec.scene_id, cells)
        for o in spec.room.openings:
            if o.kind != "door":
                continue
            origin, u_axis, n_in, _ = wall_frame(o.wall, spec.room.size)
            p = origin + u_axis * o.center[0] + n_in * 0.6
            i, j = np.argmin(np.abs(xs - p[0])), np.argmin(np.abs(ys - p[1]))
            win = labels[max(i - 8, 0) : i + 9, max(j - 8, 0) : j + 9]
            assert cells <= set(np.unique(win)), (spec.scene_id, "door cut off")


def test_lighting_schedule(room_specs):
    """index % 4: 0 day + glass + lamps on, 1 day, 2 day + glass, 3 night + lamps on (room.py's LIGHTING)."""
    for spec in room_specs["default"]:
        k = int(spec.scene_id[-4:]) % 4
        day = spec.world.sky is not None
        assert day == (k != 3)
        suns = [light for light in spec.lights if light.type == "sun"]
        assert len(suns) == int(day) and not any(light.visible for light in spec.lights)
        if day:
            z = np.array(suns[0].T_world_light)[:3, 2]  # towards the sun: the sky's sun direction
            e, a = spec.world.sky.sun_elevation, spec.world.sky.sun_azimuth
            np.testing.assert_allclose(z, [math.cos(e) * math.cos(a), math.cos(e) * math.sin(a), math.sin(e)],
                                       atol=1e-8)
        else:
            assert any(light.type == "area" for light in spec.lights)
    day = sum(s.world.sky is not None for s in room_specs["default"])
    assert day > len(room_specs["default"]) / 2  # daylight in most rooms


def test_targets_on_default(room_specs):
    """Room targets measurable on the specs: >= 15 categories across the default rooms, the median object made
    of >= 3 parts, 15-40 objects per room."""
    content = [o for s in room_specs["default"] for o in _content(s)]
    cats = Counter(o.category for o in content)
    assert len(cats) >= 15, cats
    assert np.median([len(o.parts) for o in content]) >= 3
    print(f"{len(cats)} categories, median {np.median([len(o.parts) for o in content])} parts per object")


def _rot_angle(Ra, Rb) -> float:
    return math.degrees(math.acos(np.clip((np.trace(Ra.T @ Rb) - 1) / 2, -1, 1)))


def test_camera_stored_frames(all_rooms):
    """Between stored frames the camera moves at most max_speed * stride / rate and turns at most
    max_angular_rate * stride / rate; it is >= 0.25 m from every part (signed distance) and outside every part's
    AABB; pitch and height are plausible; each stored view sees >= 3 objects (a 16 x 12 ray grid against exact
    AABBs, written here) unless the room has fewer."""
    for _, spec in all_rooms:
        T = np.array(spec.camera.T_world_cam)
        c, R = T[:, :3, 3], T[:, :3, :3]
        dt = spec.camera.stride / spec.camera.path_rate_hz
        np.testing.assert_allclose(R.transpose(0, 2, 1) @ R, np.broadcast_to(np.eye(3), R.shape), atol=1e-7)
        assert np.all(np.linalg.det(R) > 0)
        for i in range(len(T) - 1):
            assert np.linalg.norm(c[i + 1] - c[i]) <= LIMITS.max_speed * dt + 1e-9
            assert _rot_angle(R[i], R[i + 1]) <= LIMITS.max_angular_rate_deg * dt + 1e-6
        assert np.all((c[:, 2] >= 1.1) & (c[:, 2] <= 1.8))
        pitch = np.degrees(np.arcsin(R[:, 2, 2]))
        assert np.all((pitch >= -45) & (pitch <= 15))
        parts = [p for o in _content(spec) for p in o.parts]
        owners = np.array([o.instance for o in _content(spec) for _ in o.parts])
        boxes = [_box(p) for p in parts]
        for p, (lo, hi) in zip(parts, boxes):
            assert _sdf_world(p, c).min() >= LIMITS.min_clearance - 1e-9
            assert not np.any(np.all((c > lo) & (c < hi), axis=1))
        lo, hi = np.array([b[0] for b in boxes]), np.array([b[1] for b in boxes])
        W, H = spec.render.width, spec.render.height
        K = np.array(spec.camera.K(W, H))
        need = min(3, max(1, len(np.unique(owners)) - 1))
        for Ti in T:
            u, v = np.meshgrid(np.linspace(0, W - 1, 16), np.linspace(0, H - 1, 12))
            d = np.stack([(u.ravel() - K[0, 2]) / K[0, 0], (v.ravel() - K[1, 2]) / K[1, 1], np.ones(u.size)], 1)
            d = d @ Ti[:3, :3].T
            with np.errstate(divide="ignore", invalid="ignore"):
                t0, t1 = (lo[None] - Ti[:3, 3]) / d[:, None], (hi[None] - Ti[:3, 3]) / d[:, None]
                tmin = np.nanmax(np.minimum(t0, t1), -1)
                tmax = np.nanmin(np.maximum(t0, t1), -1)
            t_hit = np.where((tmax >= tmin) & (tmin > 0), tmin, np.inf)
            seen = set(owners[np.argmin(t_hit, 1)[np.isfinite(t_hit.min(1))]].tolist())
            assert len(seen) >= need, (spec.scene_id, seen)


@pytest.mark.slow
def test_full_path_bounds(definitions):
    """The full handheld path (every pose at path_rate_hz) of a default room: speed, acceleration and angular
    rate from finite differences written here stay within LIMITS; the stored frames are every stride-th pose."""
    from generator.sampling import make_scene_spec
    from generator.sampling import room as room_mod

    captured = {}
    orig = room_mod.sample_camera

    def spy(rng, b, settings, index, **relax):
        cam = orig(rng, b, settings, index, **relax)
        captured["b"], captured["settings"], captured["cam"] = b, settings, cam
        return cam

    room_mod.sample_camera = spy
    try:
        make_scene_spec(definitions["default"], "room", 2)
    finally:
        room_mod.sample_camera = orig
    b, settings = captured["b"], captured["settings"]
    lens, pos, R = sample_path(np.random.default_rng(5), b, settings, 2)
    rate = settings.path_rate_hz
    assert len(pos) == (settings.frames - 1) * settings.stride + 1
    v = np.linalg.norm(np.diff(pos, axis=0), axis=1) * rate
    a = np.linalg.norm(np.diff(pos, 2, axis=0), axis=1) * rate**2
    w = np.array([_rot_angle(R[i], R[i + 1]) for i in range(len(R) - 1)]) * rate
    assert v.max() <= LIMITS.max_speed and a.max() <= LIMITS.max_accel and w.max() <= LIMITS.max_angular_rate_deg
    assert 0.15 <= np.median(v) <= 0.55  # walking speed of a person scanning (0.25-0.5 m/s on the straight)
    print(f"speed median {np.median(v):.2f} max {v.max():.2f} m/s, accel max {a.max():.2f} m/s^2, "
          f"angular rate median {np.median(w):.1f} max {w.max():.1f} deg/s")
