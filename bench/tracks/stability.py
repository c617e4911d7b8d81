"""Stability track: the stiff/extreme inputs of the BRDF, the losses, ∇LM and fusion.

For each component the track evaluates a grid of extreme cases in float32 (forward and backward) and
the same inputs cast to float64, and records per case (one row of ``cases.csv``):

- ``n_values`` / ``n_nonfinite_values``: outputs evaluated and how many are NaN/inf (float32);
- ``n_grads`` / ``n_nonfinite_grads``: gradient entries and how many are NaN/inf (float32);
- ``err_value`` / ``err_grad``: worst normwise relative error of float32 against float64 on the same
  inputs, ``‖a − b‖ / (‖b‖ + ERR_FLOOR)`` (:func:`method.material.float32_error.rel_err`) over one vector
  (a BRDF value's 3 channels, one input's gradient, a pose, a fused point), then the max over the case's
  vectors (NaN where either is not finite, or where the float32 and float64 runs took different discrete
  decisions, e.g. a different number of fused points);
- ``tol_value`` / ``tol_grad``: the tolerances the errors are judged by. BRDF rows: the row's conditioning-
  aware ``value_rtol`` and ``brdf_grad_rtol`` (of the input with the worst gradient error;
  both :mod:`method.material.float32_error`, the float32 error model); losses ``VALUE_TOL`` (gradients
  reported, not gated); odometry/fusion ``ITERATIVE_TOL``;
- ``grad_ratio``: worst gradient error / its tolerance (BRDF: over the six inputs);
- ``passed``: finite outputs and gradients, ``err_value ≤ tol_value`` and ``grad_ratio ≤ 1`` (for "defined"
  cases; cases where the function is not defined, e.g. ``l = −v`` or a zero normal, only need to be
  finite), and for odometry the expected ``failed`` flag (a degenerate or disjoint input must be
  reported as failed, never returned as NaN);
- ``wall_s``: the wall seconds of the evaluation that produced the row (a vectorised batch's time is
  split evenly over its rows).

Components: ``brdf`` (method.material.numerics.extreme_grid, every row), the three flat losses of
DESIGN.md on maps made of the grid's rows (prediction = the grid, target = the grid shifted by one
row, and target = prediction), ``gradicp`` (``make_odometry("gradicp")``: three orthogonal planes as
control, a single plane, pure rotation by 1° and 3°, no overlap, no valid pixel, huge/small/zero damping) and
``pointfusion`` (``PointFusion(odom="gt")``: depths of 1 mm and 1 km, holes, a 1 m/10 m
discontinuity, planes at 60°, 75°, 85° and 89.5° to the optical axis). A component whose module is missing
is listed in ``sections.csv`` as unavailable, with the import error; nothing is filled in.
All of it runs on CPU in well under a minute; the profile does not change the grid.
"""

from __future__ import annotations

import math
import re
import time
import traceback
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd
import torch

from bench.io import read_csv, save_figure, write_csv
from bench.plots import new_figure
from bench.tables import Figure, Table, format_number
from bench.tracks.base import ReportFromItems, TrackContext
from method.material.float32_error import (
    BRDF_ARGS,
    ERR_FLOOR,
    FLOAT32_COS_ERR,
    GRAD_NOISE_ULPS,
    GRAD_RTOL_BASE,
    VALUE_RTOL_BASE,
    brdf_grad_rtol,
    rel_err,
    value_rtol,
)

VALUE_TOL = 1e-3
"""Largest relative error of a float32 value against float64 for a passing case (closed forms)."""
LOSS_GRAD_TOL = math.inf
"""Loss gradients are reported, not gated: the L1 of log renders has a kink wherever two renders agree
(e.g. both 0 below the horizon), and there float32 and float64 legitimately pick different subgradients."""
ITERATIVE_TOL = 1e-3
"""Largest relative error of a float32 pose/point against float64 for iterative methods (ICP, fusion)."""
MAX_LISTED = 25
"""Failing cases listed per component in the report (all are in cases.csv)."""

