"""Long-sequence track: time per frame, memory, map size and drift over hundreds of frames, exact and noisy depth.

Sequence: the analytic box room (:func:`method.io.synthetic.box_room`) along a hand-held loop
(:func:`method.io.synthetic.handheld_trajectory`, seeded by the run's seed), ray-cast at the profile's size
(:data:`PLANS`: quick 60×80 × 24 frames, default 120×160 × 100, full 480×640 × 300), twice: **exact** depth, and
through the **structured-light** sensor model (:mod:`method.io.sensor`, Kinect v1 parameters: range, incidence,
lateral edge noise, axial σ_z(z), 1/8-px disparity quantisation; one seeded generator).

Methods (:data:`JOBS`), each in a fresh process (:mod:`bench.protocol.measure_seq`; gradslam 0.1.0 in the
throwaway venv of :mod:`bench.protocol.gradslam`), every one single-threaded (:data:`THREADS`):
``ours_fusion`` (``PointFusion()`` at the true poses), ``ours_icp`` (``PointFusion(odom="icp")``, ICP against the
map), ``ours_gradicp`` (∇LM, with gradients: depth requires grad and the map's loss is backpropagated every
:data:`WINDOW` frames through those frames, then the map is detached), ``ours_fusion`` with gradients the same
way, ``gradslam_fusion`` (true poses) with and without gradients, Open3D's multi-scale point-to-plane ICP
(frame to frame, the geometry track's recipe) and Open3D's TSDF (``VoxelBlockGrid``, 1 cm voxels, true poses).

With ``--device cuda`` (the runner's default where CUDA is available) our methods run on the GPU, the whole
sequence moved there first and every timing synchronised; their rows name the GPU (``gpu``) and its peak allocated
memory (``gpu_peak_mb``), Open3D's and gradslam's stay on the CPU.

Per run (measurements.csv): seconds per frame over frames 1–10 (the mean after frame 0, which has no map to
associate with; ``s_per_frame_10``: their median), at frames 100 and 300 (the median of the 10 frames up to it;
empty where the sequence is shorter), at the last frame (the median of the last 10), peak RSS (VmHWM) and its
growth over the inputs, the map's size, ATE RMSE (tracked methods), drift per 100 frames (the mean translational
relative pose error over Δ = min(100, L − 1) frames, × 100/Δ), the final map's exact mean surface error.
per_frame.csv holds every frame's seconds (``wall_s``) and, at the checkpoints, the map size and RSS; targets.csv
the rows of :meth:`targets`; one figure per depth condition (longseq_exact.png, longseq_structured_light.png)
plots them against frames.
"""

from __future__ import annotations

import dataclasses
import json
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

from bench.io import read_csv, save_figure, write_csv, write_json
from bench.plots import new_figure
from bench.protocol import SLOTS, gradslam_env, measure_all, run_spec
from bench.tables import Figure, Table
from bench.targets import target
from bench.tracks.base import ReportFromItems, TrackContext

THREADS = 1
"""Threads of every method (torch intra-op, OMP_NUM_THREADS for Open3D): as the geometry track, single-threaded."""
WINDOW = 10
"""Frames per truncated backpropagation window of the runs with gradients."""
PLANS = {"quick": (60, 80, 24), "default": (120, 160, 100), "full": (480, 640, 300)}
"""Profile → (height, width, frames)."""
CONDITIONS = ("exact", "structured_light")
TIMEOUT_S = {"quick": 300, "default": 900, "full": 3600}
"""Per-run timeout (s)."""
MAX_FRAMES = {"gradslam_fusion": 100}
"""Frames a method runs at most (the sequence's first ones): gradslam 0.1.0's fusion took 2.0 s per frame at
480×640 after 32 frames and grows with its map, which it projects whole every frame (docs/benchmark.md,
*longseq*): 300 frames of it, with and without gradients and on both depths, would cost hours on 2 cores.
Its rows say how many frames they ran (``frames``)."""
OPEN3D_MULTISCALE = {"voxels": [0.08, 0.04, 0.02], "level_iterations": [50, 30, 14], "distance_factor": 2.0}
"""Open3D's multi-scale ICP recipe (as the geometry track's open3d_icp_multiscale)."""


