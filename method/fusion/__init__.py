"""∇PointFusion: surfel fusion of RGB-D frames into point-cloud maps."""

from method.fusion.associate import associate
from method.fusion.pointfusion import FEATURE_RULES, FusionConfig, PointFusion, fuse_frame
from method.fusion.surfel import radial_confidence, surfel_radius

__all__ = ["FEATURE_RULES", "FusionConfig", "PointFusion", "associate", "fuse_frame", "radial_confidence",
           "surfel_radius"]
