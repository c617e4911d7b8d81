"""``python -m generator compare A B``: do two builds of one definition agree in their labels?

Same definition + same generator ⇒ the same scene specs byte for byte, and the same label passes pixel for pixel
(DESIGN.md "Determinism": depth, the material AOVs and the indices are identical between processes; the beauty
differs by ~1e-5). So two sealed builds ``A`` and ``B`` are compared as:

- the scenes' small files (scene.json, meta.json, cameras.json, exposure.json) byte for byte;
- the frames each has (same (scene_id, frame) keys), and each frame's manifest record field by field except what
  a build measures on its own (:data:`OWN_FIELDS`: wall and CPU seconds, and the hashes and sizes of files whose
  bytes carry the beauty or a date), with the ``rgb`` range left to the beauty comparison;
- every EXR channel but the beauty's pixel for pixel (NaN equal to NaN), the header's camera and exposure
  attributes exactly, and the beauty (``R G B``) within ``beauty_rtol`` of the larger magnitude (reported either way);
- dataset.json's definition, scenes, splits and pass summary.

Reading goes through :class:`dataformat.DatasetReader`, so both must be sealed.
"""

from __future__ import annotations

import dataclasses
import os
import sys
from pathlib import Path

import numpy as np

from dataformat import EXPOSURE_ATTRIBUTE, PASS_CHANNELS, DatasetReader, FrameRecord, layout, read_exr, read_exr_header
from dataformat.cameras import EXR_CAMERA_ATTRIBUTES

__all__ = ["OWN_FIELDS", "Comparison", "compare_builds", "report"]

OWN_FIELDS = ("seconds", "cpu_seconds", "sha256", "bytes", "preview_sha256")
"""Record fields each build measures on its own: timings, and the bytes of an EXR (its header's date, its beauty)
and of the beauty's preview."""
INFO_FIELDS = ("definition", "scenes", "splits", "passes")
"""dataset.json fields two builds of one definition share."""
BEAUTY = PASS_CHANNELS["rgb"]


@dataclasses.dataclass(frozen=True)
class Comparison:
    """What :func:`compare_builds` found.

    Attributes:
        differences: one line per disagreement (file or frame, field or channel, both values); empty: they agree.
        frames: frames compared pixel by pixel.
        label_channels: label channels compared (summed over frames).
        beauty_max_rel: the largest |A − B| / max(|A|, |B|, 1e-6) over every beauty pixel (0.0 without beauty).
    """

    differences: tuple[str, ...]
    frames: int
    label_channels: int
    beauty_max_rel: float

    @property
    def agree(self) -> bool:
        return not self.differences


def _record_fields(r: FrameRecord) -> dict:
    out = {k: v for k, v in r.to_json().items() if k not in OWN_FIELDS}
    if out.get("ranges"):
        out["ranges"] = {p: v for p, v in out["ranges"].items() if p != "rgb"}
    return out


def _scene_files(scene_id: str) -> tuple[str, ...]:
    return (layout.scene_file(scene_id), layout.meta_file(scene_id), layout.cameras_file(scene_id),
            layout.exposure_file(scene_id))


