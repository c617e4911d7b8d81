"""What a frame costs, and what a dataset would: ``python -m generator.pipeline.cost DIR [DIR ...] [--project DEF]``.

Reads the CPU seconds every frame of a built dataset recorded (``dataset.json`` → ``cpu_seconds_per_frame``: the
worker process's CPU time, every render thread counted, so a loaded machine does not inflate it) and prints a
Markdown table per dataset: family, resolution, samples, frames, CPU seconds per frame of each pass group (mean,
min–max). With ``--project`` it scales the measured costs to another definition and prints the CPU-hours it
would take, and the days on N cores.

Scaling rule (stated, not measured): the beauty's CPU seconds are proportional to pixels × samples, the labels' to
pixels (they render at 1 spp); a room frame of the projected definition costs the measured mean per pixel-sample
(beauty) and per pixel (labels) of the measured rooms, a swatch the measured swatches' labels per pixel. Bounces,
denoising and scene content also change the cost; the projection says which settings differ.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from dataformat import layout
from generator.definition import load_definition

__all__ = ["cost_rows", "main", "project"]


def cost_rows(info: dict[str, Any]) -> list[dict[str, Any]]:
    """One row per (family, pass group) of a dataset.json: resolution, samples, frames, CPU seconds per frame."""
    d = info["definition"]
    render = d["render"]
    rows = []
    for family, groups in sorted(info.get("cpu_seconds_per_frame", {}).items()):
        w, h = (render["width"], render["height"]) if family == "room" else (d["flat"]["resolution"],) * 2
        for group, s in sorted(groups.items()):
            spp = render["samples"] if group == "beauty" else render.get("label_samples", 1)
            rows.append({"dataset": info["name"], "family": family, "pass": group, "width": w, "height": h,
                         "spp": spp, "frames": s["frames"], "cpu_s_mean": s["mean"], "cpu_s_min": s["min"],
                         "cpu_s_max": s["max"], "cpu_us_per_pixel_sample": 1e6 * s["mean"] / (w * h * spp)})
    return rows


def project(rows: list[dict[str, Any]], defn: Any) -> dict[str, Any]:
    """CPU seconds the definition ``defn`` would take, from measured ``rows`` (module docstring's scaling rule).

    Example:
        >>> rows = [{"family": "room", "pass": "beauty", "cpu_us_per_pixel_sample": 1.0},
        ...         {"family": "room", "pass": "labels", "cpu_us_per_pixel_sample": 0.1}]
        >>> from generator.definition import definition_from_dict
        >>> d = definition_from_dict({"name": "x", "seed": 0, "render": {"width": 100, "height": 100, "samples": 10},
        ...                           "rooms": {"count": 2, "frames": 5, "objects": [3, 4]}})
        >>> p = project(rows, d)   # 10 frames x (1e4 px x 10 spp x 1 µs + 1e4 px x 0.1 µs)
        >>> round(p["room"]["cpu_s"], 3), p["room"]["frames"]
        (1.01, 10)
    """
    per = {}
    for r in rows:
        per.setdefault((r["family"], r["pass"]), []).append(r["cpu_us_per_pixel_sample"] * 1e-6)
    mean = {k: sum(v) / len(v) for k, v in per.items()}
    out: dict[str, Any] = {}
    d = defn.to_dict()
    if defn.rooms is not None and defn.rooms.count:
        px, spp = defn.render.width * defn.render.height, defn.render.samples
        frame = mean.get(("room", "beauty"), 0.0) * px * spp + mean.get(("room", "labels"), 0.0) * px
        n = defn.rooms.count * defn.rooms.frames
        out["room"] = {"frames": n, "cpu_s_per_frame": frame, "cpu_s": frame * n}
    if defn.flat is not None and defn.flat.count:
        px = defn.flat.resolution ** 2
        frame = mean.get(("flat", "labels"), 0.0) * px
        out["flat"] = {"frames": defn.flat.count, "cpu_s_per_frame": frame, "cpu_s": frame * defn.flat.count}
    out["cpu_s"] = sum(v["cpu_s"] for v in out.values() if isinstance(v, dict))
    out["definition"] = d["name"]
    return out


def _md(rows: list[dict[str, Any]]) -> str:
    lines = ["| dataset | family | pass | size | spp | frames | CPU s per frame, mean (min–max) | "
             "CPU µs per pixel·sample |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['dataset']} | {r['family']} | {r['pass']} | {r['width']}×{r['height']} | {r['spp']} | "
                     f"{r['frames']} | {r['cpu_s_mean']:.1f} ({r['cpu_s_min']:.1f}–{r['cpu_s_max']:.1f}) | "
                     f"{r['cpu_us_per_pixel_sample']:.2f} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m generator.pipeline.cost", description=__doc__.split("\n\n")[0])
    ap.add_argument("datasets", nargs="+", type=Path, help="built datasets (their dataset.json)")
    ap.add_argument("--project", type=Path, default=None, help="a definition TOML to project, e.g. manifests/full.toml")
    ap.add_argument("--cores", type=int, nargs="*", default=[2, 64, 1024], help="core counts for the projection")
    a = ap.parse_args(argv)
    rows = []
    for root in a.datasets:
        try:
            info = json.loads((root / layout.DATASET_JSON).read_text())
        except (OSError, ValueError) as e:
            print(f"generator.pipeline.cost: {root / layout.DATASET_JSON}: {e}", file=sys.stderr)
            return 1
        rows += cost_rows(info)
    if not rows:
        print("generator.pipeline.cost: no frame recorded its CPU seconds (built before they were recorded?)",
              file=sys.stderr)
        return 1
    print(_md(rows))
    if a.project is not None:
        p = project(rows, load_definition(a.project))
        print()
        print(f"Projected `{p['definition']}`: " + "; ".join(
            f"{fam} {v['frames']} frames × {v['cpu_s_per_frame']:.1f} CPU s" for fam, v in p.items()
            if isinstance(v, dict)) + f" = {p['cpu_s'] / 3600:,.0f} CPU-hours; "
            + ", ".join(f"{p['cpu_s'] / 86400 / n:,.1f} days on {n} cores" for n in a.cores) + ".")
    return 0


if __name__ == "__main__":
    sys.exit(main())
