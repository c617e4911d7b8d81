"""Room lights and the world background.

1-2 ceiling area lights (0.5-1.2 m squares, 50-170 W), a point light (p 0.5; 3-10 cm, 25-100 W, clear of
the content), and a sun through the window (p 0.7 when there is one; 20-50 deg elevation, +-30 deg azimuth
off the window's inward normal, 1-2.5 W/m^2). No light is visible to camera rays. The world background is a
dim grey (strength 0.02-0.1), or sky blue (0.5-1.5) when the sun shines through a window.
"""

from __future__ import annotations

import math

import numpy as np

from generator.materials import _r, _rgb
from generator.sampling.geometry import object_aabb, overlap, pose_matrix, rot_z
from generator.sampling.placement import RoomBuilder
from generator.sampling.shell import wall_frame
from generator.spec import LightSpec, OpeningSpec, WorldSpec

__all__ = ["sample_lights"]


def sample_lights(
    rng: np.random.Generator, b: RoomBuilder, window: OpeningSpec | None
) -> tuple[list[LightSpec], WorldSpec]:
    """Lights and world of a room whose objects are already placed in ``b``."""
    sx, sy, sz = b.size
    lights = []
    for _ in range(int(rng.integers(1, 3))):
        pos = (rng.uniform(-sx / 3, sx / 3), rng.uniform(-sy / 3, sy / 3), sz - 0.05)
        lights.append(
            LightSpec(
                type="area",
                T_world_light=pose_matrix(np.eye(3), pos),
                size=_r(rng.uniform(0.5, 1.2)),
                power=_r(rng.uniform(50, 170)),  # W; linear rgb median ~0.1-0.9 in rooms
                color=_rgb(1 - rng.uniform(0, 0.15, size=3)),
                visible=False,
            )
        )
    if rng.uniform() < 0.5:
        for _ in range(50):
            pos = np.array(
                [
                    rng.uniform(-sx / 2 + 0.4, sx / 2 - 0.4),
                    rng.uniform(-sy / 2 + 0.4, sy / 2 - 0.4),
                    rng.uniform(1.9, sz - 0.3),
                ]
            )
            if all(not overlap((pos - 0.2, pos + 0.2), object_aabb(o)) for o in b.content()):
                lights.append(
                    LightSpec(
                        type="point",
                        T_world_light=pose_matrix(np.eye(3), pos),
                        size=_r(rng.uniform(0.03, 0.1)),
                        power=_r(rng.uniform(25, 100)),  # W
                        color=_rgb(1 - rng.uniform(0, 0.2, size=3)),
                        visible=False,
                    )
                )
                break
    if window is not None and rng.uniform() < 0.7:
        _, _, n_in, _ = wall_frame(window.wall, b.size)
        elev, az = math.radians(rng.uniform(20, 50)), math.radians(rng.uniform(-30, 30))
        horiz = rot_z(az) @ n_in
        travel = horiz * math.cos(elev) - np.array([0, 0, math.sin(elev)])  # direction the light travels
        z = -travel / np.linalg.norm(travel)  # the sun's local +z points back towards the sun
        x = np.cross([0.0, 0.0, 1.0], z)
        x /= np.linalg.norm(x)
        R = np.stack([x, np.cross(z, x), z], axis=1)
        lights.append(
            LightSpec(
                type="sun",
                T_world_light=pose_matrix(R, (0, 0, sz + 1)),
                size=_r(rng.uniform(0.01, 0.05)),
                power=_r(rng.uniform(1, 2.5)),  # W/m^2 (sun strength)
                color=_rgb([1.0, 0.95, 0.9]),
                visible=False,
            )
        )
        world = WorldSpec(color=_rgb([0.45, 0.6, 1.0]), strength=_r(rng.uniform(0.5, 1.5)))
    else:
        world = WorldSpec(color=_rgb([0.8, 0.8, 0.8]), strength=_r(rng.uniform(0.02, 0.1)))
    return lights, world
