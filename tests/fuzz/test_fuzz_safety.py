"""Fuzz suite for data safety: mutated definitions, mutated datasets, and kill -9 at random moments.

Counts are asserted, and printed as a table (run with ``-s``, or ``make fuzz`` which does):

- ``tracebacks``: an exception other than the one-line refusals (ValueError and its subclasses — DefinitionError,
  ExportError, UnsealedError —, OSError, LockedError);
- ``wrong accepted``: a definition accepted that breaks an invariant, a mutated dataset that verify passes, or one a
  reader accepts though its seal, manifest or a path is broken;
- ``outside OUT``: a file written, changed or removed anywhere but OUT (the dataset itself included);
- ``partial visible``: after any run, a temporary, ``.partial`` or ``.old`` name inside OUT, or a published OUT that
  is not byte-identical to an uninterrupted export.

``FUZZ_SCALE`` (default 1) multiplies the numbers of cases; ``make fuzz`` runs 3× and the kill tests.
"""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from fuzz_mutate import dataset_mutations, mutate_definition

from dataformat import LockedError
from generator.definition import DefinitionError
from generator.pipeline.build import load_plan

REPO = Path(__file__).resolve().parents[2]
SCALE = max(1, int(os.environ.get("FUZZ_SCALE", "1")))
CLEAN = (ValueError, OSError, LockedError)
"""The exception types that are one-line refusals (the CLIs print their message and exit non-zero)."""


def _table(title: str, rows: dict[str, Counter]) -> str:
    cols = ["cases", "refused", "accepted", "kills", "tracebacks", "wrong accepted", "outside OUT", "partial visible"]
    out = [title, "| case | " + " | ".join(cols) + " |", "|---" * (len(cols) + 1) + "|"]
    total = Counter()
    for name, c in rows.items():
        total.update(c)
        out.append(f"| {name} | " + " | ".join(str(c.get(k, 0)) for k in cols) + " |")
    out.append("| **all** | " + " | ".join(str(total.get(k, 0)) for k in cols) + " |")
    return "\n".join(out)


# --------------------------------------------------------------------------------------- definitions (no render)


def _invariants(defn) -> list[str]:
    """What an accepted definition must satisfy (independently of generator.definition's own checks)."""
    d = defn.to_dict()
    bad = []
    if not re.fullmatch(r"[A-Za-z0-9_-]+", d["name"]):
        bad.append(f"name {d['name']!r}")
    n = d.get("rooms", {}).get("count", 0) + d.get("flat", {}).get("count", 0)
    if n < 1:
        bad.append("no scene")
    if abs(sum(d["splits"].values()) - 1) > 1e-9:
        bad.append("splits")
    return bad


def test_fuzz_definitions(tmp_path, capsys):
    """≥ 300 mutated definitions: each is refused with a DefinitionError naming the file, or plans completely."""
    rng = np.random.default_rng(20261224)
    sources = {name: (REPO / "manifests" / f"{name}.toml").read_text() for name in ("tiny", "default")}
    rows: dict[str, Counter] = {}
    failures = []
    for i in range(300 * SCALE):
        name = ("tiny", "default")[i % 2]
        label, text = mutate_definition(sources[name], rng)
        path = tmp_path / f"m{i}.toml"
        path.write_text(text, encoding="utf-8", errors="surrogateescape")
        c = rows.setdefault(label.split(":")[0], Counter())
        c["cases"] += 1
        try:
            defn, plans = load_plan(path)
        except DefinitionError as e:
            c["refused"] += 1
            if "\n" in str(e).strip() or str(path) not in str(e):
                failures.append(f"{i} {label}: not one line naming the file: {e!r}")
            continue
        except Exception as e:  # noqa: BLE001 - counted
            c["tracebacks"] += 1
            failures.append(f"{i} {label}: {type(e).__name__}: {e}")
            continue
        c["accepted"] += 1
        bad = _invariants(defn)
        if bad or not plans:
            c["wrong accepted"] += 1
            failures.append(f"{i} {label}: accepted with {bad or 'no plans'}")
    with capsys.disabled():
        print("\n" + _table(f"definition mutations (seed 20261224, {300 * SCALE} cases)", rows))
    total = sum(rows.values(), Counter())
    assert total["cases"] >= 300 and total["refused"] > 0 and total["accepted"] > 0
    assert failures == [], failures[:10]


