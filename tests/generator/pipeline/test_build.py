"""generator build: bad definitions render nothing; a tiny build verifies by independent checks.

Independent references: `sha256sum -c` (coreutils) for SHA256SUMS, hashlib in the test for the manifest,
OpenImageIO (not the OpenEXR module the pipeline uses) for the EXR channel names, pandas for frames.csv,
and ``make_scene_spec(...).to_json()`` for the scene.json bytes.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from generator.definition import DefinitionError, load_definition
from generator.pipeline.build import build

REPO = Path(__file__).resolve().parents[3]

TINY = textwrap.dedent(
    """\
    name = "pipe_tiny"
    seed = 1
    [render]
    width = 32
    height = 24
    samples = 2
    denoise = false
    max_bounces = 1
    [rooms]
    count = 1
    frames = 2
    objects = [3, 3]
    [flat]
    count = 1
    resolution = 16
    [splits]
    train = 1.0
    val = 0.0
    test = 0.0
    """
)
CHANNELS = {
    "rgb": ["R", "G", "B"], "depth": ["depth.Z"], "normal": ["normal.X", "normal.Y", "normal.Z"],
    "diffuse": ["diffuse.R", "diffuse.G", "diffuse.B"], "specular": ["specular.R", "specular.G", "specular.B"],
    "roughness": ["roughness.Y"], "ior": ["ior.Y"], "emitter": ["emitter.Y"], "instance": ["instance.Y"],
}  # DESIGN.md's table, typed in here independently of generator.pipeline.worker.CHANNELS


def cli(*args: str, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "generator", *args], capture_output=True, text=True, cwd=REPO, **kw)


@pytest.mark.parametrize(
    "edit, field",
    [
        (lambda s: s.replace("samples = 2", "samples = 2\nsample = 3"), "render.sample"),  # unknown field
        (lambda s: s.replace("width = 32", "width = 4"), "render.width"),  # out of range
        (lambda s: s.replace("count = 1\nframes", 'count = "one"\nframes'), "rooms.count"),  # wrong type
        (lambda s: s.replace("train = 1.0", "train = 0.7"), "splits"),  # fractions do not sum to 1
    ],
)
def test_bad_definition_renders_nothing(tmp_path, edit, field):
    bad = tmp_path / "bad.toml"
    bad.write_text(edit(TINY))
    out = tmp_path / "out"
    with pytest.raises(DefinitionError, match=rf"bad\.toml: {field}"):
        build(bad, out, workers=1, progress=False)
    assert not out.exists()


def test_bad_definition_cli_exit_code(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(TINY.replace("width = 32", "width = 4"))
    out = tmp_path / "out"
    res = cli("build", str(bad), "--out", str(out))
    assert res.returncode == 2, res.stderr
    assert "render.width" in res.stderr and "4" in res.stderr
    assert not out.exists()


@pytest.mark.parametrize("option, value", [("--workers", "0"), ("--max-retries", "-1"), ("--shard-frames", "-2")])
def test_bad_option_names_it_and_writes_nothing(tmp_path, option, value):
    (tmp_path / "tiny.toml").write_text(TINY)
    out = tmp_path / "out"
    res = cli("build", str(tmp_path / "tiny.toml"), "--out", str(out), option, value)
    assert res.returncode == 2 and f"{option} must be" in res.stderr and value in res.stderr, res.stderr
    assert not out.exists()


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("build")
    (tmp / "tiny.toml").write_text(TINY)
    out = tmp / "pipe_tiny"
    res = cli("build", str(tmp / "tiny.toml"), "--out", str(out), "--workers", "2")
    assert res.returncode == 0, res.stderr
    return tmp / "tiny.toml", out, res


@pytest.mark.blender
@pytest.mark.slow
def test_build_then_verify(built):
    definition, out, res = built
    assert "%|" in res.stderr or "frame" in res.stderr  # the tqdm bar went to stderr
    v = cli("verify", str(out))
    assert v.returncode == 0 and v.stdout.strip().endswith("OK"), v.stdout + v.stderr
    # coreutils agrees with SHA256SUMS, and SHA256SUMS lists every file
    c = subprocess.run(["sha256sum", "--quiet", "-c", "SHA256SUMS"], cwd=out, capture_output=True, text=True)
    assert c.returncode == 0, c.stdout + c.stderr
    listed = {line.split("  ", 1)[1] for line in (out / "SHA256SUMS").read_text().splitlines()}
    on_disk = {p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file()} - {"SHA256SUMS"}
    assert listed == on_disk


@pytest.mark.blender
@pytest.mark.slow
def test_records_agree_with_files_and_definition(built):
    import OpenImageIO as oiio
    import pandas as pd

    from generator.sampling import make_scene_spec

    definition, out, _ = built
    defn = load_definition(definition)
    lines = [json.loads(s) for s in (out / "manifest.jsonl").read_text().splitlines()]
    assert sorted((r["scene_id"], r["frame"]) for r in lines) == [("flat_0000", 0), ("room_0000", 0), ("room_0000", 1)]
    for r in lines:
        for key in ("scene_id", "family", "split", "frame", "file", "sha256", "passes", "implied", "seconds", "seed"):
            assert key in r, key
        assert hashlib.sha256((out / r["file"]).read_bytes()).hexdigest() == r["sha256"]
        spec = make_scene_spec(defn, r["family"], int(r["scene_id"][-4:]))
        assert r["passes"] == list(spec.passes) and r["implied"] == dict(spec.implied) and r["seed"] == spec.seed
        assert (out / "scenes" / r["scene_id"] / "scene.json").read_text() == spec.to_json()
        assert set(r["seconds"]) >= {"labels", "write"} and all(s >= 0 for s in r["seconds"].values())
        inp = oiio.ImageInput.open(str(out / r["file"]))
        names = sorted(inp.spec().channelnames)
        inp.close()
        assert names == sorted(c for p in r["passes"] for c in CHANNELS[p])
    assert "depth" not in next(r for r in lines if r["family"] == "flat")["passes"]  # planned away
    # frames.csv is the manifest as a table
    df = pd.read_csv(out / "frames.csv")
    assert sorted(zip(df.scene_id, df.frame)) == sorted((r["scene_id"], r["frame"]) for r in lines)
    assert sorted(df.sha256) == sorted(r["sha256"] for r in lines)
    # dataset.json totals and per-pass seconds are the manifest's sums
    info = json.loads((out / "dataset.json").read_text())
    assert info["totals"]["frames"] == 3 and info["totals"]["scenes"] == 2
    assert info["totals"]["frame_bytes"] == sum((out / r["file"]).stat().st_size for r in lines)
    for g, s in info["seconds_per_pass_group"].items():
        assert s == pytest.approx(sum(r["seconds"].get(g, 0.0) for r in lines))
    assert info["definition"] == defn.to_dict()
    assert info["bpy_version"] == "5.0.1"
    assert set(info["passes"]) == {"room", "flat"}
    assert info["passes"]["flat"]["present"] == list(make_scene_spec(defn, "flat", 0).passes)
    assert info["pass_planning"]["bytes_saved"] > 0  # flat swatches leave out rgb and depth at least


@pytest.mark.blender
@pytest.mark.slow
def test_rebuild_is_a_no_op(built):
    definition, out, _ = built
    before = {p: (p.stat().st_mtime_ns, p.read_bytes()) for p in (out / "scenes").rglob("*") if p.is_file()}
    res = cli("build", str(definition), "--out", str(out), "--no-progress")
    assert res.returncode == 0, res.stderr
    assert "0 rendered, 3 already done" in res.stdout
    after = {p: (p.stat().st_mtime_ns, p.read_bytes()) for p in (out / "scenes").rglob("*") if p.is_file()}
    assert after == before  # same definition => same scene.json bytes, nothing re-rendered or rewritten


FLAKY = textwrap.dedent(
    """\
    # A worker that renders only the first requested frame, then fails, on its first call per scene.
    import json, os, sys
    from pathlib import Path
    from generator.pipeline import worker
    args = sys.argv[1:]
    scene_dir = Path(args[0])
    frames = [int(a) for a in args[args.index("--frames") + 1 : args.index("--device")]]
    log = Path(os.environ["FLAKY_LOG"])
    calls = [json.loads(x) for x in log.read_text().splitlines()] if log.exists() else []
    first = not any(c["scene"] == scene_dir.name for c in calls)
    with open(log, "a") as f:
        f.write(json.dumps({"scene": scene_dir.name, "frames": frames}) + "\\n")
    if first:
        worker.main([str(scene_dir), "--frames", str(frames[0])])
        print("flaky: failing on purpose", file=sys.stderr)
        sys.exit(3)
    sys.exit(worker.main(args))
    """
)


@pytest.mark.blender
@pytest.mark.slow
def test_failed_shard_is_retried_for_its_missing_frames_only(tmp_path, monkeypatch):
    (tmp_path / "flaky_worker.py").write_text(FLAKY)
    monkeypatch.setenv("PYTHONPATH", str(tmp_path))
    monkeypatch.setenv("FLAKY_LOG", str(tmp_path / "calls.jsonl"))
    definition = tmp_path / "tiny.toml"
    definition.write_text(TINY.replace("[flat]\ncount = 1\nresolution = 16\n", ""))
    out = tmp_path / "out"
    res = build(definition, out, workers=1, progress=False, worker_module="flaky_worker", max_retries=1)
    assert (res.frames_rendered, res.frames_skipped) == (2, 0)
    calls = [json.loads(x) for x in (tmp_path / "calls.jsonl").read_text().splitlines()]
    assert calls == [{"scene": "room_0000", "frames": [0, 1]}, {"scene": "room_0000", "frames": [1]}]
    assert cli("verify", str(out)).returncode == 0

    # with no retries left the build fails, names the scene and the worker's message, keeps frame 0
    (tmp_path / "calls.jsonl").unlink()
    shutil.rmtree(out)
    with pytest.raises(RuntimeError, match=r"(?s)room_0000: worker exit code 3.*failing on purpose"):
        build(definition, out, workers=1, progress=False, worker_module="flaky_worker", max_retries=0)
    lines = (out / "manifest.jsonl").read_text().splitlines()
    assert [json.loads(x)["frame"] for x in lines] == [0]
    assert not (out / "SHA256SUMS").exists()
    assert os.path.isfile(out / "scenes" / "room_0000" / "frames" / "000000.exr")


def test_one_build_per_folder_whatever_its_spelling(tmp_path, monkeypatch):
    """The lock is the folder's inode: a symbolic link, ``./`` or a trailing slash name the same folder."""
    from dataformat import LockedError, folder_lock

    definition = tmp_path / "tiny.toml"
    definition.write_text(TINY)
    out = tmp_path / "out"
    out.mkdir()
    (tmp_path / "alias").symlink_to(out, target_is_directory=True)
    monkeypatch.chdir(tmp_path)
    with folder_lock(out, "build"):  # as a running build holds it
        for spelling in (out, Path("alias"), Path("./out/"), Path("alias/../out")):
            with pytest.raises(LockedError, match="in use by another build or export"):
                build(definition, spelling, workers=1, progress=False)
    assert list(out.iterdir()) == []


