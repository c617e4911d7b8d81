"""docs/splice_results.py on a tiny results/README.md rendered by bench.tables.render_readme.

The results README is made the way `make tables` makes it (render_readme over a hand-written run.json),
with stand-in tracks whose reports hold the sections the splice copies, titled as the real tracks title
them; Settings carry a machine path and a hash, which must not reach README.md.
"""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pandas as pd
import pytest

from bench.tables import Figure, Table, render_readme, render_report

REPO = Path(__file__).resolve().parents[2]
_spec = importlib.util.spec_from_file_location("splice_results", REPO / "docs" / "splice_results.py")
splice_results = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(splice_results)

README = """# Project

Intro text.

## Results

Old results, to be replaced.

## What is where

| folder | what |
|---|---|
"""


class _Geometry:
    def report(self, out_dir):
        targets = pd.DataFrame({"target": ["fusion ≤ 0.05 s/frame", "map ≤ ½ gradslam's points"],
                                "measured": ["0.0335 s/frame", "86208 vs 124786 (0.691)"], "wall_s": [12.5, 3.25]})
        meas = pd.DataFrame({"method": ["ours_fusion"], "s_per_frame": [0.0335], "wall_s": [1.5]})
        return render_report(["## Geometry: ∇PointFusion vs gradslam", Table(meas, title="Measurements"),
                              Table(targets, title="Targets"), Figure("ate.png", "ATE")], "geometry")


class _LossEstimators:
    def report(self, out_dir):
        step = pd.DataFrame({"loss": ["L_R", "L_IR"], "median_s": [0.0286, 0.00136], "wall_s": [0.27, 0.014]})
        return render_report(["Material: two swatches on cpu.", Table(step, title="Cost per training step"),
                              Table(pd.DataFrame({"loss": ["L_R"], "rms_error": [0.5]}),
                                    title="Estimator error against renders", caption="RMS over 4 draws."),
                              Figure("estimator_error.png", "error")], "loss_estimators")


class _Materials:
    def report(self, out_dir):
        flat = pd.DataFrame({"loss": ["L1", "L_IR"], "mean": [0.795, 0.756], "wall_s": [90.0, 91.0]})
        claims = pd.DataFrame({"claim": ["L_IR best specular"], "verdict": ["inconclusive"]})
        thesis = pd.DataFrame({"loss": ["L_IR"], "mean": [0.868]})
        return render_report(["Loss convention: **deschaintre**. Budget: 30 s.",
                              Table(flat, title="flat", caption="Held-out split: test (11 scenes)."),
                              Table(claims, title="Claims (paired over seeds × swatches)"),
                              Table(flat, title="flat: 95 % intervals over seeds"),
                              Table(thesis, title="Thesis Table 1 (§4.5.1)", caption="300K iterations."),
                              Figure("ssim.png", "SSIM")], "materials")


REGISTRY = {"geometry": _Geometry, "loss_estimators": _LossEstimators, "materials": _Materials}


def _results(tmp_path: Path, *, allow_dirty: bool = False) -> Path:
    d = tmp_path / "results" / "default"
    d.mkdir(parents=True)
    tracks = {n: {"status": "done", "wall_s": w, "code_version": "v0.1-dirty" if allow_dirty else "1a2b3c4"}
              for n, w in (("geometry", 326.0), ("loss_estimators", 37.5), ("materials", 745.0))}
    run = {"settings": {"profile": "default", "seed": 0, "device": "cpu", "dataset_dir": "/home/someone/data/default"},
           "command": "python -m bench run /home/someone/data/default", "machine": {"cores": 2},
           "versions": {"torch": "2.13.0", "code": "1a2b3c4d5e"}, "tracks": tracks}
    (d / "run.json").write_text(json.dumps(run))
    out = tmp_path / "results" / "README.md"
    render_readme(tmp_path / "results", out, REGISTRY, allow_dirty=allow_dirty, checkout_version="1a2b3c4")
    return out


