"""Our own seeded mutators for the fuzz suite: dataset definitions (TOML text) and dataset folders.

Every mutation is a pure function of a ``numpy.random.Generator``, so a failing case is reproduced from its seed
and index alone (the test prints both). Dataset mutations say what a correct tool must do with them
(:class:`Mutation.expect`):

- ``"verify"``: the content is wrong but every checksum, the manifest and the seal are consistent (a tamperer who
  knows the format, or a renderer bug): ``generator verify`` must report it;
- ``"refuse"``: the seal, the manifest or a path is broken: verify must report it **and** every reader (the
  loaders, the three exports) must refuse it with one line.
"""

from __future__ import annotations

import json
import re
import shutil
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dataformat import checksums, read_exr, write_exr
from dataformat.seal import UNSEALED, seal

# ------------------------------------------------------------------------------------------------ definitions

EDGE_VALUES = ["0", "-1", "1", "2", "3", "64", "65", "9223372036854775808", "1e308", "-0.0", "nan", "inf", "-inf",
               '""', '"x"', '"tiny\\n"', '"../x"', '"a b"', "true", "false", "[]", "[1]", "[3, 1]", "[0, 0]",
               "{}", "{ a = 1 }", "1979-05-27", "0.5", "1.5", "16", "8193", '"ünïcode"']
"""Values put into a field: types TOML has, limits of our ranges, and strings a path or a name must not hold."""


def _lines(text: str) -> list[str]:
    return text.splitlines()


def mutate_definition(text: str, rng: np.random.Generator) -> tuple[str, str]:
    """One mutation of a definition's TOML text: (label, new text)."""
    lines = _lines(text)
    fields = [i for i, line in enumerate(lines) if re.match(r"\s*[A-Za-z_]+\s*=", line)]
    tables = [i for i, line in enumerate(lines) if line.strip().startswith("[")]
    op = rng.integers(0, 9)
    if op == 0 and fields:  # a field gets an edge value
        i = int(rng.choice(fields))
        key = lines[i].split("=")[0].strip()
        value = str(rng.choice(EDGE_VALUES))
        lines[i] = f"{key} = {value}"
        return f"edge value: {key} = {value}", "\n".join(lines) + "\n"
    if op == 1 and fields:  # a field is removed
        i = int(rng.choice(fields))
        label = f"field dropped: {lines[i].strip()}"
        del lines[i]
        return label, "\n".join(lines) + "\n"
    if op == 2 and tables:  # a table is removed, or renamed
        i = int(rng.choice(tables))
        if rng.random() < 0.5:
            label = f"table dropped: {lines[i]}"
            j = next((k for k in tables if k > i), len(lines))
            del lines[i:j]
        else:
            label = f"table renamed: {lines[i]}"
            lines[i] = "[" + str(rng.choice(["room", "flats", "render.x", "splits.train", ""])) + "]"
        return label, "\n".join(lines) + "\n"
    if op == 3:  # an unknown field
        i = int(rng.integers(0, len(lines) + 1))
        lines.insert(i, f"{rng.choice(['extra', 'samples', 'seed', 'count'])}x = 1")
        return "unknown field: x", "\n".join(lines) + "\n"
    if op == 4:  # duplicated line (TOML refuses a key defined twice)
        i = int(rng.integers(0, len(lines)))
        lines.insert(i, lines[i])
        return f"line duplicated: {lines[i].strip()}", "\n".join(lines) + "\n"
    if op == 5:  # bytes: truncated, NUL, invalid UTF-8 (as surrogate escapes written as bytes by the caller)
        cut = int(rng.integers(0, len(text)))
        return f"truncated: at {cut}", text[:cut]
    if op == 6:  # deep nesting
        depth = int(rng.choice([10, 200, 2000]))
        return f"deep nesting: {depth}", text + "deep = " + "{ a = " * depth + "1" + " }" * depth + "\n"
    if op == 7:  # a split that no longer sums to 1, or a count of 0 everywhere
        if rng.random() < 0.5:
            train = rng.choice(["0.3", "0.99", "1.5"])
            return "splits not summing to 1: x", re.sub(r"train = [0-9.]+", f"train = {train}", text)
        return "no scenes: x", re.sub(r"count = \d+", "count = 0", text)
    # op 8: random printable garbage line
    junk = "".join(chr(int(c)) for c in rng.integers(32, 127, int(rng.integers(1, 40))))
    lines.insert(int(rng.integers(0, len(lines) + 1)), junk)
    return f"junk line: {junk!r}", "\n".join(lines) + "\n"


