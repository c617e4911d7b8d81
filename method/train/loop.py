"""A device-agnostic, seeded, resumable training loop with a wall-clock budget.

What a run guarantees:
- **Config first.** ``out_dir/config.json`` (the frozen :class:`LoopConfig` plus the task's own config) is
  written atomically before the first step.
- **Seeds.** ``random``, numpy and torch are seeded from ``LoopConfig.seed`` before the model is built (so
  initialisation is reproducible); every step then gets its own ``torch.Generator`` seeded from
  (seed, step) that the task must use for all its sampling (batches, light/view directions). A step's
  randomness therefore depends on nothing but the seed and the step number.
- **Checkpoints.** ``out_dir/checkpoint.pt`` (model, Adam state, step, training seconds, history) is
  written atomically (:func:`dataformat.atomic_path`: a temporary name, then a rename); a crash never leaves
  half a file.
- **Resume.** ``train`` on an ``out_dir`` that holds a checkpoint continues from it. Resuming reproduces
  the uninterrupted run exactly (2 + 2 steps give the parameters of 4 steps, tested) on a deterministic
  device. The stopping rule (``steps``, ``budget_s``) may change between the runs; every other field of
  the saved config must match, or ``train`` refuses, naming the field.
- **Plateau.** With ``plateau_metric`` set (a metric the evaluator returns, higher is better, e.g. val SSIM)
  training also stops at a plateau: once the last ``plateau_patience`` evaluations all fail to beat the best
  evaluation before them by more than ``plateau_min_delta`` (:func:`plateaued`). ``steps`` stays the cap;
  :attr:`TrainResult.stopped` says which rule ended the run.
- **Budgets.** ``budget_s`` bounds the seconds spent in training steps (evaluation and checkpoint time are
  excluded and recorded separately), so runs with different losses can be compared at equal cost.
  Evaluations run every ``eval_every_s`` training seconds and/or every ``eval_every`` steps, and at the end,
  for error-against-time curves.

Tables (pandas, every row with ``wall_s``): ``losses`` (step, loss, step_s, wall_s = training seconds so
far) and ``evals`` (step, wall_s, eval_s, plus the task's metrics), also written as CSV beside the
checkpoint.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import random
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import pandas as pd
import torch
from torch import nn

from dataformat.atomic import atomic_path, atomic_write_text

CHECKPOINT = "checkpoint.pt"
CONFIG = "config.json"
_RESUMABLE_FIELDS = {"steps", "budget_s", "plateau_metric", "plateau_patience", "plateau_min_delta"}
"""LoopConfig fields that may differ between a run and its resumption (the stopping rule)."""


@dataclasses.dataclass(frozen=True)
class LoopConfig:
    """How to train (the task says what)."""

    seed: int = 0
    """Seeds random/numpy/torch before the model is built and every per-step generator."""
    steps: int = 100
    """Stop after this many optimiser steps (in total, over resumptions)."""
    budget_s: float | None = None
    """Stop once this many seconds were spent in training steps (None: no limit)."""
    lr: float = 1e-3
    """Adam learning rate."""
    grad_clip: float | None = None
    """Clip the global gradient norm to this value (None: no clipping)."""
    checkpoint_every: int = 50
    """Write a checkpoint every this many steps (and always at the end)."""
    eval_every_s: float | None = None
    """Evaluate whenever this many more training seconds have passed (None: only at the end)."""
    eval_every: int | None = None
    """Evaluate every this many optimiser steps (None: only by ``eval_every_s`` and at the end). Steps do not
    depend on the machine's load; seconds do (a loaded machine evaluates a seconds-based curve more often)."""
    device: str = "auto"
    """"cpu", "cuda", or "auto" (cuda when available)."""
    plateau_metric: str | None = None
    """Stop at a plateau of this evaluator metric (higher is better; None: no plateau rule). Module docstring."""
    plateau_patience: int = 3
    """Evaluations without improvement that make a plateau (≥ 1)."""
    plateau_min_delta: float = 0.0
    """What counts as improvement: more than this above the best earlier evaluation (≥ 0, the metric's units)."""

    def __post_init__(self) -> None:
        if self.plateau_patience < 1:
            raise ValueError(f"LoopConfig.plateau_patience: expected ≥ 1, got {self.plateau_patience}")
        if not self.plateau_min_delta >= 0:
            raise ValueError(f"LoopConfig.plateau_min_delta: expected ≥ 0, got {self.plateau_min_delta}")
        if self.plateau_metric is not None and not (self.eval_every or self.eval_every_s):
            raise ValueError("LoopConfig.plateau_metric needs evaluations during training: set eval_every or "
                             "eval_every_s")

    def resolved_device(self) -> torch.device:
        if self.device == "auto":
            return torch.device("cuda" if torch.cuda.is_available() else "cpu")
        return torch.device(self.device)


