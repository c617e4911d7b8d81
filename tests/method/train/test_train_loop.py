"""Training loop: config before training, seeds, atomic checkpoints, exact resume, wall-clock budgets."""

from __future__ import annotations

import dataclasses
import json
import time

import pytest
import torch
from torch import nn

from method.train.loop import CHECKPOINT, CONFIG, LoopConfig, step_generator, train


class _Regression:
    """y = X w* + noise with X drawn from the step's generator; checks config.json exists at every step."""

    def __init__(self, out_dir=None, sleep_s=0.0, width=4):
        self.out_dir, self.sleep_s, self.width = out_dir, sleep_s, width

    def config_dict(self):
        return {"name": "regression", "width": self.width}

    def build_model(self):
        return nn.Sequential(nn.Linear(self.width, 8), nn.Tanh(), nn.Linear(8, 1))

    def loss(self, model, generator, device):
        if self.out_dir is not None:
            assert (self.out_dir / CONFIG).exists()
        if self.sleep_s:
            time.sleep(self.sleep_s)
        x = torch.randn(16, self.width, generator=generator).to(device)
        w = torch.arange(1.0, self.width + 1, device=device)
        y = (x @ w)[:, None] / self.width + 0.01 * torch.randn(16, 1, generator=generator).to(device)
        return (model(x) - y).pow(2).mean()


def _params(model):
    return {k: v.detach().cpu().clone() for k, v in model.state_dict().items()}


def test_config_written_before_training(tmp_path):
    loop = LoopConfig(steps=3, device="cpu")
    train(_Regression(tmp_path), loop, tmp_path)
    saved = json.loads((tmp_path / CONFIG).read_text())
    assert saved["loop"]["steps"] == 3 and saved["task"] == {"name": "regression", "width": 4}


def test_resume_equals_uninterrupted(tmp_path, device):
    loop4 = LoopConfig(seed=7, steps=4, checkpoint_every=1, device=str(device))
    full = train(_Regression(), loop4, tmp_path / "full")
    first = train(_Regression(), LoopConfig(seed=7, steps=2, checkpoint_every=1, device=str(device)), tmp_path / "r")
    assert first.steps == 2
    resumed = train(_Regression(), loop4, tmp_path / "r")
    assert resumed.steps == 4
    a, b = _params(full.model), _params(resumed.model)
    for k in a:
        assert torch.equal(a[k], b[k]), k
    assert full.losses["loss"].tolist() == resumed.losses["loss"].tolist()
    # and a different seed gives a different run (the comparison above can fail)
    other = train(_Regression(), LoopConfig(seed=8, steps=4, device=str(device)), tmp_path / "other")
    assert any(not torch.equal(a[k], _params(other.model)[k]) for k in a)


def test_resume_refuses_changed_config(tmp_path):
    train(_Regression(), LoopConfig(steps=2, lr=1e-3, device="cpu"), tmp_path)
    with pytest.raises(ValueError, match=r"loop\.lr"):
        train(_Regression(), LoopConfig(steps=4, lr=1e-2, device="cpu"), tmp_path)
    with pytest.raises(ValueError, match=r"task\.width"):
        train(_Regression(width=3), LoopConfig(steps=4, lr=1e-3, device="cpu"), tmp_path)


def test_damaged_checkpoint_is_named(tmp_path):
    train(_Regression(), LoopConfig(steps=1, device="cpu"), tmp_path)
    (tmp_path / CHECKPOINT).write_bytes(b"not a checkpoint")
    with pytest.raises(RuntimeError, match=r"checkpoint\.pt: cannot read the checkpoint"):
        train(_Regression(), LoopConfig(steps=2, device="cpu"), tmp_path)
    (tmp_path / CONFIG).unlink()
    with pytest.raises(FileNotFoundError, match=r"config\.json: missing beside"):
        train(_Regression(), LoopConfig(steps=2, device="cpu"), tmp_path)