# ------------------------------------------------------------------------------------------------ datasets


@dataclass(frozen=True)
class Mutation:
    label: str
    expect: str
    """"verify" (content; verify must flag it) or "refuse" (verify and every reader must refuse it)."""
    apply: Callable[[Path], None]


def _records(root: Path) -> list[dict]:
    return [json.loads(x) for x in (root / "manifest.jsonl").read_text().splitlines() if x.strip()]


def _write_records(root: Path, recs: list[dict]) -> None:
    (root / "manifest.jsonl").write_text("".join(json.dumps(r, sort_keys=True) + "\n" for r in recs))


def reseal(root: Path) -> None:
    """Checksums, SHA256SUMS and the seal made consistent with the files as they are (what a tamperer who knows the
    format would do), so that only the content is wrong."""
    recs = _records(root)
    for r in recs:
        try:
            f = root / r["file"]
            if f.is_file():
                r["sha256"] = checksums.sha256_file(f)
        except (TypeError, KeyError):
            pass
    _write_records(root, recs)
    info = json.loads((root / "dataset.json").read_text())
    seal(root, {k: v for k, v in info.items() if k != "seal"})


def _pixels(change: Callable[[dict[str, np.ndarray], dict], dict[str, np.ndarray]], pick: str = "room",
            half: bool = False) -> Callable[[Path], None]:
    """Rewrite one frame's channels through ``change(channels, record)``, then reseal."""

    def apply(root: Path) -> None:
        recs = _records(root)
        r = next(r for r in recs if r["family"] == pick)
        f = root / r["file"]
        from dataformat import read_exr_header

        _, attrs = read_exr_header(f)
        ch = change(read_exr(f), r)
        write_exr(f, ch, half=tuple(ch) if half else (), attributes=attrs)
        reseal(root)

    return apply


def _set(pass_channel: str, value: float, where: str = "one") -> Callable:
    def change(ch, r):
        a = ch[pass_channel].copy()
        if where == "one":
            a[1, 2] = value
        else:
            a[:] = value
        ch[pass_channel] = a
        return ch

    return change


def _record_edit(edit: Callable[[dict], None], *, seal_it: bool) -> Callable[[Path], None]:
    def apply(root: Path) -> None:
        recs = _records(root)
        edit(recs[0])
        _write_records(root, recs)
        if seal_it:
            info = json.loads((root / "dataset.json").read_text())
            seal(root, {k: v for k, v in info.items() if k != "seal"})

    return apply


def _raw(edit: Callable[[Path], None]) -> Callable[[Path], None]:
    return edit


