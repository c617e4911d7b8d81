"""The dataset card: data/<name>/README.md in the Hugging Face form, followed by a datasheet.

Generated only from dataset.json and manifest.jsonl — never written by hand — so every number in it can
be recomputed from the manifest (tests/generator/pipeline/test_card.py does); its materials part (the material
targets and the contact sheet ``contact_sheet.png``) is measured from the frames by
``generator.pipeline.material_report``. The same renderer writes the card of a Parquet export
(``export hf DIR --out OUT``), which is true for *that* folder: its
previews and contact sheet are copied into it and linked relatively, its "Files" lists what the export holds,
and its commands name the dataset it was made from. The tests check every claim against the code or the
libraries (the beauty's BSDF against ``generator.render.blender.materials``, the dtypes of :data:`HF_READS` against
``datasets``, the split sizes against ``load_dataset``) and render the Markdown with a CommonMark parser whose
every relative link must resolve. Layout:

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

``python -m generator card data/<name>`` rewrites it (and SHA256SUMS, which covers it). This module imports
no exporter (``generator build`` writes the card): the export ``hf`` imports it, not the other way round.
"""

from __future__ import annotations

import json
import math
import os
from collections import defaultdict
from pathlib import Path
from typing import Any

from dataformat import FrameRecord, atomic, layout, manifest
from dataformat.checksums import source_digest
from dataformat.splits import SPLITS

BESIDE = "parquet"
"""The folder inside a dataset that ``export hf --beside`` writes (and the dataset's card then points at)."""

EXPORT_SUMMARY = "export.json"
"""The summary an export writes into its folder (``generator.export.common.SUMMARY``)."""

BEAUTY_DISTRIBUTION = "GGX"
"""The Principled BSDF's microfacet distribution in the beauty render, as ``generator.render.blender.materials`` sets it
(``_DISTRIBUTION``; the card's test checks they agree): Blender's single-scattering GGX."""

_DISTRIBUTION_TEXT = {"GGX": "single-scattering GGX", "MULTI_GGX": "multiple-scattering GGX"}

HF_READS = (
    ("`ds[i]` (no format)", "python", {}, "nested lists of Python float", "nested lists of Python float (exact)"),
    ('`ds.with_format("numpy")[i]`', "numpy", {}, "numpy float32", "numpy float32 (rounded)"),
    ('`ds.with_format("numpy", dtype=np.float64)[i]`', "numpy", {"dtype": "float64"}, "numpy float64",
     "numpy float64 (exact)"),
    ('`ds.with_format("torch")[i]`', "torch", {}, "torch.float32", "torch.float32 (rounded)"),
)
"""What a row's arrays are when a Parquet export is read with ``datasets``: (how, format, format kwargs, pass
arrays, ``K``/``T_world_cam``). They are stored as float32 (passes) and float64 (cameras); ``datasets``' numpy and
torch formatters cast every float to float32 unless given a dtype. tests/generator/pipeline/test_card.py reads each."""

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


def composition(records: list[FrameRecord]) -> list[dict[str, Any]]:
    """Rows (family, split, scenes, frames, bytes, render_seconds) recomputed from manifest records."""
    groups: dict[tuple[str, str], list[FrameRecord]] = defaultdict(list)
    for r in records:
        groups[(r.family, r.split)].append(r)
    rows = []
    for (family, split), rs in sorted(groups.items(), key=lambda kv: (kv[0][0], SPLITS.index(kv[0][1]))):
        rows.append({
            "family": family,
            "split": split,
            "scenes": len({r.scene_id for r in rs}),
            "frames": len(rs),
            "bytes": sum(int(r.bytes) for r in rs),
            "render_seconds": round(sum(sum(r.seconds.values()) for r in rs), 3),
        })
    return rows


def value_ranges(records: list[FrameRecord]) -> dict[str, dict[str, list[float]]]:
    """{family: {pass: [min, max]}} over every frame's recorded "ranges" (finite values only)."""
    out: dict[str, dict[str, list[float]]] = defaultdict(dict)
    for r in records:
        for p, (lo, hi) in (r.ranges or {}).items():
            cur = out[r.family].get(p)
            out[r.family][p] = [lo, hi] if cur is None else [min(cur[0], lo), max(cur[1], hi)]
    return dict(out)


