"""bench.tables: mean ± std tables recomputed from the raw CSV, and results/README.md assembly."""

from __future__ import annotations

import json
import re

import numpy as np
import pandas as pd
import pytest

from bench.__main__ import main
from bench.runner import RunSettings, run
from bench.tables import demote_headings, format_number, frame_markdown, markdown_table, rebase_links, summarize


def _results_csv(rng) -> pd.DataFrame:
    rows = [{"model": m, "loss": l, "seed": s, "ssim": rng.random(), "wall_s": rng.random() * 10}
            for m in ("flat", "scan2material") for l in ("L1", "L_R") for s in range(3)]
    return pd.DataFrame(rows)


def _parse(md: str) -> list[list[str]]:
    lines = [l for l in md.strip().splitlines() if l.startswith("|")]
    return [[c.strip() for c in l.strip("|").split("|")] for l in lines[2:]]


class TestMarkdownTable:
    def test_recomputed_from_csv(self, tmp_path):
        df = _results_csv(np.random.default_rng(0))
        df.to_csv(tmp_path / "r.csv", index=False)
        raw = pd.read_csv(tmp_path / "r.csv")
        rows = _parse(markdown_table(raw, ["model", "loss"], ["ssim", "wall_s"]))
        assert len(rows) == 4
        for model, loss, ssim_cell, wall_cell, n in rows:
            sel = raw[(raw.model == model) & (raw.loss == loss)]
            for cell, col in ((ssim_cell, "ssim"), (wall_cell, "wall_s")):
                v = sel[col].to_numpy()
                m, s = v.mean(), np.sqrt(((v - v.mean()) ** 2).sum() / (len(v) - 1))  # sample std, by hand
                assert cell == f"{format_number(m)} ± {format_number(s)}"
            assert n == "3"

    def test_single_seed_has_no_spread_and_nan_is_dash(self):
        df = pd.DataFrame({"k": ["a", "b"], "v": [0.123456, float("nan")]})
        assert _parse(markdown_table(df, ["k"], ["v"])) == [["a", "0.123", "1"], ["b", "–", "1"]]

    def test_summarize_and_errors(self):
        df = _results_csv(np.random.default_rng(1))
        s = summarize(df, ["model"], ["ssim"])
        assert s["n"].tolist() == [6, 6]
        assert s["ssim_std"].iloc[0] == pytest.approx(df[df.model == "flat"].ssim.std(ddof=1))
        with pytest.raises(KeyError, match=r"columns \['nope'\] not in the table"):
            markdown_table(df, ["nope"], ["ssim"])
        with pytest.raises(KeyError, match="frame_markdown: columns"):
            frame_markdown(df, ["zzz"])

    def test_frame_markdown_and_format(self):
        df = pd.DataFrame({"name": ["a|b"], "x": [1234.5678], "n": [3]})
        assert frame_markdown(df).splitlines()[2] == "| a\\|b | 1235 | 3 |"  # the pipe is escaped
        cases = {0.5: "0.500", 0.0123456: "0.0123", 12.345: "12.3", 0.0: "0", -2.5e-7: "-2.50e-07",
                 3.2e8: "3.20e+08", float("inf"): "inf", 7: "7", np.bool_(True): "True", np.int64(4): "4",
                 np.float32(0.25): "0.250", "x": "x"}
        for x, want in cases.items():
            assert format_number(x) == want, x

    def test_rebase_links(self):
        md = "![plot](render/rmse.png) [csv](render/r.csv) [web](https://x.org/a.png) <img src=\"g/p.png\"> [a](#x)"
        assert rebase_links(md, "tiny") == ("![plot](tiny/render/rmse.png) [csv](tiny/render/r.csv) "
                                            "[web](https://x.org/a.png) <img src=\"tiny/g/p.png\"> [a](#x)")


def _heading_depths(md: str) -> list[int]:
    """Depths of the ATX headings outside ``` fences, by a naive loop (the oracle for demote_headings)."""
    depths, fenced = [], False
    for line in md.splitlines():
        if line.startswith("```"):
            fenced = not fenced
        elif not fenced and re.match(r"#{1,6} ", line):
            depths.append(len(line) - len(line.lstrip("#")))
    return depths


