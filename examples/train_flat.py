"""Train the flat multi-image SVBRDF network (thesis §4.6.1) with each loss and score it on held-out swatches.

    python examples/train_flat.py --data data/default --budget-s 120                 # all five losses
    python examples/train_flat.py --loss disentangled --steps 300        # one loss, analytic swatches, no dataset
    python examples/train_flat.py --loss rendering --convention thesis   # the thesis's printed L_R (BRDF values)

Inputs are capture-like images rendered on the fly from the swatch maps (method.material.capture: a flash shot
and hemisphere views, 1/d², exposure, white balance, noise, clip, gamma 2.2, 8 bits; 1–5 views per sample);
the losses are l1 / mixed (L_R + 0.1·L1) / rendering (L_R) / disentangled (L_DR) / integrated (L_IR) in the
loss convention --convention (method.material.conventions), each trained from the same seed and
initialisation. Evaluation: 10 capture-like inputs per held-out swatch, SSIM per map (normals as (n+1)/2), at
the start, every --eval-every-s training seconds and at the end. Writes, per loss, config.json, checkpoint.pt,
losses.csv, evals.csv to --out/<loss>/ (rerunning with the same settings resumes from the checkpoints), and
the figure --out/ssim_vs_time.png: mean SSIM against training seconds per loss, and the final SSIM per map.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import torch  # noqa: E402

from dataformat.atomic import atomic_path  # noqa: E402
from dataformat.channels import MAP_NAMES  # noqa: E402
from method.nets.flat_net import FlatNetConfig  # noqa: E402
from method.train.flat import (  # noqa: E402
    FLAT_LOSSES,
    FlatTask,
    FlatTaskConfig,
    evaluate_flat,
    load_swatches,
    synthetic_swatches,  # noqa: E402
)
from method.train.loop import LoopConfig, train  # noqa: E402

MAPS = (*MAP_NAMES, "mean")


def main(argv=None) -> dict[str, dict[str, float]]:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, help="dataset root with flat swatches; without it, analytic swatches")
    ap.add_argument("--loss", nargs="+", default=list(FLAT_LOSSES), choices=FLAT_LOSSES,
                    help="one or more losses, each trained in its own run (default: all four)")
    ap.add_argument("--convention", default="deschaintre", choices=("deschaintre", "thesis"),
                    help="loss convention (method.material.conventions)")
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--budget-s", type=float, default=None, help="stop after this many training seconds")
    ap.add_argument("--eval-every-s", type=float, default=10.0, help="evaluate every this many training seconds")
    ap.add_argument("--lr", type=float, default=1e-3)
    ap.add_argument("--crop", type=int, default=32)
    ap.add_argument("--widths", type=int, nargs="+", default=[16, 32, 64])
    ap.add_argument("--features", type=int, default=32)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--device", default="auto")
    ap.add_argument("--threads", type=int, default=1, help="torch CPU threads")
    ap.add_argument("--out", type=Path, default=Path("results/examples/train_flat"))
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)

    if args.data is None:
        g = torch.Generator().manual_seed(args.seed)
        train_sw, test_sw, source = synthetic_swatches(16, 64, g), synthetic_swatches(4, 64, g), "analytic swatches"
    else:
        from method.io.dataset import list_scenes

        train_ids = list_scenes(args.data, family="flat", split="train")
        test_ids = list_scenes(args.data, family="flat", split="test") or list_scenes(args.data, "flat", "val")
        if not train_ids or not test_ids:
            raise SystemExit(f"{args.data}: needs flat swatches in the train and test (or val) splits")
        train_sw, test_sw = load_swatches(args.data, train_ids), load_swatches(args.data, test_ids)
        source = {"dataset": str(args.data), "train": train_ids, "test": test_ids}
    net = FlatNetConfig(widths=tuple(args.widths), global_width=args.features, features=args.features,
                        head_width=args.features)
    loop = LoopConfig(seed=args.seed, steps=args.steps, budget_s=args.budget_s, lr=args.lr,
                      eval_every_s=args.eval_every_s, device=args.device)
    curves, finals = {}, {}
    for loss in args.loss:
        task = FlatTask(FlatTaskConfig(loss=loss, convention=args.convention, crop=args.crop, net=net), train_sw,
                        source=source)
        res = train(task, loop, args.out / loss, evaluate=lambda m: evaluate_flat(m, test_sw), progress=True)
        curves[loss], finals[loss] = res.evals, res.evals.iloc[-1].to_dict()
        first = res.evals.iloc[0].to_dict()
        print(f"{loss}: {res.steps} steps, {res.train_s:.1f} s of training")
        for k in MAPS:
            print(f"  SSIM {k:9s}: {first[k]:.3f} (untrained) -> {finals[loss][k]:.3f}")
    _figure(curves, finals, args.out / "ssim_vs_time.png")
    print(f"wrote {args.out / 'ssim_vs_time.png'}")
    return finals


def _figure(curves: dict, finals: dict, path: Path) -> None:
    """Mean SSIM against training seconds per loss (left) and the final SSIM of each map per loss (right)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 3.8))
    for loss, ev in curves.items():
        ax1.plot(ev["wall_s"], ev["mean"], marker=".", label=loss)
    ax1.set(xlabel="training time (s)", ylabel="mean SSIM (held out)", title="SSIM against training time")
    ax1.legend(fontsize=8)
    width = 0.8 / len(finals)
    for i, (loss, f) in enumerate(finals.items()):
        ax2.bar(np.arange(len(MAPS)) + i * width, [f[k] for k in MAPS], width, label=loss)
    ax2.set_xticks(np.arange(len(MAPS)) + 0.4 - width / 2, MAPS)
    ax2.set(ylabel="SSIM (held out)", title="final SSIM per map")
    ax2.legend(fontsize=8)
    fig.tight_layout()
    with atomic_path(path) as tmp:  # the temporary keeps the .png suffix
        fig.savefig(tmp, dpi=110)
    plt.close(fig)

if __name__ == "__main__":
    main()