def front_matter(info: dict[str, Any], records: list[FrameRecord],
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
        digest = source_digest((str(r.file), str(r.sha256)) for r in records)
        head["dataset_info"] = [{"config_name": family, "description": f"{family} frames of {info['name']}; "
                                 f"frames digest sha256:{digest}"} for family in sorted(data_files)]
        head["configs"] = [
            {"config_name": family,
             "data_files": [{"split": s, "path": list(data_files[family][s])} for s in SPLITS
                            if data_files[family].get(s)]}
            for family in sorted(data_files)
        ]
    return head


def _reads_table() -> str:
    """The table of :data:`HF_READS`: what a row's arrays are under each ``datasets`` format."""
    return _table(["read with", "pass arrays", "`K`, `T_world_cam`"], [[h, p, c] for h, _, _, p, c in HF_READS])


def _loading_section(name: str, data_files: dict[str, dict[str, list[str]]] | None, source: str,
                     export: dict[str, Any] | None) -> list[str]:
    """How to load the data with the tools users have (the exports of ``python -m generator export``); every
    command names ``source``, the dataset folder."""
    out = ["## Loading", ""]
    if data_files:
        where = "This folder holds" if export else f"`{BESIDE}/` holds"
        fams = ", ".join(f'"{f}"' for f in sorted(data_files))
        out += [
            f"{where} Parquet files: `datasets.load_dataset(\"<this folder>\", NAME)` with NAME one of {fams} (the "
            "configs above) gives the splits above, one row per frame with `scene_id`, `frame`, `split`, `passes`, "
            "`implied` (JSON) and one array per pass, named as the pass and equal to its EXR channels (rgb, normal, "
            "diffuse, specular (H, W, 3); depth, roughness, ior, emitter, instance (H, W); null where the frame lacks "
            "the pass), plus `K` (3, 3) and `T_world_cam` (4, 4) for rooms, as in `cameras.json`. The passes are "
            "stored as float32 and the cameras as float64; what a row holds depends on how it is read:",
            "",
            _reads_table(),
            "",
        ]
        if export:
            out += [f"Made from the dataset `{source}` by `{export['command']}`.", ""]
    else:
        out += [
            "The frames are multi-channel EXRs, which `datasets` does not read, so this card declares no "
            f"`configs`. `python -m generator export hf {source} --beside` writes Parquet into `{BESIDE}/` "
            "and points this card at it (then `datasets.load_dataset(\"<this folder>\", \"room\")` works); "
            f"`python -m generator export hf {source} --out OUT` writes a separate Parquet dataset instead.",
            "",
        ]
    out += [
        f"Other exports: `python -m generator export tum {source} --out OUT` (TUM RGB-D folders per room: "
        "8-bit sRGB PNG, 16-bit depth PNG at 5000 per metre, groundtruth.txt, intrinsics.txt, ORB-SLAM3 settings, "
        f"an Open3D reconstruction config; `--names gradslam` for gradslam's loader) and "
        f"`python -m generator export webdataset {source} --out OUT` (tar shards, one sample per frame, at least "
        "8 per split, one per frame in a smaller split). The project's docs/usage.md shows each with the tools that "
        "read it.",
        "",
    ]
    return out


def dataset_files(records: list[FrameRecord], data_files: dict[str, dict[str, list[str]]] | None,
                  sheet: str | None, root: str | os.PathLike | None = None) -> list[tuple[str, str]]:
    """The "Files" of a dataset folder: (path or glob relative to the folder, what it holds); with ``root``, only
    the entries that match something there."""
    rooms = any(r.family == "room" for r in records)
    out = [
        (layout.CARD, "this card"),
        (layout.DATASET_JSON, "definition (resolved), versions, totals, per-pass seconds, the seal"),
        (layout.MANIFEST, "one line per frame: scene_id, family, split, frame, file, sha256, passes, implied, "
                          "seconds, seed"),
        (layout.FRAMES_CSV, "the same index as a table"),
        (layout.SHA256SUMS, "sha256 of every file (`sha256sum -c SHA256SUMS`)"),
        (layout.scene_file("*"), "the spec that was rendered"),
        (layout.meta_file("*"), "split and seed"),
        (f"{layout.scene_dir('*')}/{layout.FRAMES}/*.exr", "one multi-channel EXR per frame"),
        (f"{layout.scene_dir('*')}/{layout.PREVIEW}/*.png", "sRGB previews"),
    ]
    if rooms:
        out[6:6] = [(layout.cameras_file("room_*"), "width, height, K, T_world_cam per frame"),
                    (layout.exposure_file("room_*"), "the exposure the beauty was metered with")]
    if sheet:
        out.append((sheet, "the contact sheet of the flat swatches"))
    if data_files:
        out.append((f"{BESIDE}/{EXPORT_SUMMARY}", "what `export hf --beside` exported, from which frames"))
        out.append((f"{BESIDE}/{layout.CARD}", "the card of the Parquet export"))
        out.append((f"{BESIDE}/data/*/*.parquet", "the Parquet the configs name"))
        out.append((f"{BESIDE}/previews/*.png", "the previews the Parquet export's card shows"))
        out.append((f"{BESIDE}/contact_sheet.png", "the contact sheet the Parquet export's card shows"))
    if root is not None:  # the card and SHA256SUMS are there once the build seals (SHA256SUMS is written after this)
        out = [(p, what) for p, what in out if p in (layout.CARD, layout.SHA256SUMS) or any(Path(root).glob(p))]
    return out


def _files_section(files: list[tuple[str, str]]) -> list[str]:
    return ["### Files", "", *[f"- `{path}`: {what}" for path, what in files], ""]


def _table(header: list[str], rows: list[list[Any]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(_fmt(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def materials_section(report, sheet: str | None) -> list[str]:
    """The card's materials part: the material targets measured on the built data
    (generator.pipeline.material_report) and the contact sheet of every flat swatch."""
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


def first_previews(records: list[FrameRecord]) -> dict[str, FrameRecord]:
    """Each room's record of its first stored frame that has a preview: ``{scene_id: record}``."""
    first: dict[str, FrameRecord] = {}
    for r in records:
        if r.family == "room" and r.preview:
            if r.scene_id not in first or r.frame < first[r.scene_id].frame:
                first[r.scene_id] = r
    return first


def _room_previews(previews: dict[str, tuple[int, str]]) -> list[str]:
    """Markdown lines showing each room's first stored frame (``{scene_id: (frame, path relative to the card)}``);
    nothing where no room has a preview."""
    if not previews:
        return []
    images = " ".join(f"![{sid} frame {frame}]({path})" for sid, (frame, path) in sorted(previews.items()))
    return ["Each room's first stored frame (sRGB preview of the exposed beauty):", "", images, ""]


def render_card(info: dict[str, Any], records: list[FrameRecord],
                data_files: dict[str, dict[str, list[str]]] | None = None, materials: list[str] | None = None, *,
                source: str | None = None, previews: dict[str, tuple[int, str]] | None = None,
                files: list[tuple[str, str]] | None = None, export: dict[str, Any] | None = None) -> str:
    """README.md text from dataset.json (``info``), the manifest records, the loadable ``data_files`` (see
    :func:`front_matter`) and ``materials``: the lines of ``materials_section`` (measured from the frames by
    ``write_card``), inserted after the passes.

    Args:
        source: the dataset folder as the card's commands name it (default ``data/<name>``).
        previews: ``{scene_id: (frame, path relative to the card)}`` of the room previews shown (default: each
            room's first stored frame's preview in the dataset folder).
        files: the "Files" list, (path or glob relative to the card, what it holds) (default:
            :func:`dataset_files`, a dataset folder's).
        export: for the card of an export (not of the dataset folder): ``{"command": the export's command}``.
    """
    import yaml

    name = info["name"]
    source = source if source is not None else f"data/{name}"
    if previews is None:
        previews = {sid: (r.frame, r.preview) for sid, r in first_previews(records).items()}
    if files is None:
        files = dataset_files(records, data_files, None)
    d = info["definition"]
    render = d.get("render", {})
    comp = composition(records)
    ranges = value_ranges(records)
    families = sorted({r.family for r in records})
    seconds = defaultdict(float)
    for r in records:
        for g, s in r.seconds.items():
            seconds[g] += float(s)
    total_s = sum(seconds.values())
    total_b = sum(int(r.bytes) for r in records)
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
        f"{len({r.scene_id for r in records})} scenes, {len(records)} frames, {total_b} bytes of frames. "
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
        *_room_previews(previews),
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
        "- Colours are **linear**, scene-referred (no tone mapping); the preview PNGs are sRGB previews only.",
        "- Channel names: `R G B`, `depth.Z`, `normal.X/Y/Z`, `diffuse.R/G/B`, `specular.R/G/B`, `roughness.Y`, "
        "`ior.Y`, `emitter.Y`, `instance.Y`; one single-part EXR per frame, 32-bit float.",
        "",
        *_files_section(files),
        *_loading_section(name, data_files, source, export),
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
        "- **Principled BSDF vs the benchmark's BRDF**: the beauty pass is Cycles' Principled BSDF with "
        f"{_DISTRIBUTION_TEXT[BEAUTY_DISTRIBUTION]} (`distribution = {BEAUTY_DISTRIBUTION}`, the benchmark's lobe, "
        "rather than Blender's default multiple-scattering GGX), its exact dielectric Fresnel rescaled between F0 "
        "and 1, a diffuse lobe attenuated by the specular layer, and global illumination; the benchmark's BRDF is "
        "the thesis's Cook-Torrance form (Schlick-Fresnel approximation, Smith-Schlick G, diffuse D/π). "
        "Re-rendering the material passes with it matches the beauty only approximately and only for direct "
        "light.",
        "- Material passes are sampled at pixel centres (no anti-aliasing); beauty is anti-aliased.",
        "- Beauty differs by ~1e-5 between processes; label passes are bit-identical: compare beauty with a tolerance.",
        "",
        "## Maintenance",
        "",
        f"Regenerate the dataset with `python -m generator build DEFINITION.toml --out {source}` (resumable; "
        "DEFINITION.toml holds the definition above; the project's own datasets are defined in `manifests/`); check "
        "it with "
        f"`python -m generator verify {source}`"
        + (f"; re-export with `{export['command']}`" if export else "")
        + ". Report problems on the project's issue tracker with the generator version above. The data carry no "
        "personal information.",
        "",
    ]
    return "\n".join(out)


def shown_path(path: str | os.PathLike) -> str:
    """A folder as the card's commands name it: relative to the working directory when inside it (as a user
    typed ``data/<name>``), else absolute.

    Example:
        >>> shown_path(Path.cwd() / "data" / "x"), shown_path("/elsewhere/x")
        ('data/x', '/elsewhere/x')
    """
    p = Path(os.path.abspath(path))
    try:
        return p.relative_to(Path.cwd()).as_posix() or "."
    except ValueError:
        return p.as_posix()


def beside_data_files(root: str | os.PathLike, records: list[FrameRecord]) -> dict[str, dict[str, list[str]]] | None:
    """The card's data files of a dataset's ``parquet/`` export, or None if there is none or it is stale.

    Stale: made from other frames than ``records`` (the manifest's latest records) — a rebuild re-rendered
    something since. Paths are relative to the dataset folder.
    """
    summary = Path(root) / BESIDE / EXPORT_SUMMARY
    if not summary.is_file():
        return None
    try:
        info = json.loads(summary.read_text())
    except json.JSONDecodeError:
        return None
    digest = source_digest((r.file, r.sha256) for r in records)
    if info.get("format") != "hf" or info.get("source_digest") != digest:
        return None
    return {fam: {s: [f"{BESIDE}/{p}" for p in paths] for s, paths in splits.items() if s in SPLITS}
            for fam, splits in info.get("data_files", {}).items()}


def write_card(root: str | Path) -> Path:
    """Write root/README.md from root/dataset.json and root/manifest.jsonl (atomically), with configs for
    root/parquet/ where that export exists and was made from the current frames, and the materials measured
    from the frames with the contact sheet (root/contact_sheet.png) when there are flat swatches."""
    from generator.pipeline.material_report import measure, write_contact_sheet

    root = Path(root)
    info = json.loads((root / layout.DATASET_JSON).read_text())
    records = manifest.read_manifest(root / layout.MANIFEST, strict=True)
    data_files = beside_data_files(root, list(manifest.latest_records(records).values()))
    sheet = write_contact_sheet(root)
    materials = materials_section(measure(root), sheet.name if sheet else None)
    path = root / layout.CARD
    atomic.atomic_write_text(path, render_card(info, records, data_files, materials, source=shown_path(root),
                                               files=dataset_files(records, data_files,
                                                                   sheet.name if sheet else None, root)))
    return path
