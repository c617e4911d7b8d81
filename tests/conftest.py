"""Shared fixtures: device and dtype chosen on the command line (house style §4).

    pytest --device cpu,cuda --dtype float32,float64      (defaults: cpu / float32; "all" for every one)
Environment fallbacks: TEST_DEVICE, TEST_DTYPE.
"""

from __future__ import annotations

import os

import pytest
import torch

# Tolerances per dtype, in one table (kornia testing/base.py).
TOLERANCES = {torch.float32: dict(rtol=1e-4, atol=1e-5), torch.float64: dict(rtol=1e-9, atol=1e-10)}


def pytest_addoption(parser):
    parser.addoption("--device", default=os.environ.get("TEST_DEVICE", "cpu"), help="cpu,cuda or all")
    parser.addoption("--dtype", default=os.environ.get("TEST_DTYPE", "float32"), help="float32,float64 or all")


def _devices(spec: str) -> list[str]:
    if spec == "all":
        return ["cpu"] + (["cuda"] if torch.cuda.is_available() else [])
    return spec.split(",")


def _dtypes(spec: str) -> list[torch.dtype]:
    names = ["float32", "float64"] if spec == "all" else spec.split(",")
    return [getattr(torch, n) for n in names]


def pytest_generate_tests(metafunc):
    if "device" in metafunc.fixturenames:
        metafunc.parametrize("device", [torch.device(d) for d in _devices(metafunc.config.getoption("--device"))])
    if "dtype" in metafunc.fixturenames:
        metafunc.parametrize("dtype", _dtypes(metafunc.config.getoption("--dtype")))


@pytest.fixture(autouse=True)
def _seed_everything():
    torch.manual_seed(0)
    yield


def _requests_tiny_dataset(item) -> bool:
    """The test uses the ``tiny_dataset`` fixture: as an argument (directly or through another fixture) or
    by ``request.getfixturevalue("tiny_dataset")`` (the name is then a constant of the test's code)."""
    if "tiny_dataset" in getattr(item, "fixturenames", ()):
        return True
    code = getattr(getattr(item, "function", None), "__code__", None)
    return code is not None and "tiny_dataset" in code.co_consts


def pytest_collection_modifyitems(config, items):
    """Every test that uses the Blender-built ``tiny_dataset`` is marked ``blender`` (``-m "not blender"``
    then renders nothing), whatever its own marks say."""
    for item in items:
        if item.get_closest_marker("blender") is None and _requests_tiny_dataset(item):
            item.add_marker(pytest.mark.blender)


REPO = __import__("pathlib").Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def tiny_dataset():
    """data/_test_tiny built from manifests/tiny.toml, once per test session.

    Always goes through ``generator build``, which resumes: frames rendered from the current scene.json
    with verified checksums are skipped, stale or missing ones are rendered (seconds when current).
    Tests that read it must not modify it.
    """
    import subprocess
    import sys

    out = REPO / "data" / "_test_tiny"
    cmd = [sys.executable, "-m", "generator", "build", str(REPO / "manifests" / "tiny.toml"), "--out", str(out),
           "--no-progress"]
    import time

    for _ in range(120):  # another test process may be resuming the same folder: its lock says so, wait
        res = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        if res.returncode == 0 or "in use by another build or export" not in res.stderr:
            break
        time.sleep(1)
    assert res.returncode == 0, res.stderr
    return out