@dataclasses.dataclass(frozen=True)
class Job:
    condition: str
    method: str
    mode: str = "forward"

    @property
    def key(self) -> str:
        return f"{self.condition}|{self.method}|{self.mode}"


JOBS = [("ours_fusion", "forward"), ("ours_fusion", "backward"), ("ours_icp", "forward"),
        ("ours_gradicp", "backward"), ("gradslam_fusion", "forward"), ("gradslam_fusion", "backward"),
        ("open3d_icp_multiscale", "forward"), ("open3d_tsdf", "forward")]
"""(method, mode) of every run, per depth condition."""
TRACKED = ("ours_icp", "ours_gradicp", "open3d_icp_multiscale")
OPTIONS = {"ours_fusion": {}, "ours_icp": {"odometry": {"downsample": 2}},
           "ours_gradicp": {"odometry": {"downsample": 2}}, "gradslam_fusion": {},
           "open3d_icp_multiscale": OPEN3D_MULTISCALE, "open3d_tsdf": {"voxel": 0.01}}
COLUMNS = ["condition", "method", "mode", "key", "height", "width", "frames", "threads", "status", "s_per_frame",
           "s_per_frame_1_10", "s_per_frame_10", "s_per_frame_100", "s_per_frame_300", "s_per_frame_last",
           "odometry_s_per_frame", "backward_s", "device", "gpu", "gpu_peak_mb",
           "peak_rss_mb", "peak_growth_mb", "map_points", "ate_m", "drift_m_per_100", "surface_error_mean_m", "wall_s"]


def checkpoints(L: int) -> list[int]:
    """Frames at which map size and RSS are read: 0, every tenth frame and the last."""
    return sorted({0, *range(9, L, 10), L - 1})


def sequence(h: int, w: int, n: int, seed: int) -> dict[str, dict[str, np.ndarray]]:
    """{condition: npz arrays} of the hand-held loop: depth (n, h, w) m, K (3, 3), poses (n, 4, 4) T_world_cam."""
    import torch

    from method.io import synthetic as S
    from method.io.sensor import KINECT_V1

    poses = S.handheld_trajectory(n, np.random.default_rng([seed, 300]), dtype=torch.float64)
    K = S.intrinsics(h, w, dtype=torch.float64)
    gen = torch.Generator().manual_seed(seed)
    exact, noisy = [], []
    for i in range(0, n, 10):  # 10 frames a batch: memory stays small at 480×640
        depth, normals, _ = S.render(S.box_room(), poses[i:i + 10], K, h, w)
        exact.append(depth[..., 0])
        noisy.append(KINECT_V1.apply(depth, normals, K, gen)[..., 0])
    base = {"K": K.float().numpy(), "poses": poses.float().numpy()}
    return {"exact": base | {"depth": torch.cat(exact).float().numpy()},
            "structured_light": base | {"depth": torch.cat(noisy).float().numpy()}}


def _median_up_to(s: np.ndarray, frame: int) -> float:
    """Median seconds of the 10 frames up to ``frame`` (1-based count: frames frame−9 … frame), NaN if too short."""
    return float(np.median(s[frame - 10:frame])) if len(s) >= frame else float("nan")