class Task(Protocol):
    """What :func:`train` trains."""

    def config_dict(self) -> dict[str, Any]:
        """JSON-serialisable description of the task (saved in config.json; must match on resume)."""

    def build_model(self) -> nn.Module:
        """A fresh model (called after seeding)."""

    def loss(self, model: nn.Module, generator: torch.Generator, device: torch.device) -> torch.Tensor:
        """Scalar training loss of one step; all sampling through ``generator`` (a CPU generator)."""


Evaluator = Callable[[nn.Module], dict[str, float]]
"""model (in eval mode, under no_grad) -> {metric: value}."""


@dataclasses.dataclass
class TrainResult:
    model: nn.Module
    losses: pd.DataFrame
    """step, loss, step_s, wall_s (training seconds after that step)."""
    evals: pd.DataFrame
    """step, wall_s (training seconds), eval_s, and the evaluator's metrics."""
    steps: int
    train_s: float
    stopped: str = "steps"
    """What ended the run: "steps", "budget" or "plateau" (LoopConfig)."""


def plateaued(values: list[float], patience: int, min_delta: float = 0.0) -> bool:
    """Whether the last ``patience`` of ``values`` (one per evaluation, oldest first, higher is better) all fail
    to exceed the best value before them by more than ``min_delta``. Fewer than patience + 1 values: False.
    A NaN never counts as an improvement.

    Example:
        >>> plateaued([0.1, 0.5, 0.52, 0.51, 0.505], patience=3, min_delta=0.05)  # 0.52 ≤ 0.5 + 0.05
        True
        >>> plateaued([0.1, 0.5, 0.52, 0.51, 0.6], patience=3, min_delta=0.05)
        False
    """
    if len(values) <= patience:
        return False
    before = max((v for v in values[:-patience] if v == v), default=-float("inf"))
    return not any(v > before + min_delta for v in values[-patience:] if v == v)


def seed_everything(seed: int) -> None:
    """Seed ``random``, numpy's legacy global RNG and torch (CPU and CUDA) from one integer."""
    random.seed(seed)
    np.random.seed(seed % 2**32)
    torch.manual_seed(seed)


def step_generator(seed: int, step: int) -> torch.Generator:
    """The CPU generator of optimiser step ``step``: seeded from a stable hash of (seed, step)."""
    digest = hashlib.sha256(f"{seed}:{step}".encode()).digest()
    return torch.Generator().manual_seed(int.from_bytes(digest[:8], "little") & (2**63 - 1))


def write_json_atomic(path: Path, obj: Any) -> None:
    """Write ``obj`` as sorted, indented JSON to ``path`` atomically (:func:`dataformat.atomic_write_text`).

    Tuples and sets become lists, paths strings; any other non-JSON value is a ``TypeError`` naming it.
    """
    atomic_write_text(path, json.dumps(obj, indent=2, sort_keys=True, default=_jsonable))


def _jsonable(x: Any) -> Any:
    if isinstance(x, (tuple, set)):
        return list(x)
    if isinstance(x, Path):
        return str(x)
    raise TypeError(f"config value {x!r} of type {type(x).__name__} is not JSON-serialisable")


def _save_checkpoint(path: Path, state: dict[str, Any]) -> None:
    with atomic_path(path) as tmp:
        torch.save(state, tmp)


def _check_same_config(saved: dict[str, Any], now: dict[str, Any], path: Path) -> None:
    now = json.loads(json.dumps(now, sort_keys=True, default=_jsonable))
    for section in sorted(set(saved) | set(now)):
        a, b = saved.get(section, {}), now.get(section, {})
        for key in sorted(set(a) | set(b)):
            if section == "loop" and key in _RESUMABLE_FIELDS:
                continue
            if a.get(key) != b.get(key):
                raise ValueError(
                    f"{path}: cannot resume, config field {section}.{key} was {a.get(key)!r}, now {b.get(key)!r}"
                )


