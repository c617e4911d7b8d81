"""The dataset card (README.md): its YAML header parses, and its numbers equal those recomputed here.

The test recomputes counts, bytes, seconds and split membership from manifest.jsonl itself, and the
value ranges from the EXR files read with OpenImageIO (not the OpenEXR module the pipeline uses). The card
of a Parquet export is checked against its own folder: the Markdown rendered by a CommonMark parser
(markdown-it-py, tables on) with every relative link resolving there, "Files" equal to what is there, the
split sizes and the dtypes it states equal to what ``datasets`` loads, the beauty's BSDF equal to what
generator/render/blender/materials.py sets.
"""

from __future__ import annotations

import dataclasses
import json
from collections import defaultdict
from importlib import metadata
from pathlib import Path

import numpy as np
import pytest
import yaml

from dataformat import FrameRecord
from generator.pipeline.card import (
    _DISTRIBUTION_TEXT,
    BEAUTY_DISTRIBUTION,
    HF_READS,
    dataset_files,
    materials_section,
    render_card,
    shown_path,
    write_card,
)

REPO = Path(__file__).resolve().parents[3]

SECTIONS = ["## Motivation", "## Composition", "### Passes (EXR channels)", "### Units and conventions",
            "## How it was generated", "## Uses and limits", "## Maintenance"]


def split_card(text: str) -> tuple[dict, str]:
    assert text.startswith("---\n")
    head, body = text[4:].split("\n---\n", 1)
    return yaml.safe_load(head), body


def table_after(body: str, header: str) -> list[list[str]]:
    lines = body.splitlines()
    i = lines.index(header)
    rows = []
    for line in lines[i + 2 :]:
        if not line.startswith("|"):
            break
        rows.append([c.strip() for c in line.strip("|").split("|")])
    return rows


def _manifest(root: Path) -> list[dict]:
    return [json.loads(s) for s in (root / "manifest.jsonl").read_text().splitlines()]


@pytest.mark.blender
def test_card_header_and_numbers(tiny_dataset):
    import OpenImageIO as oiio

    root = tiny_dataset
    info = json.loads((root / "dataset.json").read_text())
    lines = _manifest(root)
    head, body = split_card((root / "README.md").read_text())
    assert head["license"] == "cc-by-4.0" and head["pretty_name"] and head["task_categories"]

    # every room is shown by its first stored frame's preview, and the link resolves in the folder
    rooms = sorted({r["scene_id"] for r in lines if r["family"] == "room"})
    assert rooms
    for sid in rooms:
        link = f"scenes/{sid}/preview/000000.png"
        assert f"]({link})" in body and (root / link).is_file(), sid

    # no configs: the folder holds EXRs, which datasets cannot read (export hf --beside adds them:
    # tests/generator/export/test_export_hf.py); the body says how to get loadable files
    assert "configs" not in head
    assert f"export hf {shown_path(root)} --beside" in body  # the real folder, not data/<name>
    check_markdown(root / "README.md")
    check_files_section(root / "README.md", root)

    # composition table == recomputation from the manifest
    rows = table_after(body, "| family | split | scenes | frames | bytes | render_seconds |")
    expect = defaultdict(lambda: [set(), 0, 0, 0.0])
    for r in lines:
        e = expect[(r["family"], r["split"])]
        e[0].add(r["scene_id"])
        e[1] += 1
        e[2] += (root / r["file"]).stat().st_size
        e[3] += sum(r["seconds"].values())
    assert len(rows) == len(expect)
    for fam, split, scenes, frames, nbytes, secs in rows:
        e = expect[(fam, split)]
        assert (int(scenes), int(frames), int(nbytes)) == (len(e[0]), e[1], e[2])
        assert float(secs) == pytest.approx(e[3], rel=1e-3, abs=1e-3)
    assert f"{len({r['scene_id'] for r in lines})} scenes, {len(lines)} frames" in body

    # passes: scene counts recomputed from the manifest; ranges recomputed from the EXRs
    for family in {r["family"] for r in lines}:
        fam_lines = [r for r in lines if r["family"] == family]
        n_scenes = len({r["scene_id"] for r in fam_lines})
        with_pass = defaultdict(set)
        for r in fam_lines:
            for p in r["passes"]:
                with_pass[p].add(r["scene_id"])
        i = body.index(f"**{family}** ({n_scenes} scenes)")
        prows = table_after(body[i:], "| pass | meaning | scenes with it | value range [min, max] |")
        assert {row[0] for row in prows} == set(with_pass)
        lo, hi = defaultdict(lambda: np.inf), defaultdict(lambda: -np.inf)
        for r in fam_lines:
            inp = oiio.ImageInput.open(str(root / r["file"]))
            px = inp.read_image("float")  # (H, W, C)
            names = list(inp.spec().channelnames)
            inp.close()
            for c, name in enumerate(names):
                p = name.split(".")[0] if "." in name else "rgb"
                lo[p], hi[p] = min(lo[p], float(px[..., c].min())), max(hi[p], float(px[..., c].max()))
        for p, _, count, rng in prows:
            assert count == f"{len(with_pass[p])}/{n_scenes}"
            got_lo, got_hi = json.loads(rng)
            assert (got_lo, got_hi) == pytest.approx((lo[p], hi[p]), rel=1e-6, abs=1e-7)

    # generation facts
    assert f"Generator version `{info['generator_version']}`, bpy `{metadata.version('bpy')}`" in body
    assert f"Dataset seed {info['definition']['seed']}" in body
    total = sum(sum(r["seconds"].values()) for r in lines)
    assert f"total {total:.1f} s" in body
    for s in SECTIONS:
        assert s in body
    for phrase in ("along the optical axis", "OpenCV", "linear", "Principled BSDF", "Synthetic"):
        assert phrase in body


