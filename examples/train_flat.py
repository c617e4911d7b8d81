"""Train the flat multi-image SVBRDF network (thesis §4.6.1) and score it on held-out swatches.

    python examples/train_flat.py --data data/default --loss integrated --budget-s 120
    python examples/train_flat.py --loss disentangled --steps 300        # analytic swatches, no dataset

Inputs are rendered on the fly from the swatch maps (1–5 views per sample, random light/view); the loss is
one of l1 / rendering (L_R) / disentangled (L_DR) / integrated (L_IR). Evaluation: 10 input renders per
held-out swatch, SSIM per map (normals as (n+1)/2). Writes config.json, checkpoint.pt, losses.csv,
evals.csv to --out; rerunning with the same settings resumes from the checkpoint.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import torch  # noqa: E402

from method.nets.flat_net import FlatNetConfig  # noqa: E402
from method.train.flat import FLAT_LOSSES, FlatTask, FlatTaskConfig, evaluate_flat, load_swatches  # noqa: E402
from method.train.flat import synthetic_swatches  # noqa: E402
from method.train.loop import LoopConfig, train  # noqa: E402


def main(argv=None) -> dict[str, float]:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, help="dataset root with flat swatches; without it, analytic swatches")
    ap.add_argument("--loss", default="integrated", choices=FLAT_LOSSES)
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--budget-s", type=float, default=None, help="stop after this many training seconds")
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
    task = FlatTask(FlatTaskConfig(loss=args.loss, crop=args.crop, net=net), train_sw, source=source)
    loop = LoopConfig(seed=args.seed, steps=args.steps, budget_s=args.budget_s, lr=args.lr, device=args.device)
    res = train(task, loop, args.out, evaluate=lambda m: evaluate_flat(m, test_sw), progress=True)
    final = res.evals.iloc[-1].to_dict()
    first = res.evals.iloc[0].to_dict()
    print(f"{res.steps} steps, {res.train_s:.1f} s of training ({args.loss})")
    for k in ("normal", "diffuse", "roughness", "specular", "mean"):
        print(f"  SSIM {k:9s}: {first[k]:.3f} (untrained) -> {final[k]:.3f}")
    return final


if __name__ == "__main__":
    main()
