"""Run once over built datasets: every scene.json decodes with the spec classes and re-encodes to identical bytes;
with ``--replan``, the dataset's stored definition (dataset.json) re-planned gives every scene.json byte for byte.

    .venv/bin/python tests/generator/spec/roundtrip_datasets.py data/default data/scan
    .venv/bin/python tests/generator/spec/roundtrip_datasets.py --replan data/default

Prints, per dataset, the scenes read, identical and differing (exit status 1 if any differ or fail to decode).
"""

from __future__ import annotations

import sys
from collections import Counter
from pathlib import Path

from generator.definition import definition_from_dict
from generator.pipeline.build import plan_scenes
from generator.spec import SceneSpec


def roundtrip(dataset: Path) -> tuple[int, list[str], Counter]:
    """(scenes read, the ones that differ or fail, kinds seen by class name)."""
    files = sorted(dataset.glob("scenes/*/scene.json"))
    bad, kinds = [], Counter()
    for f in files:
        text = f.read_text()
        try:
            spec = SceneSpec.from_json(text)
        except ValueError as e:
            bad.append(f"{f}: {e}")
            continue
        if spec.to_json() != text:
            bad.append(f"{f}: re-encoded bytes differ")
        if spec.family == "room":
            kinds.update(type(p).__name__ for o in spec.objects for p in o.parts)
            kinds.update(type(light).__name__ for light in spec.lights)
            kinds.update(type(m).__name__ for m in spec.materials.values())
            kinds.update(type(m.texture).__name__ for m in spec.materials.values() if m.texture is not None)
    return len(files), bad, kinds


def replan(dataset: Path) -> tuple[int, list[str]]:
    """(scenes planned, the ones whose planned scene.json differs from the one on disk or is missing)."""
    import json

    defn = definition_from_dict(json.loads((dataset / "dataset.json").read_text())["definition"], str(dataset))
    plans = plan_scenes(defn)
    bad = []
    for plan in plans:
        f = dataset / "scenes" / plan.scene_id / "scene.json"
        if not f.is_file() or f.read_text() != plan.spec_json:
            bad.append(f"{f}: planned bytes differ" if f.is_file() else f"{f}: missing")
    return len(plans), bad


def main(argv: list[str]) -> int:
    status = 0
    if argv[:1] == ["--replan"]:
        for arg in argv[1:]:
            n, bad = replan(Path(arg))
            print(f"{arg}: {n} scenes re-planned, {n - len(bad)} byte-identical to scene.json, {len(bad)} differ")
            for line in bad[:20]:
                print(f"  {line}")
            status |= bool(bad) or n == 0
        return status
    for arg in argv:
        n, bad, kinds = roundtrip(Path(arg))
        print(f"{arg}: {n} scene.json read, {n - len(bad)} byte-identical, {len(bad)} differ")
        print(f"  kinds: {dict(sorted(kinds.items()))}")
        for line in bad[:20]:
            print(f"  {line}")
        status |= bool(bad) or n == 0
    return status


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