def test_card_follows_the_records():
    """On hand-made records: moving a scene to another split moves it in the table (and in the configs of a
    Parquet export, which name the files per split)."""
    info = {
        "name": "x", "definition": {"seed": 1, "render": {"width": 32}}, "generator_version": "abc",
        "bpy_version": "5.0.1", "created": "now",
        "passes": {"room": {"present": ["rgb", "depth"], "scenes_with": {"rgb": 2, "depth": 2}, "left_out": ["ior"],
                            "implied": {"ior": [1.5]}, "scenes": 2}},
        "pass_planning": {"seconds_saved": 1.0, "bytes_saved": 10, "seconds_share": 0.1, "bytes_share": 0.2},
        "scenes": [],
    }

    def rec(sid, split, frame):
        return FrameRecord(scene_id=sid, family="room", split=split, frame=frame,
                           file=f"scenes/{sid}/frames/{frame:06d}.exr", sha256="0" * 64,
                           bytes=100, seconds={"beauty": 1.0, "labels": 0.5}, passes=("rgb", "depth"), implied={},
                           seed=0, ranges={"rgb": [0.0, 2.0], "depth": [0.0, 5.0]})

    records = [rec("room_0000", "train", 0), rec("room_0000", "train", 1), rec("room_0001", "test", 0)]
    head, body = split_card(render_card(info, records))
    assert "configs" not in head
    rows = table_after(body, "| family | split | scenes | frames | bytes | render_seconds |")
    assert rows == [["room", "train", "1", "2", "200", "3"], ["room", "test", "1", "1", "100", "1.5"]]
    assert "| ior | [1.5] |" in body
    records[2] = dataclasses.replace(records[2], split="val")
    head, body = split_card(render_card(info, records))
    assert table_after(body, "| family | split | scenes | frames | bytes | render_seconds |")[1][:2] == ["room", "val"]
    files = {"room": {"train": ["data/room/train-*.parquet"], "val": ["data/room/val-*.parquet"]}}
    head, body = split_card(render_card(info, records, data_files=files))
    assert head["configs"] == [{"config_name": "room", "data_files": [
        {"split": "train", "path": ["data/room/train-*.parquet"]},
        {"split": "val", "path": ["data/room/val-*.parquet"]}]}]
    assert "`parquet/` holds Parquet files" in body  # a dataset folder's card, pointed at parquet/
    head, body = split_card(render_card(info, records, data_files=files, source="/data/x",
                                        export={"command": "python -m generator export hf /data/x --out /o"}))
    assert "This folder holds Parquet files" in body and "Made from the dataset `/data/x` by `python -m" in body
    assert "`python -m generator export tum /data/x --out OUT`" in body and "data/<name>" not in body


@pytest.mark.blender
def test_card_command_rewrites_the_same_card_and_keeps_sums_valid(tiny_dataset, tmp_path):
    import shutil
    import subprocess
    import sys

    from dataformat import manifest

    root = tmp_path / "copy"
    shutil.copytree(tiny_dataset, root)
    (root / "README.md").write_text("stale")
    # the card is a function of dataset.json, the manifest and (its materials part) the frames
    from generator.pipeline.material_report import measure

    records = manifest.read_manifest(root / "manifest.jsonl")
    before = render_card(json.loads((root / "dataset.json").read_text()), records,
                         materials=materials_section(measure(root), "contact_sheet.png"), source=shown_path(root),
                         files=dataset_files(records, None, "contact_sheet.png", root))
    res = subprocess.run([sys.executable, "-m", "generator", "card", str(root)], capture_output=True, text=True,
                         cwd=Path(__file__).resolve().parents[3])
    assert res.returncode == 0, res.stderr
    assert (root / "README.md").read_text() == before  # generated only from dataset.json, manifest, frames
    assert (root / "contact_sheet.png").is_file()
    c = subprocess.run(["sha256sum", "--quiet", "-c", "SHA256SUMS"], cwd=root, capture_output=True, text=True)
    assert c.returncode == 0, c.stdout


