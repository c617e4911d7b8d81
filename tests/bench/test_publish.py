"""bench.publish: results/<dataset>/ copied to docs/results/<dataset>-<profile>/ only from a clean commit."""

from __future__ import annotations

import json

import pandas as pd
import pytest

from bench.publish import MARK, PublishError, main, publish
from bench.report import Figure, Table
from bench.runner import RunSettings, run
from bench.tracks.base import ReportFromItems


class _ItemsTrack(ReportFromItems):
    name = "items"

    def skip_reason(self, ctx):
        return None

    def run(self, ctx):
        pd.DataFrame({"loss": ["L1", "L_R"], "ssim": [0.61234567, 0.5], "wall_s": [1.0, 2.0]}).to_csv(
            ctx.out_dir / "summary.csv", index=False)
        (ctx.out_dir / "plot.png").write_bytes(b"\x89PNG")

    def report_items(self, out_dir):
        df = pd.read_csv(out_dir / "summary.csv")
        return ["Intro.", Table(df, title="Claims (paired × seeds)"), Figure("plot.png", "ssim plot")]


REG = {"items": _ItemsTrack}


@pytest.fixture
def results(tmp_path, monkeypatch):
    """results/tiny of a quick run at a clean commit; the checkout publishing it is clean too."""
    import bench.provenance
    import bench.runner

    monkeypatch.setattr(bench.provenance, "code_version", lambda repo=None: "1a2b3c4")
    monkeypatch.setattr(bench.runner, "check_seal", lambda root: {}, raising=False)  # a stand-in dataset: no seal
    data = tmp_path / "data" / "tiny"
    data.mkdir(parents=True)
    (data / "dataset.json").write_text(json.dumps({"name": "tiny"}))
    out = tmp_path / "results" / "tiny"
    run(RunSettings(data, out, profile="quick", seed=0), progress=False, registry=REG)
    return out


def test_publishes_tables_csvs_and_provenance_but_no_renders(results, tmp_path):
    dest = publish(results, tmp_path / "docs" / "results" / "tiny-quick", "quick", registry=REG)
    files = sorted(p.relative_to(dest).as_posix() for p in dest.rglob("*") if p.is_file())
    assert files == ["README.md", "items/summary.csv", MARK, "tables/items/claims_paired_seeds.csv", "tables/wall.csv"]
    shown = pd.read_csv(dest / "tables" / "items" / "claims_paired_seeds.csv")
    pd.testing.assert_frame_equal(shown, pd.read_csv(results / "items" / "summary.csv"))  # full precision
    assert pd.read_csv(dest / "tables" / "wall.csv")[["track", "status"]].values.tolist() == [["items", "done"]]
    md = (dest / "README.md").read_text()
    assert "| L1 | 0.612 | 1.00 |" in md and "](" not in md.split("## tiny", 1)[1]  # no image link survives
    assert "_(figure: ssim plot; `make benchmark` draws it under results/tiny/)_" in md
    prov = json.loads((dest / MARK).read_text())
    assert prov["profile"] == "quick" and prov["tracks"]["items"]["code_version"] == "1a2b3c4"
    calib = prov["tracks"]["items"]["calibration"]  # the machine's speed around the track, as run.json has it
    assert calib == json.loads((results / "run.json").read_text())["tracks"]["items"]["calibration"]
    assert prov["published_from"] == "1a2b3c4" and prov["made_by"].startswith("make benchmark DATASET=tiny")


def test_republish_replaces_the_folder_and_leaves_nothing_beside_it(results, tmp_path):
    dest = tmp_path / "pub" / "tiny-quick"
    publish(results, dest, "quick", registry=REG)
    (dest / "stale.csv").write_text("x\n1\n")
    publish(results, dest, "quick", registry=REG)
    assert not (dest / "stale.csv").exists() and sorted(p.name for p in dest.parent.iterdir()) == ["tiny-quick"]


def test_refusals_name_the_reason(results, tmp_path, monkeypatch, capsys):
    import bench.provenance

    dest = tmp_path / "pub" / "tiny-quick"
    with pytest.raises(PublishError, match="was run with --profile quick, not default"):
        publish(results, dest, "default", registry=REG)
    with pytest.raises(PublishError, match="this checkout is 1a2b3c4-dirty"):
        publish(results, dest, "quick", registry=REG, checkout_version="1a2b3c4-dirty")
    with pytest.raises(PublishError, match="may not equal, contain or lie inside"):
        publish(results, results / "pub", "quick", registry=REG)
    foreign = tmp_path / "hand-made"
    foreign.mkdir()
    with pytest.raises(PublishError, match="not a folder `make publish` made"):
        publish(results, foreign, "quick", registry=REG)
    # a track run from uncommitted code
    monkeypatch.setattr(bench.provenance, "code_version", lambda repo=None: "9f8e7d6-dirty")
    run(RunSettings(results.parents[1] / "data" / "tiny", results, profile="quick", force=True), progress=False,
        registry=REG)
    monkeypatch.setattr(bench.provenance, "code_version", lambda repo=None: "9f8e7d6")
    with pytest.raises(PublishError, match="tiny/items was run at 9f8e7d6-dirty"):
        publish(results, dest, "quick", registry=REG)
    assert main([str(results), "--profile", "quick", "--out", str(dest)]) == 1
    assert "refusing to publish" in capsys.readouterr().err and not dest.exists()


def test_the_readme_names_no_machine_path(results, tmp_path):
    """The run's folders (absolute, under tmp here) appear as data/<name> and results/<dataset> in the README and
    in provenance.json; a commit of the dataset's generator is left to provenance.json."""
    run_json = json.loads((results / "run.json").read_text())
    assert str(tmp_path) in run_json["command"] + run_json["settings"]["dataset_dir"]  # what the run recorded
    run_json["command"] = f"python -m bench run {run_json['settings']['dataset_dir']} --out {results}"
    (results / "run.json").write_text(json.dumps(run_json))  # as `make benchmark` records it
    dest = publish(results, tmp_path / "docs" / "results" / "tiny-quick", "quick", registry=REG)
    md = (dest / "README.md").read_text()
    assert str(tmp_path) not in md and "| dataset_dir | data/tiny |" in md
    prov = (dest / MARK).read_text()  # provenance.json too: the command with the public folders
    assert str(tmp_path) not in prov
    assert json.loads(prov)["command"] == "python -m bench run data/tiny --out results/tiny"


def test_a_machine_path_left_in_a_table_is_refused(results, tmp_path):
    summary = results / "items" / "summary.csv"
    df = pd.read_csv(summary)
    df.loc[0, "loss"] = "/home/me/checkpoints/L1"
    df.to_csv(summary, index=False)
    with pytest.raises(PublishError, match=r"machine paths \['/home/me/checkpoints/L1'\]"):
        publish(results, tmp_path / "pub" / "tiny-quick", "quick", registry=REG)
    assert not (tmp_path / "pub" / "tiny-quick").exists()


def test_a_csv_over_the_size_limit_stays_in_results(results, tmp_path, monkeypatch):
    import bench.publish

    big = results / "items" / "raw_cases.csv"
    big.write_text("x\n" + "1\n" * 600)  # 1,202 bytes
    monkeypatch.setattr(bench.publish, "MAX_CSV_BYTES", 1000)
    dest = publish(results, tmp_path / "pub" / "tiny-quick", "quick", registry=REG)
    assert not (dest / "items" / "raw_cases.csv").exists() and (dest / "items" / "summary.csv").exists()
    assert json.loads((dest / MARK).read_text())["left_out"] == {"items/raw_cases.csv": big.stat().st_size}
