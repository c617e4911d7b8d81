"""Measure the rooms of a build against the room targets: ``python -m generator.pipeline.roomstats DIR [DIR ...]``.

DIR is a dataset (``data/<name>``, its ``scenes/room_*``) or a folder of scene folders (each with scene.json and
frames/*.exr). Per dataset it reports, from the specs: categories across the rooms, objects per room, parts per
object (median), the share of rooms with daylight; from the frames: furniture objects visible per frame (instance
ids other than background and the shell seen on >= ``MIN_PIXELS`` pixels; median), the fraction of clipped beauty
pixels per frame (a channel >= 1 in the exposed rgb; median and max), the same over the pixels that show a surface
(not one of ``generator.render.exposure.light_instances``: sky, windows, lamps, which the exposure lets clip), and
per room the median luminance of its frames' median pixel (8-bit black is below ~0.003).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from dataformat import layout

__all__ = ["MIN_PIXELS", "room_stats"]

MIN_PIXELS = 10
"""An object counts as visible in a frame when it covers at least this many pixels."""
_SHELL = {"floor", "ceiling", "wall"}


def _scene_dirs(root: Path) -> list[Path]:
    base = root / layout.SCENES if (root / layout.SCENES).is_dir() else root
    return sorted(d for d in base.glob("room_*") if (d / layout.SCENE_JSON).is_file())


def room_stats(root: str | Path) -> dict:
    """The measurements above for one dataset folder (a JSON-serialisable dict)."""
    from dataformat.exr import read_exr
    from generator.render.exposure import luminance, surface_pixels
    from generator.spec import SceneSpec

    categories: set[str] = set()
    parts, objects, daylight = [], [], []
    visible, clipped, clipped_surface, room_luminance = [], [], [], {}
    for d in _scene_dirs(Path(root)):
        spec = SceneSpec.from_json((d / layout.SCENE_JSON).read_text())
        content = [o for o in spec.objects if o.category not in _SHELL]
        shell = {o.instance for o in spec.objects if o.category in _SHELL}
        categories |= {o.category for o in content}
        parts += [len(o.parts) for o in content]
        objects.append(len(content))
        daylight.append(spec.world.sky is not None)
        medians = []
        for f in sorted((d / "frames").glob("*.exr")):
            ch = read_exr(f)
            ids, counts = np.unique(ch["instance.Y"], return_counts=True)
            visible.append(int(sum(c >= MIN_PIXELS for i, c in zip(ids, counts) if i > 0 and int(i) not in shell)))
            rgb = np.stack([ch[c] for c in "RGB"], axis=-1)
            clip = rgb.max(axis=-1) >= 1.0
            clipped.append(float(np.mean(clip)))
            surface = surface_pixels(ch["instance.Y"], spec)
            clipped_surface.append(float(np.mean(clip[surface])) if surface.any() else 0.0)
            medians.append(float(np.median(luminance(rgb))))
        if medians:
            room_luminance[spec.scene_id] = float(np.median(medians))
    return {
        "rooms": len(objects),
        "categories": len(categories),
        "category_names": sorted(categories),
        "objects_per_room": objects,
        "parts_per_object_median": float(np.median(parts)) if parts else None,
        "daylight_share": float(np.mean(daylight)) if daylight else None,
        "frames": len(visible),
        "visible_objects_median": float(np.median(visible)) if visible else None,
        "clipped_fraction_median": float(np.median(clipped)) if clipped else None,
        "clipped_fraction_max": float(np.max(clipped)) if clipped else None,
        "clipped_surface_fraction_median": float(np.median(clipped_surface)) if clipped_surface else None,
        "luminance_median_by_room": room_luminance,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m generator.pipeline.roomstats", description=__doc__.split("\n\n")[0])
    ap.add_argument("dirs", nargs="+", type=Path, help="dataset folders (data/<name>) or folders of scene folders")
    args = ap.parse_args(argv)
    for root in args.dirs:
        print(json.dumps({"dataset": str(root), **room_stats(root)}, sort_keys=True))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
