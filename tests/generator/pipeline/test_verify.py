"""generator verify: OK on an intact dataset; each kind of damage is named (on copies of the tiny dataset)."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from dataformat import manifest
from generator.pipeline.verify import verify

REPO = Path(__file__).resolve().parents[3]
pytestmark = [pytest.mark.blender]


@pytest.fixture
def copy(tiny_dataset, tmp_path):
    dst = tmp_path / tiny_dataset.name
    shutil.copytree(tiny_dataset, dst)
    return dst


def _lines(root: Path) -> list[dict]:
    return [json.loads(s) for s in (root / "manifest.jsonl").read_text().splitlines()]


def _rewrite_lines(root: Path, lines: list[dict]) -> None:
    (root / "manifest.jsonl").write_text("".join(json.dumps(r) + "\n" for r in lines))


def _reseal(root: Path) -> None:
    """Make the seal and SHA256SUMS consistent with the files as they are now (as a tamperer who knows the format
    would), so that only what a test changed on purpose is left for verify to find."""
    from dataformat.seal import seal

    info = json.loads((root / "dataset.json").read_text())
    seal(root, {k: v for k, v in info.items() if k != "seal"})


def test_intact_dataset_is_ok(copy):
    assert verify(copy) == []
    res = subprocess.run([sys.executable, "-m", "generator", "verify", str(copy)], capture_output=True, text=True,
                         cwd=REPO)
    assert res.returncode == 0 and res.stdout.strip() == f"{copy}: OK"


def test_corrupt_frame_is_named(copy):
    victim = copy / _lines(copy)[-1]["file"]
    data = bytearray(victim.read_bytes())
    data[len(data) // 2] ^= 0xFF
    victim.write_bytes(bytes(data))
    problems = verify(copy)
    assert f"{victim}: sha256 differs from the manifest (corrupt or changed)" in problems
    assert f"{victim}: sha256 differs from SHA256SUMS" in problems
    res = subprocess.run([sys.executable, "-m", "generator", "verify", str(copy)], capture_output=True, text=True,
                         cwd=REPO)
    assert res.returncode == 1 and str(victim) in res.stdout


def test_missing_and_unlisted_files(copy):
    victim = copy / _lines(copy)[0]["file"]
    victim.unlink()
    (copy / "scenes" / "stray.txt").write_text("x")
    problems = verify(copy)
    assert any(p.startswith(f"{victim}: missing") for p in problems)
    assert f"{victim}: listed in SHA256SUMS but missing" in problems
    assert f"{copy / 'scenes' / 'stray.txt'}: not listed in SHA256SUMS" in problems


def test_manifest_disagreeing_with_the_definition(copy):
    lines = _lines(copy)
    dropped, changed = lines[0], lines[-1]
    changed["passes"] = changed["passes"][:-1]
    changed["split"] = "nonsense"
    _rewrite_lines(copy, lines[1:])
    problems = verify(copy, check_channels=False)
    where = f"{copy / 'manifest.jsonl'}"
    assert f"{where}: {dropped['scene_id']} frame {dropped['frame']} is missing (the definition has it)" in problems
    assert any(p.startswith(f"{where}: {changed['scene_id']} frame {changed['frame']}: passes") for p in problems)
    assert any("split 'nonsense'" in p for p in problems)
    assert any("totals.frames" in p for p in problems)


def test_exr_channels_must_match_passes(copy):
    # Claim one more pass than the file holds; keep the sha256 records consistent so only channels differ.
    lines = _lines(copy)
    r = min(lines, key=lambda x: len(x["passes"]))
    missing = next(p for p in ("ior", "emitter", "rgb", "depth") if p not in r["passes"])
    r["passes"] = r["passes"] + [missing]
    _rewrite_lines(copy, lines)
    problems = verify(copy)
    assert any(p.startswith(f"{copy / r['file']}: channels") and "expected" in p for p in problems)


def test_torn_manifest_and_edited_definition(copy):
    with open(copy / "manifest.jsonl", "ab") as f:
        f.write(b'{"scene_id": "room_00')
    info = json.loads((copy / "dataset.json").read_text())
    info["definition"]["rooms"]["frames"] += 1
    manifest.write_dataset_json(copy / "dataset.json", info)
    problems = verify(copy, check_channels=False)
    assert any("last line is torn" in p for p in problems)
    n = info["definition"]["rooms"]["frames"] - 1
    assert any(p.endswith(f"room_0000 frame {n} is missing (the definition has it)") for p in problems)
    assert f"{copy / 'dataset.json'}: sha256 differs from SHA256SUMS" in problems


def test_room_cameras_are_checked(copy):
    room = next(r["scene_id"] for r in _lines(copy) if r["family"] == "room")
    cams = copy / "scenes" / room / "cameras.json"
    c = json.loads(cams.read_text())
    c["K"][0][2] += 0.5  # half a pixel of cx: the classic convention error
    cams.write_text(json.dumps(c))
    problems = verify(copy, check_channels=False)
    assert f"{cams}: differs from the cameras of its scene.json (K or T_world_cam)" in problems
    cams.unlink()
    assert f"{cams}: missing (a room needs its cameras)" in verify(copy, check_channels=False)


@pytest.mark.slow
def test_build_restores_missing_cameras(copy, tmp_path):
    import tomli_w

    from generator.pipeline.build import build

    room = next(r["scene_id"] for r in _lines(copy) if r["family"] == "room")
    (copy / "scenes" / room / "cameras.json").unlink()
    definition = tmp_path / "def.toml"
    definition.write_text(tomli_w.dumps(json.loads((copy / "dataset.json").read_text())["definition"]))
    res = build(definition, copy, workers=1, progress=False)
    assert res.frames_rendered >= sum(r["scene_id"] == room for r in _lines(copy))  # that room again, at least
    assert (copy / "scenes" / room / "cameras.json").is_file() and verify(copy) == []


def test_header_camera_must_match_cameras_json(copy):
    """A room frame whose header holds another frame's camera, or none, is named (sha256 records kept
    consistent, so only the header differs)."""
    from dataformat import checksums, read_cameras, read_exr, write_exr
    from dataformat.cameras import exr_camera_attributes

    lines = _lines(copy)
    rooms = [r for r in lines if r["family"] == "room"]
    wrong, bare = rooms[0], rooms[1]
    cams = read_cameras(copy / "scenes" / wrong["scene_id"] / "cameras.json")
    other = (int(wrong["frame"]) + 1) % cams.num_frames
    write_exr(copy / wrong["file"], read_exr(copy / wrong["file"]),
              attributes=exr_camera_attributes(cams.K, cams.T_world_cam[other], cams.width, cams.height))
    write_exr(copy / bare["file"], read_exr(copy / bare["file"]))
    for r in (wrong, bare):
        r["sha256"] = checksums.sha256_file(copy / r["file"])
    _rewrite_lines(copy, lines)
    sums = checksums.read_sha256sums(copy / "SHA256SUMS")
    changed = (wrong["file"], bare["file"], "manifest.jsonl")
    checksums.write_sha256sums(copy, {k: v for k, v in sums.items() if k not in changed})
    _reseal(copy)
    problems = verify(copy)
    assert f"{copy / wrong['file']}: header attribute 'worldToCamera' differs" in " ".join(problems)
    assert f"{copy / wrong['file']}: header attribute 'worldToNDC' differs" in " ".join(problems)
    assert f"{copy / bare['file']}: lacks the header attribute 'worldToCamera'" in problems
    assert all(str(copy / wrong["file"]) in p or str(copy / bare["file"]) in p for p in problems), problems


def test_exposure_must_be_a_float_equal_to_the_scene_record(copy):
    """A room frame whose exposure_stops is a string (early builds), or differs from its scene's exposure.json, and a
    room without exposure.json are named (sha256 records kept consistent, so only the exposure differs)."""
    from dataformat import EXPOSURE_ATTRIBUTE, checksums, read_exr, read_exr_header, write_exr

    lines = _lines(copy)
    rooms = [r for r in lines if r["family"] == "room" and "rgb" in r["passes"]]
    text, other = rooms[0], next(r for r in rooms if r["scene_id"] == rooms[0]["scene_id"] and r is not rooms[0])
    for r, value in ((text, "1.25"), (other, None)):
        _, attrs = read_exr_header(copy / r["file"])
        value = attrs[EXPOSURE_ATTRIBUTE] + 0.125 if value is None else value
        write_exr(copy / r["file"], read_exr(copy / r["file"]), attributes={**attrs, EXPOSURE_ATTRIBUTE: value})
        r["sha256"] = checksums.sha256_file(copy / r["file"])
    _rewrite_lines(copy, lines)
    missing = next(r["scene_id"] for r in rooms if r["scene_id"] != text["scene_id"])
    (copy / "scenes" / missing / "exposure.json").unlink()
    sums = checksums.read_sha256sums(copy / "SHA256SUMS")
    changed = (text["file"], other["file"], "manifest.jsonl", f"scenes/{missing}/exposure.json")
    checksums.write_sha256sums(copy, {k: v for k, v in sums.items() if k not in changed})
    _reseal(copy)
    problems = verify(copy)
    assert f"{copy / text['file']}: exposure_stops = '1.25': expected a finite float attribute (stops)" in problems
    assert any(p.startswith(f"{copy / other['file']}: exposure_stops = ") and "exposure.json says" in p
               for p in problems), problems
    assert any(p.startswith(f"{copy / 'scenes' / missing / 'exposure.json'}: missing") for p in problems), problems
    assert len(problems) == 3, problems
