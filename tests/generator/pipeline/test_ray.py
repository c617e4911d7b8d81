"""--executor ray against a local Ray instance started here: same files as a local build; failed tasks retried.

Label passes must be bit-identical to the local build's (DESIGN.md: label passes are deterministic across
processes); the beauty pass agrees within a tolerance (Cycles differs by ~1e-5 between processes).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from dataformat.exr import read_exr
from generator.pipeline.build import BuildError, build

REPO = Path(__file__).resolve().parents[3]
pytestmark = [pytest.mark.blender, pytest.mark.slow]
ray = pytest.importorskip("ray")

DEFINITION = textwrap.dedent(
    """\
    name = "pipe_ray"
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
    train = 0.5
    val = 0.5
    test = 0.0
    """
)

FLAKY = textwrap.dedent(
    """\
    # Fails (exit 3) on its first call per scene, after rendering one frame; then behaves.
    import json, os, sys
    from pathlib import Path
    from generator.pipeline import worker
    args = sys.argv[1:]
    log = Path(os.environ["FLAKY_LOG"])
    scene = Path(args[0]).name
    first = not (log.exists() and scene in log.read_text())
    with open(log, "a") as f:
        f.write(scene + "\\n")
    if first:
        worker.main([args[0], "--frames", "0"])
        sys.exit(3)
    sys.exit(worker.main(args))
    """
)


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("ray")
    (tmp / "flaky_worker.py").write_text(FLAKY)
    saved = {k: os.environ.get(k) for k in ("PYTHONPATH", "FLAKY_LOG")}
    # Set before ray.init: the raylet and its workers inherit this environment.
    os.environ["PYTHONPATH"] = os.pathsep.join(p for p in (str(tmp), str(REPO), saved["PYTHONPATH"]) if p)
    os.environ["FLAKY_LOG"] = str(tmp / "flaky.log")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        yield tmp, ray.get_runtime_context().gcs_address
    finally:
        ray.shutdown()
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def test_ray_build_equals_local_build(cluster):
    tmp, address = cluster
    definition = tmp / "def.toml"
    definition.write_text(DEFINITION)
    local, remote = tmp / "local", tmp / "remote"
    build(definition, local, workers=2, progress=False)
    res = subprocess.run(
        [sys.executable, "-m", "generator", "build", str(definition), "--out", str(remote), "--executor", "ray",
         "--address", address, "--no-progress"],
        cwd=REPO, capture_output=True, text=True,
    )
    assert res.returncode == 0, res.stderr
    for out in (local, remote):
        v = subprocess.run([sys.executable, "-m", "generator", "verify", str(out)], cwd=REPO, capture_output=True,
                           text=True)
        assert v.returncode == 0, v.stdout
    lines = {
        name: sorted((json.loads(s) for s in (out / "manifest.jsonl").read_text().splitlines()),
                     key=lambda r: (r["scene_id"], r["frame"]))
        for name, out in (("local", local), ("remote", remote))
    }
    assert [(r["scene_id"], r["frame"], r["passes"], r["split"]) for r in lines["local"]] == [
        (r["scene_id"], r["frame"], r["passes"], r["split"]) for r in lines["remote"]
    ]
    assert len(lines["local"]) == 3
    for r in lines["local"]:
        sdir = Path("scenes") / r["scene_id"]
        assert (local / sdir / "scene.json").read_bytes() == (remote / sdir / "scene.json").read_bytes()
        a, b = read_exr(local / r["file"]), read_exr(remote / r["file"])
        assert sorted(a) == sorted(b)
        for name in a:
            if name in ("R", "G", "B"):
                np.testing.assert_allclose(a[name], b[name], rtol=1e-3, atol=1e-4, err_msg=f"{r['file']} {name}")
            else:  # labels: bit for bit
                assert a[name].tobytes() == b[name].tobytes(), f"{r['file']} {name} differs"


def test_ray_retries_a_failed_task(cluster):
    tmp, address = cluster
    definition = tmp / "def1.toml"
    definition.write_text(DEFINITION.replace("[flat]\ncount = 1\nresolution = 16\n", ""))
    out = tmp / "retried"
    res = build(definition, out, executor="ray", address=address, worker_module="flaky_worker", max_retries=1,
                progress=False)
    assert (res.frames_rendered, res.frames_skipped) == (2, 0)
    assert (tmp / "flaky.log").read_text().splitlines() == ["room_0000", "room_0000"]  # failed once, retried once
    v = subprocess.run([sys.executable, "-m", "generator", "verify", str(out)], cwd=REPO, capture_output=True,
                       text=True)
    assert v.returncode == 0, v.stdout

    (tmp / "flaky.log").unlink()
    with pytest.raises(BuildError, match=r"(?s)room_0000.*exit code 3"):
        build(definition, tmp / "failed", executor="ray", address=address, worker_module="flaky_worker",
              max_retries=0, progress=False)
