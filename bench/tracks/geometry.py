"""Geometry track: ∇PointFusion and ICP/∇LM odometry against Open3D and gradslam 0.1.0, side by side.

Sequences: the analytic box room of :mod:`method.io.synthetic` (exact depth, known poses) on a smooth orbit
at 120×160, 240×320 and 480×640; the same room along *jerky* paths (``jerky_<deg>deg_<cm>cm``, 120×160:
every frame-to-frame motion exactly that rotation and travel, each in a fresh random direction,
:func:`method.io.synthetic.jerky_trajectory`), where ATE is read against the step size, ours beside Open3D's
single- and multi-scale point-to-plane ICP; and the dataset's rooms where the loader and depth are there
(the first room in quick, up to six in default/full, 8 frames each). ``ours_icp`` is PointFusion's default
(ICP from the previous pose, retried from the constant-velocity prediction where it reports failure); on the
rooms ``ours_icp_prev_pose`` keeps the previous pose instead (``motion_model="none"``, as gradslam does), so
the motion model's effect is measured. ``ours_icp_color`` is ``ours_icp`` with the colour term
(:mod:`method.odometry.color`, ``color_weight`` = ``COLOR_WEIGHT``) on the jerky paths and the rooms: the analytic
room carries :func:`method.io.synthetic.colour`, the rooms their rendered beauty.
Every measurement runs in a fresh single-threaded process (:mod:`bench.protocol`: :mod:`bench.protocol.measure`;
gradslam in its throwaway venv, :mod:`bench.protocol.gradslam`), two at a time (:mod:`bench.protocol.slots`), and
reports seconds per frame and **peak RSS growth** (VmHWM high-water mark minus the RSS before the call;
tracemalloc misses torch's allocator). The default fusion's time against the plain one's is measured apart, both
side by side in one process with nothing else running (``fusion_presets.csv``, :meth:`GeometryTrack._presets`).
Quality: ATE RMSE (``bench.metrics.trajectory.ate_rmse``) and map accuracy/completeness
(``bench.metrics.mapquality``, threshold ``MAP_THRESHOLD_M``) against the exact surface samples
(:mod:`bench.metrics.surface_samples`: ground-truth depth at ground-truth poses, one point per ``GT_VOXEL_M``
voxel). Those samples are 5 mm
apart, so a point exactly on the surface is still ~1–2 mm from the nearest one: ``accuracy_mean_m`` mixes the
map's error with where its points fall between samples. On the analytic sequences the map is also scored by
its exact distance to the surface (``surface_error_mean_m``, :func:`bench.metrics.surface_samples.analytic_scene`),
the accuracy that the targets' "mean surface error" row compares.
An in-process sweep gives odometry error against run time over ICP iterations and downsampling, ours
and Open3D's.

Outputs (ctx.out_dir, written through :mod:`bench.io`): measurements.csv, sweep.csv, fusion_presets.csv,
ate_by_step.csv, fusion_presets_summary.csv and targets.csv (derived from those), error_vs_time.png,
ate_vs_step.png, env.json, inputs/ and runs/. The report is built from those files as tidy frames
(:meth:`GeometryTrack.report_items`).
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

from bench.io import read_csv, save_figure, write_csv, write_json
from bench.metrics.surface_samples import points_cam, score_map, surface_samples, surface_samples_prefixes
from bench.metrics.trajectory import rotation_angle_deg
from bench.plots import new_figure, plot_lines
from bench.protocol import gradslam_env, measure_all, run_spec
from bench.protocol.runner import REPO
from bench.protocol.slots import SLOTS
from bench.tables import Figure, Table
from bench.targets import target
from bench.tracks.base import ReportFromItems, TrackContext
from dataformat.atomic import temp_name

RUN_TIMEOUT_S = 600
COLUMNS = ["sequence", "method", "frames", "mode", "key", "height", "width", "s_per_frame", "odometry_s_per_frame",
           "peak_growth_mb", "peak_rss_mb", "map_points", "status", "ate_m", "accuracy_mean_m",
           "surface_error_mean_m", "completeness_mean_m", "precision", "recall", "wall_s"]
"""Column order of measurements.csv (rows are appended one by one; a row lacks what its method has not)."""


@dataclasses.dataclass(frozen=True)
class Job:
    sequence: str
    method: str
    frames: int
    mode: str = "forward"

    @property
    def key(self) -> str:
        return f"{self.sequence}|{self.method}|{self.frames}|{self.mode}"


JERKY_SIZE = (120, 160)
"""Resolution of the jerky sequences (the targets' measurement: 120×160)."""
JERKY_STEPS = ((2.0, 0.04), (4.0, 0.08), (6.0, 0.12), (8.0, 0.16), (10.0, 0.2))
"""(degrees, metres) per frame of the jerky sequences (quick: the second and the last)."""
TRACKERS = ("ours_icp", "ours_icp_prev_pose", "ours_icp_color", "ours_icp_color_prev_pose")
"""Our tracking rows read against Open3D's multi-scale ICP (ATE targets, ratio columns)."""
JERKY_METHODS = (*TRACKERS, "open3d_icp", "open3d_icp_multiscale")
COLOR_WEIGHT = 0.033
"""``color_weight`` of ``ours_icp_color``: Park et al.'s σ = 0.968 as (1 − σ)/σ (method.odometry.color)."""
FUSION_METHODS = ("ours_fusion", "ours_fusion_plain", "ours_fusion_merge", "ours_fusion_compact",
                  "ours_fusion_soft")
"""``ours_fusion`` is ``PointFusion()`` with its defaults (merging: FusionConfig's docstring says how);
``ours_fusion_plain`` is ``PointFusion(preset="plain")``
(Keller's rules, the defaults before), whose time per frame the defaults' is read against (the target
``geometry.fusion_vs_plain_time`` of bench/targets.toml)."""
MAP_TARGET_FRAMES = 32
"""The map-size and recall targets are read after this many frames (the targets: "after 32 frames")."""
PRESETS_COMPARED = ("plain", "default")
"""The fusion presets (method.fusion.pointfusion.PRESETS) timed side by side for ``geometry.fusion_vs_plain_time``:
the reference first."""
PRESETS_CSV = "fusion_presets.csv"
PRESETS_SUMMARY_CSV = "fusion_presets_summary.csv"
"""Per resolution: the presets' median CPU seconds per frame and their ratio (:meth:`GeometryTrack.preset_ratios`)."""


def jerky_name(deg: float, m: float) -> str:
    return f"jerky_{deg:g}deg_{100 * m:g}cm"


def _jerky_plan(profile: str) -> tuple[list[tuple[float, float]], int]:
    """(steps, frames) of the jerky sequences."""
    return ([JERKY_STEPS[1], JERKY_STEPS[-1]], 8) if profile == "quick" else (list(JERKY_STEPS), 16)


def _plan(profile: str) -> tuple[list[tuple[int, int]], list[Job]]:
    """Resolutions of the synthetic room and the jobs to run on them (the jerky and room jobs are added in run)."""
    if profile == "quick":
        res = [(120, 160), (240, 320)]
        jobs = []
        for h, w in res:
            s = f"synthetic_{h}x{w}"
            jobs += [Job(s, m, 8) for m in ("ours_fusion", "ours_icp", "open3d_icp", "gradslam_fusion")]
        s = "synthetic_120x160"
        jobs += [Job(s, "ours_fusion", 8, "backward"), Job(s, "ours_gradicp", 8, "backward"), Job(s, "open3d_tsdf", 8),
                 Job(s, "gradslam_fusion", 8, "backward")]
        return res, jobs
    res = [(120, 160), (240, 320), (480, 640)]
    jobs = []
    for h, w in res:
        s = f"synthetic_{h}x{w}"
        counts = (8, 32) if (h < 480 or profile == "full") else (8,)
        for L in counts:
            jobs += [Job(s, m, L) for m in (*FUSION_METHODS, "ours_icp", "open3d_icp", "open3d_icp_multiscale",
                                            "open3d_tsdf", "gradslam_fusion")]
            jobs += [Job(s, m, L, "backward") for m in ("ours_fusion", "ours_gradicp", "gradslam_fusion")]
        if MAP_TARGET_FRAMES not in counts:  # the map targets at every resolution: the maps after 32 frames
            jobs += [Job(s, m, MAP_TARGET_FRAMES) for m in (*FUSION_METHODS, "gradslam_fusion")]
        if h < 480:  # gradslam's brute-force ICP costs seconds per frame
            jobs.append(Job(s, "gradslam_icp", 8))
    return res, jobs


SWEEP_FRAMES = {"quick": 6, "default": 9, "full": 16}
"""Frames of the 240×320 orbit in the error-against-time sweep (frame pairs: one fewer). The orbit's pairs are
alike (5° each): 8 pairs give its RMS errors as well as 15, for half the sweep's seconds."""
THREADS = 1
"""Every measurement is single-threaded (torch intra-op threads and OMP_NUM_THREADS, which Open3D honours):
on a shared 2-core machine more threads measure the machine's load rather than the methods (OpenMP barriers
wait for descheduled threads; the figure is in docs/benchmark.md, *geometry*)."""

MERGE_RADIUS_M = 0.01
"""Merge radius and new-point voxel of ``ours_fusion_merge`` (m; no pixel-relative part), which also takes
the border and depth-edge pixels in with one-sided normals. Measured on the analytic room after 32 frames
(120×160, 240×320; with the crease mask of ``MERGE_CREASE_DEG``): 0.77×, 0.34× gradslam's points at
recall@1cm 0.944, 0.9954 (gradslam's: 0.776, 0.9941); with central-difference normals only, 240×320's
recall stops at 0.9866 (those pixels never enter). ``python -m bench.baselines.map_sweep --gradslam`` reproduces
these (and other radii with ``--radii``)."""
COMPACT_RADIUS_M = 0.0135
"""The same for ``ours_fusion_compact`` (central-difference normals only): 0.47×, 0.23× the points at
recall 0.797, 0.966. A radius from 0.01 to 0.017 m trades size for recall; 0.0135 is the largest that keeps
120×160's recall above gradslam's (with one-sided normals it needs 0.014 m, at precision 0.995 not 0.998).
``python -m bench.baselines.map_sweep --radii 0.01 0.0135 0.014 0.017 --one-sided both`` reproduces these."""
MERGE_CREASE_DEG = 30.0
"""``max_bend_deg`` of the merging rows: pixels whose one-sided differences bend by more than this (the
pixels on a crease, whose central difference mixes two faces) get no normal and do not enter the map. Without
it those pixels fuse the two faces' points into means off both, up to ~3 mm (0.5 % of the map's points past
0.1 mm), and the mean exact surface error after 32 frames was 3.7 µm at 240×320 against gradslam's 1.7 µm;
with it 1.2 µm (120×160: 2.2 µm against 5.2 µm). The depth here is exact; on noisy depth one-sided
differences bend everywhere, and this mask would need a tolerance above the noise. Reproduce (ours):
``python -m bench.baselines.map_sweep --sizes 240x320 --radii 0.01 --one-sided yes --crease-deg 30 none``."""


def _merging(radius_m: float, *, one_sided_normals: bool, crease_deg: float | None = MERGE_CREASE_DEG) -> dict:
    """PointFusion options of a merging variant: rule 3' (method.fusion.associate) within radius_m along the
    surface over a 5×5 neighbourhood (the radius spans 2 pixels at 240×320), new points grouped per voxel of
    that edge (method.fusion.voxelgroup), creases masked (``crease_deg``, None = not), optionally one-sided
    normals (FusionConfig.one_sided_normals)."""
    return {"merge_radius_px": 0.0, "merge_radius_m": radius_m, "merge_radius_max_px": None,
            "merge_reference_depth_m": None,
            "new_point_voxel_m": radius_m, "search_px": 2, "one_sided_normals": one_sided_normals,
            "max_bend_deg": crease_deg}


OPTIONS = {
    "ours_fusion": {"threads": THREADS},
    "ours_fusion_plain": {"threads": THREADS, "preset": "plain"},
    "ours_fusion_merge": {"threads": THREADS, "fusion": _merging(MERGE_RADIUS_M, one_sided_normals=True)},
    "ours_fusion_compact": {"threads": THREADS, "fusion": _merging(COMPACT_RADIUS_M, one_sided_normals=False)},
    "ours_fusion_soft": {"threads": THREADS, "preset": "plain", "fusion": {"association": "soft"}},
    "ours_icp": {"threads": THREADS, "odometry": {"downsample": 2}},
    "ours_icp_prev_pose": {"threads": THREADS, "odometry": {"downsample": 2}, "motion_model": "none"},
    "ours_icp_color": {"threads": THREADS, "odometry": {"downsample": 2, "color_weight": COLOR_WEIGHT}},
    "ours_icp_color_prev_pose": {"threads": THREADS, "odometry": {"downsample": 2, "color_weight": COLOR_WEIGHT},
                                 "motion_model": "none"},
    "ours_gradicp": {"threads": THREADS, "odometry": {"downsample": 2}},
    "open3d_icp": {"iterations": 30, "max_distance": 0.1},
    # Open3D's multi-scale recipe (voxels 8, 4, 2 cm; 50, 30, 14 iterations; correspondences within 2 voxels)
    "open3d_icp_multiscale": {"voxels": [0.08, 0.04, 0.02], "level_iterations": [50, 30, 14], "distance_factor": 2.0},
    "open3d_tsdf": {"voxel": 0.01},  # VoxelBlockGrid (the legacy ScalableTSDFVolume extracted 0 points here)
    "gradslam_fusion": {"threads": THREADS},
    "gradslam_icp": {"threads": THREADS},
}


def _synthetic_sequence(h: int, w: int, n: int, poses=None) -> dict[str, np.ndarray]:
    """The analytic box room seen along ``poses`` (n, 4, 4) (default: the smooth orbit)."""
    import torch

    from method.io import synthetic as S

    poses = S.orbit_trajectory(n, dtype=torch.float64) if poses is None else poses
    frames = S.scene_frames(S.box_room(), poses, h, w, dtype=torch.float64)  # exact depth, the procedural colour
    K = frames.K[0]
    return {"depth": frames.depth[0, ..., 0].float().numpy(), "rgb": frames.rgb[0].float().numpy(),
            "K": K.float().numpy(), "poses": poses.float().numpy(),
            "gt_scale": np.array(max(1, -(-240 // h)))}  # ground truth rendered at ≥ 240 rows


def _jerky_sequence(deg: float, m: float, n: int, seed: int) -> dict[str, np.ndarray]:
    """The box room along a jerky path of n frames (one seeded generator per sequence)."""
    import torch

    from method.io import synthetic as S

    rng = np.random.default_rng([seed, int(round(deg * 100)), int(round(m * 1e4))])
    return _synthetic_sequence(*JERKY_SIZE, n, S.jerky_trajectory(n, deg, m, rng, dtype=torch.float64))


def _dataset_sequences(ctx: TrackContext, n: int) -> tuple[dict[str, dict[str, np.ndarray]], str]:
    """Rooms of the dataset as sequences, or ({}, why not)."""
    try:
        from method.io.dataset import list_scenes, load_scene
    except ImportError as e:
        return {}, f"method.io.dataset not importable: {e}"
    try:
        scenes = list_scenes(ctx.dataset_dir, family="room")
    except Exception as e:  # a dataset without rooms or without the manifest
        return {}, f"no rooms listed: {e}"
    out = {}
    for sid in scenes[:1 if ctx.profile == "quick" else 6]:
        sf = load_scene(ctx.dataset_dir, sid)
        L = min(n, sf.rgbd.depth.shape[1])
        out[f"{sid}"] = {"depth": sf.rgbd.depth[0, :L, ..., 0].float().numpy(), "K": sf.K.float().numpy(),
                         "rgb": sf.rgbd.rgb[0, :L].float().numpy(), "poses": sf.T_world_cam[:L].float().numpy()}
    return out, "" if out else "dataset has no rooms"


def append_row(csv: Path, row: dict) -> None:
    """Append one measurement to ``csv`` in :data:`COLUMNS` order (missing fields empty)."""
    unknown = sorted(set(row) - set(COLUMNS))
    if unknown:
        raise ValueError(f"row: unknown fields {unknown}; expected some of {COLUMNS}")
    old = [read_csv(csv)] if csv.exists() else []
    write_csv(csv, pd.concat([*old, pd.DataFrame([row])], ignore_index=True).reindex(columns=COLUMNS))


class GeometryTrack(ReportFromItems):
    name = "geometry"

    def skip_reason(self, ctx: TrackContext) -> str | None:
        return None  # the analytic room needs no data; dataset rooms are added where present

    def __init__(self):
        self._gt_cache: dict[tuple[str, int], np.ndarray] = {}
        """Ground-truth surface samples per (sequence, frames) of the current run."""

    def run(self, ctx: TrackContext) -> None:
        self._gt_cache.clear()
        out = Path(ctx.out_dir)
        (out / "inputs").mkdir(parents=True, exist_ok=True)
        (out / "runs").mkdir(exist_ok=True)
        resolutions, jobs = _plan(ctx.profile)
        n_max = max(j.frames for j in jobs)
        sequences = {}
        for h, w in resolutions:
            sequences[f"synthetic_{h}x{w}"] = _synthetic_sequence(h, w, n_max)
        rooms, why = _dataset_sequences(ctx, n_max)
        sequences.update(rooms)
        for sid in rooms:
            jobs += [Job(sid, m, min(8, len(rooms[sid]["depth"]))) for m in (
                "ours_fusion", *TRACKERS, "open3d_icp", "open3d_icp_multiscale", "open3d_tsdf", "gradslam_fusion")]
        steps, n_jerky = _jerky_plan(ctx.profile)
        first = []  # the jerky and room sequences run first: the cheapest rows that answer the tracking questions
        for deg, m in steps:
            name = jerky_name(deg, m)
            sequences[name] = _jerky_sequence(deg, m, n_jerky, ctx.seed)
            first += [Job(name, meth, n_jerky) for meth in JERKY_METHODS]
        jobs = first + [j for j in jobs if not j.sequence.startswith("synthetic_")] + [
            j for j in jobs if j.sequence.startswith("synthetic_")]
        for name, seq in sequences.items():
            np.savez(out / "inputs" / f"{name}.npz", **seq)
        gs_python, gs_status = gradslam_env(build=ctx.profile != "quick", log_path=out / "gradslam_env.log")
        env = {"gradslam": gs_status, "gradslam_python": gs_python, "dataset_rooms": sorted(rooms) or why,
               "memory": "peak RSS growth: VmHWM (/proc/self/status) after the call minus RSS before it, "
                         "fresh process per row", "threads": THREADS, "slots": SLOTS}
        write_json(out / "env.json", env)

        csv = out / "measurements.csv"
        done = set(pd.read_csv(csv)["key"]) if csv.exists() else set()
        todo = [job for job in jobs if job.key not in done]
        lengths: dict[str, set[int]] = {}  # the ground truth first, so that measurements neighbour measurements only
        for job in todo:
            if not job.method.startswith("open3d_icp"):  # every other method returns a map
                lengths.setdefault(job.sequence, set()).add(job.frames)
        for name, Ls in lengths.items():  # each frame once per sequence (8 frames' samples are 32's first 8)
            for L, gt in surface_samples_prefixes(sequences[name], Ls).items():
                self._gt_cache[(name, L)] = gt
        processes = measure_all(todo, lambda job: self._process(job, sequences[job.sequence], out, gs_python,
                                                                gs_status))  # SLOTS at once
        for job, (outcome, row) in processes:
            append_row(csv, self._row(job, outcome, row, sequences[job.sequence]))
        self._sweep(ctx, sequences, out)
        self._presets(resolutions, out)
        self._derive(out)
        self._plot(out)

    @staticmethod
    def _presets(resolutions, out: Path) -> None:
        """fusion_presets.csv: the default and the plain fusion side by side in one fresh single-threaded process,
        frame by frame in turn (:func:`method.fusion.timing.time_presets`, the orbit room, ``MAP_TARGET_FRAMES``
        frames per resolution), alone on the machine: the time ratio of the target
        ``geometry.fusion_vs_plain_time`` is read from here, where a machine's changing load reaches both alike."""
        csv = out / PRESETS_CSV
        if csv.exists():
            return
        tmp = temp_name(csv)  # the CLI's output: this process's own temporary name beside the CSV (dataformat.atomic)
        cmd = [sys.executable, "-m", "method.fusion.timing", "--sizes", *(f"{h}x{w}" for h, w in resolutions),
               "--frames", str(MAP_TARGET_FRAMES), "--presets", *PRESETS_COMPARED, "--threads", str(THREADS),
               "--csv", str(tmp)]
        env = os.environ | {"OMP_NUM_THREADS": str(THREADS), "MKL_NUM_THREADS": str(THREADS)}
        t0 = time.perf_counter()
        try:
            subprocess.run(cmd, cwd=REPO, env=env, check=True, capture_output=True, text=True,
                           timeout=RUN_TIMEOUT_S)
            df = read_csv(tmp)
        finally:
            tmp.unlink(missing_ok=True)  # only the temporary this call named
        df["wall_s"] = (time.perf_counter() - t0) / len(df)  # each row's share of the process: they sum to it
        write_csv(csv, df)

    @staticmethod
    def preset_ratios(presets: pd.DataFrame) -> pd.DataFrame:
        """Per resolution (``size``): the median CPU seconds per frame of each of :data:`PRESETS_COMPARED` over
        frames 1 … L − 1 (frame 0 has no map to associate with), their ratio default / plain, the map sizes
        after the last frame, and the rows' ``wall_s``."""
        warm = presets[presets["frame"] >= 1]
        med = warm.pivot_table(index="size", columns="preset", values="cpu_s", aggfunc="median")
        last = presets[presets["frame"] == presets["frame"].max()].pivot_table(index="size", columns="preset",
                                                                              values="points", aggfunc="first")
        plain, default = PRESETS_COMPARED
        out = pd.DataFrame({f"{plain}_cpu_s": med[plain], f"{default}_cpu_s": med[default],
                            "ratio": med[default] / med[plain], f"{plain}_points": last[plain],
                            f"{default}_points": last[default],
                            "wall_s": presets.groupby("size")["wall_s"].sum()}).reset_index()
        return out

    @staticmethod
    def _derive(out: Path) -> None:
        """The report's derived tables as CSVs of their own (every number of the report is a CSV row):
        ate_by_step.csv and targets.csv, from measurements.csv (and fusion_presets.csv)."""
        df = read_csv(out / "measurements.csv")
        presets = read_csv(out / PRESETS_CSV) if (out / PRESETS_CSV).exists() else None
        if presets is not None:
            write_csv(out / PRESETS_SUMMARY_CSV, GeometryTrack.preset_ratios(presets))
        for name, frame in (("ate_by_step.csv", GeometryTrack.ate_by_step(df)), ("targets.csv",
                                                                                GeometryTrack.targets(df, presets))):
            if len(frame):
                write_csv(out / name, frame)

    # --- one subprocess measurement -------------------------------------------------------------------
    def _gt(self, sequence: str, frames: int, seq) -> np.ndarray:
        """The ground-truth surface samples of (sequence, frames), computed once per run (every method of a
        sequence and length scores against the same samples)."""
        key = (sequence, frames)
        if key not in self._gt_cache:
            self._gt_cache[key] = surface_samples(seq, frames)
        return self._gt_cache[key]

    def _measure(self, job: Job, seq, out: Path, gs_python, gs_status) -> dict:
        """One job's measurements.csv row: its process, then its scores."""
        return self._row(job, *self._process(job, seq, out, gs_python, gs_status), seq)

    def _process(self, job: Job, seq, out: Path, gs_python, gs_status):
        """Run the job's measurement process (thread-safe: :func:`bench.protocol.measure_all` runs several):
        (its Outcome or None where it was skipped, the row so far)."""
        t0 = time.perf_counter()
        row = dataclasses.asdict(job) | {"key": job.key, "height": int(seq["depth"].shape[1]),
                                         "width": int(seq["depth"].shape[2])}
        python = sys.executable
        if job.method.startswith("gradslam"):
            if gs_python is None:
                return None, row | {"status": f"skipped: gradslam {gs_status}", "wall_s": time.perf_counter() - t0}
            python = gs_python
        stem = job.key.replace("|", "__")
        spec = {"input": str(out / "inputs" / f"{job.sequence}.npz"), "method": job.method, "frames": job.frames,
                "mode": job.mode, "options": OPTIONS[job.method], "output": str(out / "runs" / f"{stem}.json")}
        got = run_spec("bench.protocol.measure", spec, out / "runs" / f"{stem}.spec.json", python=python,
                       timeout_s=RUN_TIMEOUT_S, threads=THREADS)
        return got, row | {"wall_s": time.perf_counter() - t0}

    def _row(self, job: Job, got, row: dict, seq) -> dict:
        """The measurements.csv row of a finished process: its timings and memory, the ATE of tracked rows and
        the map's scores; ``wall_s`` is the process's seconds plus the scoring's."""
        if got is None:
            return row
        if got.status != "ok":
            return row | {"status": got.status}
        t0 = time.perf_counter()
        res, arrays = got.result, got.arrays
        row |= {k: res[k] for k in ("s_per_frame", "odometry_s_per_frame", "peak_growth_mb", "peak_rss_mb",
                                    "map_points")}
        row["status"] = "ok"
        from bench.metrics.trajectory import ate_rmse

        gt_poses = seq["poses"][:job.frames].astype(np.float64)
        tracked = job.method not in FUSION_METHODS and not job.method.startswith(("gradslam_fusion", "open3d_tsdf"))
        # (the fusion and TSDF rows use the ground-truth poses)
        row["ate_m"] = float(ate_rmse(arrays["poses"], gt_poses)) if tracked else float("nan")
        if len(arrays["points"]):
            row |= score_map(arrays["points"], self._gt(job.sequence, job.frames, seq), seq)
        row["wall_s"] += time.perf_counter() - t0
        return row

    # --- error against run time -----------------------------------------------------------------------
    def _sweep(self, ctx: TrackContext, sequences, out: Path) -> None:
        csv = out / "sweep.csv"
        if csv.exists():
            return
        import torch

        from method.geometry.projection import unproject_depth
        from method.geometry.vertex_normal import normal_map
        from method.odometry import LiveFrame, OdometryTarget, make_odometry

        set_omp = "OMP_NUM_THREADS" not in os.environ
        if set_omp:  # before Open3D loads (it reads it once); removed again below
            os.environ["OMP_NUM_THREADS"] = str(THREADS)
        threads_before = torch.get_num_threads()
        torch.set_num_threads(THREADS)
        seq = sequences["synthetic_240x320"]
        n = SWEEP_FRAMES[ctx.profile]
        depth = torch.from_numpy(seq["depth"][:n])[..., None]
        K = torch.from_numpy(seq["K"])[None].expand(n, 3, 3).contiguous()
        poses = torch.from_numpy(seq["poses"][:n])
        V = unproject_depth(depth, K)
        N, ok = normal_map(V, depth[..., 0] > 0)
        frames = [LiveFrame(V[i:i + 1], N[i:i + 1], ok[i:i + 1], K[i:i + 1]) for i in range(n)]
        iters = (2, 5, 10) if ctx.profile == "quick" else (1, 2, 3, 5, 10, 20)
        dss = (2, 4) if ctx.profile == "quick" else (1, 2, 4, 8)
        rows = []
        for name in ("icp", "gradicp"):
            for it in iters:
                for ds in dss:
                    odom = make_odometry(name, iterations=it, downsample=ds, tolerance=0.0)
                    t0 = time.perf_counter()
                    errs, rots = [], []
                    for i in range(1, n):
                        with torch.no_grad():
                            target = OdometryTarget.from_frame(frames[i - 1], poses[i - 1:i])
                            r = odom(frames[i], target, poses[i - 1:i])
                        d = torch.linalg.inv(poses[i:i + 1].double()) @ r.T_world_cam.double()
                        errs.append(float(d[0, :3, 3].norm()))
                        rots.append(float(rotation_angle_deg(d[0, :3, :3].numpy())))
                    wall = time.perf_counter() - t0
                    rows.append(dict(method=f"ours_{name}", iterations=it, downsample=ds, pairs=n - 1,
                                     s_per_frame=wall / (n - 1),
                                     trans_err_mm=1e3 * float(np.sqrt(np.mean(np.square(errs)))),
                                     rot_err_deg=float(np.sqrt(np.mean(np.square(rots)))), wall_s=wall))
        rows += self._sweep_open3d(seq, n, iters, dss)
        torch.set_num_threads(threads_before)
        if set_omp:
            del os.environ["OMP_NUM_THREADS"]
        write_csv(csv, pd.DataFrame(rows))

    @staticmethod
    def _sweep_open3d(seq, n, iters, dss) -> list[dict]:
        import open3d as o3d

        K = seq["K"].astype(np.float64)
        H, W = seq["depth"].shape[1:]
        vv, uu = np.mgrid[:H, :W]  # (H, W) rows, columns
        reg = o3d.pipelines.registration
        rows = []
        for ds in dss:
            clouds = []
            for i in range(n):
                z = seq["depth"][i].astype(np.float64)
                pts = points_cam(z, K, (uu % ds == 0) & (vv % ds == 0))
                pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
                pc.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=0.05 * ds, max_nn=30))
                pc.orient_normals_towards_camera_location(np.zeros(3))
                clouds.append(pc)
            for it in iters:
                t0 = time.perf_counter()
                errs, rots = [], []
                for i in range(1, n):
                    r = reg.registration_icp(clouds[i], clouds[i - 1], 0.1, np.eye(4),
                                             reg.TransformationEstimationPointToPlane(),
                                             reg.ICPConvergenceCriteria(max_iteration=it))
                    P0, P1 = seq["poses"][i - 1].astype(np.float64), seq["poses"][i].astype(np.float64)
                    T_rel_gt = np.linalg.inv(P0) @ P1
                    d = np.linalg.inv(T_rel_gt) @ r.transformation
                    errs.append(float(np.linalg.norm(d[:3, 3])))
                    rots.append(float(rotation_angle_deg(d[:3, :3])))
                wall = time.perf_counter() - t0
                rows.append(dict(method="open3d_icp", iterations=it, downsample=ds, pairs=n - 1,
                                 s_per_frame=wall / (n - 1),
                                 trans_err_mm=1e3 * float(np.sqrt(np.mean(np.square(errs)))),
                                 rot_err_deg=float(np.sqrt(np.mean(np.square(rots)))), wall_s=wall))
        return rows

    @staticmethod
    def _plot(out: Path) -> None:
        df = read_csv(out / "sweep.csv")
        fig, axes = new_figure()
        ax = axes[0, 0]
        markers = {"ours_icp": "o-", "ours_gradicp": "s--", "open3d_icp": "^:"}  # method → marker, ds → colour
        colours = dict(zip(sorted(df["downsample"].unique()), ("C0", "C1", "C2", "C3", "C4")))
        for (method, ds), g in df.groupby(["method", "downsample"]):
            g = g.sort_values("iterations")
            ax.plot(g["s_per_frame"], g["trans_err_mm"].clip(lower=1e-4), markers.get(method, "x-"),
                    color=colours.get(ds, "k"), label=f"{method} ds={ds}")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("seconds per frame (odometry only)")
        ax.set_ylabel("RMS translation error per pair (mm)")
        ax.set_title("Frame-to-frame ICP, synthetic room 240×320")
        ax.legend(fontsize=6)
        fig.tight_layout()
        save_figure(fig, out / "error_vs_time.png", dpi=120)
        jerky = read_csv(out / "ate_by_step.csv") if (out / "ate_by_step.csv").exists() else pd.DataFrame()
        if len(jerky):
            long = jerky.melt(id_vars=["step_deg", "step_cm"], value_vars=[m for m in JERKY_METHODS if m in jerky],
                              var_name="method", value_name="ate_mm")
            plot_lines(long, "step_deg", "ate_mm", out / "ate_vs_step.png", group="method", logy=True,
                       title="ATE against step size (jerky paths, 120×160)", xlabel="degrees (and cm × 2) per frame",
                       ylabel="ATE RMSE (mm)")

    # --- report: tidy frames ----------------------------------------------------------------------------
    @staticmethod
    def ate_by_step(df: pd.DataFrame) -> pd.DataFrame:
        """ATE (mm) of every jerky sequence: one row per step size, one column per method, the ratios of
        ours to Open3D's multi-scale ICP, and ``wall_s`` (the sequence's measurements summed)."""
        ok = df[(df["status"] == "ok") & df["sequence"].str.startswith("jerky_")]
        if not len(ok):
            return pd.DataFrame()
        t = ok.pivot_table(index="sequence", columns="method", values="ate_m", aggfunc="first") * 1e3
        wall = ok.groupby("sequence")["wall_s"].sum().reindex(t.index)
        steps = t.index.str.extract(r"jerky_([0-9.]+)deg_([0-9.]+)cm").astype(float)
        t = t.reset_index(drop=True)
        t.insert(0, "step_cm", steps[1].to_numpy())
        t.insert(0, "step_deg", steps[0].to_numpy())
        t.columns.name = None
        for ours in TRACKERS:
            if ours in t and "open3d_icp_multiscale" in t:
                t[f"{ours}/open3d_multiscale"] = t[ours] / t["open3d_icp_multiscale"]
        t["wall_s"] = wall.to_numpy()  # the measurements of the step's sequence, all methods
        return t.sort_values("step_deg").reset_index(drop=True)

    @staticmethod
    def targets(df: pd.DataFrame, presets: pd.DataFrame | None = None) -> pd.DataFrame:
        """The targets read from the measured rows: one row per (target, sequence) with the measured value,
        the reference it is compared with, their ratio, whether the target is met and ``wall_s`` (the measured
        row's run time). The default fusion's time against the plain one's is read from ``presets``
        (fusion_presets.csv: both side by side in one process), one row per resolution."""
        ok = df[df["status"] == "ok"]

        def val(seq, method, frames, mode, col):
            r = ok[(ok["sequence"] == seq) & (ok["method"] == method) & (ok["frames"] == frames) & (ok["mode"] == mode)]
            return float(r[col].iloc[0]) if len(r) and col in r else float("nan")

        def row(key: str, seq: str, frames, method: str, measured: float, reference: float | None = None) -> dict:
            t = target(key)
            reference = t.bound if t.kind == "absolute" else reference
            return dict(target=t.text, sequence=seq, frames=frames, method=method, measured=measured,
                        reference=reference, ratio=t.ratio(measured, reference), met=t.met(measured, reference))

        map_targets = {"geometry.map_size": "map_points", "geometry.recall": "recall",
                       "geometry.accuracy": "accuracy_mean_m", "geometry.surface_error": "surface_error_mean_m"}
        rows = []
        for seq in sorted(s for s in ok["sequence"].unique() if s.startswith("synthetic_")):
            for L in sorted(ok.loc[ok["sequence"] == seq, "frames"].unique()):
                for m in FUSION_METHODS if L >= MAP_TARGET_FRAMES else ():
                    for key, col in map_targets.items():
                        rows.append(row(key, seq, L, m, val(seq, m, L, "forward", col),
                                        val(seq, "gradslam_fusion", L, "forward", col)))
                f, g = (val(seq, m, L, "forward", "s_per_frame") for m in ("ours_fusion", "gradslam_fusion"))
                if not (math.isnan(f) or math.isnan(g)):  # a length the speed was measured at
                    rows.append(row("geometry.fusion_speed", seq, L, "ours_fusion", f, g))
                icp = val(seq, "ours_icp", L, "forward", "odometry_s_per_frame")
                if not math.isnan(icp):  # (480×640 has maps after 32 frames, ICP after 8 only)
                    rows.append(row("geometry.icp_time", seq, L, "ours_icp", icp))
        ate = lambda seq, m: val(seq, m, int(ok.loc[ok["sequence"] == seq, "frames"].max()), "forward", "ate_m")  # noqa: E731
        for seq in sorted(ok["sequence"].unique()):
            if seq.startswith("synthetic_"):
                continue
            ref = ate(seq, "open3d_icp_multiscale")
            for m in TRACKERS:
                a = ate(seq, m)
                if math.isnan(a):
                    continue
                rows.append(row("geometry.ate_vs_open3d", seq, np.nan, m, a, ref))
                if seq.startswith("jerky_"):
                    rows.append(row("geometry.ate_jerky", seq, np.nan, m, a))
        for r in rows:  # the measured row's run time
            L = r["frames"]
            if math.isnan(L):
                L = int(ok.loc[ok["sequence"] == r["sequence"], "frames"].max())
            r["wall_s"] = val(r["sequence"], r["method"], L, "forward", "wall_s")
        if presets is not None and len(presets):
            plain, default = PRESETS_COMPARED
            L = int(presets["frame"].max()) + 1
            for _, p in GeometryTrack.preset_ratios(presets).iterrows():
                r = row("geometry.fusion_vs_plain_time", f"synthetic_{p['size']}", L, "ours_fusion",
                        float(p[f"{default}_cpu_s"]), float(p[f"{plain}_cpu_s"]))
                rows.append(r | {"wall_s": float(p["wall_s"])})
        return pd.DataFrame(rows)

    def report_items(self, out_dir: Path) -> list:
        out = Path(out_dir)
        items: list = ["## Geometry: ∇PointFusion and odometry vs Open3D and gradslam 0.1.0"]
        if (out / "env.json").exists():
            env = json.loads((out / "env.json").read_text())
            items.append(f"gradslam: {env.get('gradslam')}; dataset rooms: {env.get('dataset_rooms')}; "
                         f"memory = {env.get('memory')}.")
        if (out / "measurements.csv").exists():
            df = read_csv(out / "measurements.csv")
            cols = [c for c in ("sequence", "method", "frames", "mode", "s_per_frame", "odometry_s_per_frame",
                                "peak_growth_mb", "map_points", "ate_m", "accuracy_mean_m", "surface_error_mean_m",
                                "recall", "status",
                                "wall_s") if c in df.columns]
            items.append(Table(df[cols].reset_index(drop=True), title="Measurements"))
            if (out / "ate_by_step.csv").exists():
                items += [Table(read_csv(out / "ate_by_step.csv"),
                                title="ATE (mm) against step size: jerky paths, 120×160",
                                caption="Every frame-to-frame motion is the stated rotation and camera travel in a "
                                        "random direction. Open3D runs frame to frame from the identity; ours "
                                        "frame to model, with (ours_icp) and without (ours_icp_prev_pose) the "
                                        "motion model, and the same two with the colour term (ours_icp_color, "
                                        "ours_icp_color_prev_pose)."),
                          Figure("ate_vs_step.png", "ATE against step size")]
            if (out / "targets.csv").exists():
                items.append(Table(read_csv(out / "targets.csv"), title="Targets"))
        if (out / PRESETS_SUMMARY_CSV).exists():
            items.append(Table(read_csv(out / PRESETS_SUMMARY_CSV),
                               title="The default fusion against the plain one, side by side",
                               caption=f"Median CPU seconds per frame over frames 1–{MAP_TARGET_FRAMES - 1} of the "
                                       "orbit room, both fused frame by frame in turn in one single-threaded "
                                       "process (python -m method.fusion.timing --presets plain default)."))
        if (out / "sweep.csv").exists():
            items += [Table(read_csv(out / "sweep.csv"), title="Error against run time (frame-to-frame, 240×320)"),
                      Figure("error_vs_time.png", "error vs time")]
        return items
