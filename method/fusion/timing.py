"""Timing of ∇PointFusion with ground-truth poses on the analytic room (for reports and bench/; not a test).

    .venv/bin/python -m method.fusion.timing --sizes 120x160 240x320 480x640 --frames 32 --threads 1
    .venv/bin/python -m method.fusion.timing --sizes 120x160 --frames 8 --association hard soft
    .venv/bin/python -m method.fusion.timing --sizes 120x160 240x320 480x640 --frames 16 --presets plain default

With several ``--presets`` (:data:`method.fusion.pointfusion.PRESETS`) the maps are fused side by side, frame by
frame in turn (:func:`time_presets`), so that a machine's changing load reaches each alike; the summary adds each
preset's median CPU seconds per frame over the first preset's (``cpu_ratio``).

Prints and optionally writes (``--csv``) one row per (size, frame): wall and CPU seconds of
``fuse_frame`` and the map size, so that callers can take medians and the counts after 8 / 32 frames.
The scene is :func:`method.io.synthetic.room_frames` (orbit 5° per frame: ~8 % of each frame is newly
revealed surface, which the map must grow by).
"""

from __future__ import annotations

import argparse
import time

import torch

from method.fusion.pointfusion import FusionConfig, fuse_frame
from method.io.synthetic import room_frames
from method.structures.pointclouds import Pointclouds

__all__ = ["time_fusion", "time_presets"]


def time_fusion(H: int, W: int, L: int = 32, *, step_deg: float = 5.0, config: FusionConfig | None = None,
                device="cpu", dtype=torch.float32, backward: bool = False) -> list[dict]:
    """Fuse L frames of the analytic room; one dict per frame (wall_s, cpu_s, points, size).

    With ``backward``, depth requires grad and the last row also reports the backward pass of
    ``points.sum()`` through all L frames (``backward_wall_s``).
    """
    frames = room_frames(H, W, L, step_deg=step_deg, dtype=dtype, device=device)
    if backward:
        from method.structures.rgbdimages import RGBDImages

        frames = RGBDImages(frames.rgb, frames.depth.clone().requires_grad_(), frames.intrinsics, frames.poses)
    sync = torch.cuda.synchronize if frames.device.type == "cuda" else (lambda: None)
    pcs = Pointclouds.empty(1, device=frames.device, dtype=dtype)
    rows = []
    for i in range(L):
        live = frames[:, i:i + 1]
        sync()
        t0, c0 = time.perf_counter(), time.process_time()
        pcs = fuse_frame(pcs, live, live.poses[:, 0], config or FusionConfig())
        sync()
        rows.append(dict(size=f"{H}x{W}", frame=i, wall_s=time.perf_counter() - t0, cpu_s=time.process_time() - c0,
                         points=int(pcs.num_points_per_pointcloud()[0]), threads=torch.get_num_threads()))
    if backward:
        t0 = time.perf_counter()
        pcs.points_packed.sum().backward()
        sync()
        rows[-1]["backward_wall_s"] = time.perf_counter() - t0
    return rows


def time_presets(H: int, W: int, L: int, presets: list[str], *, step_deg: float = 5.0, device="cpu",
                 dtype=torch.float32) -> list[dict]:
    """Fuse L frames of the analytic room once per :data:`~method.fusion.pointfusion.PRESETS` name, frame by
    frame in turn (frame i of every preset before frame i + 1); one dict per (preset, frame) as :func:`time_fusion`
    with ``preset``."""
    frames = room_frames(H, W, L, step_deg=step_deg, dtype=dtype, device=device)
    sync = torch.cuda.synchronize if frames.device.type == "cuda" else (lambda: None)
    configs = {p: FusionConfig.preset(p) for p in presets}
    maps = {p: Pointclouds.empty(1, device=frames.device, dtype=dtype) for p in presets}
    rows = []
    for i in range(L):
        live = frames[:, i:i + 1]
        for p, cfg in configs.items():
            sync()
            t0, c0 = time.perf_counter(), time.process_time()
            maps[p] = fuse_frame(maps[p], live, live.poses[:, 0], cfg)
            sync()
            rows.append(dict(size=f"{H}x{W}", preset=p, frame=i, wall_s=time.perf_counter() - t0,
                             cpu_s=time.process_time() - c0, points=int(maps[p].num_points_per_pointcloud()[0]),
                             threads=torch.get_num_threads()))
    return rows


def main(argv=None):
    p = argparse.ArgumentParser(description="Seconds per frame of ∇PointFusion (gt poses) on the analytic room")
    p.add_argument("--sizes", nargs="+", default=["120x160", "240x320", "480x640"])
    p.add_argument("--frames", type=int, default=32)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--device", default="cpu")
    p.add_argument("--backward", action="store_true")
    p.add_argument("--association", nargs="+", choices=("hard", "soft"), default=["hard"],
                   help="FusionConfig.association of each run (one summary row per size and association)")
    p.add_argument("--presets", nargs="+", default=None,
                   help="PRESETS names fused side by side, frame by frame in turn (instead of --association)")
    p.add_argument("--csv", help="write every row to this CSV")
    args = p.parse_args(argv)
    torch.set_num_threads(args.threads)
    import pandas as pd

    if args.presets:
        rows = []
        for s in args.sizes:
            H, W = (int(v) for v in s.split("x"))
            rows += time_presets(H, W, args.frames, args.presets, device=args.device)
        df = pd.DataFrame(rows)
        keys = ["size", "preset"]
        summary = df[df.frame >= 1].groupby(keys, sort=False).agg(
            wall_s_median=("wall_s", "median"), cpu_s_median=("cpu_s", "median"))
        first = summary.xs(args.presets[0], level="preset")["cpu_s_median"]
        summary["cpu_ratio"] = summary["cpu_s_median"] / first.reindex(summary.index.get_level_values("size")).values
        summary["points_after_last"] = df[df.frame == args.frames - 1].set_index(keys)["points"]
        print(summary.to_string())
        if args.csv:
            df.to_csv(args.csv, index=False)
        return
    rows = []
    for s in args.sizes:
        H, W = (int(v) for v in s.split("x"))
        for a in args.association:
            rows += [r | {"association": a} for r in time_fusion(H, W, args.frames, device=args.device,
                                                                 backward=args.backward,
                                                                 config=FusionConfig(association=a))]
    df = pd.DataFrame(rows)
    warm = df[df.frame >= 1]  # frame 0 has no association step
    keys = ["size", "association"]
    summary = warm.groupby(keys, sort=False).agg(wall_s_median=("wall_s", "median"), cpu_s_median=("cpu_s", "median"),
                                                 wall_s_min=("wall_s", "min"))
    counts = df[df.frame.isin([7, args.frames - 1])].pivot(index=keys, columns="frame", values="points")
    counts.columns = [f"points_after_{c + 1}" for c in counts.columns]
    print(summary.join(counts).to_string())
    if args.csv:
        df.to_csv(args.csv, index=False)


if __name__ == "__main__":
    main()
