"""Direct optimisation of the four maps of flat swatches (no network), thesis §4.3 Fig. 26 and §4.5.2 Fig. 28.

The maps themselves are the parameters: starting from given maps (the materials track starts from
``train_mean``), Adam minimises one loss of :mod:`method.material.losses` against the ground truth until the
convergence rule below stops it. Each swatch of the batch has its own parameters and Adam is elementwise, so the
swatches are optimised independently in one batch (only the stopping step is shared).

**Losses** (:data:`DIRECT_LOSSES`): ``"L1"`` (:func:`map_l1_loss`), ``"L_R"`` (:func:`rendering_loss`),
``"L_DR"`` (:func:`disentangled_rendering_loss`), ``"L_IR"`` (:func:`integrated_rendering_loss`). L_R and L_DR
see a **fixed** set of ``n_renders`` light/view configurations for the whole optimisation (drawn once from the
caller's generator by the published scheme): L_R then fits a fixed set of renders of the ground truth, the setting
of Fig. 26, and :func:`render_error` scores the result on fresh configurations.

**Parametrisation** (one place; states the bounds that the projection keeps):

- normal: two slopes (a, b) per pixel, N = (a, b, 1)/|(a, b, 1)| — always a unit vector of the upper
  hemisphere, and every such normal is reachable (a = N_x/N_z, b = N_y/N_z);
- diffuse ∈ [0, 1], specular ∈ [:data:`SPECULAR_LOW`, 1], roughness ∈ [:data:`ROUGHNESS_LOW`, 1]: the values
  themselves, projected onto these intervals after every Adam step. The lower bounds are L_IR's floors
  (``numerics.SPECULAR_MIN``, ``numerics.IR_ROUGHNESS_MIN``): below them L_IR's clamps give a zero gradient, so
  a value projected there could never leave.

**Convergence rule** (:class:`DirectConfig`): every ``window`` steps, compare the mean loss of the last window
with that of the window before; when it fell by no more than ``rtol`` of the earlier one (relative), the learning rate
is divided by 10 (a constant-rate Adam hovers at a distance of about ``lr`` from the minimum); the ``decays + 1``-th
such plateau stops the optimisation, as does ``max_steps``. ``DirectResult.converged`` says which.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import torch

from method.material import numerics as nm
from method.material.conventions import DEFAULT_CONVENTION
from method.material.lightview import LightView, sample_flat_lightview
from method.material.render_flat import MAP_KEYS, check_maps, render_flat

Maps = dict[str, torch.Tensor]
DIRECT_LOSSES = ("L1", "L_R", "L_DR", "L_IR")
SPECULAR_LOW = nm.SPECULAR_MIN
"""Lower bound of the optimised specular (L_IR's floor of log S, 1e-3)."""
ROUGHNESS_LOW = nm.IR_ROUGHNESS_MIN
"""Lower bound of the optimised roughness (L_IR's floor of 1/R², 0.01)."""
_BOUNDS = {"diffuse": (0.0, 1.0), "specular": (SPECULAR_LOW, 1.0), "roughness": (ROUGHNESS_LOW, 1.0)}


@dataclasses.dataclass(frozen=True)
class DirectConfig:
    """One direct optimisation: the loss, its configurations, Adam and the convergence rule."""

    loss: str = "L1"
    """One of DIRECT_LOSSES."""
    n_renders: int = 9
    """Fixed light/view configurations of L_R and L_DR (unused by L1 and L_IR)."""
    convention: str = DEFAULT_CONVENTION
    """Loss convention (method.material.conventions) of L1, L_R and L_DR; L_IR has none."""
    lr: float = 0.01
    """Adam learning rate, in map units (slopes for the normal)."""
    window: int = 50
    """Steps per convergence check."""
    rtol: float = 1e-3
    """Stop when the window's mean loss fell by less than rtol × the previous window's mean."""
    decays: int = 2
    """Plateaus that divide the learning rate by 10 before the next one stops the optimisation."""
    max_steps: int = 2000
    """Stop here if the rule has not stopped the optimisation before (a multiple of ``window`` is natural)."""

    def __post_init__(self):
        if self.loss not in DIRECT_LOSSES:
            raise ValueError(f"loss: expected one of {DIRECT_LOSSES}, got {self.loss!r}")
        if self.window < 1 or self.max_steps < 1 or self.n_renders < 1:
            raise ValueError(f"window, max_steps, n_renders: expected ≥ 1, got {self.window}, {self.max_steps}, "
                             f"{self.n_renders}")


class DirectResult(NamedTuple):
    """Optimised maps {map: (B, C, H, W)} (detached), the steps taken, the loss per step (steps,) and whether the
    convergence rule (not ``max_steps``) stopped it."""

    maps: Maps
    steps: int
    losses: torch.Tensor
    converged: bool


def _slopes(normal: torch.Tensor) -> torch.Tensor:
    """(B, 3, H, W) normals with N_z > 0 -> (B, 2, H, W) slopes (N_x/N_z, N_y/N_z)."""
    nz = normal[:, 2:3].clamp_min(1e-3)  # a start normal at the horizon starts at slope 1e3, not inf
    return normal[:, :2] / nz


def _normal(slopes: torch.Tensor) -> torch.Tensor:
    """(B, 2, H, W) slopes -> (B, 3, H, W) unit normals (a, b, 1)/|(a, b, 1)|."""
    n = torch.cat([slopes, torch.ones_like(slopes[:, :1])], dim=1)  # (B, 3, H, W)
    return n / n.norm(dim=1, keepdim=True)


def direct_loss(config: DirectConfig, pred: Maps, target: Maps, lightview: LightView | None) -> torch.Tensor:
    """The scalar loss ``config.loss`` of ``pred`` against ``target`` (maps (B, C, H, W)) under ``lightview``."""
    from method.material import losses

    if config.loss == "L1":
        return losses.map_l1_loss(pred, target, convention=config.convention)
    if config.loss == "L_IR":
        return losses.integrated_rendering_loss(pred, target)
    if config.loss == "L_R":
        return losses.rendering_loss(pred, target, convention=config.convention, lightview=lightview)
    return losses.disentangled_rendering_loss(pred, target, convention=config.convention, lightview=lightview)


def optimise_maps(start: Maps, target: Maps, config: DirectConfig,
                  generator: torch.Generator | None = None) -> DirectResult:
    """Optimise the four maps from ``start`` towards ``target`` under ``config`` (module docstring).

    Args:
        start: the initial maps {map: (B, C, H, W)}, all four; values outside the bounds are projected first.
        target: the ground-truth maps, all four, same shapes.
        config: the loss, its configurations, Adam and the convergence rule.
        generator: draws the fixed configurations of L_R / L_DR (``sample_flat_lightview``, published scheme);
            unused by L1 and L_IR.
    Returns:
        :class:`DirectResult`.

    Example:
        >>> from method.train.flat import synthetic_swatches
        >>> gt = synthetic_swatches(1, 8, torch.Generator().manual_seed(0))
        >>> start = {k: torch.full_like(v, 0.5) if k != "normal" else v for k, v in gt.items()}
        >>> res = optimise_maps(start, gt, DirectConfig(loss="L1", lr=0.05, window=20))
        >>> bool((res.maps["diffuse"] - gt["diffuse"]).abs().max() < 0.05)
        True
    """
    check_maps(start, "start")
    check_maps(target, "target")
    missing = [k for k in MAP_KEYS if k not in start or k not in target]
    if missing:
        raise ValueError(f"start, target: direct optimisation needs all of {MAP_KEYS}; missing {missing}")
    B, _, H, W = target["normal"].shape
    target = {k: v.detach() for k, v in target.items()}
    params = {"normal": _slopes(start["normal"].detach()).clone().requires_grad_(True)}
    for k, (lo, hi) in _BOUNDS.items():
        params[k] = start[k].detach().clamp(lo, hi).clone().requires_grad_(True)
    lightview = None
    if config.loss in ("L_R", "L_DR"):
        x = target["normal"]
        lightview = sample_flat_lightview(B, H, W, config.n_renders, generator, dtype=x.dtype, device=x.device)
    opt = torch.optim.Adam(list(params.values()), lr=config.lr)
    history: list[float] = []
    converged = False
    plateaus, last_plateau = 0, 0  # plateaus seen; the step of the last one (windows after it are compared)
    for step in range(config.max_steps):
        opt.zero_grad(set_to_none=True)
        pred = {"normal": _normal(params["normal"]), **{k: params[k] for k in _BOUNDS}}
        loss = direct_loss(config, pred, target, lightview)
        loss.backward()
        opt.step()
        with torch.no_grad():
            for k, (lo, hi) in _BOUNDS.items():
                params[k].clamp_(lo, hi)
        history.append(float(loss.detach()))
        w = config.window
        if (step + 1) % w == 0 and len(history) - last_plateau >= 2 * w:
            prev = sum(history[-2 * w:-w]) / w
            cur = sum(history[-w:]) / w
            if prev - cur <= config.rtol * abs(prev):
                if plateaus == config.decays:
                    converged = True
                    break
                plateaus, last_plateau = plateaus + 1, len(history)
                for group in opt.param_groups:
                    group["lr"] *= 0.1
    with torch.no_grad():
        maps = {"normal": _normal(params["normal"]), **{k: params[k].detach().clone() for k in _BOUNDS}}
    return DirectResult(maps, len(history), torch.tensor(history, dtype=torch.float64), converged)


def render_error(pred: Maps, target: Maps, lightview: LightView) -> torch.Tensor:
    """RMSE between renders of ``pred`` and ``target`` under ``lightview``, per swatch.

    Renders: :func:`method.material.render_flat.render_flat` (radiance π · f · max(N·l, 0), the BRDF of DESIGN.md),
    each clipped to [0, 1] (what an 8-bit display of the linear render shows; unclipped GGX peaks reach 1e3 and
    would make the RMSE a count of highlights).

    Args:
        pred, target: all four maps (B, C, H, W).
        lightview: ``light``, ``view`` (B, n, H, W, 3), e.g. fresh configurations from ``sample_flat_lightview``.
    Returns:
        (B,) RMSE over configurations, channels and pixels (radiance units, white Lambertian head-on = 1).
    """
    with torch.no_grad():
        a = render_flat(pred, lightview).clamp(0, 1)  # (B, n, 3, H, W)
        b = render_flat(target, lightview).clamp(0, 1)
        return ((a - b) ** 2).flatten(1).mean(1).sqrt()


def downsample_maps(maps: Maps, size: int) -> Maps:
    """Area-average maps {map: (B, C, H, W)} to ``size``×``size`` (H, W multiples of ``size``); normals are
    re-normalised (norm floor ``numerics.NORM_EPS``). ``size`` ≥ H returns the maps unchanged."""
    H, W = maps["normal"].shape[-2:]
    if size >= H and size >= W:
        return dict(maps)
    if H % size or W % size:
        raise ValueError(f"size: expected a divisor of the swatch size {H}×{W}, got {size}")
    out = {k: torch.nn.functional.avg_pool2d(v, (H // size, W // size)) for k, v in maps.items()}
    out["normal"] = nm.safe_normalize(out["normal"].movedim(1, -1)).movedim(-1, 1)
    return out


__all__ = ["DIRECT_LOSSES", "DirectConfig", "DirectResult", "ROUGHNESS_LOW", "SPECULAR_LOW", "direct_loss",
           "downsample_maps", "optimise_maps", "render_error"]