COLUMNS = ["component", "case", "defined", "n_values", "n_nonfinite_values", "n_grads", "n_nonfinite_grads",
           "err_value", "err_grad", "tol_value", "tol_grad", "grad_ratio", "passed", "note", "wall_s"]


def _e(x: float) -> str:
    """A small number as the report writes it: 2.4e-7, 1e-4 (no zero-padded exponent)."""
    return re.sub(r"\.?0*e-0*", "e-", f"{x:.1e}")


def _worst(e: torch.Tensor) -> float:
    """Largest entry; NaN if any entry is NaN (torch.max propagates it: a comparison was impossible) or none."""
    return float(e.max()) if e.numel() else float("nan")


def _nonfinite(x: torch.Tensor | None, dim: int | None = None):
    """Count of NaN/inf entries: an int, or per row (a tensor) when ``dim`` is given; 0 for None."""
    if x is None:
        return 0
    bad = ~torch.isfinite(x.detach())
    return int(bad.sum()) if dim is None else bad.sum(dim=dim)


# ------------------------------------------------------------------------------------------- BRDF
def brdf_cases(seed: int) -> list[dict]:
    """One row per extreme-grid row: value and gradients w.r.t. all six inputs, float32 vs float64.

    Criterion (defined rows): value error ≤ :func:`method.material.float32_error.value_rtol` of the row, and
    every input's gradient error ≤ its :func:`method.material.float32_error.brdf_grad_rtol`. The row records the
    raw worst errors, the value
    tolerance, the tolerance of the input with the worst gradient error, and ``grad_ratio`` = the
    largest gradient error / tolerance over the six inputs (≤ 1 passes).
    """
    from method.material.brdf import brdf
    from method.material.numerics import extreme_grid

    t0 = time.perf_counter()
    out = {}
    g = extreme_grid(torch.float32)  # the float32 inputs, cast up for the reference
    for dtype in (torch.float32, torch.float64):
        inputs = [getattr(g, n).to(dtype).clone().requires_grad_(True) for n in BRDF_ARGS]
        f = brdf(*inputs)  # (M, 3)
        grads = torch.autograd.grad(f.sum(), inputs, allow_unused=True)
        out[dtype] = (f.detach(), [torch.zeros_like(x) if gr is None else gr for x, gr in zip(inputs, grads)])
    tol_value = value_rtol(g.normal, g.light, g.view, g.roughness)[:, 0]  # (M,) float64
    tol_grad = brdf_grad_rtol([getattr(g, n).double() for n in BRDF_ARGS])  # (M, 6)
    wall = (time.perf_counter() - t0) / len(g)
    (f32, g32), (f64, g64) = out[torch.float32], out[torch.float64]
    ev = rel_err(f32, f64)  # (M,) normwise over RGB
    eg_all = torch.stack([rel_err(a, b) for a, b in zip(g32, g64)], 1)  # (M, 6)
    eg, worst = eg_all.max(1)  # (M,) worst of the 6 inputs (NaN propagates) and which one
    tg = tol_grad.gather(1, worst[:, None])[:, 0]
    ratio = (eg_all / tol_grad).amax(1)  # (M,)
    nv = _nonfinite(f32, 1)
    ng = sum(_nonfinite(gr, 1) for gr in g32)  # (M,)
    n_grads = sum(gr.shape[1] for gr in g32)  # 16 per row (roughness has one channel)
    return [_row("brdf", label, bool(g.defined[i]), 3, int(nv[i]), n_grads, int(ng[i]), float(ev[i]), float(eg[i]),
                 wall, float(tol_value[i]), float(tg[i]), grad_ratio=float(ratio[i]))
            for i, label in enumerate(g.labels)]


