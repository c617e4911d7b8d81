"""bench.targets: the targets file is validated strictly, and each kind's arithmetic is the documented one."""

from __future__ import annotations

import math
import re
from pathlib import Path

import pytest

from bench.targets import TARGETS, Target, TargetsError, load_targets, target

GOOD = '[t.a]\nlabel = "x ≤ {bound:g}×"\nop = "<="\nbound = 2\nkind = "relative"\n'


def _load(tmp_path, text: str):
    p = tmp_path / "targets.toml"
    p.write_text(text)
    return load_targets(p)


def test_a_good_file_loads_with_ints_as_floats(tmp_path):
    t = _load(tmp_path, GOOD)["t.a"]
    assert t == Target("t.a", "x ≤ {bound:g}×", "<=", 2.0, "relative") and t.text == "x ≤ 2×"


@pytest.mark.parametrize("edit, message", [
    (GOOD + 'bonud = 1\n', "[t.a]: unknown key 'bonud'"),
    (GOOD.replace('op = "<="\n', ""), "[t.a]: missing key 'op'"),
    (GOOD.replace('"<="', '"=<"'), "[t.a]: op must be one of <=, >=, <, got '=<'"),
    (GOOD.replace('"relative"', '"scaled"'), "[t.a]: kind must be one of absolute, relative, inverse, got 'scaled'"),
    (GOOD.replace("bound = 2", 'bound = "2"'), "[t.a]: bound must be a finite number"),
    (GOOD.replace("bound = 2", "bound = nan"), "[t.a]: bound must be a finite number"),
    (GOOD.replace('"relative"', '"absolute"') + "slack = 1.0\n", "[t.a]: slack applies to relative targets only"),
    (GOOD.replace("{bound:g}", "{limit}"), "[t.a]: label 'x ≤ {limit}×' does not format"),
    ('[t]\nlabel = "x"\n', "[t] must hold one table per target"),
])
def test_errors_name_the_table_and_key(tmp_path, edit, message):
    with pytest.raises(TargetsError, match=re.escape(message)):
        _load(tmp_path, edit)


def test_relative_absolute_and_inverse_arithmetic():
    rel = Target("k", "l", "<=", 1.5, "relative", slack=16.0)
    assert rel.met(46.0, 20.0) and not rel.met(46.5, 20.0)  # 1.5 · 20 + 16 = 46
    assert rel.ratio(46.0, 20.0) == 2.3
    ge = Target("k", "l", ">=", 1.0, "relative")
    assert ge.met(0.5, 0.5) and not ge.met(0.4999, 0.5)
    ab = Target("k", "l", "<=", 0.1, "absolute")
    assert ab.met(0.1) and not ab.met(0.1000001) and ab.ratio(0.05) == 0.5
    inv = Target("k", "l", ">=", 5.0, "inverse")  # speed-up: reference seconds / measured seconds
    assert inv.met(0.2, 1.0) and not inv.met(0.25, 1.0) and inv.ratio(0.25, 1.0) == 4.0
    assert not rel.met(math.nan, 1.0) and not ab.met(math.nan) and not inv.met(1.0, math.nan)


def test_millimetre_labels():
    assert Target("k", "ATE ≤ {bound_mm:g} mm", "<=", 0.005, "absolute").text == "ATE ≤ 5 mm"


def test_the_repository_file_holds_every_target_the_tracks_read():
    keys = set()
    for py in (Path(__file__).resolve().parents[2] / "bench").rglob("*.py"):
        keys |= set(re.findall(r'target\(\s*f?"([a-z_]+\.[A-Za-z_{}]+)"', py.read_text()))
    keys = {k.replace("{name}", n) for k in keys for n in ("L_IR", "L_DR")} if any("{" in k for k in keys) else keys
    keys = {k for k in keys if "{" not in k}
    assert keys and keys <= set(TARGETS), sorted(keys - set(TARGETS))
    with pytest.raises(KeyError, match="'geometry.nope' is not a target of"):
        target("geometry.nope")
