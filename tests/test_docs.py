"""Every command shown in README.md and docs/*.md runs on the tiny dataset and exits 0.

Each fenced block tagged ``sh`` is run with bash (``set -e``, an ERR trap that names the failing
command), each block tagged ``python`` with the venv's Python, in document order (README.md first,
then docs/*.md sorted), from the root of a **copy** of the working tree, so the commands' outputs
(data/tiny, results/, docs images) never touch the checkout. The environment is that of an activated
venv (``.venv/bin`` first on PATH) with ``DATASET=tiny``, ``PROFILE=quick`` and ``PYTHONPATH`` = the
copy. data/tiny starts as a copy of the ``tiny_dataset`` fixture (the same definition), so the build
command resumes it instead of rendering from scratch. Blocks tagged ``text`` are shown, not run.

The test also fails on a block tagged anything else (a typo such as ``bash`` would silently escape),
and on a docs page that shows no runnable block at all.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
DOCS = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]
RUNNABLE = {"sh", "python"}
SHOWN = {"text"}
BLOCK_TIMEOUT_S = 300
FENCE = re.compile(r"^```(\S*)\s*$")

def extract_blocks(path: Path) -> list[tuple[str, int, str]]:
    """Fenced blocks of a Markdown file as (language, first line number, code)."""
    blocks, lang, start, body = [], None, 0, []
    for i, line in enumerate(path.read_text().splitlines(), 1):
        m = FENCE.match(line)
        if lang is None and m:
            lang, start, body = m.group(1), i, []
        elif lang is not None and line.strip() == "```":
            blocks.append((lang, start, "\n".join(body) + "\n"))
            lang = None
        elif lang is not None:
            body.append(line)
    if lang is not None:
        raise ValueError(f"{path}:{start}: unclosed ``` block")
    return blocks


def _all_blocks():
    out = []
    for path in DOCS:
        for lang, line, code in extract_blocks(path):
            out.append(pytest.param(path, lang, line, code, id=f"{path.relative_to(REPO)}:{line}:{lang}"))
    return out


BLOCKS = _all_blocks()


def test_fence_languages():
    """Every block is tagged sh/python (run) or text (shown); every page shows something runnable."""
    bad = [f"{p.values[0].relative_to(REPO)}:{p.values[2]}: ```{p.values[1]}" for p in BLOCKS
           if p.values[1] not in RUNNABLE | SHOWN]
    assert not bad, "untagged or unknown fence languages (use sh, python or text):\n" + "\n".join(bad)
    pages = {p.values[0] for p in BLOCKS if p.values[1] in RUNNABLE}
    missing = [str(d.relative_to(REPO)) for d in DOCS if d not in pages]
    assert not missing, f"pages without a runnable block: {missing}"


LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")
MAX_IMAGE_BYTES = 300_000


def test_links_and_images():
    """Relative links and images in the docs point at files that exist; committed images stay small."""
    broken = []
    for path in DOCS:
        in_code = False
        for i, line in enumerate(path.read_text().splitlines(), 1):
            if line.startswith("```"):
                in_code = not in_code
            if in_code:
                continue
            for target in LINK.findall(line):
                if re.match(r"[a-z]+://|#|mailto:", target):
                    continue
                if not (path.parent / target.split("#")[0]).exists():
                    broken.append(f"{path.relative_to(REPO)}:{i}: {target}")
    assert not broken, "broken links:\n" + "\n".join(broken)
    big = [f"{p.relative_to(REPO)}: {p.stat().st_size} bytes" for p in (REPO / "docs" / "images").glob("*")
           if p.stat().st_size > MAX_IMAGE_BYTES]
    assert not big, f"images over {MAX_IMAGE_BYTES} bytes: {big}"


README_MAX_LINES = 150
_TRACKER = re.compile(r"\bissues?\s*#?\d+|\(#\d+\)", re.I)  # a tracker's number, bare or with '#'; '(#N)'


def test_readme_speaks_to_users():
    """README.md is short, and carries no build state, commit hash, machine path, tracker issue or file
    that a clone lacks (results/ is made by the commands, not committed)."""
    text = (REPO / "README.md").read_text()
    assert len(text.splitlines()) <= README_MAX_LINES, f"README.md: {len(text.splitlines())} lines"
    bad = {"a commit hash": r"\b(?=[0-9a-f]*[a-f])(?=[0-9a-f]*[0-9])[0-9a-f]{7,40}\b",
           "a build state": r"(?<!--allow)-dirty\b",
           "a machine path": r"(?<![\w.~])/(?:home|work|tmp|root|Users|mnt|scratch|var)/",
           "a tracker issue": _TRACKER.pattern, "results/README.md": r"results/README\.md"}
    found = {what: m.group(0) for what, rx in bad.items() if (m := re.search(rx, text, re.I if "issue" in what else 0))}
    assert not found, f"README.md carries {found}"


def test_no_tracker_issue_numbers():
    """Code and docs say what a target or a fix is, not which tracker issue asked for it."""
    hits = []
    for rel in _workspace_files():
        if rel.endswith((".py", ".md")) and not rel.startswith(("data/", "results/")):
            for i, line in enumerate((REPO / rel).read_text(errors="replace").splitlines(), 1):
                if _TRACKER.search(line):
                    hits.append(f"{rel}:{i}: {line.strip()[:100]}")
    assert not hits, "tracker issue numbers:\n" + "\n".join(hits)


def test_extract_blocks(tmp_path):
    """The extractor itself: languages, line numbers, bodies, nested backticks inside a block."""
    md = tmp_path / "x.md"
    md.write_text("intro\n```sh\necho a\necho b\n```\ntext\n```text\nnot run `x`\n```\n```python\nprint(1)\n```\n")
    assert extract_blocks(md) == [("sh", 2, "echo a\necho b\n"), ("text", 7, "not run `x`\n"),
                                  ("python", 10, "print(1)\n")]
    md.write_text("```sh\necho never closed\n")
    with pytest.raises(ValueError, match="unclosed"):
        extract_blocks(md)


def test_failing_command_is_named(tmp_path):
    """A block stops at its first failing command, exits non-zero and names that command."""
    res = _run_block("sh", "true\nfalse\necho not reached\n", tmp_path, dict(os.environ))
    assert res.returncode != 0 and "FAILED COMMAND: false" in res.stderr and "not reached" not in res.stdout
    res = _run_block("python", "raise SystemExit(3)\n", tmp_path, dict(os.environ))
    assert res.returncode == 3


def _workspace_files() -> list[str]:
    """Tracked and untracked-but-not-ignored files of the checkout (what a user's clone would hold)."""
    out = subprocess.run(["git", "ls-files", "-co", "--exclude-standard", "-z"], cwd=REPO, capture_output=True,
                         check=True).stdout.decode()
    return [f for f in out.split("\0") if f and (REPO / f).is_file()]


@pytest.fixture(scope="module")
def workspace(tmp_path_factory, tiny_dataset):
    """A copy of the working tree with the venv linked in and data/tiny seeded from the fixture."""
    root = tmp_path_factory.mktemp("docs") / "repo"
    for rel in _workspace_files():
        dst = root / rel
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(REPO / rel, dst)  # copy2 keeps mtimes: make must not think pyproject.toml changed
    (root / ".venv").symlink_to(REPO / ".venv")
    # make's install rule ($(STAMP): pyproject.toml) must never fire from the copy: it would point the shared
    # venv's editable install at this temporary folder. The checkout's venv is what is tested.
    stamp = REPO / ".venv" / ".installed"
    if not stamp.exists():
        pytest.skip(f"{stamp} missing: run `make setup` first (the docs' make commands would install into .venv)")
    t = stamp.stat().st_mtime - 1
    os.utime(root / "pyproject.toml", (t, t))
    # a user's clone is a clean commit: `make tables` publishes only results of committed code (bench.provenance)
    git = ["git", "-c", "user.name=docs", "-c", "user.email=docs@localhost", "-c", "commit.gpgsign=false"]
    subprocess.run(["git", "init", "-q"], cwd=root, check=True)
    subprocess.run([*git, "add", "-A"], cwd=root, check=True)
    subprocess.run([*git, "commit", "-q", "-m", "docs workspace"], cwd=root, check=True)
    shutil.copytree(tiny_dataset, root / "data" / "tiny", copy_function=shutil.copy2)
    env = dict(os.environ)
    env.update(PATH=f"{REPO / '.venv' / 'bin'}{os.pathsep}{env.get('PATH', '')}", VIRTUAL_ENV=str(REPO / ".venv"),
               DATASET="tiny", PROFILE="quick", MPLBACKEND="Agg", PYTHONDONTWRITEBYTECODE="1")
    env.pop("RAY_ADDRESS", None)
    # the copy's packages, also for scripts run by path (python examples/x.py puts examples/ first on sys.path)
    env["PYTHONPATH"] = str(root)
    return root, env


def _run_block(lang: str, code: str, root: Path, env: dict) -> subprocess.CompletedProcess:
    if lang == "sh":
        script = "set -e -o pipefail\ntrap 'echo \"FAILED COMMAND: $BASH_COMMAND\" >&2' ERR\n" + code
        cmd = ["bash", "-c", script]
        stdin = None
    else:
        cmd = [str(REPO / ".venv" / "bin" / "python"), "-"]
        stdin = code
    return subprocess.run(cmd, cwd=root, env=env, input=stdin, capture_output=True, text=True,
                          timeout=BLOCK_TIMEOUT_S)


@pytest.mark.slow
@pytest.mark.blender  # the workspace starts from the Blender-built tiny dataset
@pytest.mark.parametrize("path, lang, line, code", [p for p in BLOCKS if p.values[1] in RUNNABLE])
def test_block_runs(workspace, path, lang, line, code):
    root, env = workspace
    try:
        res = _run_block(lang, code, root, env)
    except subprocess.TimeoutExpired:
        pytest.fail(f"{path.relative_to(REPO)}:{line}: ```{lang} block ran past {BLOCK_TIMEOUT_S} s:\n{code}")
    if res.returncode != 0:
        failing = re.findall(r"FAILED COMMAND: (.*)", res.stderr)
        pytest.fail(
            f"{path.relative_to(REPO)}:{line}: ```{lang} block exited {res.returncode}"
            + (f"; failing command: {failing[-1]}" if failing else "")
            + f"\n--- block ---\n{code}--- stdout (tail) ---\n{res.stdout[-3000:]}\n--- stderr (tail) ---\n"
            f"{res.stderr[-3000:]}"
        )


USAGE_TOOLS = ["Hugging Face `datasets`", "WebDataset", "PyTorch", "Open3D", "evo", "ORB-SLAM3", "gradslam"]
"""The sections of docs/usage.md ("Use it with …"), one per tool users read our files with."""


def _sections(path: Path) -> dict[str, str]:
    out, name = {}, None
    for line in path.read_text().splitlines():
        if line.startswith("## "):
            name = line[3:].strip()
            out[name] = ""
        elif name is not None:
            out[name] += line + "\n"
    return out


def test_usage_has_a_runnable_snippet_per_tool():
    sections = _sections(REPO / "docs" / "usage.md")
    assert list(sections) == USAGE_TOOLS
    for name, text in sections.items():
        assert re.search(r"^```(sh|python)$", text, re.M), f"docs/usage.md: {name} has no runnable block"


def test_usage_gradslam_block_with_gradslam(workspace):
    """The gradslam snippet, run with gradslam (its own venv, bench/protocol/gradslam_env.sh) where it is built: the
    docs workspace has no results/, so test_block_runs takes the snippet's other branch."""
    venv_python = REPO / "results" / ".baselines" / "gradslam-venv" / "bin" / "python"
    if not venv_python.exists():
        pytest.skip(f"gradslam not built at {venv_python}")
    root, env = workspace
    blocks = [code for lang, _, code in extract_blocks(REPO / "docs" / "usage.md")
              if lang == "sh" and "gradslam.datasets" in code]
    assert len(blocks) == 1
    setup = "python -m generator export tum data/tiny --out data/tiny_use/gradslam --names gradslam --overwrite " \
            "--no-progress\n"
    res = _run_block("sh", setup + blocks[0], root, {**env, "GRADSLAM_PY": str(venv_python)})
    assert res.returncode == 0, res.stderr[-3000:]
    assert "not built" not in res.stdout and "torch.Size([3, 4, 4])" in res.stdout
