"""Networks: the U-Net, the flat multi-image SVBRDF network (thesis §4.6.1), point-voxel convolution and
Scan2Material (thesis §5.3)."""

from method.nets.flat_net import MAP_CHANNELS, FlatMultiViewNet, FlatNetConfig
from method.nets.pvconv import PointVoxelNet, PVConv, devoxelize, voxel_coordinates, voxelize
from method.nets.scan2material import (
    POINT_MAPS,
    Scan2Material,
    Scan2MaterialConfig,
    Scan2MaterialOutput,
    viewing_cosine,
)
from method.nets.unet import UNet

__all__ = [
    "MAP_CHANNELS",
    "POINT_MAPS",
    "Scan2Material",
    "Scan2MaterialConfig",
    "Scan2MaterialOutput",
    "viewing_cosine",
    "FlatMultiViewNet",
    "FlatNetConfig",
    "PVConv",
    "PointVoxelNet",
    "UNet",
    "devoxelize",
    "voxel_coordinates",
    "voxelize",
]
