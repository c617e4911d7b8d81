"""Readers (our dataset, TUM RGB-D, ICL-NUIM), ``torch.utils.data.Dataset``s over our dataset (frames, sequences,
swatches), exports (PLY, TUM trajectories) and an analytic test scene."""

from method.io.dataset import SceneFrames, list_scenes, load_scene, load_swatch
from method.io.export import load_trajectory_tum, save_ply, save_trajectory_tum
from method.io.iclnuim import load_iclnuim
from method.io.torch_datasets import FrameDataset, SequenceDataset, SwatchDataset, collate_rgbd
from method.io.tum import RGBDSequence, load_tum, read_tum_trajectory, write_tum_trajectory

__all__ = ["FrameDataset", "RGBDSequence", "SceneFrames", "SequenceDataset", "SwatchDataset", "collate_rgbd",
           "list_scenes", "load_iclnuim", "load_scene", "load_swatch", "load_tum",
           "load_trajectory_tum", "read_tum_trajectory", "save_ply", "save_trajectory_tum", "write_tum_trajectory"]