class TestDemoteHeadings:
    def test_shallowest_becomes_level_four_relative_depths_kept(self):
        md = "## Geometry\n\ntext #1\n\n### Sub\n\n```\n# not a heading\n```\n\n#### Deep\n| a |\n|---|\n#5 too"
        out = demote_headings(md)
        assert _heading_depths(md) == [2, 3, 4] and _heading_depths(out) == [4, 5, 6]
        assert "#### Geometry" in out and "\n# not a heading\n" in out and "\n#5 too" in out
        assert out.replace("#### Geometry", "## Geometry").replace("##### Sub", "### Sub").replace(
            "###### Deep", "#### Deep") == md  # nothing else changed

    def test_setext_deep_and_headingless(self):
        md = "Title\n=====\ntext\nPart\n----\n\n---\n###### six"
        out = demote_headings(md)
        # setext H1/H2 become ATX at 4/5; the thematic break (blank line above) stays; 6 + 3 capped at 6
        assert out == "#### Title\ntext\n##### Part\n\n---\n###### six"
        assert demote_headings("##### late\n###### later") == "#### late\n##### later"
        assert demote_headings("no headings\n| a |") == "no headings\n| a |"


class _TableTrack:
    name = "table"

    def skip_reason(self, ctx):
        return None

    def run(self, ctx):
        _results_csv(np.random.default_rng(ctx.seed)).to_csv(ctx.out_dir / "results.csv", index=False)
        (ctx.out_dir / "plot.png").write_bytes(b"\x89PNG")

    def report(self, out_dir):
        df = pd.read_csv(out_dir / "results.csv")
        return ("## Results\n\n" + markdown_table(df, ["model", "loss"], ["ssim"])
                + f"\n### Plot\n\n![ssim]({out_dir.name}/plot.png)\n")


class _SkipTrack(_TableTrack):
    name = "skipper"

    def skip_reason(self, ctx):
        return "no emitter pass"


@pytest.fixture(autouse=True)
def _clean_checkout(monkeypatch):
    """Tables tests run as from a clean commit, whatever the state of the checkout running them, on a stand-in
    dataset (dataset.json only: the runner's seal check is switched off)."""
    import bench.provenance
    import bench.runner

    monkeypatch.setattr(bench.provenance, "code_version", lambda repo=None: "1a2b3c4")
    monkeypatch.setattr(bench.runner, "check_seal", lambda root: {}, raising=False)


class TestReadme:
    def test_readme_from_results(self, tmp_path):
        data = tmp_path / "data" / "tiny"
        data.mkdir(parents=True)
        (data / "dataset.json").write_text(json.dumps({"name": "tiny"}))
        reg = {"table": _TableTrack, "skipper": _SkipTrack}
        out = tmp_path / "results" / "tiny"
        run(RunSettings(data, out, profile="quick", seed=3), progress=False, registry=reg)
        readme = tmp_path / "results" / "README.md"
        assert main(["tables", str(tmp_path / "results"), "--out", str(readme)], registry=reg) == 0
        text = readme.read_text()
        assert "## tiny" in text and "gaussian_weights=True" in text and "version torch" in text
        assert "machine cores" in text and "| skipper | no emitter pass |" in text
        assert "![ssim](tiny/table/plot.png)" in text  # link rebased to README's folder
        assert re.search(r"\| table \| done \| [0-9.e-]+ \|", text)
        raw = pd.read_csv(out / "table" / "results.csv")
        sel = raw[(raw.model == "flat") & (raw.loss == "L_R")].ssim
        assert f"| flat | L_R | {format_number(sel.mean())} ± {format_number(sel.std())} | 3 |" in text
        assert main(["tables", str(tmp_path / "nothing")], registry=reg) == 2
        # README structure: # title, ## dataset, ### track; the track's own ## / ### moved to #### / #####
        assert [l for l in text.splitlines() if re.match(r"#{1,3} ", l)] == ["# Benchmark results", "## tiny",
                                                                            "### table"]
        section = text.split("### table", 1)[1]
        assert _heading_depths(section) == [4, 5] and "#### Results" in section and "##### Plot" in section


class _FailingTrack(_TableTrack):
    name = "broken"

    def run(self, ctx):
        raise RuntimeError("no frames.csv in the dataset")


