"""Training: a seeded, resumable, budgeted loop and the tasks of the flat network and Scan2Material."""

from method.train.flat import FLAT_LOSSES, FlatTask, FlatTaskConfig, evaluate_flat, load_swatches
from method.train.loop import LoopConfig, TrainResult, seed_everything, step_generator, train
from method.train.scan2material import (
    S2M_LOSSES,
    Scan2MaterialTask,
    Scan2MaterialTaskConfig,
    Sequence,
    evaluate_scan2material,
    load_sequences,
)

__all__ = [
    "FLAT_LOSSES",
    "S2M_LOSSES",
    "FlatTask",
    "FlatTaskConfig",
    "LoopConfig",
    "Scan2MaterialTask",
    "Scan2MaterialTaskConfig",
    "Sequence",
    "TrainResult",
    "evaluate_flat",
    "evaluate_scan2material",
    "load_sequences",
    "load_swatches",
    "seed_everything",
    "step_generator",
    "train",
]
