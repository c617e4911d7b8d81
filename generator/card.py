"""The dataset card: data/<name>/README.md in the Hugging Face form, followed by a datasheet.

Generated only from dataset.json and manifest.jsonl — never written by hand — so every number in it can
be recomputed from the manifest (tests/generator/test_card.py does); its materials part (the material targets and
the contact sheet ``contact_sheet.png``) is measured from the frames by ``generator.material_report``. Layout:

- YAML front matter between ``---`` lines: license, task_categories, tags, size_categories, pretty_name,
  and — only where there are files that ``datasets.load_dataset`` reads — ``configs`` (one per scene
  family) whose ``data_files`` list, per split, the Parquet files of that split. The EXR frames are not
  such files (``datasets`` has no EXR reader), so a dataset folder's card has configs only once
  ``python -m generator export hf DIR --beside`` wrote ``DIR/parquet/`` from its current frames; the card
  of a Parquet export (``export hf DIR --out OUT``) always has them.
- The datasheet (Gebru et al., "Datasheets for Datasets"): motivation; composition (families, counts per
  split, passes present and left out with their implied values, value ranges measured over the frames,
  units and conventions); how it was generated (versions, definition, seeds, render settings, seconds);
  uses and limits; maintenance.

``python -m generator card data/<name>`` rewrites it (and SHA256SUMS, which covers it).
"""

from __future__ import annotations

import json
import math
from collections import defaultdict
from pathlib import Path
from typing import Any

from dataformat import atomic, layout, manifest
from dataformat.splits import SPLITS

LICENSE = "cc-by-4.0"
"""The card's license: the data are rendered from procedural scenes the generator makes from a seed
(no third-party assets), so the project releases them under CC BY 4.0."""

TASK_CATEGORIES = ["depth-estimation", "image-to-image", "image-segmentation"]
TAGS = ["synthetic", "rgb-d", "slam", "inverse-rendering", "svbrdf", "material-estimation", "blender", "cycles"]

_PASS_MEANING = {
    "rgb": "beauty render, linear scene-referred RGB (Cycles path tracing)",
    "depth": "z-depth: distance along the optical axis (camera z), metres; 0 where the ray hits nothing",
    "normal": "unit shading normal in camera space (OpenCV: x right, y down, z forward); flat: swatch frame",
    "diffuse": "diffuse albedo D = base_color·(1−metallic)·(1−transmission), linear",
    "specular": "specular albedo S = Fresnel reflectance at normal incidence F0 of the Principled BSDF, linear",
    "roughness": "roughness R (GGX α = R²)",
    "ior": "index of refraction",
    "emitter": "1 where the first hit is a light or an emissive surface, else 0",
    "instance": "object index, 0 = background",
}


def _size_category(n: int) -> str:
    for limit, name in ((1_000, "n<1K"), (10_000, "1K<n<10K"), (100_000, "10K<n<100K"), (1_000_000, "100K<n<1M")):
        if n < limit:
            return name
    return "n>1M"


def _fmt(x: Any) -> str:
    if isinstance(x, float):
        if math.isnan(x):
            return "nan"
        return f"{x:.4g}"
    return json.dumps(x) if not isinstance(x, str) else x


def _implied_text(values: list | None) -> str:
    """The implied values of a left-out pass: the list when short, else its range."""
    if values is None:
        return "— (present wherever it is not left out)"
    if len(values) <= 4:
        return json.dumps(values)
    nums = [v for v in values if v is not None]
    text = f"{len(values)} distinct values (one per scene, see scene.json)"
    if nums:
        text += f" in [{min(nums):.4g}, {max(nums):.4g}]"
    return text + (", some null" if None in values else "")


