"""Flat swatches share worker processes (build.batch_flats, Shard.batch, the worker's several directories):
the grouping itself, and a real build that logs every worker call and, once, fails half-way through a batch —
the retry renders only the swatches the failed call did not report, and the dataset verifies."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from generator.pipeline.build import batch_flats, build
from generator.pipeline.executors import Shard, worker_command

REPO = Path(__file__).resolve().parents[3]

DEFINITION = textwrap.dedent(
    """\
    name = "batch_tiny"
    seed = 4
    [render]
    width = 32
    height = 24
    samples = 1
    denoise = false
    max_bounces = 0
    [flat]
    count = 5
    resolution = 16
    [splits]
    train = 1.0
    val = 0.0
    test = 0.0
    """
)

# Logs its argv; on its first call renders the first swatch only, then dies (as a crashed process would).
FLAKY = textwrap.dedent(
    """\
    import json, os, sys
    from pathlib import Path
    from generator.pipeline import worker
    args = sys.argv[1:]
    dirs = [a for a in args[: args.index("--frames")]]
    log = Path(os.environ["BATCH_LOG"])
    first = not log.exists()
    with open(log, "a") as f:
        f.write(json.dumps([Path(d).name for d in dirs]) + "\\n")
    if first and len(dirs) > 1:
        worker.main([dirs[0], dirs[1], "--frames", "--device", "cpu"])  # two of them, then a crash
        sys.exit(5)
    sys.exit(worker.main(args))
    """
)


def test_batch_flats_groups_flats_only():
    shards = [Shard("room_0000", "/r0", (0, 1))] + [Shard(f"flat_{i:04d}", f"/f{i}", (0,)) for i in range(5)]
    family = {s.scene_id: s.scene_id.split("_")[0] for s in shards}
    out = batch_flats(shards, family, size=2)
    assert [s.scene_id for s in out] == ["room_0000", "flat_0000", "flat_0002", "flat_0004"]
    assert out[0].batch == () and out[1].batch == (("flat_0001", "/f1"),) and out[3].batch == ()
    assert [p.scene_id for p in out[2].parts()] == ["flat_0002", "flat_0003"]
    cmd = worker_command(out[1])
    assert cmd[cmd.index("generator.pipeline.worker") + 1 : cmd.index("--frames")] == ["/f0", "/f1"]
    # a FRAME record goes to the scene it names; an unknown one is an error
    assert out[1].part_of({"scene": "f1"}).scene_id == "flat_0001"
    assert out[1].part_of({}).scene_id == "flat_0000"
    with pytest.raises(ValueError, match="not in its shard flat_0000"):
        out[1].part_of({"scene": "f7"})


@pytest.mark.blender
@pytest.mark.slow
def test_batched_build_retries_the_unreported_swatches(tmp_path, monkeypatch):
    import generator.pipeline.build as gb

    (tmp_path / "flaky_batch_worker.py").write_text(FLAKY)
    monkeypatch.setenv("PYTHONPATH", str(tmp_path))
    monkeypatch.setenv("BATCH_LOG", str(tmp_path / "calls.jsonl"))
    monkeypatch.setattr(gb, "FLAT_BATCH", 4)
    definition = tmp_path / "batch.toml"
    definition.write_text(DEFINITION)
    out = tmp_path / "out"
    res = build(definition, out, workers=1, progress=False, worker_module="flaky_batch_worker", max_retries=1)
    assert (res.frames_rendered, res.frames_skipped) == (5, 0)
    calls = [json.loads(x) for x in (tmp_path / "calls.jsonl").read_text().splitlines()]
    # batch 1 (4 swatches) crashes after 2; its retry renders the other 2; batch 2 is the fifth swatch alone
    assert sorted(map(tuple, calls)) == sorted(
        [
            ("flat_0000", "flat_0001", "flat_0002", "flat_0003"),
            ("flat_0002", "flat_0003"),
            ("flat_0004",),
        ]
    )
    records = [json.loads(x) for x in (out / "manifest.jsonl").read_text().splitlines()]
    assert sorted(r["scene_id"] for r in records) == [f"flat_{i:04d}" for i in range(5)]
    assert all(r["file"] == f"scenes/{r['scene_id']}/frames/000000.exr" for r in records)
    proc = subprocess.run(
        [sys.executable, "-m", "generator", "verify", str(out)], capture_output=True, text=True, cwd=REPO
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
