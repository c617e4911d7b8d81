"""Data structures: batched RGB-D sequences and surfel point clouds."""

from method.structures.pointclouds import Pointclouds
from method.structures.rgbdimages import RGBDImages

__all__ = ["Pointclouds", "RGBDImages"]