def _row(component, case, defined, n_values, nf_values, n_grads, nf_grads, err_value, err_grad, wall,
         value_tol, grad_tol, note="", extra_ok=True, grad_ratio=None) -> dict:
    """One cases.csv row; ``grad_ratio`` (worst gradient error / its tolerance) defaults to err_grad / grad_tol."""
    finite = nf_values == 0 and nf_grads == 0
    if grad_ratio is None:
        grad_ratio = err_grad / grad_tol if n_grads else float("nan")
    if defined:
        errs_ok = (n_values == 0 or err_value <= value_tol) and (n_grads == 0 or grad_ratio <= 1)
    else:
        errs_ok = True
    return dict(component=component, case=case, defined=defined, n_values=n_values, n_nonfinite_values=nf_values,
                n_grads=n_grads, n_nonfinite_grads=nf_grads, err_value=err_value, err_grad=err_grad,
                tol_value=value_tol, tol_grad=grad_tol, grad_ratio=grad_ratio,
                passed=bool(finite and errs_ok and extra_ok), note=note, wall_s=wall)


# ----------------------------------------------------------------------------------------- losses
def loss_cases(seed: int) -> list[dict]:
    """The flat losses on 1×M maps of the grid rows: the scalar loss, and each pixel's gradient."""
    from method.material import losses
    from method.material.numerics import extreme_grid

    g = extreme_grid(torch.float32)
    maps32 = g.as_maps()  # {"normal": (1,3,1,M), ...}
    M = len(g)
    pairings = {"target=shifted grid": {k: v.roll(1, dims=-1) for k, v in maps32.items()},
                "target=prediction": {k: v.clone() for k, v in maps32.items()}}
    fns: dict[str, Callable] = {
        "rendering_loss": lambda p, t, gen: losses.rendering_loss(p, t, n_renders=9, generator=gen),
        "disentangled_rendering_loss": lambda p, t, gen: losses.disentangled_rendering_loss(
            p, t, n_renders=9, generator=gen),
        "disentangled_rendering_loss(autograd)": lambda p, t, gen: losses.disentangled_rendering_loss(
            p, t, n_renders=9, generator=gen, closed_form=False),
        "integrated_rendering_loss": lambda p, t, gen: losses.integrated_rendering_loss(p, t),
    }
    rows = []
    for loss_name, fn in fns.items():
        for pairing, target32 in pairings.items():
            t0 = time.perf_counter()
            res = {}
            for dtype in (torch.float32, torch.float64):
                pred = {k: v.to(dtype).clone().requires_grad_(True) for k, v in maps32.items()}
                target = {k: v.to(dtype) for k, v in target32.items()}
                gen = torch.Generator().manual_seed(seed)  # draws are float64 then cast: same configurations
                value = fn(pred, target, gen)
                grads = torch.autograd.grad(value, list(pred.values()), allow_unused=True)
                grads = [torch.zeros_like(x) if gr is None else gr for x, gr in zip(pred.values(), grads)]
                res[dtype] = (value.detach(), [gr.reshape(-1, M).T for gr in grads])  # (), [(M, C)] per map
            wall = time.perf_counter() - t0
            (v32, g32), (v64, g64) = res[torch.float32], res[torch.float64]
            eg = torch.stack([rel_err(a, b) for a, b in zip(g32, g64)], 1).amax(1)  # (M,) worst map, normwise
            ng = sum(_nonfinite(gr, 1) for gr in g32)
            rows.append(_row(loss_name, f"{pairing}: loss value", True, 1, _nonfinite(v32), 0, 0,
                             _worst(rel_err(v32.reshape(1), v64.reshape(1))), float("nan"), wall / (M + 1),
                             VALUE_TOL, math.inf, note=f"value {float(v64):.6g} (float64)"))
            target_defined = g.defined.roll(1) if pairing.startswith("target=shifted") else g.defined
            for i, label in enumerate(g.labels):
                rows.append(_row(loss_name, f"{pairing}: ∂/∂pred at {label}", bool(g.defined[i] & target_defined[i]),
                                 0, 0, 10, int(ng[i]), float("nan"), float(eg[i]), wall / (M + 1),
                                 VALUE_TOL, LOSS_GRAD_TOL))
    return rows


# --------------------------------------------------------------------------------------- geometry
def _intrinsics(H: int, W: int, f: float, dtype) -> torch.Tensor:
    return torch.tensor([[f, 0.0, (W - 1) / 2], [0.0, f, (H - 1) / 2], [0.0, 0.0, 1.0]], dtype=dtype)