def summarize(frame_s: list[float], est: np.ndarray, gt: np.ndarray, tracked: bool,
              odometry_s: list[float] | None = None) -> dict[str, float]:
    """The timing and trajectory columns of a run: frame_s (L,) seconds, est and gt (L, 4, 4) T_world_cam;
    ``odometry_s`` (L,) the seconds of each frame's localisation (ours), whose mean over frames 1 … L − 1 is
    ``odometry_s_per_frame`` (a frame-to-frame tracker that makes no map, Open3D's ICP: the whole frame)."""
    from bench.metrics.trajectory import ate_rmse, rpe

    s = np.asarray(frame_s, dtype=np.float64)
    L = len(s)
    o = s if odometry_s is None else np.asarray(odometry_s, dtype=np.float64)
    out = {"s_per_frame": float(s[1:].mean()) if L > 1 else float(s.mean()),
           "odometry_s_per_frame": (float(o[1:].mean()) if L > 1 else float(o.mean())) if tracked else float("nan"),
           "s_per_frame_1_10": float(s[1:11].mean()) if L > 1 else float("nan"),
           "s_per_frame_10": float(np.median(s[1:11])) if L > 1 else float("nan"),
           "s_per_frame_100": _median_up_to(s, 100), "s_per_frame_300": _median_up_to(s, 300),
           "s_per_frame_last": float(np.median(s[-10:]))}
    if tracked:
        delta = min(100, L - 1)
        out["ate_m"] = float(ate_rmse(est, gt))
        out["drift_m_per_100"] = float(rpe(est, gt, delta).trans_m.mean()) * 100.0 / delta
    return out