def test_definition_cli_errors_are_one_line(tmp_path):
    """Through the command line: no traceback for a malformed definition or a bad --out."""
    cases = {
        "nested.toml": "name = 'x'\nseed = 1\nx = " + "{ a = " * 3000 + "1" + " }" * 3000 + "\n",
        "newline.toml": (REPO / "manifests" / "tiny.toml").read_text().replace('name = "tiny"', 'name = "tiny\\n"'),
        "empty.toml": (REPO / "manifests" / "tiny.toml").read_text().replace("count = 2", "count = 0")
        .replace("count = 3", "count = 0"),
        "binary.toml": None,
    }
    for name, text in cases.items():
        p = tmp_path / name
        p.write_bytes(b"\xff\xfe\x00name" if text is None else text.encode())
        res = subprocess.run([sys.executable, "-m", "generator", "build", str(p), "--out", str(tmp_path / "o")],
                             capture_output=True, text=True, cwd=REPO)
        assert res.returncode == 2 and "Traceback" not in res.stderr and len(res.stderr.strip().splitlines()) == 1, (
            name, res.stderr)
        assert not (tmp_path / "o").exists()


# --------------------------------------------------------------------------------------- datasets


def _listing(root: Path) -> dict[str, str]:
    """{relative path: sha256 or '<dir>' or '-> target'} of everything under root (links not followed)."""
    out = {}
    for dirpath, dirs, files in os.walk(root):
        for n in dirs + files:
            p = Path(dirpath) / n
            rel = p.relative_to(root).as_posix()
            if p.is_symlink():
                out[rel] = "-> " + os.readlink(p)
            elif p.is_dir():
                out[rel] = "<dir>"
            else:
                out[rel] = hashlib.sha256(p.read_bytes()).hexdigest()
    return out


def _readers(root: Path, out_base: Path):
    """Every reader of a dataset: (name, callable, OUT or None)."""
    from generator.export import export_hf, export_tum, export_webdataset
    from method.io.dataset import list_scenes, load_scene, load_swatch

    def load_all():
        for sid in list_scenes(root):
            load_scene(root, sid)
        for sid in list_scenes(root, family="flat"):
            load_swatch(root, sid)

    return [
        ("loaders", load_all, None),
        ("export tum", lambda: export_tum(root, out_base / "tum", progress=False), out_base / "tum"),
        ("export webdataset", lambda: export_webdataset(root, out_base / "wds", progress=False), out_base / "wds"),
        ("export hf", lambda: export_hf(root, out_base / "hf", progress=False), out_base / "hf"),
    ]


def _outside_out(case: Path) -> dict[str, str]:
    """The listing of a fuzz case's folder, less ``out/`` (where the exports write)."""
    return {k: v for k, v in _listing(case).items() if k != "out" and not k.startswith("out/")}


def _visible_partials(out: Path) -> list[str]:
    if not out.exists():
        return []
    return [p.as_posix() for p in out.rglob("*") if p.name.startswith(".") or ".tmp" in p.name
            or p.name.endswith((".partial", ".old"))]


