"""bench.protocol.gradslam: the gradslam venv is found, or its absence is a status naming the build script."""

from __future__ import annotations

from bench.protocol import gradslam as G


def test_missing_venv_without_build_names_the_script(tmp_path, monkeypatch):
    monkeypatch.setattr(G, "GRADSLAM_VENV", tmp_path / "absent-venv")
    python, status = G.gradslam_env(build=False, log_path=tmp_path / "log")
    assert python is None
    assert status == f"not built ({tmp_path / 'absent-venv'}); run bash bench/protocol/gradslam_env.sh"
    assert not (tmp_path / "log").exists()  # nothing was built


def test_the_build_script_exists_beside_the_module():
    assert G.ENV_SCRIPT.is_file() and G.ENV_SCRIPT.read_text().startswith("#!/usr/bin/env bash")