class LongSeqTrack(ReportFromItems):
    name = "longseq"
    device = "cpu"
    """Where our methods run (the run's ``--device``; set by :meth:`run`)."""

    def skip_reason(self, ctx: TrackContext) -> str | None:
        return None  # the analytic room needs no data

    def run(self, ctx: TrackContext, plan: tuple[int, int, int] | None = None,
            jobs: list[tuple[str, str, str]] | None = None) -> None:
        """Measure every job of the profile (or ``plan`` = (height, width, frames) and ``jobs`` = [(condition,
        method, mode)], for :func:`main`), resuming where measurements.csv already holds a job."""
        out = Path(ctx.out_dir)
        (out / "inputs").mkdir(parents=True, exist_ok=True)
        (out / "runs").mkdir(exist_ok=True)
        h, w, n = plan or PLANS[ctx.profile]
        self.device = ctx.device  # where ours runs (Open3D and gradslam: the CPU)
        seqs = sequence(h, w, n, ctx.seed)
        for cond, arrays in seqs.items():
            np.savez(out / "inputs" / f"{cond}.npz", **arrays)
        gs_python, gs_status = gradslam_env(build=ctx.profile != "quick", log_path=out / "gradslam_env.log")
        write_json(out / "env.json", {"gradslam": gs_status, "size": [h, w], "frames": n, "threads": THREADS,
                                      "slots": SLOTS, "device": self.device,
                                      "window": WINDOW, "sensor": "method.io.sensor.KINECT_V1",
                                      "memory": "VmHWM after the run minus RSS before it; RSS at checkpoints"})
        csv = out / "measurements.csv"
        done = set(read_csv(csv)["key"]) if csv.exists() else set()
        todo = [Job(c, m, d) for c, m, d in jobs or [(c, m, d) for c in CONDITIONS for m, d in JOBS]]
        todo = [job for job in todo if job.key not in done]
        timeout_s = TIMEOUT_S[ctx.profile]
        processes = measure_all(todo, lambda job: self._process(job, out, L=n, H=h, W=w, gs_python=gs_python,
                                                                gs_status=gs_status, timeout_s=timeout_s))
        for job, (got, row) in processes:  # SLOTS at once; rows in the jobs' order
            row, frames = self._row(job, got, row, seqs[job.condition])
            _append(csv, row, COLUMNS)
            if frames is not None:
                _append(out / "per_frame.csv", frames, None)
        df = read_csv(csv)
        write_csv(out / "targets.csv", self.targets(df))
        self._plot(out)

    def _measure(self, job: Job, seq, out: Path, gs_python, gs_status, timeout_s: int):
        """One job: its measurements.csv row and its per_frame.csv rows (None where it did not run)."""
        L, H, W = seq["depth"].shape
        got, row = self._process(job, out, L=L, H=H, W=W, gs_python=gs_python, gs_status=gs_status,
                                 timeout_s=timeout_s)
        return self._row(job, got, row, seq)

    def _process(self, job: Job, out: Path, *, L: int, H: int, W: int, gs_python, gs_status, timeout_s: int):
        """Run the job's measurement process on the first L frames, at most the method's ``MAX_FRAMES``
        (thread-safe): (its Outcome or None where it was skipped, the row so far)."""
        t0 = time.perf_counter()
        L = min(L, MAX_FRAMES.get(job.method, L))
        row = dataclasses.asdict(job) | {"key": job.key, "height": H, "width": W, "frames": L, "threads": THREADS}
        python = sys.executable
        if job.method.startswith("gradslam"):
            if gs_python is None:
                return None, row | {"status": f"skipped: gradslam {gs_status}", "wall_s": time.perf_counter() - t0}
            python = gs_python
        stem = job.key.replace("|", "__")
        opts = OPTIONS[job.method] | {"threads": THREADS, "window": WINDOW, "checkpoints": checkpoints(L)}
        if job.method.startswith("ours"):
            opts["device"] = self.device
        spec = {"input": str(out / "inputs" / f"{job.condition}.npz"), "method": job.method, "frames": L,
                "mode": job.mode, "options": opts, "output": str(out / "runs" / f"{stem}.json")}
        got = run_spec("bench.protocol.measure_seq", spec, out / "runs" / f"{stem}.spec.json", python=python,
                       timeout_s=timeout_s, threads=THREADS)
        return got, row | {"wall_s": time.perf_counter() - t0}

    def _row(self, job: Job, got, row: dict, seq):
        """A finished process's measurements.csv row and per_frame.csv rows (None unless it ran); ``wall_s`` is
        the process's seconds plus the scoring's."""
        if got is None:
            return row, None
        if got.status != "ok":
            return row | {"status": got.status}, None
        t0 = time.perf_counter()
        L = row["frames"]
        res, arrays = got.result, got.arrays
        gt = seq["poses"][:L].astype(np.float64)  # a capped run (MAX_FRAMES) ran the first L frames
        row |= summarize(res["frame_s"], arrays["poses"], gt, job.method in TRACKED, res.get("odometry_s"))
        row |= {k: res.get(k) for k in ("backward_s", "peak_rss_mb", "peak_growth_mb", "map_points", "device", "gpu",
                                        "gpu_peak_mb")}
        if len(arrays["points"]):
            import torch

            from method.io import synthetic as S

            row["surface_error_mean_m"] = float(S.surface_distance(
                S.box_room(), torch.from_numpy(arrays["points"].astype(np.float64))).mean())
        row["status"] = "ok"
        row["wall_s"] += time.perf_counter() - t0
        marks = {m["frame"]: m for m in res["checkpoints"]}
        err = np.linalg.norm(arrays["poses"][:, :3, 3] - gt[:, :3, 3], axis=1)  # frame 0 anchors both
        frames = pd.DataFrame({"condition": job.condition, "method": job.method, "mode": job.mode,
                               "frame": np.arange(L), "wall_s": res["frame_s"],
                               "odometry_s": res.get("odometry_s") or np.nan, "position_error_m": err,
                               "map_points": [marks.get(i, {}).get("map_points", np.nan) for i in range(L)],
                               "rss_mb": [marks.get(i, {}).get("rss_mb", np.nan) for i in range(L)]})
        return row, frames

    @staticmethod
    def targets(df: pd.DataFrame) -> pd.DataFrame:
        """The targets (bench/targets.toml) read from measurements.csv: one row per (target, condition, method,
        mode) with the measured value, its reference, their ratio, whether it is met and the measured run's
        ``wall_s``."""
        ok = df[df["status"] == "ok"]
        rows = []

        def get(cond, method, mode="forward"):
            r = ok[(ok["condition"] == cond) & (ok["method"] == method) & (ok["mode"] == mode)]
            return r.iloc[0] if len(r) else None

        for _, r in ok.iterrows():
            base = dict(condition=r["condition"], method=r["method"], mode=r["mode"], height=r["height"],
                        width=r["width"], frames=r["frames"], wall_s=r["wall_s"])
            ten, last, flat = float(r["s_per_frame_10"]), r["s_per_frame_last"], target("longseq.flat_time")
            rows.append(base | dict(target=flat.text, measured=last, reference=ten, ratio=flat.ratio(last, ten),
                                    met=flat.met(last, ten)))
        for cond in CONDITIONS:
            o3d_icp, tsdf, ours_f, ours_icp = (get(cond, m) for m in ("open3d_icp_multiscale", "open3d_tsdf",
                                                                     "ours_fusion", "ours_icp"))
            if ours_f is not None and tsdf is not None:
                rows.append(_pair_row("longseq.fusion_time_vs_tsdf", ours_f, tsdf, "s_per_frame"))
            if ours_icp is not None and o3d_icp is not None:  # the trackers' own seconds (ours: localisation)
                t = _pair_row("longseq.icp_time_vs_open3d", ours_icp, o3d_icp, "odometry_s_per_frame")
                t["met"] = bool(t["met"] and ours_icp["ate_m"] <= o3d_icp["ate_m"])  # at an ATE no worse
                rows.append(t)
            for m in ("ours_icp", "ours_gradicp"):
                ours = get(cond, m, "forward" if m == "ours_icp" else "backward")
                if ours is not None and o3d_icp is not None:
                    rows.append(_pair_row("longseq.ate_vs_open3d", ours, o3d_icp, "ate_m"))
        return pd.DataFrame(rows)

    @staticmethod
    def memory_rows(per_frame: pd.DataFrame) -> pd.DataFrame:
        """"Memory linear in the map": per run, the RSS growth per map point (bytes) over the first and the second
        half of the checkpoints, and their ratio (the target ``longseq.memory_linear`` of bench/targets.toml: not
        growing faster than the map)."""
        rows = []
        marks = per_frame.dropna(subset=["map_points", "rss_mb"])
        for (cond, method, mode), g in marks.groupby(["condition", "method", "mode"], sort=False):
            g = g.sort_values("frame")
            if len(g) < 5 or g["map_points"].iloc[-1] <= g["map_points"].iloc[0]:
                continue
            mid = len(g) // 2
            rss, pts = g["rss_mb"].to_numpy() * 2**20, g["map_points"].to_numpy()
            # bytes per map point, from frame 9 on (frame 0's RSS holds the imports and the first allocations)
            first, second = (float((rss[b] - rss[a]) / max(1.0, pts[b] - pts[a])) for a, b in ((1, mid),
                                                                                           (mid, len(g) - 1)))
            rows.append(dict(condition=cond, method=method, mode=mode, bytes_per_point_first_half=first,
                             bytes_per_point_second_half=second, ratio=second / first if first > 0 else np.nan,
                             met=target("longseq.memory_linear").met(second, max(first, 0.0))))
        return pd.DataFrame(rows)

    @staticmethod
    def _plot(out: Path) -> None:
        if not (out / "per_frame.csv").exists():
            return
        pf = read_csv(out / "per_frame.csv")
        mem = LongSeqTrack.memory_rows(pf)
        if len(mem):
            runs = read_csv(out / "measurements.csv")[["condition", "method", "mode", "wall_s"]]
            write_csv(out / "memory.csv", mem.merge(runs, on=["condition", "method", "mode"], how="left"))
        for cond in CONDITIONS:
            sub = pf[pf["condition"] == cond]
            if not len(sub):
                continue
            fig, axes = new_figure(2, 2)
            for k, ((method, mode), g) in enumerate(sub.groupby(["method", "mode"], sort=False)):
                style = {"label": f"{method} ({mode})", "color": f"C{k % 10}",
                         "linestyle": "--" if mode == "backward" else "-"}  # one colour per run in every panel
                g = g.sort_values("frame")
                axes[0, 0].plot(g["frame"], g["wall_s"].rolling(5, min_periods=1).median(), **style)
                m = g.dropna(subset=["map_points"])
                if m["map_points"].max() > 0:
                    axes[0, 1].plot(m["frame"], m["map_points"], marker=".", **style)
                axes[1, 0].plot(m["frame"], m["rss_mb"], marker=".", **style)
                if method in TRACKED:
                    axes[1, 1].plot(g["frame"], 1e3 * g["position_error_m"], **style)
            for ax, (t, y) in zip(axes.flat, (("time per frame (rolling median of 5)", "s"),
                                              ("map size", "points"), ("memory", "RSS (MB)"),
                                              ("tracking", "position error (mm)"))):
                ax.set_title(t, fontsize=9)
                ax.set_xlabel("frame")
                ax.set_ylabel(y)
                ax.legend(fontsize=6)
            axes[0, 0].set_yscale("log")
            fig.suptitle(f"Hand-held loop, {cond.replace('_', ' ')} depth")
            fig.tight_layout()
            save_figure(fig, out / f"longseq_{cond}.png", dpi=110)

    def report_items(self, out_dir: Path) -> list:
        out = Path(out_dir)
        items: list = ["## Long sequences: time, memory, map size and drift against frames"]
        if (out / "env.json").exists():
            env = json.loads((out / "env.json").read_text())
            items.append(f"{env.get('size')} × {env.get('frames')} frames, {env.get('threads')} thread(s), gradients "
                         f"through windows of {env.get('window')} frames; gradslam: {env.get('gradslam')}; sensor: "
                         f"{env.get('sensor')}.")
        for name, title in (("measurements.csv", "Measurements"), ("targets.csv", "Targets"),
                            ("memory.csv", "Memory against map size")):
            if (out / name).exists():
                items.append(Table(read_csv(out / name), title=title))
        for cond in CONDITIONS:
            if (out / f"longseq_{cond}.png").exists():
                items.append(Figure(f"longseq_{cond}.png", f"against frames, {cond} depth"))
        return items