def test_fuzz_datasets(tiny_dataset, tmp_path, capsys):
    """≥ 80 mutated copies of the tiny dataset through verify, the loaders and the three exports."""
    from generator.pipeline.verify import verify

    rng = np.random.default_rng(7)
    rows: dict[str, Counter] = {}
    failures = []
    n = 80 * SCALE
    i = 0
    while i < n:
        for m in dataset_mutations(rng):
            if i >= n:
                break
            case = tmp_path / f"c{i}"
            root = case / "data" / "tiny"
            shutil.copytree(tiny_dataset, root, symlinks=True)
            m.apply(root)
            c = rows.setdefault(m.label, Counter())
            c["cases"] += 1
            try:
                problems = verify(root)
            except Exception as e:  # noqa: BLE001 - counted
                c["tracebacks"] += 1
                failures.append(f"{i} {m.label}: verify raised {type(e).__name__}: {e}")
                problems = ["raised"]
            if not problems:
                c["wrong accepted"] += 1
                failures.append(f"{i} {m.label}: verify passed it")
            for name, read, out in _readers(root, case / "out"):
                before = _outside_out(case)
                try:
                    read()
                    accepted = True
                except CLEAN as e:
                    accepted = False
                    if "\n" in str(e).strip():
                        failures.append(f"{i} {m.label}: {name}: a refusal of several lines: {e}")
                except Exception as e:  # noqa: BLE001 - counted
                    accepted = False
                    c["tracebacks"] += 1
                    failures.append(f"{i} {m.label}: {name} raised {type(e).__name__}: {e}")
                c["refused" if not accepted else "accepted"] += 1
                if accepted and m.expect == "refuse":
                    c["wrong accepted"] += 1
                    failures.append(f"{i} {m.label}: {name} accepted it")
                after = _outside_out(case)
                changed = sorted(k for k in set(before) | set(after) if before.get(k) != after.get(k))
                # beside OUT only OUT itself, the other exports' OUTs and our staging folders
                strays = sorted(p.name for p in (case / "out").iterdir()
                                if p.name not in ("tum", "wds", "hf") and not p.name.startswith(".s2m-partial-")
                                ) if (case / "out").is_dir() else []
                if changed or strays:
                    c["outside OUT"] += 1
                    failures.append(f"{i} {m.label}: {name} changed {changed[:3]} {strays[:3]}")
                if out is not None and _visible_partials(out):
                    c["partial visible"] += 1
                    failures.append(f"{i} {m.label}: {name} left {_visible_partials(out)[:3]}")
            shutil.rmtree(case)
            i += 1
    with capsys.disabled():
        print("\n" + _table(f"dataset mutations (seed 7, {n} cases, each through verify and 4 readers: loaders, 3 "
                             "exports; refused/accepted count reader runs)", rows))
    total = sum(rows.values(), Counter())
    assert total["cases"] >= 80
    assert failures == [], failures[:10]


# --------------------------------------------------------------------------------------- kill -9 (make fuzz)


def _run_until_killed(cmd: list[str], delay: float) -> bool:
    """Start ``cmd``, kill -9 it (and its workers) after ``delay`` s; True if it was still running then."""
    proc = subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    time.sleep(delay)
    alive = proc.poll() is None
    if alive:
        os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    return alive


def _labels(root: Path) -> dict[str, np.ndarray]:
    from dataformat import read_exr

    out = {}
    for f in sorted((root / "scenes").rglob("*.exr")):
        for k, v in read_exr(f).items():
            if k not in ("R", "G", "B"):  # the beauty differs by ~1e-5 between processes (DESIGN.md)
                out[f"{f.relative_to(root)}:{k}"] = v
    return out