def _table_rows(md: str) -> list[str]:
    return [line for line in md.splitlines() if line.startswith("|")]


def test_splices_the_sections_and_nothing_else(tmp_path):
    results = _results(tmp_path)
    text = results.read_text()
    assert "/home/someone" in text and "1a2b3c4d5e" in text  # the settings the splice must leave out
    readme = tmp_path / "README.md"
    readme.write_text(README)
    assert splice_results.main(["--results", str(results), "--readme", str(readme)]) == 0
    out = readme.read_text()
    head, rest = out.split("## Results\n", 1)
    section, tail = rest.split("\n## What is where", 1)
    assert head == README.split("## Results\n")[0] and tail == README.split("\n## What is where")[1]
    assert "Old results" not in section
    rows = _table_rows(section)
    # wall table, then targets, then the step table (not the estimator table after its paragraph), then materials
    assert rows[:5] == ["| track | status | wall_s |", "|---|---|---|", "| geometry | done | 326 |",
                        "| loss_estimators | done | 37.5 |", "| materials | done | 745 |"]
    assert "| fusion ≤ 0.05 s/frame | 0.0335 s/frame | 12.5 |" in rows
    assert "| L_IR | 0.00136 | 0.0140 |" in rows and "| L_R | 0.500 |" not in rows
    assert "| L1 | 0.795 | 90.0 |" in rows and "| L_IR best specular | inconclusive |" in rows
    assert "| L_IR | 0.868 |" in rows and "Held-out split: test (11 scenes)." in section
    assert "Loss convention: **deschaintre**. Budget: 30 s." in section and "Material: two swatches" in section
    assert "Measurements" not in section and "95 % intervals" not in section and "![" not in section
    assert "Cost per training step" not in section and "RMS over 4 draws" not in section  # heading, next table
    for leak in ("/home/someone", "1a2b3c4", "-dirty", "python -m bench run"):
        assert leak not in section
    # splicing again gives the same README (the Results section is replaced, not appended to)
    assert splice_results.main(["--results", str(results), "--readme", str(readme)]) == 0
    assert readme.read_text() == out


def test_refuses_dirty_results_and_leaks(tmp_path, capsys):
    results = _results(tmp_path, allow_dirty=True)
    readme = tmp_path / "README.md"
    readme.write_text(README)
    assert splice_results.main(["--results", str(results), "--readme", str(readme)]) == 1
    assert "published with --allow-dirty" in capsys.readouterr().err and readme.read_text() == README
    clean = results.read_text().replace("> **Published with `--allow-dirty`:**", "")
    with pytest.raises(splice_results.SpliceError, match=r"a build state \('-dirty'\)"):
        splice_results.excerpt(clean.replace("| 12.5 |", "| 12.5 v0.1-dirty |"))
    with pytest.raises(splice_results.SpliceError, match=r"a commit hash \('3f9c2ab'\)"):
        splice_results.excerpt(clean.replace("0.0335 s/frame", "0.0335 s/frame at 3f9c2ab"))
    with pytest.raises(splice_results.SpliceError, match=r"a machine path \('/home/'\)"):
        splice_results.excerpt(clean.replace("Budget: 30 s.", "Budget: 30 s, /home/me/x."))


def test_names_a_missing_section(tmp_path):
    text = _results(tmp_path).read_text()
    with pytest.raises(splice_results.SpliceError, match=r"no '## tiny' section"):
        splice_results.excerpt(text, dataset="tiny")
    with pytest.raises(splice_results.SpliceError, match=r"### geometry: no heading 'Targets'"):
        splice_results.excerpt(text.replace("##### Targets", "##### Goals"))
    with pytest.raises(splice_results.SpliceError, match=r"### loss_estimators: no heading 'Cost per training step'"):
        splice_results.excerpt(text.replace("# Cost per training step", "# Step cost"))