# -- the card is true for the folder it is in ---------------------------------------------------------------------

def check_markdown(card: Path) -> list:
    """Render the card (less its YAML front matter, which the Hub strips) with markdown-it-py; assert every table
    parsed as a table, no backtick is left outside code (nested backticks break code spans), and every relative
    link and image resolves inside the card's folder. Returns the tokens."""
    markdown_it = pytest.importorskip("markdown_it")
    head, body = split_card(card.read_text())
    tokens = markdown_it.MarkdownIt("commonmark").enable("table").parse(body)
    separators = [line for line in body.splitlines() if line.startswith("|---")]
    assert sum(t.type == "table_open" for t in tokens) == len(separators) > 0
    targets = []
    for t in tokens:
        for c in t.children or []:
            if c.type == "text":
                assert "`" not in c.content, f"stray backtick in {c.content!r}"
            if c.type in ("image", "link_open"):
                targets.append(c.attrGet("src") or c.attrGet("href"))
    for target in targets:
        if "://" in target or target.startswith("#"):
            continue
        path = (card.parent / target).resolve()
        assert path.is_file() and card.parent.resolve() in path.parents, f"{card}: link {target} does not resolve"
    return tokens


def _files_listed(card: Path) -> list[str]:
    body = split_card(card.read_text())[1]
    section = body.split("### Files\n", 1)[1].split("\n#", 1)[0]
    return [line.split("`")[1] for line in section.splitlines() if line.startswith("- `")]


def check_files_section(card: Path, folder: Path) -> None:
    """Every path or glob of "Files" matches something in the folder, and every file there is matched by one."""
    listed = _files_listed(card)
    assert listed
    for pattern in listed:
        assert list(folder.glob(pattern)), f"{pattern}: listed in Files, nothing in {folder}"
    present = [p.relative_to(folder) for p in folder.rglob("*") if p.is_file() and not p.name.startswith(".")]
    unlisted = [str(p) for p in present if not any(p.match(pattern) for pattern in listed)]
    assert not unlisted, f"files in {folder} the card does not list: {unlisted}"


def test_beauty_bsdf_claim_is_the_backends():
    """The card names the distribution generator/render/blender/materials.py gives the Principled BSDF (read from its
    source: importing it needs bpy)."""
    import ast

    tree = ast.parse((REPO / "generator" / "render" / "blender" / "materials.py").read_text())
    values = [n.value.value for n in ast.walk(tree) if isinstance(n, ast.Assign)
              and any(getattr(t, "id", None) == "_DISTRIBUTION" for t in n.targets)]
    assert values == [BEAUTY_DISTRIBUTION] == ["GGX"]
    info = {"name": "x", "definition": {"seed": 1}, "passes": {}, "scenes": []}
    body = split_card(render_card(info, []))[1]
    assert f"Principled BSDF with {_DISTRIBUTION_TEXT[values[0]]}" in body and "single-scattering GGX" in body
    assert "multiple scattering GGX" not in body


def test_dataset_folder_card(tmp_path):
    from export_fixtures import make_dataset

    root = make_dataset(tmp_path / "hand")
    write_card(root)
    check_markdown(root / "README.md")
    check_files_section(root / "README.md", root)
    body = split_card((root / "README.md").read_text())[1]
    assert f"`python -m generator export hf {shown_path(root)} --beside`" in body and "data/hand" not in body