def composition(records: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Rows (family, split, scenes, frames, bytes, render_seconds) recomputed from manifest records."""
    groups: dict[tuple[str, str], list[dict]] = defaultdict(list)
    for r in records:
        groups[(r["family"], r["split"])].append(r)
    rows = []
    for (family, split), rs in sorted(groups.items(), key=lambda kv: (kv[0][0], SPLITS.index(kv[0][1]))):
        rows.append({
            "family": family,
            "split": split,
            "scenes": len({r["scene_id"] for r in rs}),
            "frames": len(rs),
            "bytes": sum(int(r["bytes"]) for r in rs),
            "render_seconds": round(sum(sum(r["seconds"].values()) for r in rs), 3),
        })
    return rows


def value_ranges(records: list[dict[str, Any]]) -> dict[str, dict[str, list[float]]]:
    """{family: {pass: [min, max]}} over every frame's recorded "ranges" (finite values only)."""
    out: dict[str, dict[str, list[float]]] = defaultdict(dict)
    for r in records:
        for p, (lo, hi) in (r.get("ranges") or {}).items():
            cur = out[r["family"]].get(p)
            out[r["family"]][p] = [lo, hi] if cur is None else [min(cur[0], lo), max(cur[1], hi)]
    return dict(out)


def front_matter(info: dict[str, Any], records: list[dict[str, Any]],
                 data_files: dict[str, dict[str, list[str]]] | None = None) -> dict[str, Any]:
    """The YAML header as a dict.

    Args:
        data_files: ``{family: {split: [path or glob]}}`` of files ``datasets`` reads (the Parquet export),
            relative to the card's folder; None: no ``configs`` (module docstring).
    """
    head = {
        "license": LICENSE,
        "pretty_name": f"scan2material synthetic indoor scenes with material passes ({info['name']})",
        "task_categories": TASK_CATEGORIES,
        "tags": TAGS,
        "size_categories": [_size_category(len(records))],
    }
    if data_files:
        # datasets caches a loaded folder by its name and this header alone (not the files' contents): a
        # description naming the frames' digest makes a re-export of other frames a new cache entry, never a
        # stale copy of the last one
        from generator.export.source import source_digest

        digest = source_digest((str(r.get("file")), str(r.get("sha256"))) for r in records)
        head["dataset_info"] = [{"config_name": family, "description": f"{family} frames of {info['name']}; "
                                 f"frames digest sha256:{digest}"} for family in sorted(data_files)]
        head["configs"] = [
            {"config_name": family,
             "data_files": [{"split": s, "path": list(data_files[family][s])} for s in SPLITS
                            if data_files[family].get(s)]}
            for family in sorted(data_files)
        ]
    return head


def _loading_section(name: str, data_files: dict[str, dict[str, list[str]]] | None) -> list[str]:
    """How to load the data with the tools users have (the exports of ``python -m generator export``)."""
    out = ["## Loading", ""]
    if data_files:
        fams = " or ".join(f'`"{f}"`' for f in sorted(data_files))
        out += [
            f"This folder holds Parquet files: `datasets.load_dataset(<this folder>, {fams})` gives the splits "
            "above, one row per frame with `scene_id`, `frame`, `split`, `passes`, `implied` (JSON) and one float32 "
            "array per pass, named as the pass and equal to its EXR channels (rgb, normal, diffuse, specular "
            "(H, W, 3); depth, roughness, ior, emitter, instance (H, W); null where the frame lacks the pass), "
            "plus `K` (3, 3) and `T_world_cam` (4, 4), float64, for rooms. Use `.with_format(\"numpy\")` for arrays.",
            "",
        ]
    else:
        out += [
            "The frames are multi-channel EXRs, which `datasets` does not read, so this card declares no "
            f"`configs`. `python -m generator export hf data/{name} --beside` writes Parquet into `parquet/` "
            "and points this card at it (then `datasets.load_dataset(<this folder>, \"room\")` works); "
            "`--out OUT` writes a separate Parquet dataset instead.",
            "",
        ]
    out += [
        f"Other exports: `python -m generator export tum data/{name} --out OUT` (TUM RGB-D folders per room: "
        "8-bit sRGB PNG, 16-bit depth PNG at 5000 per metre, groundtruth.txt, intrinsics.txt) and "
        f"`python -m generator export webdataset data/{name} --out OUT` (tar shards, one sample per frame).",
        "",
    ]
    return out


def _table(header: list[str], rows: list[list[Any]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(_fmt(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def materials_section(report, sheet: str | None) -> list[str]:
    """The card's materials part: the material targets measured on the built data (generator.material_report) and
    the contact sheet of every flat swatch."""
    out = ["### Materials", ""]
    out += [
        "Flat swatches and room surfaces are materials of the generator's SVBRDF library (`generator/svbrdf/`): "
        "procedural families with base colours, metalness and IOR/F0 from the PhysicallyBased database, "
        "tileable maps, a share of pairwise mixes. Measured on the files of this dataset:",
        "",
    ]
    out += [f"- {line}" for line in report.lines()]
    if report.family_shares:
        out += ["", _table(["material family", "share of the swatches"],
                           [[k, f"{100 * v:.1f} %"] for k, v in sorted(report.family_shares.items())])]
    if sheet:
        out += [
            "",
            f"![contact sheet]({sheet})",
            "",
            f"`{sheet}`: every swatch in scene order, each as normal ((n+1)/2), diffuse, roughness, specular and a "
            "flash-lit render of those maps with the benchmark's BRDF (thesis eq. 14 in numpy, not Cycles), "
            "downsampled to 64×64.",
        ]
    return out + [""]


def _room_previews(records: list[dict[str, Any]]) -> list[str]:
    """Markdown lines showing each room's first stored frame (its sRGB preview, a path relative to the card);
    nothing where no room has a preview."""
    first: dict[str, dict[str, Any]] = {}
    for r in records:
        if r.get("family") == "room" and r.get("preview"):
            if r["scene_id"] not in first or int(r["frame"]) < int(first[r["scene_id"]]["frame"]):
                first[r["scene_id"]] = r
    if not first:
        return []
    images = " ".join(f"![{sid} frame {int(r['frame'])}]({r['preview']})" for sid, r in sorted(first.items()))
    return ["Each room's first stored frame (sRGB preview of the exposed beauty):", "", images, ""]


def render_card(info: dict[str, Any], records: list[dict[str, Any]],
                data_files: dict[str, dict[str, list[str]]] | None = None, materials: list[str] | None = None) -> str:
    """README.md text from dataset.json (``info``), the manifest records, the loadable ``data_files`` (see
    :func:`front_matter`) and ``materials``: the lines of ``materials_section`` (measured from the frames by
    ``write_card``), inserted after the passes."""
    import yaml

    name = info["name"]
    d = info["definition"]
    render = d.get("render", {})
    comp = composition(records)
    ranges = value_ranges(records)
    families = sorted({r["family"] for r in records})
    seconds = defaultdict(float)
    for r in records:
        for g, s in r["seconds"].items():
            seconds[g] += float(s)
    total_s = sum(seconds.values())
    total_b = sum(int(r["bytes"]) for r in records)
    pp = info.get("pass_planning", {})

    out = ["---", yaml.safe_dump(front_matter(info, records, data_files), sort_keys=False).rstrip(), "---", ""]
    out += [
        f"# {name}: synthetic indoor RGB-D sequences and material swatches with per-pixel material passes",
        "",
        f"Generated by `python -m generator build` (generator {info.get('generator_version')}, bpy "
        f"{info.get('bpy_version')}) on {info.get('created')}; this card by `python -m generator card`. "
        "Every number below is computed from `dataset.json` and `manifest.jsonl`.",
        "",
        "## Motivation",
        "",
        "Inverse rendering and differentiable SLAM (∇PointFusion/∇SLAM with material prediction) need RGB-D "
        "sequences whose every pixel comes with the material that produced it. Real captures have no such "
        "ground truth and Hypersim-style data need purchased assets and renderers; this dataset is rendered "
        "from a seed by Blender's Cycles with nothing but open registries, so anyone can regenerate, resize "
        "or extend it.",
        "",
        "## Composition",
        "",
        f"{len({r['scene_id'] for r in records})} scenes, {len(records)} frames, {total_b} bytes of frames. "
        "Splits are by scene: no scene appears in two splits.",
        "",
        _table(["family", "split", "scenes", "frames", "bytes", "render_seconds"],
               [[c[k] for k in ("family", "split", "scenes", "frames", "bytes", "render_seconds")] for c in comp]),
        "",
        "Families: `room` — a procedural furnished room (a room type's furniture from multi-part generators, "
        "library materials on every surface, sun and sky through its windows and lamps, or lamps alone at "
        "night) seen along a handheld camera path, one EXR per stored frame; `flat` — a planar material swatch "
        "of the procedural SVBRDF library, one EXR with its normal, diffuse, roughness and specular maps.",
        "",
        *_room_previews(records),
        "### Passes (EXR channels)",
        "",
        "A pass is rendered only where the scene makes it informative; where it is left out, the value it "
        "would hold everywhere is given as *implied* (null = not defined for that scene). Value ranges are "
        "measured over every pixel of every frame, background included (label passes hold 0 where the ray "
        "hits nothing).",
        "",
    ]
    for family in families:
        ps = info["passes"][family]
        rows = []
        for p in ps["present"]:
            rows.append([p, _PASS_MEANING.get(p, ""), f"{ps['scenes_with'].get(p, 0)}/{ps['scenes']}",
                         ranges.get(family, {}).get(p, "")])
        out += [f"**{family}** ({ps['scenes']} scenes)", "",
                _table(["pass", "meaning", "scenes with it", "value range [min, max]"], rows), ""]
        left = [[p, _implied_text(ps["implied"].get(p))] for p in ps["left_out"]]
        if left:
            out += ["Left out (in some or all scenes), with the implied value:", "",
                    _table(["pass", "implied value(s)"], left), ""]
    out += materials or []
    out += [
        "### Units and conventions",
        "",
        "- Metres; world frame z up, floor at z = 0.",
        "- Camera: **OpenCV** (x right, y down, z forward); `cameras.json` holds K = [[fx,0,cx],[0,fy,cy],[0,0,1]] "
        "with pixel (col, row) centred at (col, row), and per frame `T_world_cam` (4×4, camera-to-world).",
        "- `depth.Z` is **z-depth along the optical axis**, not the distance along the ray; 0 = no hit.",
        "- Colours are **linear**, scene-referred (no tone mapping); `preview/*.png` are sRGB previews only.",
        "- Channel names: `R G B`, `depth.Z`, `normal.X/Y/Z`, `diffuse.R/G/B`, `specular.R/G/B`, `roughness.Y`, "
        "`ior.Y`, `emitter.Y`, `instance.Y`; one single-part EXR per frame, 32-bit float.",
        "",
        "### Files",
        "",
        "`dataset.json` (definition, versions, totals), `manifest.jsonl` (one line per frame: scene_id, family, "
        "split, frame, file, sha256, passes, implied, seconds, seed), `frames.csv` (the same table), "
        "`SHA256SUMS` (`sha256sum -c SHA256SUMS`), `scenes/<id>/scene.json` (the spec that was rendered), "
        "`scenes/<id>/meta.json` (split, seed), `scenes/<id>/cameras.json`, `scenes/<id>/frames/*.exr`, "
        "`scenes/<id>/preview/*.png`.",
        "",
        *_loading_section(name, data_files),
        "## How it was generated",
        "",
        f"- Generator version `{info.get('generator_version')}`, bpy `{info.get('bpy_version')}` (Cycles, CPU "
        "unless noted); one fresh Blender process per scene shard.",
        f"- Dataset seed {d.get('seed')}; each scene's seed is a stable hash of (dataset seed, family, index) "
        "and is stored in its scene.json. Same definition + same generator version ⇒ the same scene specs, "
        "byte for byte.",
        "- Render settings: " + ", ".join(f"{k} = {_fmt(v)}" for k, v in sorted(render.items())) + ". "
        "The labels are rendered in a separate pass of their own (label_samples spp) from shader AOVs: the "
        "material parameters at the pixel centre, not lighting-dependent colour passes.",
        "- Render seconds (sum over frames, per pass group): "
        + ", ".join(f"{g} {s:.1f} s" for g, s in sorted(seconds.items()))
        + f"; total {total_s:.1f} s.",
        f"- Pass planning saved (estimated, {pp.get('method', 'n/a')}): "
        + "; ".join(
            f"{fam} {_fmt(float(e['seconds_saved']))} s of render time ({100 * e['seconds_share']:.1f} %) and "
            f"{e['bytes_saved']} bytes ({100 * e['bytes_share']:.1f} %)"
            for fam, e in sorted(pp.get("by_family", {}).items())
        )
        + f"; in all {_fmt(float(pp.get('seconds_saved', 0.0)))} s and {pp.get('bytes_saved', 0)} bytes.",
        "",
        "Definition (resolved):",
        "",
        "```json",
        json.dumps(d, indent=2, sort_keys=True),
        "```",
        "",
        "Scenes:",
        "",
        _table(["scene_id", "family", "split", "seed", "frames", "passes"],
               [[s["scene_id"], s["family"], s["split"], s["seed"], s["frames"], " ".join(s["passes"])]
                for s in info.get("scenes", [])]),
        "",
        "## Uses and limits",
        "",
        "- Intended for: benchmarking RGB-D fusion and odometry with exact geometry, and training/evaluating "
        "per-pixel material (SVBRDF) prediction with exact diffuse, specular, roughness and normal targets.",
        "- **Synthetic**: procedural rooms of primitives with procedural SVBRDF materials (fourteen families "
        "whose base values are measured, but whose patterns are noise and lattices, not scans); no real "
        "sensor noise, no motion blur, no rolling shutter; lighting and clutter are simpler than real homes. "
        "Expect a domain gap to real captures.",
        "- **Principled BSDF vs the benchmark's BRDF**: the beauty pass is Cycles' Principled BSDF (multiple "
        "scattering GGX, its own Fresnel, energy compensation, global illumination); the benchmark's BRDF is "
        "the thesis's Cook-Torrance form (Schlick-Fresnel approximation, Smith-Schlick G, diffuse D/π). "
        "Re-rendering the material passes with it matches the beauty only approximately and only for direct "
        "light.",
        "- Material passes are sampled at pixel centres (no anti-aliasing); beauty is anti-aliased.",
        "- Beauty differs by ~1e-5 between processes; label passes are bit-identical: compare beauty with a tolerance.",
        "",
        "## Maintenance",
        "",
        "Regenerate with `python -m generator build <definition.toml> --out data/<name>` (resumable); check with "
        "`python -m generator verify data/<name>`. Report problems on the project's issue tracker with the "
        "generator version above. The data carry no personal information.",
        "",
    ]
    return "\n".join(out)


def write_card(root: str | Path) -> Path:
    """Write root/README.md from root/dataset.json and root/manifest.jsonl (atomically), with configs for
    root/parquet/ where that export exists and was made from the current frames, and the materials measured
    from the frames with the contact sheet (root/contact_sheet.png) when there are flat swatches."""
    from generator.export.hf import beside_data_files
    from generator.material_report import measure, write_contact_sheet

    root = Path(root)
    info = json.loads((root / layout.DATASET_JSON).read_text())
    records = manifest.read_manifest(root / layout.MANIFEST, strict=True)
    data_files = beside_data_files(root, list(manifest.latest_records(records).values()))
    sheet = write_contact_sheet(root)
    materials = materials_section(measure(root), sheet.name if sheet else None)
    path = root / layout.CARD
    atomic.atomic_write_text(path, render_card(info, records, data_files, materials))
    return path