LOGGING = textwrap.dedent(
    """\
    import json, os, sys
    from generator.pipeline import worker
    args = sys.argv[1:]
    with open(os.environ["WORKER_LOG"], "a") as f:
        f.write(json.dumps(args[args.index("--frames") + 1 : args.index("--device")]) + "\\n")
    sys.exit(worker.main(args))
    """
)


@pytest.mark.blender
@pytest.mark.slow
def test_shard_frames_splits_a_scene_over_processes(tmp_path, monkeypatch):
    (tmp_path / "logging_worker.py").write_text(LOGGING)
    monkeypatch.setenv("PYTHONPATH", str(tmp_path))
    monkeypatch.setenv("WORKER_LOG", str(tmp_path / "calls.jsonl"))
    definition = tmp_path / "tiny.toml"
    definition.write_text(TINY.replace("[flat]\ncount = 1\nresolution = 16\n", ""))
    res = build(definition, tmp_path / "out", workers=2, progress=False, worker_module="logging_worker", shard_frames=1)
    assert res.frames_rendered == 2
    calls = sorted(json.loads(x) for x in (tmp_path / "calls.jsonl").read_text().splitlines())
    assert calls == [["0"], ["1"]]  # one fresh process per one-frame shard
    assert cli("verify", str(tmp_path / "out")).returncode == 0


def test_room_frame_without_header_camera_is_not_done(tmp_path):
    """A room frame written before the EXR header carried the camera is re-rendered on resume."""
    import numpy as np

    from dataformat import FrameRecord, sha256_file, write_exr
    from dataformat.cameras import exr_camera_attributes
    from generator.pipeline.build import ScenePlan, _frame_ok

    plan = ScenePlan(family="room", index=0, scene_id="room_0000", split="train", seed=1, spec_json="{}\n",
                     passes=("depth",), implied={}, frames=(0,), width=4, height=3)
    f = tmp_path / "scenes" / "room_0000" / "frames" / "000000.exr"
    for attrs, done in ((None, False), (exr_camera_attributes(np.eye(3), np.eye(4), 4, 3), True)):
        write_exr(f, {"depth.Z": np.ones((3, 4))}, attributes=attrs)
        r = FrameRecord(scene_id="room_0000", family="room", split="train", frame=0, spec_sha256=plan.spec_sha256,
                        file="scenes/room_0000/frames/000000.exr", sha256=sha256_file(f), passes=("depth",),
                        implied={}, seconds={}, seed=1)
        assert _frame_ok(tmp_path, r, plan) is done