def _compare_frame(a: Path, b: Path, where: str, beauty_rtol: float, out: list[str]) -> tuple[int, float]:
    """Pixels and header of one frame in both builds; differences go to ``out``. Returns (label channels, beauty
    max relative difference)."""
    ca, cb = read_exr(a), read_exr(b)
    if sorted(ca) != sorted(cb):
        out.append(f"{where}: channels {sorted(ca)} != {sorted(cb)}")
    labels, beauty = 0, 0.0
    for name in sorted(set(ca) & set(cb)):
        x, y = ca[name], cb[name]
        if x.shape != y.shape or x.dtype != y.dtype:
            out.append(f"{where}: {name} is {x.dtype}{x.shape} in A, {y.dtype}{y.shape} in B")
        elif name in BEAUTY:
            rel = np.abs(x.astype(np.float64) - y) / np.maximum(np.maximum(np.abs(x), np.abs(y)), 1e-6)
            worst = float(np.nanmax(rel)) if rel.size else 0.0
            beauty = max(beauty, worst)
            if worst > beauty_rtol:
                out.append(f"{where}: beauty {name} differs by {worst:.3g} (relative; tolerance {beauty_rtol:g})")
        else:
            labels += 1
            differ = ~((x == y) | (np.isnan(x) & np.isnan(y)))
            if differ.any():
                r, c = np.argwhere(differ)[0]
                out.append(f"{where}: {name} differs at {int(differ.sum())} pixels, first (row {r}, col {c}): "
                           f"{x[r, c]!r} != {y[r, c]!r}")
    ha, hb = read_exr_header(a)[1], read_exr_header(b)[1]
    for key in (*EXR_CAMERA_ATTRIBUTES, EXPOSURE_ATTRIBUTE):
        va, vb = ha.get(key), hb.get(key)
        if (va is None) != (vb is None) or (va is not None and not np.array_equal(np.asarray(va), np.asarray(vb))):
            out.append(f"{where}: header attribute {key} {va!r} != {vb!r}")
    return labels, beauty


def compare_builds(a: str | os.PathLike, b: str | os.PathLike, *, beauty_rtol: float = 1e-3) -> Comparison:
    """Compare two sealed builds of one definition (module docstring).

    Args:
        a, b: the dataset folders.
        beauty_rtol: the largest relative beauty difference that still agrees.
    """
    ra, rb = DatasetReader(a), DatasetReader(b)
    out: list[str] = []
    for key in INFO_FIELDS:
        if ra.info.get(key) != rb.info.get(key):
            out.append(f"{layout.DATASET_JSON}: {key} differs")
    recs_a = {r.key: r for r in ra.records}
    recs_b = {r.key: r for r in rb.records}
    for only, there in ((sorted(recs_a.keys() - recs_b.keys()), "A"), (sorted(recs_b.keys() - recs_a.keys()), "B")):
        out += [f"{layout.frame_file(*k)}: only in {there}" for k in only]
    for sid in sorted({k[0] for k in recs_a} & {k[0] for k in recs_b}):
        for rel in _scene_files(sid):
            pa, pb = ra.path(rel), rb.path(rel)
            if pa.is_file() != pb.is_file():
                out.append(f"{rel}: only in {'A' if pa.is_file() else 'B'}")
            elif pa.is_file() and pa.read_bytes() != pb.read_bytes():
                out.append(f"{rel}: differs")
    frames, labels, beauty = 0, 0, 0.0
    for k in sorted(recs_a.keys() & recs_b.keys()):
        x, y = recs_a[k], recs_b[k]
        fa, fb = _record_fields(x), _record_fields(y)
        for field in sorted(fa.keys() | fb.keys()):
            if fa.get(field) != fb.get(field):
                out.append(f"{layout.MANIFEST}: {k[0]} frame {k[1]}: {field} {fa.get(field)!r} != {fb.get(field)!r}")
        n, worst = _compare_frame(ra.path(x.file), rb.path(y.file), x.file, beauty_rtol, out)
        frames, labels, beauty = frames + 1, labels + n, max(beauty, worst)
    return Comparison(tuple(out), frames, labels, beauty)


def report(a: Path, b: Path, *, beauty_rtol: float) -> int:
    """Print the comparison (each difference, then one summary line); 0 when the builds agree, else 1."""
    res = compare_builds(a, b, beauty_rtol=beauty_rtol)
    for line in res.differences:
        print(line)
    verdict = "agree" if res.agree else f"differ in {len(res.differences)} place(s)"
    print(f"{a} and {b} {verdict}: {res.frames} frames, {res.label_channels} label channels compared pixel for "
          f"pixel; beauty within {res.beauty_max_rel:.3g} (relative)", file=sys.stdout if res.agree else sys.stderr)
    return 0 if res.agree else 1