def test_export_card_is_true_for_its_folder(tmp_path):
    """export hf --out OUT: the previews and contact sheet are in OUT and linked relatively, Files lists OUT, the
    composition's frames per split are what datasets loads, the dtypes table is what each format gives."""
    datasets = pytest.importorskip("datasets")
    import torch
    from export_fixtures import make_dataset

    from dataformat import read_cameras
    from generator.export import export_hf

    root = make_dataset(tmp_path / "hand")
    out = tmp_path / "out"
    export_hf(root, out, progress=False)
    card = out / "README.md"
    tokens = check_markdown(card)
    images = [c.attrGet("src") for t in tokens for c in t.children or [] if c.type == "image"]
    assert "contact_sheet.png" in images and (out / "contact_sheet.png").is_file()
    check_files_section(card, out)
    head, body = split_card(card.read_text())
    src = shown_path(root)
    assert f"Made from the dataset `{src}` by `python -m generator export hf {src} --out OUT`" in body
    assert f"`python -m generator export tum {src} --out OUT`" in body and "data/hand" not in body
    rows = table_after(body, "| family | split | scenes | frames | bytes | render_seconds |")
    for fam in ("room", "flat"):
        dd = datasets.load_dataset(str(out), fam, cache_dir=str(tmp_path / "cache"))
        assert {r[1]: int(r[3]) for r in rows if r[0] == fam} == {split: len(ds) for split, ds in dd.items()}
    ds = datasets.load_dataset(str(out), "room", cache_dir=str(tmp_path / "cache"))["train"]
    K = read_cameras(root / "scenes" / ds[0]["scene_id"] / "cameras.json").K
    shown = table_after(body, "| read with | pass arrays | `K`, `T_world_cam` |")
    assert [r[0] for r in shown] == [h for h, *_ in HF_READS]
    for _, fmt, kwargs, pass_text, cam_text in HF_READS:
        row = ds[0] if fmt == "python" else ds.with_format(fmt, **{k: getattr(np, v) for k, v in kwargs.items()})[0]
        rgb, k = row["rgb"], row["K"]
        if fmt == "python":
            assert isinstance(rgb[0][0][0], float) and isinstance(k[0][0], float)
            T = read_cameras(root / "scenes" / row["scene_id"] / "cameras.json").T_world_cam[row["frame"]]
            assert pass_text.startswith("nested lists of Python float") and np.array_equal(np.array(k), K)
            assert np.array_equal(np.array(row["T_world_cam"]), T) and cam_text.endswith("(exact)")
        else:
            dtype = {"numpy": lambda a: f"numpy {a.dtype}", "torch": lambda a: str(a.dtype)}[fmt]
            assert (dtype(rgb), dtype(k)) == (pass_text, cam_text.split(" (")[0])
            T = read_cameras(root / "scenes" / ds[0]["scene_id"] / "cameras.json").T_world_cam[ds[0]["frame"]]
            exact = np.array_equal(np.asarray(row["T_world_cam"], dtype=np.float64), T)  # random rotations
            assert exact == cam_text.endswith("(exact)"), (fmt, kwargs)
            assert isinstance(rgb, np.ndarray if fmt == "numpy" else torch.Tensor)


@pytest.mark.blender
@pytest.mark.slow
def test_tiny_export_card_shows_its_own_previews(tiny_dataset, tmp_path):
    """On the rendered tiny dataset (previews, swatches): the export's card shows each room's first preview and
    the contact sheet from inside OUT, equal to the dataset's; --beside's card (in parquet/) too."""
    import shutil

    pytest.importorskip("datasets")
    from generator.export import export_hf

    out = tmp_path / "hf"
    export_hf(tiny_dataset, out, progress=False)
    tokens = check_markdown(out / "README.md")
    check_files_section(out / "README.md", out)
    images = sorted(c.attrGet("src") for t in tokens for c in t.children or [] if c.type == "image")
    rooms = sorted({r["scene_id"] for r in _manifest(tiny_dataset) if r["family"] == "room"})
    assert images == ["contact_sheet.png"] + [f"previews/{sid}.png" for sid in rooms]
    for sid in rooms:
        assert (out / "previews" / f"{sid}.png").read_bytes() == (
            tiny_dataset / "scenes" / sid / "preview" / "000000.png").read_bytes()
    copy = tmp_path / "tiny"
    shutil.copytree(tiny_dataset, copy)
    export_hf(copy, beside=True, progress=False)
    for card in (copy / "README.md", copy / "parquet" / "README.md"):
        check_markdown(card)
        check_files_section(card, card.parent)


def test_build_and_card_import_no_exporter():
    """generator build writes the card: neither imports an exporter (hf, tum, webdataset, their staging), nor does
    the command `python -m generator build` (its parser names the exports' defaults only), and the card does not
    import the hf export that imports it (no cycle)."""
    import subprocess
    import sys

    code = ("import sys, generator.pipeline.build, generator.pipeline.card\n"
            "print(sorted(m for m in sys.modules if m.startswith('generator.export')))\n")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO, check=True)
    assert set(json.loads(res.stdout.replace("'", '"'))) <= {"generator.export", "generator.export.source"}
    code = ("import runpy, sys\n"
            "sys.argv = ['generator', 'build', '--help']\n"
            "try:\n    runpy.run_module('generator', run_name='__main__')\n"
            "except SystemExit:\n    pass\n"
            "print(sorted(m for m in sys.modules if m.startswith('generator.export')), file=sys.stderr)\n")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO, check=True)
    loaded = set(json.loads(res.stderr.strip().splitlines()[-1].replace("'", '"')))
    assert not loaded & {f"generator.export.{m}" for m in ("hf", "tum", "webdataset", "staging")}, loaded
    res = subprocess.run([sys.executable, "-c", "import generator.export.hf as h, generator.pipeline.card as c; "
                          "assert h.beside_data_files is c.beside_data_files"], capture_output=True, text=True,
                         cwd=REPO)
    assert res.returncode == 0, res.stderr
