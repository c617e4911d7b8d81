"""The materials of a built dataset, measured from its files: the material targets and the card's contact sheet.

Read from ``data/<name>/``: the manifest, each scene's scene.json (material families) and its frame EXRs.

Targets (default dataset):
    * flat swatches: >= 90 % spatially varying and >= 60 % with relief (``generator.svbrdf.stats`` defines both),
      >= 12 material families present and none above 20 % of the swatches;
    * rooms: >= 60 % of the visible room surfaces textured. A surface is one (scene, instance) seen in at least
      MIN_SURFACE_PIXELS pixels over the scene's frames; it is textured when its ``diffuse`` pass varies over those
      pixels: a per-channel standard deviation >= VARYING_STD (the diffuse pass is the material parameter at the
      pixel centre, independent of lighting, so a constant material has deviation 0).

The contact sheet (``contact_sheet.png``, in the card): one cell per swatch — its normal ((n + 1) / 2), diffuse,
roughness and specular maps (sRGB-encoded) and a flash-lit render of them with the benchmark's BRDF (thesis
eq. 14 in numpy, ``generator.svbrdf.preview.render_flash``; not Cycles), each shown at THUMB x THUMB pixels (box
averages of the stored maps; normals renormalised), CELLS_PER_ROW cells per row, in scene order.

``python -m generator materials data/<name>`` prints the numbers.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dataformat import MAP_NAMES, PASS_CHANNELS, FrameRecord, atomic_path, layout, read_exr, read_manifest
from generator.svbrdf.preview import contact_row, render_flash
from generator.svbrdf.stats import VARYING_STD, family_shares, swatch_stats

__all__ = ["MIN_SURFACE_PIXELS", "MaterialReport", "measure", "write_contact_sheet"]

MIN_SURFACE_PIXELS = 100
THUMB = 64
CELLS_PER_ROW = 4
SHEET = "contact_sheet.png"
"""File name of the contact sheet in the dataset folder."""


@dataclass(frozen=True)
class MaterialReport:
    swatches: int
    varying: float
    """Fraction of swatches with spatially varying maps."""
    relief: float
    """Fraction of swatches with relief."""
    family_shares: dict[str, float]
    """Material family -> fraction of the swatches."""
    mixed: float
    """Fraction of swatches that are pairwise mixes."""
    room_surfaces: int
    """Visible room surfaces (scene, instance) with >= MIN_SURFACE_PIXELS pixels."""
    room_textured: float
    """Fraction of them whose diffuse varies; nan without rooms."""

    def lines(self) -> list[str]:
        """The targets as text lines (with the targets in brackets)."""
        fam = self.family_shares
        top = max(fam.values()) if fam else float("nan")
        return [
            f"flat swatches: {self.swatches}, mixed {self.mixed:.1%}",
            f"spatially varying: {self.varying:.1%} (target >= 90 %)",
            f"relief: {self.relief:.1%} (target >= 60 %)",
            f"material families: {len(fam)} present (target >= 12), largest share {top:.1%} (target <= 20 %)",
            f"room surfaces textured: {self.room_textured:.1%} of {self.room_surfaces} visible (target >= 60 %)",
        ]


def _maps(ch: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The four maps of a swatch frame, (H, W, C) each."""
    return {p: np.stack([ch[c] for c in PASS_CHANNELS[p]], axis=-1) for p in MAP_NAMES}


def _flat_records(root: Path) -> list[FrameRecord]:
    recs = [r for r in read_manifest(root / layout.MANIFEST, strict=True) if r.family == "flat"]
    return sorted(recs, key=lambda r: r.scene_id)


def _material(root: Path, scene_id: str) -> dict:
    return json.loads((root / layout.scene_file(scene_id)).read_text())["material"]


def measure(root: str | Path) -> MaterialReport:
    """Measure the targets on a built dataset folder (module docstring)."""
    root = Path(root)
    fams, varying, relief, mixed = [], 0, 0, 0
    flats = _flat_records(root)
    for r in flats:
        s = swatch_stats(_maps(read_exr(root / r.file)))
        m = _material(root, r.scene_id)
        fams.append(m["family"])
        varying += s.varying
        relief += s.relief
        mixed += m.get("mix") is not None
    n = max(len(flats), 1)
    surfaces = textured = 0
    rooms: dict[str, list[FrameRecord]] = {}
    for r in read_manifest(root / layout.MANIFEST, strict=True):
        if r.family == "room":
            rooms.setdefault(r.scene_id, []).append(r)
    for recs in rooms.values():
        inst, diff = [], []
        for r in recs:
            ch = read_exr(root / r.file)
            inst.append(ch["instance.Y"].ravel())
            diff.append(np.stack([ch[c] for c in PASS_CHANNELS["diffuse"]], axis=-1).reshape(-1, 3))
        inst_all, diff_all = np.concatenate(inst), np.concatenate(diff)
        for i in np.unique(inst_all):
            sel = inst_all == i
            if i == 0 or sel.sum() < MIN_SURFACE_PIXELS:
                continue
            surfaces += 1
            textured += float(diff_all[sel].std(axis=0).max()) >= VARYING_STD
    return MaterialReport(
        swatches=len(flats),
        varying=varying / n,
        relief=relief / n,
        family_shares=family_shares(fams) if fams else {},
        mixed=mixed / n,
        room_surfaces=surfaces,
        room_textured=textured / surfaces if surfaces else float("nan"),
    )


def _thumb(x: np.ndarray, size: int) -> np.ndarray:
    """Box average (H, W, C) -> (size, size, C) when H is a multiple of size, else nearest texels."""
    H = x.shape[0]
    if H % size == 0:
        k = H // size
        return x.reshape(size, k, size, k, -1).mean(axis=(1, 3))
    idx = (np.arange(size) * H) // size
    return x[idx][:, idx]


def write_contact_sheet(root: str | Path, out: str | Path | None = None) -> Path | None:
    """Write the contact sheet PNG (module docstring) atomically; None (nothing written) without flat swatches."""
    import OpenImageIO as oiio

    root = Path(root)
    flats = _flat_records(root)
    if not flats:
        return None
    cells = []
    for r in flats:
        maps = _maps(read_exr(root / r.file))
        render = render_flash(maps, distance=1.0, exposure=2.0)
        small = {k: _thumb(v.astype(np.float64), THUMB) for k, v in maps.items()}
        small["normal"] /= np.maximum(np.linalg.norm(small["normal"], axis=-1, keepdims=True), 1e-12)
        cells.append(contact_row(small, _thumb(render, THUMB)))
    h, w, _ = cells[0].shape
    gap = 8
    rows = []
    for i in range(0, len(cells), CELLS_PER_ROW):
        row = cells[i : i + CELLS_PER_ROW]
        row += [np.full_like(cells[0], 255)] * (CELLS_PER_ROW - len(row))
        sep = np.full((h, gap, 3), 255, dtype=np.uint8)
        rows.append(np.concatenate([x for c in row for x in (c, sep)][:-1], axis=1))
    hsep = np.full((gap // 2, rows[0].shape[1], 3), 255, dtype=np.uint8)
    img = np.ascontiguousarray(np.concatenate([x for r in rows for x in (r, hsep)][:-1], axis=0))
    path = Path(out) if out is not None else root / SHEET
    with atomic_path(path) as tmp:
        o = oiio.ImageOutput.create(str(tmp))
        if o is None or not o.open(str(tmp), oiio.ImageSpec(img.shape[1], img.shape[0], 3, "uint8")):
            raise OSError(f"{path}: cannot write PNG ({oiio.geterror()})")
        o.write_image(img)
        o.close()
    return path
