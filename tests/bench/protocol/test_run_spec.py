"""bench.protocol.runner.run_spec: a job in a fresh process, its three outcomes (ok, error, timeout)."""

from __future__ import annotations

import json
import sys

import numpy as np

from bench.protocol.runner import _error_line, run_spec


def _interpreter(tmp_path, body: str) -> str:
    """A stand-in for a venv's python: called as ``python -m MODULE SPEC``, it runs ``body`` with the spec loaded."""
    exe = tmp_path / "python"
    exe.write_text(f"#!{sys.executable}\nimport json, os, sys, time\nimport numpy as np\n"
                   f"spec = json.load(open(sys.argv[3]))\n{body}\n")
    exe.chmod(0o755)
    return str(exe)


def test_ok_returns_the_scripts_json_and_arrays(tmp_path):
    body = ("assert sys.argv[1:3] == ['-m', 'some.module']\n"
            "np.savez(spec['output'][:-5] + '.npz', points=np.ones((2, 3), np.float32), poses=np.eye(4)[None])\n"
            "json.dump({'threads': os.environ['OMP_NUM_THREADS'], 'mkl': os.environ['MKL_NUM_THREADS'],"
            " 'x': spec['x']}, open(spec['output'], 'w'))")
    spec = {"x": 7, "output": str(tmp_path / "run.json")}
    got = run_spec("some.module", spec, tmp_path / "run.spec.json", python=_interpreter(tmp_path, body),
                   timeout_s=60, threads=1)
    assert got.status == "ok"
    assert got.result == {"threads": "1", "mkl": "1", "x": 7}
    assert got.arrays["points"].shape == (2, 3) and np.array_equal(got.arrays["poses"], np.eye(4)[None])
    assert json.loads((tmp_path / "run.spec.json").read_text()) == spec  # the spec stays beside the run


def test_a_crash_is_an_error_status_naming_the_error(tmp_path):
    body = "print('warming up', file=sys.stderr)\nraise ValueError('empty images')"
    got = run_spec("m", {"output": str(tmp_path / "o.json")}, tmp_path / "s.json",
                   python=_interpreter(tmp_path, body), timeout_s=60, threads=1)
    assert got.status == "error: ValueError: empty images"
    assert got.result is None and got.arrays is None


def test_a_slow_run_is_a_timeout_status(tmp_path):
    got = run_spec("m", {"output": str(tmp_path / "o.json")}, tmp_path / "s.json",
                   python=_interpreter(tmp_path, "time.sleep(30)"), timeout_s=0.5, threads=1)
    assert got.status == "timeout after 0.5 s"


def test_error_line_picks_the_last_error_and_strips_colour():
    assert _error_line("a\n\x1b[31mKeyError: 'x'\x1b[0m\nfinal words\n") == "KeyError: 'x'"
    assert _error_line("no error here\nlast\n") == "last"
    assert _error_line("") == "?"