def test_checkpoint_is_complete_and_atomic(tmp_path):
    train(_Regression(), LoopConfig(steps=5, checkpoint_every=2, device="cpu"), tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["checkpoint.pt", "config.json", "evals.csv", "losses.csv"]
    state = torch.load(tmp_path / CHECKPOINT, weights_only=False)
    assert state["step"] == 5 and len(state["losses"]) == 5 and set(state) >= {"model", "optimizer", "train_s"}


def test_budget_stops_after_crossing_it(tmp_path):
    # Each step sleeps 20 ms, so a 0.1 s budget ends the run after a handful of the 1000 allowed steps:
    # the last step is the first one whose cumulative training time reaches the budget.
    res = train(_Regression(sleep_s=0.02), LoopConfig(steps=1000, budget_s=0.1, device="cpu"), tmp_path)
    assert res.steps < 1000
    assert res.train_s >= 0.1
    assert res.train_s - res.losses["step_s"].iloc[-1] < 0.1
    assert (res.losses["wall_s"].diff().dropna() > 0).all()


def test_evaluations_against_training_time(tmp_path):
    calls = []

    def evaluate(model):
        assert not model.training and not torch.is_grad_enabled()
        calls.append(1)
        return {"score": float(model[0].weight.sum())}

    res = train(_Regression(sleep_s=0.01), LoopConfig(steps=12, eval_every_s=0.03, device="cpu"), tmp_path,
                evaluate=evaluate)
    ev = res.evals
    assert ev["step"].iloc[0] == 0 and ev["wall_s"].iloc[0] == 0.0  # untrained model first
    assert ev["step"].iloc[-1] == 12 and len(ev) >= 3
    assert ev["wall_s"].is_monotonic_increasing and "eval_s" in ev and len(calls) == len(ev)
    assert (tmp_path / "evals.csv").exists()


def test_evaluations_every_n_steps(tmp_path):
    res = train(_Regression(), LoopConfig(steps=7, eval_every=3, device="cpu"), tmp_path,
                evaluate=lambda m: {"score": float(m[0].weight.sum())})
    assert res.evals["step"].tolist() == [0, 3, 6, 7]  # the untrained model, every 3 steps, the end


def test_training_reduces_loss(tmp_path):
    # 200 Adam steps on a noise-free-ish regression: the mean of the last 10 losses is below 10 % of the first 10.
    res = train(_Regression(), LoopConfig(steps=200, lr=1e-2, device="cpu"), tmp_path)
    l = res.losses["loss"]
    assert l.tail(10).mean() < 0.1 * l.head(10).mean()


def test_step_generators_are_stable_and_distinct():
    a = torch.rand(3, generator=step_generator(1, 5))
    assert torch.equal(a, torch.rand(3, generator=step_generator(1, 5)))
    assert not torch.equal(a, torch.rand(3, generator=step_generator(1, 6)))
    assert not torch.equal(a, torch.rand(3, generator=step_generator(2, 5)))


# ---------------------------------------------------------------------------------------------- plateau rule
def _scripted(values):
    """An evaluator that returns values[k] at its k-th call (the curve a plateau test wants)."""
    calls = iter(values)
    return lambda model: {"val": next(calls)}


def test_plateau_stops_once_patience_evaluations_fail_to_improve(tmp_path):
    # evaluations at steps 0, 2, 4, …: 0.1 0.5 0.52 0.51 0.505 → the last three are within 0.05 of 0.5: stop at 8
    loop = LoopConfig(steps=100, eval_every=2, device="cpu", plateau_metric="val", plateau_patience=3,
                      plateau_min_delta=0.05)
    res = train(_Regression(), loop, tmp_path, evaluate=_scripted([0.1, 0.5, 0.52, 0.51, 0.505] + [0.9] * 50))
    assert res.stopped == "plateau" and res.steps == 8
    assert res.evals["step"].tolist() == [0, 2, 4, 6, 8]  # no evaluation after the one that made the plateau


def test_an_improvement_resets_the_patience(tmp_path):
    loop = LoopConfig(steps=100, eval_every=2, device="cpu", plateau_metric="val", plateau_patience=2)
    vals = [0.1, 0.2, 0.2, 0.3, 0.3, 0.3] + [0.0] * 50  # 0.3 beats 0.2 at step 6, then steps 8 and 10 do not
    res = train(_Regression(), loop, tmp_path, evaluate=_scripted(vals))
    assert res.stopped == "plateau" and res.steps == 10


def test_steps_stay_the_cap_and_resume_keeps_the_rule(tmp_path):
    rising = [0.1 * k for k in range(100)]
    loop = LoopConfig(steps=6, eval_every=2, checkpoint_every=2, device="cpu", plateau_metric="val")
    res = train(_Regression(), loop, tmp_path, evaluate=_scripted(rising))
    assert res.stopped == "steps" and res.steps == 6
    # resumed with a larger cap, on a curve that now stalls: the saved evaluations count towards the plateau
    res = train(_Regression(), dataclasses.replace(loop, steps=100), tmp_path, evaluate=_scripted([0.3] * 50))
    assert res.stopped == "plateau" and res.steps == 12  # 0.3 at 8, 10, 12 is no better than 0.3 at step 6


@pytest.mark.parametrize("kw, match", [({"plateau_patience": 0}, "plateau_patience"),
                                       ({"plateau_min_delta": -0.1}, "plateau_min_delta"),
                                       ({"plateau_metric": "val", "eval_every": None}, "needs evaluations")])
def test_plateau_fields_are_checked(kw, match):
    with pytest.raises(ValueError, match=match):
        LoopConfig(**{"eval_every": 2, **kw})


def test_a_plateau_metric_the_evaluator_does_not_return_is_named(tmp_path):
    loop = LoopConfig(steps=10, eval_every=2, device="cpu", plateau_metric="val_ssim")
    with pytest.raises(KeyError, match="val_ssim"):
        train(_Regression(), loop, tmp_path, evaluate=lambda m: {"val": 0.0})
    with pytest.raises(ValueError, match="needs an evaluate"):
        train(_Regression(), loop, tmp_path)