class _BadReportTrack(_TableTrack):
    name = "badreport"

    def report(self, out_dir):
        raise KeyError("column 'x' missing")


def test_readme_lists_failures_and_returns_nonzero(tmp_path):
    data = tmp_path / "data" / "tiny"
    data.mkdir(parents=True)
    (data / "dataset.json").write_text(json.dumps({"name": "tiny"}))
    reg = {"table": _TableTrack, "broken": _FailingTrack, "badreport": _BadReportTrack}
    run(RunSettings(data, tmp_path / "results" / "tiny", profile="quick"), progress=False, registry=reg)
    readme = tmp_path / "results" / "README.md"
    assert main(["tables", str(tmp_path / "results"), "--out", str(readme)], registry=reg) == 1
    text = readme.read_text()
    assert "#### Failed tracks" in text and "| broken | RuntimeError: no frames.csv in the dataset |" in text
    assert "_report() failed: KeyError" in text and "### table" in text  # the others still render


class TestReportItems:
    def test_table_pm_columns_and_render(self):
        from bench.tables import Figure, Table, render_report

        df = pd.DataFrame({"loss": ["L1", "L_R"], "ssim": [0.6, 0.5], "ssim_std": [0.1, float("nan")],
                           "steps": [10, 12]})
        t = Table(df, title="SSIM", caption="Mean over seeds.", pm={"ssim": "ssim_std"})
        md = render_report(["Intro.", t, Figure("p.png", "plot")], "materials")
        assert md == ("Intro.\n\n### SSIM\n\nMean over seeds.\n\n| loss | ssim | steps |\n|---|---|---|\n"
                      "| L1 | 0.600 ± 0.100 | 10 |\n| L_R | 0.500 | 12 |\n\n![plot](materials/p.png)\n")
        assert Table(df, columns=("steps", "loss")).markdown().splitlines()[0] == "| steps | loss |"
        with pytest.raises(KeyError, match=r"\['wall_s'\]"):
            Table(df, columns=("wall_s",)).markdown()


def test_refuses_to_publish_uncommitted_results(tmp_path, monkeypatch, capsys):
    import bench.provenance

    data = tmp_path / "data" / "tiny"
    data.mkdir(parents=True)
    (data / "dataset.json").write_text(json.dumps({"name": "tiny"}))
    reg = {"table": _TableTrack}
    monkeypatch.setattr(bench.provenance, "code_version", lambda repo=None: "1a2b3c4-dirty")
    run(RunSettings(data, tmp_path / "results" / "tiny", profile="quick"), progress=False, registry=reg)
    assert json.loads((tmp_path / "results" / "tiny" / "run.json").read_text())["tracks"]["table"][
        "code_version"] == "1a2b3c4-dirty"
    readme = tmp_path / "results" / "README.md"
    monkeypatch.setattr(bench.provenance, "code_version", lambda repo=None: "5d6e7f8")  # a clean checkout now
    assert main(["tables", str(tmp_path / "results"), "--out", str(readme)], registry=reg) == 2
    assert "tiny/table was run at 1a2b3c4-dirty" in capsys.readouterr().err and not readme.exists()
    assert main(["tables", str(tmp_path / "results"), "--out", str(readme), "--allow-dirty"], registry=reg) == 0
    assert "**Published with `--allow-dirty`:** tiny/table was run at 1a2b3c4-dirty" in readme.read_text()
    # clean results, but the checkout rendering them has uncommitted changes
    run(RunSettings(data, tmp_path / "results" / "tiny", profile="quick", force=True), progress=False, registry=reg)
    monkeypatch.setattr(bench.provenance, "code_version", lambda repo=None: "5d6e7f8-dirty")
    assert main(["tables", str(tmp_path / "results"), "--out", str(readme)], registry=reg) == 2
    assert "this checkout is 5d6e7f8-dirty" in capsys.readouterr().err


def test_report_layer_is_re_exported():
    """bench.tables re-exports bench.report (the report layer tracks build on), the same objects."""
    import bench.report
    import bench.tables

    for name in bench.report.__all__:
        assert getattr(bench.tables, name) is getattr(bench.report, name), name
