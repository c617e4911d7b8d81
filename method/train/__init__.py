"""Training: a seeded, resumable, budgeted loop and the tasks of the flat network and Scan2Material."""

from method.train.loop import LoopConfig, TrainResult, seed_everything, step_generator, train

__all__ = ["LoopConfig", "TrainResult", "seed_everything", "step_generator", "train"]
