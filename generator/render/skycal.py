"""Measure the daylight table of generator.sampling.lights: ``python -m generator.render.skycal``.

For each sun elevation it renders (``generator.render.blender.renderer.measure_sky``) a white Lambertian plane
lit by Blender 5.0's MULTIPLE_SCATTERING sky without and with its sun disc, and prints the horizontal irradiance of
the sky and of the sun (the difference), in Blender's units, as the Python tuples that lights.py holds.
"""

from __future__ import annotations

import math

ELEVATIONS_DEG = (5.0, 10.0, 20.0, 30.0, 45.0, 60.0, 75.0, 89.9)


def main() -> None:
    from generator.render.blender.renderer import measure_sky

    sky, sun = [], []
    for e in ELEVATIONS_DEG:
        e_sky = measure_sky(math.radians(e), disc=False, samples=128)
        e_all = measure_sky(math.radians(e), disc=True, samples=1024)
        sky.append(round(e_sky, 3))
        sun.append(round(e_all - e_sky, 3))
    print(f"_DAYLIGHT_ELEV = {ELEVATIONS_DEG}\n_SKY_E = {tuple(sky)}\n_SUN_E = {tuple(sun)}")


if __name__ == "__main__":
    main()
