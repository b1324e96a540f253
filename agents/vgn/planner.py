"""The VGN planner: one depth image -> a TSDF -> the network's volumes -> the best grasp.

`VGNPlanner.plan` fuses the observation's depth image into the workspace TSDF (`fuse_tsdf`),
runs the network once (`VGNNet`) and reads the grasps off its volumes (`read_grasps`). It
returns the best one's pose, or raises `agents.scoring.NoGraspFound` when none reaches the
readout's threshold (a clutter round then ends, as VGN's does). It is deterministic: there is
nothing to reseed.

A VGN file is a ``torch.save`` dict of tensors, numbers and strings only (``format`` "vgn",
``version``, the network's ``config``, the ``readout``, the ``state_dict`` and a free-form
``card``), read without running code (`critic.checkpoint.read_torch_dict`); a file of another
format or network shape is refused before anything is loaded.
"""

from __future__ import annotations

import os
import pathlib
from collections.abc import Mapping
from dataclasses import replace
from typing import Any

import numpy as np
import torch

from agents.scoring import NoGraspFound
from agents.vgn.network import VGNConfig, VGNNet
from agents.vgn.readout import ReadoutConfig, VolumeGrasps, read_grasps
from agents.vgn.tsdf import TSDF, fuse_tsdf
from critic.checkpoint import config_from_dict, config_to_dict, read_torch_dict, save_torch_atomic

__all__ = [
    "SHIPPED_VGN",
    "VGN_FORMAT",
    "VGN_VERSION",
    "VGNPlanner",
    "load_vgn",
    "save_vgn",
    "shipped_vgn",
]

VGN_FORMAT = "vgn"
VGN_VERSION = 1
SHIPPED_VGN = pathlib.Path(__file__).resolve().parents[1] / "data" / "vgn.pt"
"""The shipped VGN file (``agents.planners.build("vgn")``); its card is ``vgn.json`` beside it."""


class VGNPlanner:
    """Plans with a VGN network (module doc).

    Args:
        net: The network (put in eval mode here).
        readout: How grasps are read off its volumes.
        card: What the file said about itself (its data, its training), kept for reports.

    Attributes:
        last_tsdf: The last plan's `TSDF`.
        last_grasps: The last plan's `VolumeGrasps`, best first.
    """

    def __init__(
        self, net: VGNNet, readout: ReadoutConfig | None = None, card: Mapping | None = None
    ) -> None:
        self.net = net.eval()
        self.readout = readout or ReadoutConfig()
        self.card = dict(card or {})
        self.last_tsdf: TSDF | None = None
        self.last_grasps: VolumeGrasps | None = None

    def with_readout(self, **changes: Any) -> VGNPlanner:
        """The same network with some readout settings changed (e.g. ``threshold=0.5``)."""
        return VGNPlanner(self.net, replace(self.readout, **changes), self.card)

    @property
    def last_score(self) -> float | None:
        """The last plan's best smoothed quality (None before a plan or when none was found)."""
        grasps = self.last_grasps
        return float(grasps.scores[0]) if grasps is not None and len(grasps) else None

    def reseed(self, seed: int) -> None:
        """Nothing to reseed: a plan is a function of the observation."""

    def volumes(self, tsdf: TSDF) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The network on one TSDF: quality (R,R,R), rotation (4,R,R,R), width (R,R,R)."""
        inputs = torch.from_numpy(np.ascontiguousarray(tsdf.values))[None, None]
        with torch.inference_mode():
            quality, rotation, width = self.net(inputs)
        return quality[0, 0].numpy(), rotation[0].numpy(), width[0, 0].numpy()

    def grasps(self, observation: Mapping) -> VolumeGrasps:
        """Every grasp at or above the threshold on an observation, best first."""
        self.last_tsdf = tsdf = fuse_tsdf(
            observation["depth"], observation["view_matrix"], observation["projection_matrix"]
        )
        self.last_grasps = read_grasps(*self.volumes(tsdf), tsdf, self.readout)
        return self.last_grasps

    def plan(self, observation: Mapping) -> np.ndarray:
        """The best grasp's (7,) world pose.

        Raises:
            NoGraspFound: when no voxel reaches the readout's threshold.
        """
        grasps = self.grasps(observation)
        if not len(grasps):
            raise NoGraspFound(
                f"VGN found no grasp with quality >= {self.readout.threshold:g} in the view"
            )
        return grasps.poses()[0]


def save_vgn(planner: VGNPlanner, path: str | os.PathLike) -> None:
    """Write a planner's network, readout and card to a VGN file (atomic)."""
    data = {
        "format": VGN_FORMAT,
        "version": VGN_VERSION,
        "config": config_to_dict(planner.net.config),
        "readout": config_to_dict(planner.readout),
        "state_dict": {k: v.detach().cpu().clone() for k, v in planner.net.state_dict().items()},
        "card": dict(planner.card),
    }
    save_torch_atomic(data, path)


def load_vgn(path: str | os.PathLike) -> VGNPlanner:
    """Read a VGN file (module doc) into a planner; nothing in it runs.

    Raises:
        FileNotFoundError: if there is no such file.
        ValueError: naming the file, for anything else than a VGN file of this version whose
            weights fit its stated network.
    """
    data = read_torch_dict(path, "VGN file")
    if data.get("format") != VGN_FORMAT or data.get("version") != VGN_VERSION:
        raise ValueError(
            f"{path} is not a VGN file of version {VGN_VERSION} (format "
            f"{data.get('format')!r}, version {data.get('version')!r})"
        )
    try:
        config = config_from_dict(VGNConfig, data["config"])
        readout = config_from_dict(ReadoutConfig, data["readout"])
        net = VGNNet(config)
        net.load_state_dict(data["state_dict"], strict=True)
    except (KeyError, TypeError, ValueError, RuntimeError) as err:
        raise ValueError(f"{path}: its network or readout does not load: {err}") from err
    card = data.get("card", {})
    if not isinstance(card, dict):
        raise ValueError(f"{path}: its card is a {type(card).__name__}, not a dict")
    return VGNPlanner(net, readout, card)


def shipped_vgn() -> VGNPlanner:
    """The shipped VGN planner (`SHIPPED_VGN`).

    Trained on the ``clutter`` dataset under `DepthNoise()`, its threshold chosen on validation
    scenes; its card (``vgn.json`` beside it) says on which data and by which command.
    """
    return load_vgn(SHIPPED_VGN)
