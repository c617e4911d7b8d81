"""Room lights and the world: daylight (physical sky + sun at a seeded time of day), ceiling lights, lamps.

Day rooms: the world is Blender's physical sky (``SkySpec``: type MULTIPLE_SCATTERING, no sun disc) and a sun
light shines from the sun's position (``sun_position``) at a seeded latitude U[35, 60] deg N, day of the year
U{1..365}, local solar time U[7, 18] h (resampled until the sun stands >= ``MIN_SUN_ELEVATION_DEG`` high) and
a seeded direction of north. Through the windows come skylight and, when the sun is in front of a window, direct
sun. The sun light's strength (its normal irradiance, W/m^2 in Blender's units) is what Blender's own sky gives:
the horizontal irradiance of the sky's sun disc at that elevation (``daylight_irradiance``, measured with
``python -m generator.render.skycal``: sky with its disc minus sky without) over sin(elevation); so sun and sky keep the
sky model's ratio (direct / diffuse on a horizontal plane 0.8 at 5 deg, 3.9 at 20 deg, 7.4 at 45 deg, 9.6 at the
zenith). Ceiling area lights are on with p 0.25.

Night rooms: a dark blue background (strength U[.002, .01]); 1-2 ceiling area lights (0.4-1 m squares,
40-120 W) are on; the lamps' bulbs emit (``sampling.roles``: the bulb role is emissive in lit rooms).

No light is visible to camera rays (the emitter pass marks the emissive bulbs). The exposure that makes the
beauty neither black nor clipped is chosen per scene when it is rendered (``generator.render.exposure``).
"""

from __future__ import annotations

import math

import numpy as np

from generator.sampling.geometry import pose_matrix
from generator.sampling.placement import RoomBuilder
from generator.spec import AreaLight, LightSpec, SkySpec, SunLight, WorldSpec
from generator.svbrdf.materials import _r, _rgb

__all__ = ["MIN_SUN_ELEVATION_DEG", "daylight_irradiance", "sample_lights", "sun_position"]

MIN_SUN_ELEVATION_DEG = 8.0
SUN_ANGLE = 0.0093
"""Angular diameter of the sun (rad)."""

# Horizontal irradiance (W/m^2, Blender units) of Blender 5.0's MULTIPLE_SCATTERING sky (Background strength 1,
# air, aerosol, ozone 1, altitude 100 m) at sun elevations (deg): of the sky without its sun disc, and of the disc
# (with minus without). E = pi L of a white Lambertian plane; measured with `python -m generator.render.skycal` on
# bpy 5.0.1 (128 and 1024 spp, 16 x 16 px; Monte Carlo noise ~1 %).
_DAYLIGHT_ELEV = (5.0, 10.0, 20.0, 30.0, 45.0, 60.0, 75.0, 89.9)
_SKY_E = (4.63, 7.079, 9.767, 11.37, 13.06, 14.22, 14.93, 15.17)
_SUN_E = (3.684, 13.37, 37.89, 62.86, 96.48, 122.5, 139.0, 144.9)


def daylight_irradiance(elevation_rad: float) -> tuple[float, float]:
    """(sky, sun) horizontal irradiance (W/m^2, Blender units) at a sun elevation (rad), linearly interpolated in
    the measured table."""
    e = math.degrees(elevation_rad)
    return float(np.interp(e, _DAYLIGHT_ELEV, _SKY_E)), float(np.interp(e, _DAYLIGHT_ELEV, _SUN_E))


def sun_position(latitude_deg: float, day_of_year: int, hour: float) -> tuple[float, float]:
    """Solar elevation (rad) and azimuth (rad, clockwise from north) at local solar time ``hour``.

    Declination delta = 23.44 deg sin(2 pi (284 + day) / 365) (Cooper 1969), hour angle H = 15 deg (hour - 12);
    sin(e) = sin(phi) sin(delta) + cos(phi) cos(delta) cos(H); cos(A) = (sin(delta) - sin(e) sin(phi)) /
    (cos(e) cos(phi)), A in the west (> 180 deg) after noon.

    Example:
        >>> e, a = sun_position(0.0, 80, 12.0)  # equator near the March equinox, at noon: almost overhead
        >>> round(math.degrees(e), 1), round(math.degrees(a))
        (89.6, 180)
    """
    phi = math.radians(latitude_deg)
    delta = math.radians(23.44) * math.sin(2 * math.pi * (284 + day_of_year) / 365)
    H = math.radians(15.0 * (hour - 12.0))
    sin_e = math.sin(phi) * math.sin(delta) + math.cos(phi) * math.cos(delta) * math.cos(H)
    e = math.asin(max(-1.0, min(1.0, sin_e)))
    cos_a = (math.sin(delta) - sin_e * math.sin(phi)) / max(math.cos(e) * math.cos(phi), 1e-12)
    a = math.acos(max(-1.0, min(1.0, cos_a)))
    if H > 0:
        a = 2 * math.pi - a
    return e, a


