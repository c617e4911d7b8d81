"""The import graph of the project's packages: no cycles, and the layering of DESIGN.md's Flow.

Imports run one way: bench → method, bench → generator, both → dataformat. So method imports neither
generator nor bench, generator imports neither method, torch nor bench, and dataformat imports none of
them (nor torch or bpy). The graph is read from the sources (``ast``), every import statement counted,
those inside functions too: a lazy import still ties two modules together. ``from pkg import name``
is an edge to ``pkg.name`` where that is a module, else to ``pkg``. Nothing is imported to build it.
"""

from __future__ import annotations

import ast
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ("dataformat", "generator", "method", "bench")
FORBIDDEN = {
    "dataformat": {"generator", "method", "bench", "torch", "bpy"},
    "generator": {"method", "bench", "torch"},
    "method": {"generator", "bench"},
    "bench": set(),
}
"""Top-level package -> the top-level names its modules may not import."""
KNOWN_CYCLES: dict[frozenset[str], str] = {}
"""Cycles that another change is removing ({modules: why}): tolerated until then, and flagged once gone."""


def _modules(repo: Path = REPO) -> dict[str, Path]:
    """Dotted module name -> file, for every .py of the project's packages."""
    mods = {}
    for pkg in PACKAGES:
        for f in sorted((repo / pkg).rglob("*.py")):
            parts = list(f.relative_to(repo).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            mods[".".join(parts)] = f
    return mods


def import_graph(repo: Path = REPO) -> tuple[dict[str, set[str]], dict[str, set[str]]]:
    """(first-party edges, third-party top-level names) per module of the project's packages."""
    mods = _modules(repo)

    def resolve(name: str) -> str | None:
        while name and name not in mods:
            name = name.rpartition(".")[0]
        return name or None

    edges: dict[str, set[str]] = {}
    external: dict[str, set[str]] = {}
    for mod, path in mods.items():
        package = mod if path.name == "__init__.py" else mod.rpartition(".")[0]
        inside, outside = set(), set()
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:  # relative: from .x import y
                    up = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                    base = ".".join(up + ([node.module] if node.module else []))
                targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in mods else base for a in node.names]
            else:
                continue
            for t in targets:
                r = resolve(t)
                (inside.add(r) if r else outside.add(t.split(".")[0]))
        inside.discard(mod)
        edges[mod], external[mod] = inside, outside
    return edges, external


def cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:  # the graph is ~200 modules deep at most: recursion is fine
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(edges.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return sorted(out)


FOUND = cycles(import_graph()[0])


def test_no_import_cycles():
    """No group of the project's modules imports itself round (those named in KNOWN_CYCLES aside)."""
    new = [c for c in FOUND if frozenset(c) not in KNOWN_CYCLES]
    assert not new, "import cycles:\n" + "\n".join(" -> ".join(c) for c in new)


def test_known_cycles_are_current():
    """An entry of KNOWN_CYCLES names a cycle that still exists (drop the entry once the cycle is gone)."""
    gone = [sorted(k) for k in KNOWN_CYCLES if sorted(k) not in FOUND]
    assert not gone, f"cycles gone, drop them from KNOWN_CYCLES: {gone}"


def test_layering():
    """dataformat ← generator, method ← bench: no module imports against the Flow."""
    edges, external = import_graph()
    bad = []
    for mod in sorted(edges):
        top = mod.split(".")[0]
        names = {t.split(".")[0]: t for t in edges[mod]} | {t: t for t in external[mod]}
        bad += [f"{mod} imports {names[n]}" for n in sorted(FORBIDDEN[top] & names.keys())]
    assert not bad, "imports against the layering of DESIGN.md's Flow:\n" + "\n".join(bad)


def test_the_graph_sees_lazy_relative_and_from_imports(tmp_path):
    """The reader itself, on a made-up tree: a function-level import, a relative one, a cycle, torch."""
    for rel, text in {"dataformat/__init__.py": "", "dataformat/a.py": "def f():\n    import torch\n",
                      "generator/__init__.py": "", "generator/x.py": "from . import y\n",
                      "generator/y.py": "def g():\n    from generator.x import h\n",
                      "method/__init__.py": "from method import z\n", "method/z.py": "import numpy as np\n",
                      "bench/__init__.py": ""}.items():
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text(text)
    edges, external = import_graph(tmp_path)
    assert edges["generator.x"] == {"generator.y"} and edges["generator.y"] == {"generator.x"}
    assert edges["method"] == {"method.z"} and external["method.z"] == {"numpy"}
    assert external["dataformat.a"] == {"torch"}
    assert cycles(edges) == [["generator.x", "generator.y"]]


def _reachable(edges: dict[str, set[str]], start: str) -> set[str]:
    """Every module ``start`` imports, directly or through others (lazy imports included)."""
    seen, todo = set(), [start]
    while todo:
        for w in edges.get(todo.pop(), ()):
            if w not in seen:
                seen.add(w)
                todo.append(w)
    return seen


def test_the_build_and_the_worker_import_no_exporter():
    """``generator build`` (generator.pipeline.build) and the worker process reach no module of generator.export:
    an exporter's dependencies (pyarrow, webdataset …) are never a build's."""
    edges, _ = import_graph()
    for start in ("generator.pipeline.build", "generator.pipeline.worker"):
        bad = sorted(m for m in _reachable(edges, start) if m.split(".")[:2] == ["generator", "export"])
        assert not bad, f"{start} imports {bad}"


def test_generator_build_help_loads_no_exporter():
    """The command line itself: ``python -m generator build --help`` loads no generator.export module."""
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-X", "importtime", "-m", "generator", "build", "--help"], cwd=REPO,
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    loaded = [line.rsplit("|", 1)[-1].strip() for line in out.stderr.splitlines() if line.startswith("import time:")]
    assert not [m for m in loaded if m.startswith("generator.export")]
    assert "generator.pipeline.build" in loaded
