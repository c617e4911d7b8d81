"""Training: a seeded, resumable, budgeted loop and the tasks of the flat network and Scan2Material."""

from method.train.flat import (
    FLAT_LOSSES,
    FlatTask,
    FlatTaskConfig,
    constant_maps,
    evaluate_flat,
    evaluate_flat_swatches,
    evaluation_inputs,
    load_swatches,
    score_maps,
    train_mean_maps,
)
from method.train.loop import LoopConfig, TrainResult, seed_everything, step_generator, train
from method.train.scan2material import (
    S2M_LOSSES,
    Scan2MaterialTask,
    Scan2MaterialTaskConfig,
    Sequence,
    evaluate_scan2material,
    evaluate_scan2material_sequences,
    load_sequences,
    train_mean_values,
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
    "constant_maps",
    "evaluate_flat",
    "evaluate_flat_swatches",
    "evaluate_scan2material",
    "evaluate_scan2material_sequences",
    "evaluation_inputs",
    "load_sequences",
    "load_swatches",
    "score_maps",
    "seed_everything",
    "step_generator",
    "train",
    "train_mean_maps",
    "train_mean_values",
]
