"""A build on a two-node Ray cluster on this machine survives the loss of a node, and of its driver.

The cluster is started as on real machines: ``ray start --head`` and a second ``ray start --address`` with
resources of its own, both bound to the loopback address, with a token of this test's (Ray's token
authentication). The second node runs under ``ray start --block`` in a session of its own, so that killing that
session with SIGKILL takes the node down as a machine loss would.

- node loss: a ≥ 20-room build, the second node killed mid-build; the build finishes on the survivor (Ray retries
  the lost tasks) or, failing that, a re-run resumes; verify passes and the labels are bit-identical to a local
  build's.
- driver loss: the build process killed mid-build; a re-run resumes, and no frame recorded before the kill is
  rendered again.

It takes minutes (a local reference build, then two cluster builds of 20 rooms), so ``make test`` leaves it out:
``make test-cluster`` runs it (docs/dataset.md, "Building on a Ray cluster").
"""

from __future__ import annotations

import json
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from dataformat import read_exr

REPO = Path(__file__).resolve().parents[3]
pytestmark = [pytest.mark.blender, pytest.mark.slow, pytest.mark.cluster]
pytest.importorskip("ray")
RAY = str(Path(sys.executable).with_name("ray"))

ROOMS = textwrap.dedent(
    """\
    name = "ray_rooms"
    seed = 5
    [render]
    width = 32
    height = 24
    samples = 1
    denoise = false
    max_bounces = 0
    [rooms]
    count = 20
    frames = 1
    objects = [2, 3]
    [splits]
    train = 0.8
    val = 0.1
    test = 0.1
    """
)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture()
def cluster(tmp_path):
    """(address, env, kill_worker_node): a head and a worker node on 127.0.0.1."""
    token = tmp_path / "ray_token"
    token.write_text(secrets.token_hex(32))
    env = {**os.environ, "RAY_AUTH_TOKEN_PATH": str(token), "RAY_USAGE_STATS_ENABLED": "0"}
    port = _free_port()
    common = ["--num-cpus", "1", "--object-store-memory", "100000000", "--node-ip-address", "127.0.0.1",
              "--disable-usage-stats"]
    head = subprocess.run([RAY, "start", "--head", "--port", str(port), "--include-dashboard", "false",
                           "--resources", '{"s2m_head": 1}', *common], env=env, capture_output=True, text=True,
                          timeout=180)
    assert head.returncode == 0, head.stderr[-2000:]
    address = f"127.0.0.1:{port}"
    worker = subprocess.Popen([RAY, "start", "--address", address, "--resources", '{"s2m_worker": 1}', "--block",
                               *common], env=env, start_new_session=True, stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL)
    probe = f"import ray; ray.init(address='{address}'); print(sum(n['Alive'] for n in ray.nodes()))"
    deadline = time.monotonic() + 120
    while True:
        res = subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True, text=True, timeout=120)
        if res.stdout.strip().endswith("2"):
            break
        assert time.monotonic() < deadline, f"the second node did not join: {res.stdout} {res.stderr[-1000:]}"
        time.sleep(2)

    def kill_worker_node() -> None:
        os.killpg(worker.pid, signal.SIGKILL)
        worker.wait()

    try:
        yield address, env, kill_worker_node
    finally:
        if worker.poll() is None:
            kill_worker_node()
        subprocess.run([RAY, "stop", "--force"], env=env, capture_output=True, timeout=120)


def _labels(root: Path) -> dict[str, np.ndarray]:
    out = {}
    for f in sorted((root / "scenes").rglob("*.exr")):
        for k, v in read_exr(f).items():
            if k not in ("R", "G", "B"):  # the beauty differs by ~1e-5 between processes (DESIGN.md)
                out[f"{f.relative_to(root)}:{k}"] = v
    return out


def _build(definition: Path, out: Path, *extra: str, env=None, **kw):
    cmd = [sys.executable, "-m", "generator", "build", str(definition), "--out", str(out), "--no-progress", *extra]
    return subprocess.Popen(cmd, cwd=REPO, env=env, start_new_session=True, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, **kw)


def _lines(out: Path) -> int:
    m = out / "manifest.jsonl"
    return m.read_bytes().count(b"\n") if m.exists() else 0


def _wait_for_lines(proc, out: Path, n: int, timeout: float = 600) -> None:
    deadline = time.monotonic() + timeout
    while _lines(out) < n:
        assert proc.poll() is None, proc.stderr.read()[-3000:]
        assert time.monotonic() < deadline, f"fewer than {n} frames within {timeout} s"
        time.sleep(0.1)


def test_build_survives_the_loss_of_a_node_and_of_its_driver(cluster, tmp_path):
    address, env, kill_worker_node = cluster
    from generator.pipeline.verify import verify

    definition = tmp_path / "rooms.toml"
    definition.write_text(ROOMS)
    local = tmp_path / "local"
    res = _build(definition, local, "--workers", "2")
    assert res.wait(timeout=1800) == 0, res.stderr.read()[-3000:]
    reference = _labels(local)
    assert len(reference) > 0

    # 1. the second node dies mid-build
    out = tmp_path / "ray"
    ray_args = ("--executor", "ray", "--address", address, "--max-retries", "3")
    proc = _build(definition, out, *ray_args, env=env)
    _wait_for_lines(proc, out, 4)
    kill_worker_node()
    rc = proc.wait(timeout=1800)
    if rc != 0:  # a task could not be retried in time: the re-run resumes what is recorded
        assert _build(definition, out, *ray_args, env=env).wait(timeout=1800) == 0
    assert verify(out) == []
    got = _labels(out)
    assert set(got) == set(reference)
    assert all(np.array_equal(got[k], reference[k]) for k in reference), "labels differ from the local build"

    # 2. the driver dies mid-build (on the survivor alone)
    out2 = tmp_path / "ray_driver"
    proc = _build(definition, out2, *ray_args, env=env)
    _wait_for_lines(proc, out2, 3)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    recorded = [json.loads(x) for x in (out2 / "manifest.jsonl").read_text().splitlines() if x.endswith("}")]
    mtimes = {r["file"]: (out2 / r["file"]).stat().st_mtime_ns for r in recorded}
    proc = _build(definition, out2, *ray_args, env=env)
    stdout, stderr = proc.communicate(timeout=1800)
    assert proc.returncode == 0, stderr[-3000:]
    assert f"{len({(r['scene_id'], r['frame']) for r in recorded})} already done" in stdout
    assert {f: (out2 / f).stat().st_mtime_ns for f in mtimes} == mtimes  # nothing recorded was rendered twice
    assert verify(out2) == []
    got = _labels(out2)
    assert all(np.array_equal(got[k], reference[k]) for k in reference)
    shutil.rmtree(local)