def _vertex_maps(scene, K: torch.Tensor, H: int, W: int, T_world_cam: torch.Tensor | None = None):
    """The analytic scene ray-cast by :func:`method.io.synthetic.render` as odometry's inputs, float64.

    Args:
        scene: synthetic primitives (world frame, m). K: (3, 3) intrinsics (OpenCV, integer pixel centres).
        T_world_cam: (4, 4) camera-to-world (identity if None).

    Returns:
        vertex_map_cam (H, W, 3) (m), normal_map_cam (H, W, 3) (unit, facing the camera), valid (H, W).
    """
    from method.geometry.projection import unproject_depth
    from method.io.synthetic import render

    T = torch.eye(4, dtype=torch.float64) if T_world_cam is None else T_world_cam.double()
    depth, normals, valid = render(scene, T[None], K.double(), H, W)  # (1, H, W, 1), (1, H, W, 3), (1, H, W)
    return unproject_depth(depth, K.double()[None])[0], normals[0], valid[0]


def _plane(n: tuple[float, float, float], d: float):
    """The plane ``n·x = d`` (world frame, m) as a synthetic primitive."""
    from method.io.synthetic import Primitive

    return Primitive("plane", (*n, d))


def _pose(rotvec=(0.0, 0.0, 0.0), t=(0.0, 0.0, 0.0)) -> torch.Tensor:
    from scipy.spatial.transform import Rotation

    T = torch.eye(4, dtype=torch.float64)
    T[:3, :3] = torch.from_numpy(Rotation.from_rotvec(rotvec).as_matrix())
    T[:3, 3] = torch.tensor(t, dtype=torch.float64)
    return T


CORNER = [_plane((0.0, 0.0, 1.0), 3.0), _plane((1.0, 0.0, 0.0), -0.7), _plane((0.0, 1.0, 0.0), 0.6)]
"""Three orthogonal planes (back wall z = 3 m, left wall x = −0.7 m, floor y = 0.6 m): all 6 DoF observable."""
PLANE = [_plane((0.0, 0.0, 1.0), 2.0)]
"""One plane 2 m ahead: translation in the plane and rotation about its normal are unobservable."""


