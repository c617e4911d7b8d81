"""docs/splice_results.py: README.md's Results are the headline of docs/results/, cell for cell.

The committed README.md must be what the splice makes from the committed docs/results/default-default/
(so the README's numbers are the published ones); on a copy of that folder, a changed cell changes the
README, a missing row is named, and provenance (a hash, a build state, a machine path) never reaches it.
"""

from __future__ import annotations

import importlib.util
import re
import shutil
import sys
from pathlib import Path

import pandas as pd
import pytest

REPO = Path(__file__).resolve().parents[2]
_spec = importlib.util.spec_from_file_location("splice_results", REPO / "docs" / "splice_results.py")
splice_results = importlib.util.module_from_spec(_spec)
sys.modules["splice_results"] = splice_results  # dataclasses look their module up while the class is made
_spec.loader.exec_module(splice_results)
PUBLISHED = REPO / splice_results.PUBLISHED
S2M = PUBLISHED.parent / splice_results.S2M_RUN
TARGETS = Path("tables") / f"{splice_results.TARGETS}.csv"

README = "# Project\n\nIntro.\n\n## Results\n\nOld results, to be replaced.\n\n## Conventions\n\n- metres\n"


def _section(readme_md: str) -> str:
    return readme_md.split("## Results\n", 1)[1].split("\n## ", 1)[0]


def _copy(tmp_path: Path) -> Path:
    """A copy of the published runs the headline reads, side by side as in docs/results/; the headline's own."""
    shutil.copytree(S2M, tmp_path / S2M.name)
    shutil.copytree(PUBLISHED, tmp_path / PUBLISHED.name)
    return tmp_path / PUBLISHED.name


def _rows(md: str) -> list[list[str]]:
    return [[c.strip() for c in line.strip("|").split("|")] for line in md.splitlines() if line.startswith("| ")]


def test_committed_readme_is_the_published_headline(capsys):
    assert splice_results.main(["--check"]) == 0, capsys.readouterr().err


def test_every_headline_number_is_a_published_number():
    """The measured and anchor cells' numbers appear in the published Markdown tables as printed."""
    published = (PUBLISHED / "README.md").read_text() + (S2M / "README.md").read_text()
    cells = {c for row in _rows(_section((REPO / "README.md").read_text()))[1:] for c in row[1:3]}
    numbers = {n for c in cells for n in re.findall(r"(?<![\w.])-?\d+(?:\.\d+)?(?:e-?\d+)?(?![\w.])", c)}
    assert numbers, "no numbers found in the headline"
    missing = sorted(n for n in numbers if not re.search(rf"\| {re.escape(n)} \|", published))
    assert not missing, f"headline numbers not in {PUBLISHED / 'README.md'} or {S2M / 'README.md'}: {missing}"


def test_headline_has_one_row_per_question_at_most_ten():
    rows = _rows(splice_results.headline(PUBLISHED))
    assert rows[0] == ["question", "this benchmark", "anchor", "verdict"]
    assert len(rows) - 1 == len(splice_results.HEADLINE) <= 10


def test_a_changed_cell_changes_the_readme_and_check_notices(tmp_path, capsys):
    pub = _copy(tmp_path)
    df = pd.read_csv(pub / TARGETS)
    sel = (df.target == "fusion ≥ 5× gradslam's speed") & (df.sequence == "synthetic_240x320") & (df.frames == 32)
    df.loc[sel, "measured"] = 0.0123456
    df.to_csv(pub / TARGETS, index=False)
    from bench.report import format_number

    ref = format_number(float(df.loc[sel, "reference"].iloc[0]))  # the published gradslam cell, as the headline has it
    readme = tmp_path / "README.md"
    readme.write_text(README)
    assert splice_results.main(["--published", str(pub), "--readme", str(readme), "--check"]) == 1
    assert "differ from" in capsys.readouterr().err and readme.read_text() == README
    assert splice_results.main(["--published", str(pub), "--readme", str(readme)]) == 0
    out = readme.read_text()
    assert out.startswith("# Project\n\nIntro.\n\n## Results\n") and out.endswith("## Conventions\n\n- metres\n")
    assert "Old results" not in out and f"| 0.0123 | gradslam 0.1.0: {ref} |" in out
    assert "[the published tables](default-default/README.md)" in out  # relative to the README's folder
    assert splice_results.main(["--published", str(pub), "--readme", str(readme), "--check"]) == 0


def test_names_a_missing_table_or_row(tmp_path):
    pub = _copy(tmp_path)
    df = pd.read_csv(pub / TARGETS)
    df[df.method != "ours_fusion"].to_csv(pub / TARGETS, index=False)
    with pytest.raises(splice_results.SpliceError, match=r"0 rows where .*ours_fusion.*faster than gradslam"):
        splice_results.headline(pub)
    (pub / TARGETS).unlink()
    with pytest.raises(splice_results.SpliceError, match=r"targets\.csv: missing"):
        splice_results.headline(pub)


@pytest.mark.parametrize("leak, what", [("room_0005 at 3f9c2ab", "a commit hash"), ("room_0005-dirty", "a build state"),
                                        ("room_0005 /home/me/x", "a machine path")])
def test_refuses_provenance_in_the_readme(tmp_path, leak, what):
    pub = _copy(tmp_path)
    df = pd.read_csv(pub / TARGETS)
    df["sequence"] = df["sequence"].replace("room_0005", leak)
    df.to_csv(pub / TARGETS, index=False)
    with pytest.raises(splice_results.SpliceError, match=re.escape(what)):
        splice_results.splice(README, pub)


def test_headline_tables_are_the_names_publish_writes():
    """The CSVs the headline reads are those bench.publish writes for the tracks' titled tables."""
    from bench.publish import table_slug
    from bench.tracks.loss_estimators import STEP_TITLE

    assert splice_results.TARGETS == f"geometry/{table_slug('Targets')}"
    assert splice_results.STEPS == f"loss_estimators/{table_slug(STEP_TITLE)}"
    assert splice_results.CLAIMS == f"materials/{table_slug('Claims (paired over seeds × swatches)')}"
    assert splice_results.THESIS == f"materials/{table_slug('Thesis Table 1 (§4.5.1)')}"
    s2m_target = "Target: the best fused row"
    assert splice_results.S2M_TARGET == f"scan2material/{table_slug(s2m_target)}"
    for track, title in (("geometry", "Targets"), ("materials", "Claims (paired over seeds × swatches)"),
                         ("materials", "Thesis Table 1 (§4.5.1)"), ("scan2material", s2m_target)):
        assert f'title="{title}"' in (REPO / "bench" / "tracks" / f"{track}.py").read_text(), title


def test_a_row_of_another_run_reads_that_run(tmp_path):
    pub = _copy(tmp_path)
    target = tmp_path / S2M.name / "tables" / f"{splice_results.S2M_TARGET}.csv"
    df = pd.read_csv(target)
    df.loc[df.target == "best fused row > no fusion", "diff"] = 0.0987654
    df.to_csv(target, index=False)
    assert "| 0.0988 [" in splice_results.headline(pub)
    shutil.rmtree(tmp_path / S2M.name)
    with pytest.raises(splice_results.SpliceError, match=r"target_the_best_fused_row\.csv: missing"):
        splice_results.headline(pub)
