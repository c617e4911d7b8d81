"""``python -m generator.svbrdf bench|sheet|stats``: the library's cost, a contact sheet, its target fractions.

    bench  [--n 256] [--repeats 5] [--seeds 4]  CPU seconds (time.process_time) to generate one n x n swatch's
                                                 maps, per family (median over seeds x repeats), mixed swatches
                                                 too, beside a yardstick measured in the same process (one n x n
                                                 float64 rfft2 + irfft2 pair) so runs on other machines compare.
    sheet  OUT.png [--n 256] [--seed 0]         one sampled material per family: normal, diffuse, roughness,
                                                 specular and a flash-lit eq. 14 render (preview.py) per row.
    stats  [--count 280] [--mix-fraction 0.3] [--n 256] [--seed 0]
                                                 the targets (stats.py) over materials sampled the way the flat
                                                 sampler does (families in turn); the built dataset's numbers
                                                 come from ``python -m generator materials-stats``.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from generator.svbrdf.families import FAMILY_NAMES
from generator.svbrdf.library import generate_maps, sample_material
from generator.svbrdf.measured import load_table
from generator.svbrdf.preview import contact_row, render_flash
from generator.svbrdf.stats import family_shares, swatch_stats


def _cpu(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t = time.process_time()
        fn()
        times.append(time.process_time() - t)
    return statistics.median(times)


def bench(n: int, repeats: int, seeds: int) -> None:
    load_table()  # parse the JSON once, outside the timings
    x = np.random.default_rng(0).standard_normal((n, n))
    yard = _cpu(lambda: np.fft.irfft2(np.fft.rfft2(x), s=x.shape), max(repeats, 20))
    print(f"yardstick: {n}x{n} rfft2+irfft2 = {yard * 1e3:.2f} ms CPU")
    print(f"{'family':16s} {'ms CPU':>8s} {'x yardstick':>12s}")
    worst = 0.0
    for fam in FAMILY_NAMES:
        per_seed = []
        for s in range(seeds):
            m = sample_material(np.random.default_rng(s), family=fam)
            generate_maps(m, n)  # warm-up
            per_seed.append(_cpu(lambda m=m: generate_maps(m, n), repeats))
        t = statistics.median(per_seed)
        worst = max(worst, max(per_seed))
        print(f"{fam:16s} {t * 1e3:8.1f} {t / yard:12.1f}")
    mixed = []
    for s in range(seeds * 2):
        m = sample_material(np.random.default_rng(100 + s), mix_fraction=1.0)
        mixed.append(_cpu(lambda m=m: generate_maps(m, n), repeats))
    print(f"{'mixed (pairs)':16s} {statistics.median(mixed) * 1e3:8.1f} {statistics.median(mixed) / yard:12.1f}")
    print(f"slowest single material: {max(worst, max(mixed)) * 1e3:.1f} ms CPU (target <= 200 ms)")


def sheet(out: Path, n: int, seed: int) -> None:
    import OpenImageIO as oiio

    rows = []
    for i, fam in enumerate(FAMILY_NAMES):
        maps = generate_maps(sample_material(np.random.default_rng(seed * 1000 + i), family=fam), n).as_dict()
        rows.append(contact_row(maps, render_flash(maps, exposure=2.0)))
    sep = np.full((2, rows[0].shape[1], 3), 255, dtype=np.uint8)
    img = np.concatenate([r for row in rows for r in (row, sep)][:-1], axis=0)
    out.parent.mkdir(parents=True, exist_ok=True)
    o = oiio.ImageOutput.create(str(out))
    o.open(str(out), oiio.ImageSpec(img.shape[1], img.shape[0], 3, "uint8"))
    o.write_image(img)
    o.close()
    print(f"wrote {out} ({len(rows)} families, {n}^2 maps)")


def stats(count: int, mix_fraction: float, n: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    fams, varying, relief = [], 0, 0
    for i in range(count):
        m = sample_material(rng, family=FAMILY_NAMES[i % len(FAMILY_NAMES)], mix_fraction=mix_fraction)
        s = swatch_stats(generate_maps(m, n).as_dict())
        fams.append(m.family)
        varying += s.varying
        relief += s.relief
    shares = family_shares(fams)
    print(f"{count} materials at {n}^2, mix fraction {mix_fraction}:")
    print(f"  spatially varying: {varying / count:.1%} (target >= 90 %)")
    print(f"  relief:            {relief / count:.1%} (target >= 60 %)")
    print(f"  families: {len(shares)} present (target >= 12), largest share {max(shares.values()):.1%} (<= 20 %)")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m generator.svbrdf", description=__doc__.split("\n")[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    b = sub.add_parser("bench", help="CPU cost per swatch, per family")
    b.add_argument("--n", type=int, default=256)
    b.add_argument("--repeats", type=int, default=5)
    b.add_argument("--seeds", type=int, default=4)
    s = sub.add_parser("sheet", help="contact sheet of one material per family")
    s.add_argument("out", type=Path)
    s.add_argument("--n", type=int, default=256)
    s.add_argument("--seed", type=int, default=0)
    t = sub.add_parser("stats", help="target fractions over sampled materials")
    t.add_argument("--count", type=int, default=280)
    t.add_argument("--mix-fraction", type=float, default=0.3)
    t.add_argument("--n", type=int, default=256)
    t.add_argument("--seed", type=int, default=0)
    a = p.parse_args(argv)
    if a.cmd == "bench":
        bench(a.n, a.repeats, a.seeds)
    elif a.cmd == "sheet":
        sheet(a.out, a.n, a.seed)
    else:
        stats(a.count, a.mix_fraction, a.n, a.seed)
    return 0


if __name__ == "__main__":
    sys.exit(main())