def _sun_light(sky: SkySpec, sz: float) -> LightSpec:
    e, phi = sky.sun_elevation, sky.sun_azimuth
    z = np.array([math.cos(e) * math.cos(phi), math.cos(e) * math.sin(phi), math.sin(e)])  # towards the sun
    x = np.cross([0.0, 0.0, 1.0], z)
    x /= np.linalg.norm(x)
    R = np.stack([x, np.cross(z, x), z], axis=1)
    power = sky.strength * daylight_irradiance(e)[1] / math.sin(e)
    return SunLight(
        T_world_light=pose_matrix(R, (0, 0, sz + 1)),
        size=SUN_ANGLE,
        power=_r(power),
        color=_rgb([1.0, 0.96, 0.9]),
        visible=False,
    )


def _sample_sky(rng: np.random.Generator) -> SkySpec:
    lat, day, north = float(rng.uniform(35.0, 60.0)), int(rng.integers(1, 366)), float(rng.uniform(0, 2 * math.pi))
    for _ in range(50):
        hour = float(rng.uniform(7.0, 18.0))
        e, a = sun_position(lat, day, hour)
        if math.degrees(e) >= MIN_SUN_ELEVATION_DEG:
            break
    else:
        hour = 12.0
        e, a = sun_position(lat, day, hour)
    # azimuth A is clockwise from north seen from above; world angles are counter-clockwise from +x
    return SkySpec(
        time_of_day=_r(hour),
        latitude_deg=_r(lat),
        day_of_year=day,
        north_azimuth=_r(north),
        sun_elevation=_r(e),
        sun_azimuth=_r((north - a) % (2 * math.pi)),
        air_density=_r(rng.uniform(0.8, 1.5)),
        aerosol_density=_r(rng.uniform(0.5, 2.0)),
        ozone_density=_r(rng.uniform(0.8, 1.2)),
        strength=1.0,
    )


def _ceiling_light(rng, b: RoomBuilder) -> LightSpec | None:
    sx, sy, sz = b.size
    for _ in range(50):
        side = rng.uniform(0.4, 1.0)
        pos = np.array([rng.uniform(-sx / 3, sx / 3), rng.uniform(-sy / 3, sy / 3), sz - 0.02])
        lo, hi = pos - [side / 2, side / 2, 0.5], pos + [side / 2, side / 2, 0.02]
        if b.free(lo[None], hi[None], keepout=False):
            return AreaLight(
                T_world_light=pose_matrix(np.eye(3), pos),
                size=_r(side),
                power=_r(rng.uniform(40, 120)),
                color=_rgb(1 - rng.uniform(0, 0.15, size=3)),
                visible=False,
            )
    return None


def sample_lights(rng: np.random.Generator, b: RoomBuilder, night: bool) -> tuple[list[LightSpec], WorldSpec]:
    """Lights and world of a room whose objects are placed in ``b`` (module docstring)."""
    lights: list[LightSpec] = []
    n_ceiling = int(rng.integers(1, 3)) if night else int(rng.uniform() < 0.25)
    for _ in range(n_ceiling):
        light = _ceiling_light(rng, b)
        if light is not None:
            lights.append(light)
    if night:
        world = WorldSpec(color=_rgb([0.25, 0.35, 0.6]), strength=_r(rng.uniform(0.002, 0.01)), sky=None)
    else:
        sky = _sample_sky(rng)
        lights.append(_sun_light(sky, b.size[2]))
        world = WorldSpec(color=(0.0, 0.0, 0.0), strength=0.0, sky=sky)
    return lights, world
