"""The data-safety cases, one test each: every one gets a one-line refusal or an intact result.

1. a build never writes into a folder that is not its own dataset (nor deletes a user's hidden files);
2. an export never replaces, contains or writes into its source, and ``--overwrite`` replaces only an export;
3. scene ids and paths from the records stay inside the dataset (no file outside OUT, no tar-slip);
4. a half-rebuilt (unsealed) dataset is refused by every reader, naming how to resume;
5. verify checks content, not only headers (the fuzz suite covers more);
6. a killed export leaves nothing partial in or beside OUT, and a re-run publishes the same bytes;
7. locks by real path (spellings of one folder are one lock);
8. one line, never a traceback, for OS errors and bad options.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import tarfile
import time
from pathlib import Path

import pytest

from dataformat import LockedError, folder_lock
from dataformat.seal import UNSEALED, seal
from generator.export import export_hf, export_tum, export_webdataset
from generator.pipeline.verify import verify

REPO = Path(__file__).resolve().parents[2]
TINY = REPO / "manifests" / "tiny.toml"
EXPORTS = {"tum": export_tum, "webdataset": export_webdataset, "hf": export_hf}


def _cli(*args: str, cwd: Path = REPO, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", *args], capture_output=True, text=True, cwd=cwd, **kw)


def _one_line(res: subprocess.CompletedProcess) -> str:
    err = res.stderr.strip()
    assert res.returncode != 0 and "Traceback" not in err and len(err.splitlines()) == 1, res.stderr
    return err


def _tree(root: Path) -> dict[str, bytes | None]:
    return {p.relative_to(root).as_posix(): (None if p.is_dir() else p.read_bytes()) for p in sorted(root.rglob("*"))}


@pytest.fixture()
def data(tiny_dataset, tmp_path) -> Path:
    """A private copy of the tiny dataset (tests change it)."""
    out = tmp_path / "data" / "tiny"
    shutil.copytree(tiny_dataset, out)
    return out


def test_1_build_refuses_a_folder_that_is_not_its_dataset(tmp_path):
    home = tmp_path / "home"
    for hidden in (".ssh", ".git", ".config"):
        (home / hidden).mkdir(parents=True)
        (home / hidden / "secret").write_text(hidden)
    (home / "notes.txt").write_text("mine")
    before = _tree(home)
    err = _one_line(_cli("generator", "build", str(TINY), "--out", str(home)))
    assert f"{home}: not empty and not a dataset (holds .config, .git, .ssh, notes.txt); build into a new" in err
    assert _tree(home) == before
    # --out "" from inside a project: refused, its .git and README untouched
    project = tmp_path / "project"
    (project / ".git").mkdir(parents=True)
    (project / "README.md").write_text("project readme")
    before = _tree(project)
    err = _one_line(_cli("generator", "build", str(TINY), "--out", "", cwd=project))
    assert "--out is empty" in err and _tree(project) == before
    # a dataset of another definition is refused too
    other = tmp_path / "other"
    other.mkdir()
    (other / "dataset.json").write_text(json.dumps({"name": "default"}))
    assert "holds the dataset 'default', not 'tiny'" in _one_line(_cli("generator", "build", str(TINY), "--out",
                                                                        str(other)))


@pytest.mark.parametrize("fmt", sorted(EXPORTS))
def test_2_export_never_replaces_or_writes_into_its_source(data, fmt):
    before = _tree(data.parent)
    for out in (data, data.parent, data / "scenes" / "x", data / "inside"):
        err = _one_line(_cli("generator", "export", fmt, str(data), "--out", str(out), "--overwrite", "--no-progress"))
        assert "may not be, contain or lie inside the dataset" in err, err
    assert _tree(data.parent) == before
    assert verify(data) == []


def test_3_paths_from_the_records_stay_inside(data, tmp_path):
    # an absolute path in a rewritten SHA256SUMS is named by verify
    sums = data / "SHA256SUMS"
    kept = sums.read_text()
    sums.write_text(kept + f"{'0' * 64}  /etc/hostname\n")
    assert any("'/etc/hostname': expected a relative path that stays inside the dataset" in p for p in verify(data))
    sums.write_text(kept)
    man = data / "manifest.jsonl"
    lines = [json.loads(x) for x in man.read_text().splitlines()]
    lines[0]["scene_id"] = "../scenes/room_0000"
    man.write_text("".join(json.dumps(r) + "\n" for r in lines))
    seal(data, {k: v for k, v in json.loads((data / "dataset.json").read_text()).items() if k != "seal"})
    sandbox = tmp_path / "sandbox"
    sandbox.mkdir()
    for fmt in ("tum", "webdataset"):
        err = _one_line(_cli("generator", "export", fmt, str(data), "--out", str(sandbox / fmt), "--no-progress"))
        assert "scene_id = '../scenes/room_0000': expected one plain name" in err
    assert list(sandbox.iterdir()) == [] and not (tmp_path / "data" / "scenes").exists()
    assert any("expected one plain name" in p for p in verify(data))


def test_3_webdataset_members_are_confined(tiny_dataset, tmp_path):
    """Every member of every shard passes PEP 706's 'data' filter (no absolute path, no '..', no link)."""
    out = tmp_path / "wds"
    export_webdataset(tiny_dataset, out, progress=False)
    for shard in sorted(out.glob("*.tar")):
        with tarfile.open(shard) as t:
            for m in t.getmembers():
                tarfile.data_filter(m, str(tmp_path / "x"))  # raises on anything unsafe
                assert m.isfile() and "/" not in m.name and not m.name.startswith(".")


