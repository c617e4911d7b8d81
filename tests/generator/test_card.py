"""The dataset card (README.md): its YAML header parses, and its numbers equal those recomputed here.

The test recomputes counts, bytes, seconds and split membership from manifest.jsonl itself, and the
value ranges from the EXR files read with OpenImageIO (not the OpenEXR module the pipeline uses).
"""

from __future__ import annotations

import json
from collections import defaultdict
from importlib import metadata
from pathlib import Path

import numpy as np
import pytest
import yaml

from generator.card import render_card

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
    # tests/generator/test_export_hf.py); the body says how to get loadable files
    assert "configs" not in head
    assert "export hf data/tiny --beside" in body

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
        return {"scene_id": sid, "family": "room", "split": split, "frame": frame,
                "file": f"scenes/{sid}/frames/{frame:06d}.exr",
                "bytes": 100, "seconds": {"beauty": 1.0, "labels": 0.5}, "passes": ["rgb", "depth"],
                "ranges": {"rgb": [0.0, 2.0], "depth": [0.0, 5.0]}}

    records = [rec("room_0000", "train", 0), rec("room_0000", "train", 1), rec("room_0001", "test", 0)]
    head, body = split_card(render_card(info, records))
    assert "configs" not in head
    rows = table_after(body, "| family | split | scenes | frames | bytes | render_seconds |")
    assert rows == [["room", "train", "1", "2", "200", "3"], ["room", "test", "1", "1", "100", "1.5"]]
    assert "| ior | [1.5] |" in body
    records[2]["split"] = "val"
    head, body = split_card(render_card(info, records))
    assert table_after(body, "| family | split | scenes | frames | bytes | render_seconds |")[1][:2] == ["room", "val"]
    files = {"room": {"train": ["data/room/train-*.parquet"], "val": ["data/room/val-*.parquet"]}}
    head, body = split_card(render_card(info, records, data_files=files))
    assert head["configs"] == [{"config_name": "room", "data_files": [
        {"split": "train", "path": ["data/room/train-*.parquet"]},
        {"split": "val", "path": ["data/room/val-*.parquet"]}]}]
    assert "This folder holds Parquet files" in body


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
    from generator.card import materials_section
    from generator.material_report import measure

    before = render_card(json.loads((root / "dataset.json").read_text()),
                         manifest.read_manifest(root / "manifest.jsonl"),
                         materials=materials_section(measure(root), "contact_sheet.png"))
    res = subprocess.run([sys.executable, "-m", "generator", "card", str(root)], capture_output=True, text=True,
                         cwd=Path(__file__).resolve().parents[2])
    assert res.returncode == 0, res.stderr
    assert (root / "README.md").read_text() == before  # generated only from dataset.json, manifest, frames
    assert (root / "contact_sheet.png").is_file()
    c = subprocess.run(["sha256sum", "--quiet", "-c", "SHA256SUMS"], cwd=root, capture_output=True, text=True)
    assert c.returncode == 0, c.stdout
