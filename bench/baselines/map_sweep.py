"""Map size against completeness for fusion's merge radius, on the geometry track's analytic room.

    python -m bench.baselines.map_sweep --sizes 120x160 240x320 --frames 32 --radii 0.01 0.0135 --one-sided both
    python -m bench.baselines.map_sweep --sizes 240x320 --frames 32 --radii --ceiling
    python -m bench.baselines.map_sweep --sizes 240x320 --radii 0.01 --one-sided yes --crease-deg 30 none
    python -m bench.baselines.map_sweep --sizes 120x160 240x320 480x640 --frames 32 --radii --presets default plain \
        --gradslam

One row per (size, radius, one-sided normals, crease mask): PointFusion with ground-truth poses and the options of
the track's merging rows (:func:`bench.tracks.geometry._merging`: the merge radius along the surface = the new-point
voxel, 5×5 search), scored as the track scores its maps: points, recall and precision at
``bench.metrics.surface_samples.MAP_THRESHOLD_M``, mean
accuracy (m, to the ground-truth samples), mean surface error (m, exact), seconds per frame. ``--ceiling`` adds, per
size, the unfused clouds of every pixel with a central-difference normal, every pixel with a one-sided normal, and
every pixel with depth: the recall that no map made of those pixels can exceed. ``--presets`` adds a row per
``PointFusion(preset=...)`` (method.fusion.pointfusion.PRESETS: "default", "plain"); ``--gradslam`` a row of
gradslam 0.1.0's fusion on the same frames, measured as the track measures it (:mod:`bench.protocol`, in the
venv of :mod:`bench.protocol.gradslam`, which must exist). Single-threaded, in this process
(not a timing benchmark: the track's fresh-process rows are).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import pandas as pd
import torch

from bench.metrics.surface_samples import score_map, surface_samples
from bench.tracks.geometry import MERGE_CREASE_DEG, _merging, _synthetic_sequence

__all__ = ["sweep"]


def _frames(seq: dict[str, np.ndarray], dtype=torch.float32):
    from method.structures.rgbdimages import RGBDImages

    depth = torch.from_numpy(seq["depth"])[None, ..., None].to(dtype)
    K = torch.eye(4, dtype=dtype)[None, None].clone()
    K[..., :3, :3] = torch.from_numpy(seq["K"]).to(dtype)
    rgb, poses = torch.from_numpy(seq["rgb"])[None].to(dtype), torch.from_numpy(seq["poses"])[None].to(dtype)
    return RGBDImages(rgb, depth, K, poses)


def _score(points: np.ndarray, gt: np.ndarray, seq: dict[str, np.ndarray]) -> dict:
    q = score_map(points, gt, seq)  # the track's own scoring
    return dict(points=len(points), recall=q["recall"], precision=q["precision"],
                accuracy_mean_m=q["accuracy_mean_m"], surface_error_mean_m=q["surface_error_mean_m"])


def _ceiling_rows(frames, gt: np.ndarray, seq: dict[str, np.ndarray]) -> list[dict]:
    """The unfused clouds (module docstring), world frame."""
    T = frames.poses[0].double()  # (L, 4, 4)
    rows = []
    for name, one_sided in (("central normals", False), ("one-sided normals", True), ("every pixel", None)):
        V, _, ok = frames.vertex_normal_maps(one_sided=bool(one_sided))
        if one_sided is None:
            ok = frames.valid
        V, ok = V[0].double(), ok[0]  # (L, H, W, 3), (L, H, W)
        world = V @ T[:, None, :3, :3].transpose(-1, -2) + T[:, None, None, :3, 3]
        rows.append(dict(method=f"unfused: {name}", **_score(world[ok].numpy(), gt, seq)))
    return rows


def _gradslam_row(seq: dict[str, np.ndarray], frames: int, gt: np.ndarray) -> dict:
    """gradslam 0.1.0's fusion of the sequence in a fresh process of its venv (the geometry track's protocol)."""
    import tempfile
    from pathlib import Path

    from bench.protocol import GRADSLAM_VENV, run_spec
    from bench.tracks.geometry import OPTIONS, THREADS

    with tempfile.TemporaryDirectory() as tmp:
        np.savez(Path(tmp) / "in.npz", **seq)
        spec = {"input": str(Path(tmp) / "in.npz"), "method": "gradslam_fusion", "frames": frames, "mode": "forward",
                "options": OPTIONS["gradslam_fusion"], "output": str(Path(tmp) / "out.json")}
        got = run_spec("bench.protocol.measure", spec, Path(tmp) / "spec.json",
                       python=str(GRADSLAM_VENV / "bin" / "python"), timeout_s=3600, threads=THREADS)
        if got.status != "ok":
            raise RuntimeError(f"gradslam_fusion: {got.status}")
        res, pts = got.result, got.arrays["points"]
    return dict(method="gradslam_fusion", s_per_frame=res["s_per_frame"], **_score(pts, gt, seq))


def sweep(sizes: list[tuple[int, int]], frames: int, radii: list[float], one_sided: list[bool],
          ceiling: bool = False, crease_degs: tuple[float | None, ...] = (MERGE_CREASE_DEG,),
          presets: tuple[str, ...] = (), gradslam: bool = False) -> pd.DataFrame:
    """The rows of the module docstring, one DataFrame."""
    from method.fusion.pointfusion import PointFusion

    rows = []
    for H, W in sizes:
        seq = _synthetic_sequence(H, W, frames)
        gt = surface_samples(seq, frames)
        fr = _frames(seq)
        base = dict(size=f"{H}x{W}", frames=frames)
        if ceiling:
            rows += [base | r for r in _ceiling_rows(fr, gt, seq)]
        if gradslam:
            rows.append(base | _gradslam_row(seq, frames, gt))
        for name in presets:
            slam = PointFusion(odom="gt", preset=name)
            t0 = time.perf_counter()
            with torch.no_grad():
                pcs, _ = slam(fr)
            s = (time.perf_counter() - t0) / frames
            n = int(pcs.num_points_per_pointcloud()[0])
            rows.append(base | dict(method=f"preset {name}", s_per_frame=s,
                                    **_score(pcs.points_padded[0, :n].numpy(), gt, seq)))
        for r in radii:
            for side in one_sided:
                for crease in crease_degs:
                    slam = PointFusion(odom="gt", **_merging(r, one_sided_normals=side, crease_deg=crease))
                    t0 = time.perf_counter()
                    with torch.no_grad():
                        pcs, _ = slam(fr)
                    s = (time.perf_counter() - t0) / frames
                    n = int(pcs.num_points_per_pointcloud()[0])
                    rows.append(base | dict(method="merge", radius_m=r, one_sided=side, crease_deg=crease,
                                            s_per_frame=s, **_score(pcs.points_padded[0, :n].numpy(), gt, seq)))
    return pd.DataFrame(rows)


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description="Map size against recall for fusion's merge radius (analytic room)")
    p.add_argument("--sizes", nargs="+", default=["120x160", "240x320"])
    p.add_argument("--frames", type=int, default=32)
    p.add_argument("--radii", nargs="*", type=float, default=[0.008, 0.01, 0.0135, 0.015])
    p.add_argument("--one-sided", choices=("no", "yes", "both"), default="both")
    p.add_argument("--ceiling", action="store_true", help="add the unfused clouds' rows")
    p.add_argument("--crease-deg", nargs="+", default=[str(MERGE_CREASE_DEG)],
                   help="max_bend_deg of the merging rows, one run per value ('none': creases not masked)")
    p.add_argument("--presets", nargs="*", default=[], help="PointFusion presets to add a row for (default, plain)")
    p.add_argument("--gradslam", action="store_true", help="add gradslam 0.1.0's row (needs its venv)")
    p.add_argument("--csv", help="also write the rows to this CSV")
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    sizes = [tuple(int(v) for v in s.split("x")) for s in args.sizes]
    sides = {"no": [False], "yes": [True], "both": [False, True]}[args.one_sided]
    creases = tuple(None if c == "none" else float(c) for c in args.crease_deg)
    df = sweep(sizes, args.frames, args.radii, sides, args.ceiling, creases, tuple(args.presets), args.gradslam)
    print(df.to_string(index=False))
    if args.csv:
        df.to_csv(args.csv, index=False)


if __name__ == "__main__":
    main()