def test_4_a_killed_rebuild_is_refused_by_every_reader(data, tmp_path):
    """A rebuild of another definition (new stride) into the folder, killed once it has started changing it."""
    edited = tmp_path / "tiny.toml"
    edited.write_text(TINY.read_text().replace("stride = 10", "stride = 3"))
    proc = subprocess.Popen([sys.executable, "-m", "generator", "build", str(edited), "--out", str(data),
                             "--no-progress", "--workers", "1"], cwd=REPO, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    while not (data / UNSEALED).exists():
        assert proc.poll() is None and time.monotonic() < deadline
        time.sleep(0.02)
    time.sleep(0.3)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    assert (data / UNSEALED).exists()
    hint = f"resume it with `python -m generator build {edited} --out {data}`"
    for fmt in ("tum", "webdataset"):
        err = _one_line(_cli("generator", "export", fmt, str(data), "--out", str(tmp_path / fmt), "--no-progress"))
        assert "unsealed" in err and hint in err, err
    err = _one_line(_cli("bench", "run", str(data), "--out", str(tmp_path / "results"), "--no-progress",
                         "--device", "cpu", "--tracks", "geometry"))
    assert "unsealed" in err and hint in err
    from method.io.dataset import load_scene

    with pytest.raises(ValueError, match="unsealed"):
        load_scene(data, "room_0001")
    assert verify(data) != []
    res = _cli("generator", "build", str(edited), "--out", str(data), "--no-progress")  # the resume seals it
    assert res.returncode == 0, res.stderr
    assert verify(data) == [] and load_scene(data, "room_0001").frames == (0, 1, 2)


@pytest.mark.parametrize("edit, problem", [
    ("nan", "non-finite values"), ("inf", "non-finite values"), ("negative", "outside its range"),
    ("small", "the manifest says 64x48"), ("transposed", "the manifest says 64x48"), ("half", "stored as float16"),
    ("ior_below_1", "besides 0 where nothing is hit, outside its range"), ("ior_zero", None),
])
def test_5_verify_reads_the_content(data, edit, problem):
    import numpy as np
    from fuzz_mutate import reseal

    from dataformat import read_exr, read_exr_header, write_exr

    rec = next(json.loads(x) for x in (data / "manifest.jsonl").read_text().splitlines()
               if json.loads(x)["family"] == "room")
    f = data / rec["file"]
    _, attrs = read_exr_header(f)
    ch = read_exr(f)
    if edit in ("nan", "inf", "negative"):
        ch["depth.Z" if edit != "inf" else "R"][3, 4] = {"nan": np.nan, "inf": np.inf, "negative": -1.0}[edit]
    elif edit.startswith("ior"):  # 0 is what the renderer stores where the ray hits nothing; (0, 1) never
        assert "ior" in rec["passes"]
        ch["ior.Y"][3, 4] = 0.5 if edit == "ior_below_1" else 0.0
    elif edit == "small":
        ch = {k: np.ascontiguousarray(v[:24, :32]) for k, v in ch.items()}
    elif edit == "transposed":
        ch = {k: np.ascontiguousarray(v.T) for k, v in ch.items()}
    write_exr(f, ch, half=tuple(ch) if edit == "half" else (), attributes=attrs)
    reseal(data)  # every checksum and the seal consistent: only the pixels are wrong
    if problem is None:  # a legitimate value: nothing to report but the range the manifest recorded
        assert all("outside its range" not in p for p in verify(data)), verify(data)
        return
    assert any(str(f) in p and problem in p for p in verify(data)), verify(data)


def test_5_read_exr_raises_on_corrupt_pixels_and_verify_survives_odd_json(data):
    from dataformat import read_exr

    rec = json.loads((data / "manifest.jsonl").read_text().splitlines()[0])
    f = data / rec["file"]
    raw = f.read_bytes()
    for damaged in (raw[: len(raw) // 2], raw[:-100], raw[:200] + bytes(len(raw) - 200),
                    raw[: len(raw) // 2] + bytes([raw[len(raw) // 2] ^ 0xFF]) + raw[len(raw) // 2 + 1:]):
        f.write_bytes(damaged)
        with pytest.raises(ValueError, match=str(f)):
            read_exr(f)
    (data / "dataset.json").write_text("[]")
    assert verify(data) == [f"{data / 'dataset.json'}: expected a JSON object, got list"]


@pytest.mark.parametrize("fmt", sorted(EXPORTS))
def test_6_killed_publication_leaves_nothing_and_resumes_identically(tiny_dataset, tmp_path, monkeypatch, fmt):
    """kill -9 between the two renames of --overwrite (simulated: the second rename fails), then a re-run."""
    import generator.export.staging as staging

    sandbox = tmp_path / "sandbox"
    sandbox.mkdir()
    out = sandbox / "out"
    EXPORTS[fmt](tiny_dataset, out, progress=False)
    reference = _tree(out)
    real_replace = os.replace
    calls = []

    def replace_then_die(a, b):
        calls.append((a, b))
        if Path(a).name == ".s2m-partial-out":  # OUT was moved aside; the staging folder is not in place yet
            raise KeyboardInterrupt("killed between the renames")
        return real_replace(a, b)

    monkeypatch.setattr(staging.os, "replace", replace_then_die)
    with pytest.raises(KeyboardInterrupt):
        EXPORTS[fmt](tiny_dataset, out, overwrite=True, progress=False)
    monkeypatch.setattr(staging.os, "replace", real_replace)
    assert not out.exists() and {p.name for p in sandbox.iterdir()} == {".s2m-old-out", ".s2m-partial-out"}
    EXPORTS[fmt](tiny_dataset, out, overwrite=True, progress=False)
    assert [p.name for p in sandbox.iterdir()] == ["out"]  # no .old, no .partial left beside OUT
    assert _tree(out) == reference


def test_7_a_lock_is_the_folder_not_its_spelling(data, tmp_path, monkeypatch):
    (tmp_path / "alias").symlink_to(data, target_is_directory=True)
    with folder_lock(data, "build"):
        for spelling, cwd in ((str(tmp_path / "alias"), REPO), (".", data), ("../tiny/", data)):
            err = _one_line(_cli("generator", "build", str(TINY), "--out", spelling, cwd=cwd))
            assert "in use by another build or export" in err
        err = _one_line(_cli("generator", "export", "tum", str(tmp_path / "alias"), "--out", str(tmp_path / "t"),
                             "--no-progress"))
        assert "being written by another build or export" in err
    with pytest.raises(LockedError), folder_lock(data, "export", shared=True), folder_lock(data, "build"):
        pass


def _unshared(cmd: str) -> subprocess.CompletedProcess:
    """Run ``cmd`` in a private mount namespace with a read-only and a full file system mounted (root only)."""
    script = ("set -e; mkdir -p /tmp/s2m-ro /tmp/s2m-full; mount -t tmpfs -o ro tmpfs /tmp/s2m-ro; "
              "mount -t tmpfs -o size=64k tmpfs /tmp/s2m-full; " + cmd)
    return subprocess.run(["unshare", "-m", "sh", "-c", script], capture_output=True, text=True, cwd=REPO)


def test_8_one_line_for_every_os_error(tiny_dataset, tmp_path):
    py = sys.executable
    a_file = tmp_path / "a_file"
    a_file.write_text("x")
    cases = {
        "out is a file": ["generator", "build", str(TINY), "--out", str(a_file)],
        "out below a file": ["generator", "build", str(TINY), "--out", str(a_file / "sub")],
        "name too long": ["generator", "build", str(TINY), "--out", str(tmp_path / ("n" * 300))],
        "not permitted": ["generator", "build", str(TINY), "--out", "/sys/fs/s2m-test"],
        "export name too long": ["generator", "export", "tum", str(tiny_dataset), "--out", str(tmp_path / ("n" * 300)),
                                 "--no-progress"],
        "export out is a file": ["generator", "export", "webdataset", str(tiny_dataset), "--out", str(a_file),
                                 "--no-progress"],
        "bench --tracks ,": ["bench", "run", str(tiny_dataset), "--tracks", ",", "--out", str(tmp_path / "r")],
        "bench --device tpu": ["bench", "run", str(tiny_dataset), "--device", "tpu", "--out", str(tmp_path / "r")],
    }
    for name, args in cases.items():
        err = _one_line(_cli(*args))
        assert err, name
    assert not (tmp_path / "r").exists()
    probe = _unshared("true")
    if probe.returncode != 0:
        pytest.skip(f"no private mount namespace here ({probe.stderr.strip()})")
    for target, word in (("/tmp/s2m-ro/d", "read-only"), ("/tmp/s2m-full/d", "no space left")):
        res = _unshared(f"{py} -m generator build {TINY} --out {target} --no-progress --workers 1")
        assert res.returncode == 1 and "Traceback" not in res.stderr and word in res.stderr, res.stderr
        assert len(res.stderr.strip().splitlines()) == 1, res.stderr
        res = _unshared(f"{py} -m generator export tum {tiny_dataset} --out {target} --no-progress")
        assert res.returncode == 1 and "Traceback" not in res.stderr and word in res.stderr, res.stderr