def gradicp_cases(seed: int) -> list[dict]:
    """∇LM on degenerate inputs; the live frame's gradient is of a seeded random projection of T."""
    from method.odometry import LiveFrame, OdometryTarget, make_odometry

    H = W = 24
    K64 = _intrinsics(H, W, 24.0, torch.float64)
    small = _pose((0.004, -0.01, 0.006), (0.02, -0.015, 0.01))
    # case: (scene, T_world_live (true live pose), options, expected failed flag or None, moved target)
    cases = {
        "corner (control)": (CORNER, small, {}, False, None),
        "single plane": (PLANE, small, {}, True, None),
        "pure rotation (1°)": (CORNER, _pose((0.0, -math.radians(1), 0.0)), {}, False, None),
        # 3° at 3 m moves points ~0.16 m > max_distance = 0.1: pairs are gated away; the flag is reported, not gated
        "pure rotation (3°)": (CORNER, _pose((0.0, -math.radians(3), 0.0)), {}, None, None),
        "no overlap (target 50 m away)": (CORNER, small, {}, True, (50.0, 0.0, 0.0)),
        "no valid live pixel": (CORNER, small, {}, True, "empty"),
        "huge damping (λ = 1e4)": (CORNER, small, {"lambda_init": 1e4}, None, None),
        "small damping (λ = 1e-8)": (CORNER, small, {"lambda_init": 1e-8}, False, None),
        "zero damping on a plane (λ = 0)": (PLANE, small, {"lambda_init": 0.0, "lambda_bounds": (0.0, 1e4)}, True,
                                            None),
    }
    rng = torch.Generator().manual_seed(seed)
    weights = torch.randn(4, 4, generator=rng, dtype=torch.float64)
    rows = []
    for name, (planes, T_live, opts, expect_failed, special) in cases.items():
        t0 = time.perf_counter()
        V_t, N_t, ok_t = _vertex_maps(planes, K64, H, W)  # target frame = world frame (identity pose)
        V_l, N_l, ok_l = _vertex_maps(planes, K64, H, W, T_live)
        if special == "empty":
            ok_l = torch.zeros_like(ok_l)
        res = {}
        try:
            for dtype in (torch.float32, torch.float64):
                V = V_l.to(dtype)[None].clone().requires_grad_(True)
                live = LiveFrame(V, N_l.to(dtype)[None], ok_l[None], K64.to(dtype)[None])
                pts = V_t.to(dtype).reshape(1, -1, 3)
                if isinstance(special, tuple):
                    pts = pts + torch.tensor(special, dtype=dtype)
                target = OdometryTarget(pts, N_t.to(dtype).reshape(1, -1, 3), ok_t.reshape(1, -1))
                odom = make_odometry("gradicp", iterations=10, downsample=1, min_inliers=50, **opts)
                r = odom(live, target, torch.eye(4, dtype=dtype)[None])
                (grad,) = torch.autograd.grad((r.T_world_cam[0] * weights.to(dtype)).sum(), V, allow_unused=True)
                res[dtype] = (r, torch.zeros_like(V) if grad is None else grad)
        except Exception as e:  # noqa: BLE001 - a case that raises is a failing case, recorded
            rows.append(_row("gradicp", name, True, 16, 16, 0, 0, float("nan"), float("nan"),
                             time.perf_counter() - t0, ITERATIVE_TOL, math.inf,
                             note=f"raised {type(e).__name__}: {e}", extra_ok=False))
            continue
        (r32, g32), (r64, g64) = res[torch.float32], res[torch.float64]
        failed = bool(r32.failed[0])
        pose_err = float((r64.T_world_cam[0, :3, 3].detach().double() - T_live[:3, 3]).norm())
        note = (f"failed={failed} ({r32.reason[0] or 'ok'}); float64 failed={bool(r64.failed[0])}; "
                f"translation error vs truth {pose_err:.3g} m")
        ok = expect_failed is None or failed == expect_failed
        if not ok:
            note += f"; expected failed={expect_failed}"
        rows.append(_row("gradicp", name, True, 16, _nonfinite(r32.T_world_cam), g32.numel(), _nonfinite(g32),
                         float(rel_err(r32.T_world_cam, r64.T_world_cam, (-2, -1))), float(rel_err(g32.flatten(),
                                                                                                   g64.flatten())),
                         time.perf_counter() - t0, ITERATIVE_TOL, math.inf, note=note, extra_ok=ok))
    return rows


