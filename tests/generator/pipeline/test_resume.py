"""Resume: kill -9 mid-build leaves no partial final file; a re-run completes without redoing done frames.

Also kill -9 landing *inside* the writes themselves (frame EXRs, atomic records, manifest appends), in a child
killed at random moments; the test requires that some kills left a temporary behind, i.e. really hit a write.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from dataformat import atomic, manifest
from dataformat.exr import read_exr

REPO = Path(__file__).resolve().parents[3]

ROOM4 = textwrap.dedent(
    """\
    name = "pipe_resume"
    seed = 1
    [render]
    width = 32
    height = 24
    samples = 2
    denoise = false
    max_bounces = 1
    [rooms]
    count = 1
    frames = 4
    objects = [3, 3]
    [splits]
    train = 1.0
    val = 0.0
    test = 0.0
    """
)


def _build_cmd(definition: Path, out: Path) -> list[str]:
    return [sys.executable, "-m", "generator", "build", str(definition), "--out", str(out), "--workers", "1",
            "--no-progress"]


def _frame_lines(out: Path) -> int:
    m = out / "manifest.jsonl"
    return m.read_bytes().count(b"\n") if m.exists() else 0


@pytest.mark.blender
@pytest.mark.slow
def test_kill_9_then_resume(tmp_path):
    definition = tmp_path / "room4.toml"
    definition.write_text(ROOM4)
    out = tmp_path / "out"
    proc = subprocess.Popen(_build_cmd(definition, out), cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 240
    while _frame_lines(out) < 1:
        assert proc.poll() is None, proc.stderr.read().decode()
        assert time.monotonic() < deadline, "no frame within 240 s"
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    time.sleep(0.5)  # the worker dies with its parent (PR_SET_PDEATHSIG); give the kernel a moment

    frames_dir = out / "scenes" / "room_0000" / "frames"
    done = manifest.read_manifest(out / "manifest.jsonl")
    assert 1 <= len(done) < 4
    # no partial *final* file: every frame file that exists reads back completely (a hidden temp file that the
    # kill interrupted, ".000001.exr.tmpN.exr", may be partial: the resume below must remove it)
    for f in frames_dir.glob("*.exr"):
        if not f.name.startswith("."):
            assert read_exr(f)["depth.Z"].shape == (24, 32)
    assert not (out / "SHA256SUMS").exists()  # an interrupted build is never sealed
    mtimes = {r.file: (out / r.file).stat().st_mtime_ns for r in done}

    res = subprocess.run(_build_cmd(definition, out), cwd=REPO, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert f"{len(done)} already done" in res.stdout
    for file, t in mtimes.items():  # frames finished before the kill were not rendered again
        assert (out / file).stat().st_mtime_ns == t
    assert sorted(r.frame for r in manifest.read_manifest(out / "manifest.jsonl")) == [0, 1, 2, 3]
    leftovers = [p for p in out.rglob("*") if p.name.startswith(".")]
    assert leftovers == []
    v = subprocess.run([sys.executable, "-m", "generator", "verify", str(out)], cwd=REPO, capture_output=True,
                       text=True)
    assert v.returncode == 0, v.stdout

    # a corrupted frame is re-rendered on the next run, and only that one
    victim = frames_dir / "000002.exr"
    victim.write_bytes(victim.read_bytes()[:100])
    others = {f: f.stat().st_mtime_ns for f in frames_dir.glob("*.exr") if f != victim}
    res = subprocess.run(_build_cmd(definition, out), cwd=REPO, capture_output=True, text=True)
    assert res.returncode == 0 and "1 rendered, 3 already done" in res.stdout, res.stdout + res.stderr
    assert read_exr(victim)["depth.Z"].shape == (24, 32)
    assert {f: f.stat().st_mtime_ns for f in others} == others
    v = subprocess.run([sys.executable, "-m", "generator", "verify", str(out)], cwd=REPO, capture_output=True,
                       text=True)
    assert v.returncode == 0, v.stdout


# A child that rewrites one file over and over (each version uniform in its iteration number i) until it is
# killed: after a kill -9 at a random moment the file must be one complete version, never a mix or a stub.
_REWRITER = textwrap.dedent(
    """\
    import sys
    import numpy as np
    from dataformat.atomic import atomic_write_bytes
    from dataformat.exr import write_exr
    from dataformat.manifest import append_manifest
    kind, path = sys.argv[1], sys.argv[2]
    i = 0
    while True:
        if kind == "exr":
            write_exr(path, {c: np.full((384, 512), float(i), np.float32) for c in ("R", "G", "B", "depth.Z")})
        elif kind == "bytes":
            atomic_write_bytes(path, bytes([i % 251]) * (16 << 20))
        else:
            for _ in range(200):
                append_manifest(path, {"scene_id": "room_0000", "family": "room", "split": "train",
                                       "frame": i, "file": "x" * 4000, "sha256": "0" * 64, "passes": [],
                                       "implied": {}, "seconds": {}, "seed": 1})
        i += 1
        if i == 2:
            print("go", flush=True)
    """
)


@pytest.mark.parametrize("kind", ["exr", "bytes", "manifest"])
def test_kill_9_mid_write_leaves_a_whole_version(tmp_path, kind):
    import numpy as np

    rng = np.random.default_rng(0)
    target = tmp_path / ("f.exr" if kind == "exr" else "f.bin" if kind == "bytes" else "manifest.jsonl")
    torn = 0
    for trial in range(6):
        proc = subprocess.Popen([sys.executable, "-c", _REWRITER, kind, str(target)], cwd=REPO,
                                stdout=subprocess.PIPE, env={**os.environ, "PYTHONPATH": str(REPO)})
        assert proc.stdout.readline().strip() == b"go", f"trial {trial}: the child did not start"
        time.sleep(float(rng.uniform(0.0, 0.2)))
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        temps = [p for p in tmp_path.iterdir() if atomic.is_temp_name(p.name)]
        if kind == "exr":
            ch = read_exr(target)
            assert sorted(ch) == ["B", "G", "R", "depth.Z"]
            values = {float(v) for c in ch.values() for v in np.unique(c)}
            assert len(values) == 1 and all(c.shape == (384, 512) for c in ch.values()), f"trial {trial}"
        elif kind == "bytes":
            data = target.read_bytes()
            assert len(data) == 16 << 20 and data == data[:1] * len(data), f"trial {trial}"
        else:
            whole = target.read_bytes()
            torn += not whole.endswith(b"\n")
            good = manifest.read_manifest(target)
            assert good and all(r.file == "x" * 4000 for r in good)
            manifest.repair_manifest(target)
            assert len(manifest.read_manifest(target, strict=True)) == len(good)
        torn += bool(temps)
        atomic.remove_temp_files(tmp_path)
        assert [p for p in tmp_path.iterdir() if atomic.is_temp_name(p.name)] == []
    if kind != "manifest":
        # evidence that the kills landed mid-write (a temporary was left behind), so the checks above can fail
        assert torn >= 1, "no kill landed inside a write; the test did not exercise anything"
