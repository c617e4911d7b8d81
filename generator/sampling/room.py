"""Room assembly: the shell, a window pane, furniture and items, lights and the camera path of one room.

Room layout (metres, world z up, interior x in [-sx/2, sx/2], y in [-sy/2, sy/2], z in [0, sz]):
    * size: floor area U[10, 16] + 2 n_objects m^2, aspect U[1, 1.6] (long side along x or y), height U[2.5, 3.2];
    * shell objects, instances 1..6: floor, ceiling, walls x-, x+, y-, y+ (``sampling.shell``; a wall with an
      opening is made of up to four boxes around it);
    * furniture and items (n in the definition's [min, max]): one or two supports when n >= 3 (tables, shelves; tables
      free-standing with yaw 0 or 90 deg, shelves against a wall), floor objects (cabinets, boxes, cylinders,
      spheres; boxes/cylinders with any yaw) and small items on support tops or the floor (``sampling.furniture``,
      placed by ``sampling.placement``); the space in front of a door (1 m deep) stays free. Support surfaces are
      table tops and every shelf board (items inside a compartment fit under the board above, 2 cm clearance);
    * glass and emitters follow the scene index so every dataset of >= 2 rooms has scenes with and without
      them (pass planning is exercised): index % 4 = 0: glass + emitter, 1: neither, 2: glass only,
      3: emitter only. Glass: a window pane if there is a window, else a glass item; emitter: an emissive
      ceiling panel or an emissive lamp item;
    * lights: ``sampling.lights``; camera path: ``sampling.camera_path``.
"""

from __future__ import annotations

import math

import numpy as np

from generator.materials import _r, sample_material
from generator.sampling.camera_path import sample_camera
from generator.sampling.furniture import floor_item, shelf, small_item, table
from generator.sampling.geometry import part_aabb, pose_matrix
from generator.sampling.lights import sample_lights
from generator.sampling.placement import RoomBuilder, add_panel, fit_checker, parts_at, place_floor, place_on_top
from generator.sampling.scene import render_spec, with_passes
from generator.sampling.shell import WALL_THICKNESS, WALLS, sample_openings, wall_frame, wall_parts
from generator.spec import PartSpec, RoomSceneSpec, RoomSpec, SpecError

__all__ = ["sample_room_scene"]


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
    openings = sample_openings(rng, size)
    window = next((o for o in openings if o.kind == "window"), None)
    b = RoomBuilder(rng, size)

    # shell: floor, ceiling, walls
    sx, sy, sz = size
    t = WALL_THICKNESS
    floor_mat = sample_material(rng, "dielectric", textured=rng.uniform() < 0.6)
    floor_part = PartSpec("box", pose_matrix(np.eye(3), (0, 0, -t / 2)), (_r(sx + 2 * t), _r(sy + 2 * t), t))
    b.add("floor", [floor_part], floor_mat, 0)
    ceil_mat = sample_material(rng, "dielectric", textured=False)
    b.add(
        "ceiling",
        [PartSpec("box", pose_matrix(np.eye(3), (0, 0, sz + t / 2)), (_r(sx + 2 * t), _r(sy + 2 * t), t))],
        ceil_mat,
        0,
    )
    walls = {w: wall_parts(w, size, next((o for o in openings if o.wall == w), None)) for w in WALLS}
    wall_mat = fit_checker(rng, sample_material(rng, "dielectric"), [p for ps in walls.values() for p in ps])
    for wall in WALLS:
        b.add("wall", walls[wall], wall_mat, 0, key="walls")
    floor_inst = 1
    for o in openings:
        if o.kind == "door":  # keep 1 m in front of the door free
            origin, u_axis, n_in, _ = wall_frame(o.wall, size)
            c = origin + u_axis * o.center[0] + n_in * 0.5
            half = np.abs(u_axis) * (o.size[0] / 2 + 0.1) + np.abs(n_in) * 0.5
            b.keepout.append((np.array([*(c - half)[:2], 0.0]), np.array([*(c + half)[:2], sz])))

    # glass pane in the window
    glass_done = False
    if want_glass and window is not None:
        origin, u_axis, n_in, _ = wall_frame(window.wall, size)
        c = origin - n_in * t / 2 + u_axis * window.center[0] + np.array([0, 0, window.center[1]])
        ext = np.abs(u_axis) * window.size[0] + np.abs(n_in) * 0.01 + np.array([0, 0, window.size[1]])
        pane = PartSpec("box", pose_matrix(np.eye(3), c), tuple(_r(e) for e in ext))
        b.add("pane", [pane], sample_material(rng, "glass"), 0)
        glass_done = True

    # emissive ceiling panel (an emitter; not counted among the objects)
    emitter_done = want_emitter and rng.uniform() < 0.6 and add_panel(b, rng)

    # supports
    n_sup = int(rng.integers(1, min(2, n_obj // 3) + 1)) if n_obj >= 3 else 0
    placed = 0
    for _ in range(n_sup):
        local, dims, cat = table(rng) if rng.uniform() < 0.55 else shelf(rng)
        pose = place_floor(b, rng, local, dims, "axis" if cat == "table" else "wall")
        if pose is None:
            continue
        R, tt = pose
        kind = "metal" if rng.uniform() < 0.2 else "dielectric"
        obj = b.add(cat, parts_at(local, R, tt), sample_material(rng, kind), floor_inst)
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
            local, dims, cat = small_item(rng, kind)
            pose = place_on_top(b, rng, dims)
            if pose is None:  # no room on a top: specials go on the floor
                fp = place_floor(b, rng, local, dims, "any")
                pose = None if fp is None else (*fp, floor_inst)
        else:
            kind = ("cabinet", "box", "cylinder", "sphere")[int(rng.choice(4, p=[0.25, 0.3, 0.25, 0.2]))]
            local, dims, cat = floor_item(rng, kind)
            fp = place_floor(b, rng, local, dims, "axis" if kind == "cabinet" else "any")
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
        b.add(cat, parts_at(local, R, tt), mat, support)
        if special:
            specials.pop(0)
        placed += 1
    if specials == ["lamp"] and add_panel(b, rng):  # no slot left for a lamp: a ceiling panel emits instead
        specials = []
    if placed < n_min or specials:
        raise SpecError(f"room_{index:04d}: could only place {placed} of {n_obj} objects (specials left: {specials})")

    lights, world = sample_lights(rng, b, window)
    camera = sample_camera(rng, b, settings.frames, index)
    render = render_spec(defn.render, seed, defn.render.width, defn.render.height)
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
    return with_passes(spec)