def _pair_row(key: str, ours, ref, col: str) -> dict:
    """A targets.csv row: the target ``key`` (bench/targets.toml) of ours's ``col`` against ref's."""
    t, measured, reference = target(key), float(ours[col]), float(ref[col])
    return dict(target=t.text, condition=ours["condition"], method=ours["method"], mode=ours["mode"],
                height=ours["height"], width=ours["width"], frames=ours["frames"], measured=measured,
                reference=reference, ratio=t.ratio(measured, reference), met=t.met(measured, reference),
                wall_s=ours["wall_s"])


def _append(csv: Path, rows, columns) -> None:
    """Append a row (dict) or rows (DataFrame) to ``csv`` (columns in ``columns`` order where given)."""
    new = pd.DataFrame([rows]) if isinstance(rows, dict) else rows
    old = [read_csv(csv)] if csv.exists() else []
    df = pd.concat([*old, new], ignore_index=True)
    write_csv(csv, df.reindex(columns=columns) if columns else df)



def main(argv=None) -> None:
    """``python -m bench.tracks.longseq --out DIR [--size 480x640] [--frames 300] [--methods ...]``: the track's
    measurements at any size and length, outside the runner (the runner's ``--profile full`` is 480×640 × 300)."""
    import argparse

    p = argparse.ArgumentParser(description="Long-sequence measurements (the longseq track) at a chosen size")
    p.add_argument("--out", required=True, type=Path)
    p.add_argument("--size", default="120x160")
    p.add_argument("--frames", type=int, default=100)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--device", default="cpu", help="where ours runs: cpu or cuda[:i] (Open3D, gradslam: the CPU)")
    p.add_argument("--conditions", nargs="+", default=list(CONDITIONS), choices=CONDITIONS)
    p.add_argument("--methods", nargs="+", default=None,
                   help="method:mode pairs of JOBS (e.g. ours_fusion:forward open3d_tsdf:forward); default all")
    args = p.parse_args(argv)
    h, w = (int(v) for v in args.size.split("x"))
    pairs = [tuple(m.split(":")) for m in args.methods] if args.methods else JOBS
    unknown = sorted(set(pairs) - set(JOBS))
    if unknown:
        p.error(f"--methods: unknown {unknown}; expected some of {[f'{m}:{d}' for m, d in JOBS]}")
    track = LongSeqTrack()
    track.run(TrackContext(Path("."), args.out, "full", args.seed, args.device), plan=(h, w, args.frames),
              jobs=[(c, m, d) for c in args.conditions for m, d in pairs])
    print(read_csv(args.out / "targets.csv").to_string())


if __name__ == "__main__":
    main()
