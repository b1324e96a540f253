"""A VGN peer (Breyer et al., "Volumetric Grasping Network", CoRL 2020), written from its paper.

- `tsdf`: the workspace TSDF (40^3 voxels of 7.5 mm), fused from one depth image;
- `network`: the fully convolutional 3D network, quality, rotation and width per voxel;
- `readout`: the grasps read off its volumes (smoothed, masked to the surface, suppressed);
- `planner`: `VGNPlanner`, TSDF -> network -> best grasp, and its file (`load_vgn`,
  `save_vgn`; nothing in a file runs), and the shipped one (`shipped_vgn`,
  ``agents.planners.build("vgn")``).
"""

from agents.vgn.network import VGNConfig, VGNNet
from agents.vgn.planner import SHIPPED_VGN, VGNPlanner, load_vgn, save_vgn, shipped_vgn
from agents.vgn.readout import ReadoutConfig, VolumeGrasps, read_grasps
from agents.vgn.tsdf import TSDF, fuse_tsdf

__all__ = [
    "SHIPPED_VGN",
    "TSDF",
    "ReadoutConfig",
    "VGNConfig",
    "VGNNet",
    "VGNPlanner",
    "VolumeGrasps",
    "fuse_tsdf",
    "load_vgn",
    "read_grasps",
    "save_vgn",
    "shipped_vgn",
]
