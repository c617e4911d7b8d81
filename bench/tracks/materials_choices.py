"""Cheap val-split experiments behind the materials track's design choices (crop geometry, input transform,
normal weight, capacity): one flat run on a few train swatches, scored on the first val swatches at full
resolution with the track's capture-like inputs, SSIM per map. The figures and their commands are logged in
docs/benchmark.md (materials section).

``--step-cost PROFILES`` instead measures CPU seconds per training step of each named materials profile and loss
(:func:`step_cost`: 8 train swatches, ``--steps`` timed steps after one warm-up; the ``full`` profile 2 steps).

Usage (one thread; one line per run on stdout, a CSV row with ``--csv``):
    python -m bench.tracks.materials_choices data/default --steps 400 --geometry window --input linear \
        --normal-weight 10 [--loss l1] [--widths 4,8,16] [--features 8] [--crop 64] [--train 32] [--val 4]
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path


def step_cost(data: str, profiles: list[str], steps: int) -> list[dict]:
    """CPU seconds (``time.process_time``, one thread) per optimiser step of each profile's flat task and loss."""
    import torch

    import bench.tracks.materials as mt
    from method.train import FlatTask, load_swatches
    from method.train.loop import step_generator

    torch.set_num_threads(1)
    sw = load_swatches(data, mt.usable_scenes(Path(data))["flat"]["train"][:8])
    cpu = torch.device("cpu")
    rows = []
    for name in profiles:
        prof = mt.PROFILES[name]
        n = 2 if name == "full" else steps
        for row in prof.losses:
            task = FlatTask(mt._flat_task_config(prof, mt.TRAINED[row][0], sw["diffuse"].shape[-1]), sw)
            torch.manual_seed(0)
            model = task.build_model()
            opt = torch.optim.Adam(model.parameters(), lr=prof.lr)
            task.loss(model, step_generator(0, 0), cpu).backward()  # warm-up
            t = time.process_time()
            for s in range(1, n + 1):
                loss = task.loss(model, step_generator(0, s), cpu)
                opt.zero_grad()
                loss.backward()
                opt.step()
            rows.append({"profile": name, "loss": row, "cpu_s_per_step": (time.process_time() - t) / n, "steps": n,
                         "params": sum(p.numel() for p in model.parameters())})
            print(json.dumps(rows[-1]), flush=True)
    return rows


def main(argv: list[str] | None = None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("data")
    p.add_argument("--steps", type=int, default=400)
    p.add_argument("--loss", default="l1")
    p.add_argument("--geometry", default="window", choices=("window", "whole"))
    p.add_argument("--input", default="linear", choices=("unit", "linear"))
    p.add_argument("--normal-weight", type=float, default=1.0)
    p.add_argument("--widths", default="4,8,16")
    p.add_argument("--features", type=int, default=8)
    p.add_argument("--crop", type=int, default=64)
    p.add_argument("--batch", type=int, default=2)
    p.add_argument("--lr", type=float, default=1e-3)
    p.add_argument("--train", type=int, default=32, help="first N train swatches")
    p.add_argument("--val", type=int, default=4, help="first N val swatches")
    p.add_argument("--views", type=int, default=10)
    p.add_argument("--score-split", default="val", choices=("val", "train"),
                   help="train: score the first --val training swatches (an overfit check)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--maps", default="normal,diffuse,roughness,specular",
                   help="maps the l1 loss holds (a subset: the thesis's normal-only check)")
    p.add_argument("--min-views", type=int, default=1)
    p.add_argument("--max-views", type=int, default=5)
    p.add_argument("--normal-l2", type=float, default=0.0,
                   help="add this × mean (N̂ − N)² to the loss (a squared normal term: an experiment)")
    p.add_argument("--step-cost", default=None, help="comma-separated materials profiles: time their steps instead")
    p.add_argument("--csv", default=None, help="append one row to this CSV")
    a = p.parse_args(argv)
    if a.step_cost:
        return {"step_cost": step_cost(a.data, a.step_cost.split(","), a.steps)}

    import torch

    torch.set_num_threads(1)
    from bench.tracks.materials import usable_scenes
    from dataformat.channels import MAP_NAMES
    from method.material.capture import CaptureConfig, capture
    from method.nets import FlatNetConfig
    from method.train import FlatTask, FlatTaskConfig, LoopConfig, evaluate_flat, load_swatches, train
    from method.train.flat import flat_loss, oracle_constant_maps, score_maps, train_mean_maps

    usable = usable_scenes(Path(a.data))["flat"]
    train_sw = load_swatches(a.data, usable["train"][: a.train])
    val_sw = load_swatches(a.data, usable[a.score_split][: a.val])
    f = a.features
    net = FlatNetConfig(widths=tuple(int(w) for w in a.widths.split(",")), global_width=f, features=f, head_width=f,
                        input_transform=a.input)
    cfg = FlatTaskConfig(loss=a.loss, batch=a.batch, crop=a.crop, crop_geometry=a.geometry, min_views=a.min_views,
                         max_views=a.max_views,
                         normal_weight=a.normal_weight, capture=CaptureConfig(), net=net)
    keys = tuple(a.maps.split(","))
    if keys != MAP_NAMES and a.loss != "l1":
        raise SystemExit("--maps: a subset of the maps needs --loss l1")

    class _Task(FlatTask):
        def loss(self, model, generator, device):  # FlatTask.loss with the l1 target restricted to ``keys``
            c = self.config
            target, surface = self.sample_with_surface(generator, device)
            views = int(torch.randint(c.min_views, c.max_views + 1, (1,), generator=generator))
            pred = model(capture(target, views, generator, c.capture, surface=surface))
            out = flat_loss(c.loss, pred, {k: target[k] for k in keys}, n_renders=c.n_renders, generator=generator,
                            convention=c.convention, normal_weight=c.normal_weight)
            return out + a.normal_l2 * (pred["normal"] - target["normal"]).square().mean()

    task = _Task(cfg, train_sw) if keys != MAP_NAMES or a.normal_l2 else FlatTask(cfg, train_sw)
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.process_time()
        res = train(task, LoopConfig(seed=a.seed, steps=a.steps, lr=a.lr, checkpoint_every=0, device="cpu"), tmp)
        cpu_s = time.process_time() - t0
    got = evaluate_flat(res.model, val_sw, views=a.views, seed=0, config=cfg.capture)
    params = sum(p.numel() for p in res.model.parameters())
    refs = {name: {k: float(v.double().mean()) for k, v in score_maps(pred, val_sw).items()}
            for name, pred in (("train_mean", train_mean_maps(train_sw, val_sw)),
                               ("oracle_constant", oracle_constant_maps(val_sw)))}
    row = {**{k: v for k, v in vars(a).items() if k not in ("data", "csv")}, "params": params,
           "cpu_s_per_step": cpu_s / max(res.steps, 1), **{k: round(v, 4) for k, v in got.items()},
           **{f"{n}_{k}": round(v, 4) for n, r in refs.items() for k, v in r.items() if k in ("normal", "mean")}}
    print(json.dumps(row), flush=True)
    if a.csv:
        import pandas as pd

        path = Path(a.csv)
        pd.DataFrame([row]).to_csv(path, mode="a", header=not path.exists(), index=False)
    return row


if __name__ == "__main__":
    main()