@pytest.mark.fuzz
@pytest.mark.blender
def test_kill_9_build_at_random_moments(tiny_dataset, tmp_path, capsys):
    """A build killed at random moments, then resumed: verify passes, labels equal an uninterrupted build's, and
    no temporary is left; readers refuse the folder while it is unsealed."""
    from generator.pipeline.verify import verify
    from method.io.dataset import list_scenes

    rng = np.random.default_rng(3)
    reference = _labels(tiny_dataset)
    cmd_for = lambda out: [sys.executable, "-m", "generator", "build", str(REPO / "manifests" / "tiny.toml"), "--out",
                           str(out), "--no-progress", "--workers", "1"]
    rows = {"build": Counter()}
    t0 = time.monotonic()
    assert subprocess.run(cmd_for(tmp_path / "uninterrupted"), cwd=REPO, capture_output=True).returncode == 0
    wall = time.monotonic() - t0  # kills land anywhere in a build of this length
    for k in range(4 * SCALE):
        out = tmp_path / f"b{k}"
        for frac in rng.uniform(0.05, 1.0, 3):
            rows["build"]["kills"] += _run_until_killed(cmd_for(out), float(frac) * wall)
            if out.exists() and (out / ".s2m-unsealed").exists():
                with pytest.raises(ValueError, match="unsealed"):
                    list_scenes(out)
        res = subprocess.run(cmd_for(out), cwd=REPO, capture_output=True, text=True)
        c = rows["build"]
        c["cases"] += 1
        c["tracebacks"] += "Traceback" in res.stderr
        assert res.returncode == 0, res.stderr
        assert verify(out) == []
        got = _labels(out)
        c["wrong accepted"] += int(set(got) != set(reference) or any(not np.array_equal(got[x], reference[x])
                                                                      for x in reference))
        c["partial visible"] += len([p for p in out.rglob("*") if p.name.startswith(".")])
        c["accepted"] += 1
    with capsys.disabled():
        print("\n" + _table("kill -9 during builds, then resume", rows))
    total = rows["build"]
    assert total["tracebacks"] == total["wrong accepted"] == total["partial visible"] == 0


@pytest.mark.fuzz
@pytest.mark.blender
@pytest.mark.parametrize("fmt", ["tum", "webdataset", "hf"])
def test_kill_9_export_at_random_moments(tiny_dataset, tmp_path, capsys, fmt):
    """An export killed at random moments (also with --overwrite over an earlier export), then re-run: OUT is
    byte-identical to an uninterrupted export into the same path, and nothing is left in or beside it."""
    rng = np.random.default_rng({"tum": 1, "webdataset": 2, "hf": 3}[fmt])
    sandbox = tmp_path / "sandbox"
    sandbox.mkdir()
    out = sandbox / "out"
    cmd = [sys.executable, "-m", "generator", "export", fmt, str(tiny_dataset), "--out", str(out), "--no-progress",
           "--shard-mb", "0.05"] if fmt != "tum" else [sys.executable, "-m", "generator", "export", fmt,
                                                       str(tiny_dataset), "--out", str(out), "--no-progress"]
    t0 = time.monotonic()
    assert subprocess.run(cmd, cwd=REPO, capture_output=True).returncode == 0
    wall = time.monotonic() - t0  # kills land anywhere in a run of this length
    reference = _listing(out)
    rows = {fmt: Counter()}
    c = rows[fmt]
    before_dataset = _listing(tiny_dataset)
    for k in range(3 * SCALE):
        overwrite = k % 2 == 1  # replace the earlier export in place
        if not overwrite:
            shutil.rmtree(out)
        run = cmd + (["--overwrite"] if overwrite else [])
        finished = False
        for frac in rng.uniform(0.05, 1.0, 3):
            if not _run_until_killed(run, float(frac) * wall):
                finished = True  # it completed before the kill: nothing to resume
                break
            c["kills"] += 1
            c["partial visible"] += len(_visible_partials(out))
            if out.exists() and not overwrite:
                finished = True  # killed after publishing OUT: a re-run without --overwrite would refuse it
                break
        c["cases"] += 1
        if not finished:
            res = subprocess.run(run, cwd=REPO, capture_output=True, text=True)
            c["tracebacks"] += "Traceback" in res.stderr
            assert res.returncode == 0, res.stderr
        c["accepted"] += 1
        c["wrong accepted"] += _listing(out) != reference
        c["partial visible"] += len(_visible_partials(out))
        c["outside OUT"] += sorted(p.name for p in sandbox.iterdir()) != ["out"]
        c["outside OUT"] += _listing(tiny_dataset) != before_dataset
    with capsys.disabled():
        print("\n" + _table(f"kill -9 during export {fmt}, then re-run", rows))
    assert c["tracebacks"] == c["wrong accepted"] == c["partial visible"] == c["outside OUT"] == 0