def _corrupt_bytes(rng: np.random.Generator) -> Callable[[Path], None]:
    how = int(rng.integers(0, 4))

    def apply(root: Path) -> None:
        r = next(r for r in _records(root) if r["family"] == "room")
        f = root / r["file"]
        data = bytearray(f.read_bytes())
        n = len(data)
        if how == 0:
            data = data[: int(rng.integers(1, n - 1))]
        elif how == 1:
            for i in rng.integers(n // 4, n, 16):
                data[int(i)] ^= 0xFF
        elif how == 2:
            data[n // 3: n // 3 + 400] = bytes(400)
        else:
            data = data[:300] + bytes(rng.integers(0, 256, n - 300, dtype=np.uint8))
        f.write_bytes(bytes(data))
        reseal(root)  # the bytes are consistent with every checksum: only decoding can tell

    return apply


def dataset_mutations(rng: np.random.Generator) -> list[Mutation]:
    """One of every kind, each with its parameters drawn from ``rng`` (the suite draws this list repeatedly)."""
    d = "depth.Z"
    out = [
        Mutation("NaN depth everywhere", "verify", _pixels(_set(d, float("nan"), "all"))),
        Mutation("one NaN depth", "verify", _pixels(_set(d, float("nan")))),
        Mutation("R = +inf", "verify", _pixels(_set("R", float("inf")))),
        Mutation("negative depth", "verify", _pixels(_set(d, -float(rng.uniform(0.01, 5))))),
        Mutation("diffuse > 1", "verify", _pixels(_set("diffuse.G", 1.0 + float(rng.uniform(0.01, 3))))),
        Mutation("roughness < 0", "verify", _pixels(_set("roughness.Y", -float(rng.uniform(0.01, 1))))),
        Mutation("fractional instance", "verify", _pixels(_set("instance.Y", 2.5))),
        Mutation("32x24 frame", "verify", _pixels(lambda ch, r: {k: np.ascontiguousarray(v[:24, :32])
                                                                   for k, v in ch.items()})),
        Mutation("transposed frame", "verify", _pixels(lambda ch, r: {k: np.ascontiguousarray(v.T)
                                                                        for k, v in ch.items()})),
        Mutation("half-float channels", "verify", _pixels(lambda ch, r: ch, half=True)),
        Mutation("value outside the recorded range", "verify",
                 _pixels(_set("specular.R", float(rng.uniform(0.7, 0.99))), pick="room")),
        Mutation("a pass's channel dropped", "verify", _pixels(lambda ch, r: {k: v for k, v in ch.items()
                                                                               if k != "roughness.Y"})),
        Mutation("corrupt EXR bytes", "verify", _corrupt_bytes(rng)),
        Mutation("dataset.json = []", "refuse", _raw(lambda root: (root / "dataset.json").write_text("[]"))),
        Mutation("dataset.json not JSON", "refuse", _raw(lambda root: (root / "dataset.json").write_text("{"))),
        Mutation("dataset.json without seal", "refuse", _raw(lambda root: (root / "dataset.json").write_text(
            json.dumps({k: v for k, v in json.loads((root / "dataset.json").read_text()).items() if k != "seal"})))),
        Mutation("unsealed marker (killed build)", "refuse",
                 _raw(lambda root: (root / UNSEALED).write_text('{"name": "tiny", "started": "x"}'))),
        Mutation("manifest line appended after the seal", "refuse",
                 _raw(lambda root: (root / "manifest.jsonl").write_text(
                     (root / "manifest.jsonl").read_text() + (root / "manifest.jsonl").read_text().splitlines()[0]
                     + "\n"))),
        Mutation("scene_id ../scenes/room_0000, sealed", "refuse",
                 _record_edit(lambda r: r.update(scene_id="../scenes/" + r["scene_id"]), seal_it=True)),
        Mutation("scene_id with a slash, sealed", "refuse",
                 _record_edit(lambda r: r.update(scene_id="room/" + r["scene_id"]), seal_it=True)),
        Mutation("absolute file, sealed", "refuse",
                 _record_edit(lambda r: r.update(file=str(Path("/etc/hostname"))), seal_it=True)),
        Mutation("file ../../x, sealed", "refuse",
                 _record_edit(lambda r: r.update(file="scenes/../../" + r["file"]), seal_it=True)),
        Mutation("frame = -1, sealed", "refuse", _record_edit(lambda r: r.update(frame=-1), seal_it=True)),
        Mutation("passes not a list, sealed", "refuse", _record_edit(lambda r: r.update(passes="rgb"),
                                                                     seal_it=True)),
        Mutation("scene.json edited after the seal", "refuse",
                 _raw(lambda root: (root / "scenes" / "room_0000" / "scene.json").write_text("{}"))),
        Mutation("cameras.json deleted", "refuse",
                 _raw(lambda root: (root / "scenes" / "room_0000" / "cameras.json").unlink())),
        Mutation("a frame deleted", "refuse", _raw(lambda root: (root / _records(root)[0]["file"]).unlink())),
        Mutation("manifest deleted", "refuse", _raw(lambda root: (root / "manifest.jsonl").unlink())),
        Mutation("SHA256SUMS deleted", "refuse", _raw(lambda root: (root / "SHA256SUMS").unlink())),
        Mutation("scenes/ is a symlink out of the dataset", "refuse", _raw(_symlink_scenes)),
    ]
    return out


def _symlink_scenes(root: Path) -> None:
    outside = root.parent / (root.name + "-outside")
    shutil.move(root / "scenes", outside)
    (root / "scenes").symlink_to(outside, target_is_directory=True)