def train(task: Task, loop: LoopConfig, out_dir: str | Path, *, evaluate: Evaluator | None = None,
          resume: bool = True, progress: bool = False) -> TrainResult:
    """Train ``task.build_model()`` with Adam under ``loop``; see the module docstring for the guarantees.

    Args:
        task: what to train (model, per-step loss, config).
        loop: how to train.
        out_dir: where config.json, checkpoint.pt, losses.csv and evals.csv go (created).
        evaluate: optional metrics at evaluation points (every ``loop.eval_every_s`` training seconds and at
            the end); its time is not counted in the budget.
        resume: continue from ``out_dir/checkpoint.pt`` when it exists (else start afresh, overwriting).
        progress: print one line per checkpoint.

    Returns:
        :class:`TrainResult` with the model on ``loop.resolved_device()``.
    """
    if loop.plateau_metric is not None and evaluate is None:
        raise ValueError(f"LoopConfig.plateau_metric {loop.plateau_metric!r}: train() needs an evaluate function")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    device = loop.resolved_device()
    config = {"loop": dataclasses.asdict(loop), "task": task.config_dict()}
    ckpt_path = out / CHECKPOINT
    resuming = resume and ckpt_path.exists()
    if resuming:
        if not (out / CONFIG).is_file():
            raise FileNotFoundError(f"{out / CONFIG}: missing beside {ckpt_path}; cannot tell what it checkpoints")
        _check_same_config(json.loads((out / CONFIG).read_text()), config, out / CONFIG)
    write_json_atomic(out / CONFIG, config)  # before any training step

    seed_everything(loop.seed)
    model = task.build_model().to(device)
    optimizer = torch.optim.Adam(model.parameters(), lr=loop.lr)
    step, train_s, loss_rows, eval_rows = 0, 0.0, [], []
    if resuming:
        try:
            state = torch.load(ckpt_path, map_location=device, weights_only=False)
        except Exception as e:  # written atomically, so only outside damage gets here
            raise RuntimeError(f"{ckpt_path}: cannot read the checkpoint ({e}); delete it to start afresh") from e
        model.load_state_dict(state["model"])
        optimizer.load_state_dict(state["optimizer"])
        step, train_s = state["step"], state["train_s"]
        loss_rows, eval_rows = state["losses"], state["evals"]

    def checkpoint() -> None:
        _save_checkpoint(ckpt_path, {"model": model.state_dict(), "optimizer": optimizer.state_dict(),
                                     "step": step, "train_s": train_s, "losses": loss_rows, "evals": eval_rows})
        with atomic_path(out / "losses.csv") as tmp:
            pd.DataFrame(loss_rows, columns=["step", "loss", "step_s", "wall_s"]).to_csv(tmp, index=False)
        with atomic_path(out / "evals.csv") as tmp:
            pd.DataFrame(eval_rows).to_csv(tmp, index=False)

    def run_eval() -> None:
        if evaluate is None or (eval_rows and eval_rows[-1]["step"] == step):
            return
        t0 = time.perf_counter()
        model.eval()
        with torch.no_grad():
            metrics = evaluate(model)
        model.train()
        eval_rows.append({"step": step, "wall_s": train_s, "eval_s": time.perf_counter() - t0, **metrics})

    def stop_reason() -> str | None:
        if step >= loop.steps:
            return "steps"
        if loop.budget_s is not None and train_s >= loop.budget_s:
            return "budget"
        if loop.plateau_metric is not None:
            vals = [float(r[loop.plateau_metric]) for r in eval_rows if loop.plateau_metric in r]
            if len(vals) != len(eval_rows):
                raise KeyError(f"LoopConfig.plateau_metric {loop.plateau_metric!r}: the evaluator returned "
                               f"{sorted(set().union(*eval_rows) - {'step', 'wall_s', 'eval_s'})}")
            if plateaued(vals, loop.plateau_patience, loop.plateau_min_delta):
                return "plateau"
        return None

    def done() -> bool:
        return stop_reason() is not None

    next_eval = (int(train_s // loop.eval_every_s) + 1) * loop.eval_every_s if loop.eval_every_s else None
    if evaluate is not None and not eval_rows and step == 0:
        run_eval()  # the untrained model: the curve's start
    model.train()
    while not done():
        t0 = time.perf_counter()
        loss = task.loss(model, step_generator(loop.seed, step), device)
        if not torch.isfinite(loss):
            raise FloatingPointError(f"step {step}: training loss is {loss.item()}")
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        if loop.grad_clip is not None:
            nn.utils.clip_grad_norm_(model.parameters(), loop.grad_clip)
        optimizer.step()
        if device.type == "cuda":
            torch.cuda.synchronize(device)
        dt = time.perf_counter() - t0
        step, train_s = step + 1, train_s + dt
        loss_rows.append({"step": step, "loss": float(loss.detach()), "step_s": dt, "wall_s": train_s})
        if next_eval is not None and train_s >= next_eval and not done():
            run_eval()
            next_eval = (int(train_s // loop.eval_every_s) + 1) * loop.eval_every_s
        if loop.eval_every and step % loop.eval_every == 0 and not done():
            run_eval()
        if loop.checkpoint_every and step % loop.checkpoint_every == 0 and not done():
            checkpoint()
            if progress:
                print(f"step {step}: loss {loss_rows[-1]['loss']:.4g}, {train_s:.1f} s", flush=True)
    stopped = stop_reason() or "steps"  # before the final evaluation: it must not change why the run ended
    run_eval()
    checkpoint()
    model.eval()
    return TrainResult(model=model, losses=pd.DataFrame(loss_rows, columns=["step", "loss", "step_s", "wall_s"]),
                       evals=pd.DataFrame(eval_rows), steps=step, train_s=train_s, stopped=stopped)