def pointfusion_cases(seed: int) -> list[dict]:
    """PointFusion(odom="gt") over two frames of extreme depth maps; gradient of the fused points/normals."""
    from method.fusion.pointfusion import PointFusion
    from method.structures.rgbdimages import RGBDImages

    H = W = 24
    K64 = _intrinsics(H, W, 24.0, torch.float64)
    gen = np.random.default_rng(seed)

    def plane_at(angle_deg: float):
        a = math.radians(angle_deg)  # angle between the plane's normal and the optical axis
        n = (math.sin(a), 0.0, -math.cos(a))
        return [_plane((-n[0], -n[1], -n[2]), 2.0 * math.cos(a))]  # passes through (0, 0, 2)

    def depth_of(planes):
        V, _, ok = _vertex_maps(planes, K64, H, W)
        return torch.where(ok, V[..., 2], torch.zeros_like(V[..., 2]))

    holes = depth_of(PLANE) * torch.from_numpy(gen.random((H, W)) > 0.5)
    step = torch.full((H, W), 1.0, dtype=torch.float64)
    step[:, W // 2:] = 10.0
    cases = {
        "plane at 2 m (control)": depth_of(PLANE),
        "depth 1 mm": torch.full((H, W), 1e-3, dtype=torch.float64),
        "depth 1 km": torch.full((H, W), 1e3, dtype=torch.float64),
        "50 % holes": holes,
        "1 m / 10 m discontinuity": step,
        "plane at 60°": depth_of(plane_at(60.0)),
        "plane at 75° (grazing)": depth_of(plane_at(75.0)),
        "plane at 85° (grazing)": depth_of(plane_at(85.0)),
        "plane at 89.5° (grazing)": depth_of(plane_at(89.5)),
    }
    moved = _pose((0.0, 0.01, 0.0), (0.01, 0.0, 0.0))
    rows = []
    for name, depth in cases.items():
        t0 = time.perf_counter()
        res = {}
        try:
            for dtype in (torch.float32, torch.float64):
                d = depth.to(dtype)[None, None, ..., None].expand(1, 2, H, W, 1).clone().requires_grad_(True)
                Kh = torch.eye(4, dtype=dtype)
                Kh[:3, :3] = K64.to(dtype)
                poses = torch.stack([torch.eye(4, dtype=dtype), moved.to(dtype)])[None]  # (1,2,4,4)
                rgb = torch.full((1, 2, H, W, 3), 0.5, dtype=dtype)
                pcs, _ = PointFusion(odom="gt")(RGBDImages(rgb, d, Kh[None, None], poses))
                p, n = pcs.points_packed, pcs.normals_packed
                objective = p.sum() + (n.sum() if n is not None else 0.0)
                (grad,) = torch.autograd.grad(objective, d, allow_unused=True)
                res[dtype] = (p.detach(), None if n is None else n.detach(),
                              torch.zeros_like(d) if grad is None else grad)
        except Exception as e:  # noqa: BLE001 - a case that raises is a failing case, recorded
            rows.append(_row("pointfusion", name, True, 0, 0, 0, 0, float("nan"), float("nan"),
                             time.perf_counter() - t0, ITERATIVE_TOL, math.inf,
                             note=f"raised {type(e).__name__}: {e.__str__().splitlines()[0]}", extra_ok=False))
            continue
        (p32, n32, g32), (p64, n64, g64) = res[torch.float32], res[torch.float64]
        vals32 = torch.cat([p32, n32], -1) if n32 is not None else p32
        vals64 = torch.cat([p64, n64], -1) if n64 is not None else p64
        same = vals32.shape == vals64.shape
        note = f"{p32.shape[0]} points (float64: {p64.shape[0]})"
        ev = _worst(rel_err(vals32, vals64)) if same else float("nan")  # worst point (position+normal)
        eg = float(rel_err(g32.flatten(), g64.flatten())) if same else float("nan")
        if not same:
            note += "; float32 and float64 fused differently"
        rows.append(_row("pointfusion", name, True, vals32.numel(), _nonfinite(vals32), g32.numel(), _nonfinite(g32),
                         ev, eg, time.perf_counter() - t0, ITERATIVE_TOL, math.inf, note=note, extra_ok=same))
    return rows


SECTIONS: dict[str, Callable[[int], list[dict]]] = {
    "brdf": brdf_cases,
    "losses": loss_cases,
    "gradicp": gradicp_cases,
    "pointfusion": pointfusion_cases,
}


def summarize_cases(cases: pd.DataFrame) -> pd.DataFrame:
    """Per component: cases, non-finite counts, worst float32-vs-float64 errors, failing cases, wall seconds.

    Worst errors are over the defined cases with a finite comparison (NaN entries are cases that
    could not be compared and are counted in ``failing`` when they matter).
    """
    rows = []
    for comp, g in cases.groupby("component", sort=False):
        d = g[g["defined"]]
        rows.append({
            "component": comp, "cases": len(g), "defined": int(g["defined"].sum()),
            "values": int(g["n_values"].sum()), "nonfinite_values": int(g["n_nonfinite_values"].sum()),
            "grads": int(g["n_grads"].sum()), "nonfinite_grads": int(g["n_nonfinite_grads"].sum()),
            "worst_err_value": float(d["err_value"].max()) if d["err_value"].notna().any() else float("nan"),
            "worst_err_grad": float(d["err_grad"].max()) if d["err_grad"].notna().any() else float("nan"),
            "failing": int((~g["passed"]).sum()), "wall_s": float(g["wall_s"].sum()),
        })
    return pd.DataFrame(rows)


class StabilityTrack(ReportFromItems):
    """Counts of non-finite values/gradients and float32-vs-float64 errors on extreme inputs (CPU; its wall time:
    ``python -m bench run data/default --tracks stability``)."""

    name = "stability"
    sources = ("method.material.brdf", "method.material.losses", "method.material.disentangled",
               "method.material.numerics",
               "method.material.render_flat", "method.material.lightview", "method.odometry.gradicp",
               "method.odometry.icp", "method.odometry.lm", "method.odometry.association",
               "method.fusion.pointfusion", "method.fusion.associate", "method.fusion.surfel",
               "method.geometry.vertex_normal", "method.geometry.se3", "method.structures.rgbdimages",
               "method.structures.pointclouds")

    def skip_reason(self, ctx: TrackContext) -> str | None:
        return None  # synthetic inputs: every dataset supports it

    def run(self, ctx: TrackContext) -> None:
        """Evaluate every section on CPU (ctx.device is not used: these are float64 references on tiny inputs)."""
        from tqdm import tqdm

        rows, sections = [], []
        for sec, fn in tqdm(SECTIONS.items(), desc="stability", unit="section", leave=False):
            t0 = time.perf_counter()
            status, error, r = "measured", "", []
            try:
                r = fn(ctx.seed)
            except ImportError as e:  # the component is not written (yet): say so, fabricate nothing
                status, error = "unavailable", f"{type(e).__name__}: {e}"
            except Exception as e:  # noqa: BLE001 - a whole section raising is itself a finding
                status, error = "raised", traceback.format_exc().strip().splitlines()[-1] or repr(e)
            sections.append({"section": sec, "status": status, "error": error, "cases": len(r),
                             "wall_s": time.perf_counter() - t0})
            rows += r
        write_csv(ctx.out_dir / "cases.csv", pd.DataFrame(rows, columns=COLUMNS))
        write_csv(ctx.out_dir / "sections.csv", pd.DataFrame(sections))
        summary = summarize_cases(read_csv(ctx.out_dir / "cases.csv"))
        write_csv(ctx.out_dir / "summary.csv", summary)
        _plot(summary, ctx.out_dir / "stability.png")

    def report_items(self, out_dir: Path) -> list[Table | Figure | str]:
        """The criterion, the per-component summary, the BRDF's worst rows, unmeasured sections, the failing
        cases per component (worst first) and every odometry/fusion case, from the track's CSVs."""
        out_dir = Path(out_dir)
        cases = read_csv(out_dir / "cases.csv")
        cases["note"] = cases["note"].fillna("")
        sections = read_csv(out_dir / "sections.csv").fillna("")
        δ = FLOAT32_COS_ERR
        items: list[Table | Figure | str] = [
            "Extreme inputs evaluated in float32 (forward and backward) against the same inputs in float64. "
            f"Relative error |a − b|/(|b| + {ERR_FLOOR:g}); a case passes with finite values and gradients and, "
            "where the function is defined, errors within its tolerance. BRDF: per row, value error ≤ "
            f"`value_rtol` = {_e(VALUE_RTOL_BASE)} + {_e(δ)}·(1/(k + N·l) + 1/(k + N·v) + "
            "1/|l̂ + v̂|) (`tol_value`), "
            f"and each input's gradient error ≤ {GRAD_RTOL_BASE:g} + its float64 gradient's relative change when "
            f"float32-sized errors ({_e(δ)} along ±x, ±y, ±z) are injected into l̂ + v̂ and into N̂ "
            f"(the two responses summed) + for directions {GRAD_NOISE_ULPS}·{_e(δ)}·‖f‖/‖x‖ of rounding "
            "noise, "
            "relative to ‖∇f‖ (`tol_grad`: the tolerance of the input with the worst error; `grad_ratio`: "
            "worst error/tolerance over the six inputs, ≤ 1 passes). "
            f"Losses: errors ≤ {VALUE_TOL:g} (values; gradients reported, not gated); "
            f"≤ {ITERATIVE_TOL:g} for poses and fused points; odometry must also flag "
            "degenerate and disjoint inputs as failed. Worst errors are the raw ones over the defined cases.",
            Table(read_csv(out_dir / "summary.csv")),
            Figure("stability.png", "stability"),
        ]
        b = cases[(cases["component"] == "brdf") & cases["defined"]]
        if len(b):
            wv, wg = b.loc[b["err_value"].idxmax()], b.loc[b["err_grad"].idxmax()]
            items.append(
                f"BRDF, {len(b)} defined rows: raw worst value error {format_number(wv['err_value'])} "
                f"(tolerance there {format_number(wv['tol_value'])}, {wv['case']}), raw worst gradient error "
                f"{format_number(wg['err_grad'])} (tolerance there {format_number(wg['tol_grad'])}, {wg['case']}); "
                f"largest error/tolerance: value {format_number((b['err_value'] / b['tol_value']).max())}, "
                f"gradient {format_number(b['grad_ratio'].max())}; rows failing this criterion: "
                f"{int((~b['passed']).sum())} (listed below); {int((b['tol_grad'] > 1).sum())} rows are so "
                "ill-conditioned that their worst input's gradient tolerance exceeds 1 (no correct float32 digit "
                "expected; only finiteness is tested there).")
        missing = sections[sections["status"] != "measured"]
        if len(missing):
            items.append(Table(missing[["section", "status", "error"]].reset_index(drop=True),
                               caption="Sections not measured:"))
        failing = cases[~cases["passed"]].copy()
        failing["_nonfinite"] = failing["n_nonfinite_values"] + failing["n_nonfinite_grads"]
        failing = failing.sort_values(["_nonfinite", "grad_ratio", "err_value"], ascending=False, na_position="first")
        for comp, g in failing.groupby("component", sort=False):
            caption = (f"Failing {comp} cases ({len(g)} of {int((cases['component'] == comp).sum())}, worst first"
                       + (f"; {MAX_LISTED} listed, all in cases.csv" if len(g) > MAX_LISTED else "") + "):")
            items.append(Table(g.head(MAX_LISTED)[list(FAILING_COLUMNS)].reset_index(drop=True), caption=caption))
        odo = cases[cases["component"].isin(["gradicp", "pointfusion"])]
        if len(odo):
            items.append(Table(odo[list(ODOMETRY_COLUMNS)].reset_index(drop=True),
                               caption="Odometry and fusion cases:"))
        return items


FAILING_COLUMNS = ("case", "defined", "n_nonfinite_values", "n_nonfinite_grads", "err_value", "tol_value",
                   "err_grad", "tol_grad", "grad_ratio", "note")
"""Columns of the failing-case tables."""
ODOMETRY_COLUMNS = ("component", "case", "passed", "n_nonfinite_values", "n_nonfinite_grads", "err_value",
                    "err_grad", "note", "wall_s")
"""Columns of the odometry/fusion table."""


def _plot(summary: pd.DataFrame, path: Path) -> None:
    fig, axes = new_figure(2, panel_size=(5.0, 4.2))
    a, b = axes[0]
    x = np.arange(len(summary))
    w = 0.27
    for k, (col, label) in enumerate([("failing", "failing cases"), ("nonfinite_values", "non-finite values"),
                                      ("nonfinite_grads", "non-finite gradients")]):
        a.bar(x + (k - 1) * w, summary[col], w, label=label)
    a.set_xticks(x, summary["component"], rotation=30, ha="right", fontsize=8)
    a.set_title("float32 failures on the extreme grids", fontsize=9)
    a.set_ylabel("count (float32)")
    a.legend(fontsize=8)
    for k, (col, label) in enumerate([("worst_err_value", "value"), ("worst_err_grad", "gradient")]):
        b.bar(x + (k - 0.5) * 0.4, summary[col].fillna(0).clip(lower=1e-17), 0.4, label=label)
    b.set_yscale("log")
    b.set_xticks(x, summary["component"], rotation=30, ha="right", fontsize=8)
    b.set_title("worst error of defined cases (0 shown as 1e-17)", fontsize=9)
    b.set_ylabel("worst relative error vs float64")
    b.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, path)
