"""Train VGN's network on a clutter dataset: resumable, deterministic, validated on held-out units.

Each step draws `VGNTrainConfig.batch_size` training views (with replacement, from the step's
own generator), fuses each view's TSDF (under `DepthNoise()` drawn afresh when
``depth_noise``), turns it by a random quarter turn (`rotate_sample`), and computes VGN's loss
at the labelled voxels only (the heads evaluated there alone, `VGNNet.heads_at`):

- quality: binary cross-entropy against the trial's label, every grasp;
- rotation: `rotation_loss` (the nearer of the two jaw-symmetric quaternions), successes only;
- width: squared error in centimetres, successes only.

Every `checkpoint_every` steps the network, the optimizer and the step are written atomically
to ``<out>/checkpoint.pt``; a run started again on the same folder resumes there and ends
with the same weights as one that never stopped (each step's randomness comes from
``SeedSequence([seed, step])``, not from a stream that a restart would lose). Every
`validate_every` steps, and at the end, the validation units' views (clean depth) give the
loss and the accuracy of the quality at 0.5; the log is ``<out>/log.jsonl``.
"""

from __future__ import annotations

import json
import os
import pathlib
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F

from agents.vgn.data import VGNSample, rotate_sample, sample_views, split_units, view_sample
from agents.vgn.network import VGNConfig, VGNNet, rotation_loss
from agents.vgn.planner import VGNPlanner
from agents.vgn.readout import ReadoutConfig
from critic.checkpoint import config_from_dict, config_to_dict, read_torch_dict, save_torch_atomic
from grasp_env.dataset.storage import read_manifest
from grasp_env.depth_noise import DepthNoise

__all__ = ["VGNTrainConfig", "load_views", "planner_from_run", "train_vgn", "validate"]

_KEEP_VIEWS = ("depth", "view_matrix", "projection_matrix", "scene")
_KEEP_GRASPS = ("pose", "success", "scene", "preshape_opening_m", "target")


@dataclass(frozen=True)
class VGNTrainConfig:
    """How VGN is trained (module doc).

    Attributes:
        steps: Optimizer steps.
        batch_size: Views per step.
        lr: Adam's learning rate.
        rotation_weight: Weight of the rotation loss.
        width_weight: Weight of the width loss (its error in centimetres, squared).
        depth_noise: Fuse training views from depth under `DepthNoise()`.
        validate_every: Steps between validations (and at the end).
        checkpoint_every: Steps between checkpoints (and at the end).
        validation_every: One unit in this many validates (`split_units`).
        seed: The run's seed.
        network: The network's shape.
    """

    steps: int = 4000
    batch_size: int = 16
    lr: float = 1e-3
    rotation_weight: float = 1.0
    width_weight: float = 0.01
    depth_noise: bool = True
    validate_every: int = 500
    checkpoint_every: int = 100
    validation_every: int = 10
    seed: int = 0
    network: VGNConfig = VGNConfig()

    def __post_init__(self) -> None:
        for name in ("steps", "batch_size", "validate_every", "checkpoint_every"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"{name} must be at least 1, got {getattr(self, name)}")
        if not self.lr > 0 or self.rotation_weight < 0 or self.width_weight < 0:
            raise ValueError(
                "lr must be positive and the loss weights at least 0, got "
                f"{self.lr}, {self.rotation_weight}, {self.width_weight}"
            )


def load_views(root: str | os.PathLike, unit_ids: Sequence[int]) -> list[tuple[dict, int]]:
    """(shard, view) of every view of the units (`sample_views`), each shard trimmed once.

    Only what a sample needs is kept (depth, the matrices, the grasps' poses and labels).
    """
    trimmed: dict[int, dict] = {}
    views: list[tuple[dict, int]] = []
    for unit, shard, view in sample_views(root, unit_ids):
        if unit not in trimmed:
            trimmed[unit] = {
                "views": {k: shard["views"][k] for k in _KEEP_VIEWS},
                "grasps": {k: shard["grasps"][k] for k in _KEEP_GRASPS},
            }
        views.append((trimmed[unit], view))
    return views


def _batch(samples: Sequence[VGNSample]) -> dict[str, torch.Tensor]:
    tsdf = torch.from_numpy(np.stack([s.tsdf for s in samples]))[:, None]
    index = np.concatenate(
        [np.c_[np.full(len(s), b), s.voxels] for b, s in enumerate(samples)]
    ).astype(np.int64)
    return {
        "tsdf": tsdf,
        "index": torch.from_numpy(index.reshape(-1, 4)),
        "success": torch.from_numpy(np.concatenate([s.success for s in samples])).float(),
        "quaternions": torch.from_numpy(np.concatenate([s.quaternions for s in samples])),
        "widths": torch.from_numpy(np.concatenate([s.widths for s in samples])),
    }


def _losses(net: VGNNet, batch: dict, config: VGNTrainConfig) -> dict[str, torch.Tensor]:
    quality, rotation, width = net.heads_at(net.features(batch["tsdf"]), batch["index"])
    q = quality.clamp(1e-6, 1 - 1e-6)
    label = batch["success"]
    held = label > 0.5
    quality_loss = F.binary_cross_entropy(q, label)
    zero = quality.sum() * 0.0
    if held.any():
        rotation_term = rotation_loss(rotation[held], batch["quaternions"][held]).mean()
        width_error_cm = (width[held] - batch["widths"][held]) * 100.0
        width_term = (width_error_cm**2).mean()
    else:
        rotation_term = width_term = zero
    total = quality_loss + config.rotation_weight * rotation_term + config.width_weight * width_term
    correct = ((q > 0.5).float() == label).float().sum()
    return {
        "loss": total,
        "quality": quality_loss,
        "rotation": rotation_term,
        "width_cm2": width_term,
        "correct": correct,
        "n": torch.tensor(float(len(label))),
    }


def validate(net: VGNNet, views: Sequence[tuple[dict, int]], config: VGNTrainConfig) -> dict:
    """Loss and accuracy (quality at 0.5) over views, clean depth, in batches."""
    net.eval()
    sums: dict[str, float] = {}
    with torch.inference_mode():
        for start in range(0, len(views), config.batch_size):
            chunk = [view_sample(shard, v) for shard, v in views[start : start + config.batch_size]]
            chunk = [s for s in chunk if len(s)]
            if not chunk:
                continue
            out = _losses(net, _batch(chunk), config)
            n = float(out["n"])
            for key in ("loss", "quality", "rotation", "width_cm2"):
                sums[key] = sums.get(key, 0.0) + float(out[key]) * n
            sums["correct"] = sums.get("correct", 0.0) + float(out["correct"])
            sums["n"] = sums.get("n", 0.0) + n
    net.train()
    n = sums.get("n", 0.0)
    if not n:
        return {"grasps": 0}
    report = {k: sums[k] / n for k in ("loss", "quality", "rotation", "width_cm2")}
    report["accuracy"] = sums["correct"] / n
    report["grasps"] = int(n)
    return report


def _draw(views: Sequence[tuple[dict, int]], config: VGNTrainConfig, step: int) -> list:
    rng = np.random.default_rng(np.random.SeedSequence([int(config.seed), int(step)]))
    noise = DepthNoise() if config.depth_noise else None
    samples = []
    for pick in rng.integers(len(views), size=config.batch_size):
        shard, v = views[int(pick)]
        sample = view_sample(shard, v, noise, rng if noise is not None else None)
        samples.append(rotate_sample(sample, int(rng.integers(4))))
    return [s for s in samples if len(s)]


def train_vgn(
    data: str | os.PathLike,
    out: str | os.PathLike,
    config: VGNTrainConfig | None = None,
    progress: bool = True,
    max_steps: int | None = None,
) -> dict:
    """Train (or resume training) VGN's network (module doc).

    Args:
        data: A clutter dataset folder (`vrgrasp dataset generate --preset clutter`).
        out: The run's folder (created; resumed when it holds a checkpoint of this config).
        config: The run's settings; defaults to `VGNTrainConfig()`.
        progress: Show a progress bar.
        max_steps: Stop after this many steps of this call, checkpointed (a run in slices:
            call again to go on); None runs to `VGNTrainConfig.steps`.

    Returns:
        {"config", "train_units", "validation_units", "validation" (the last report),
        "step" (where the run stands), "complete", "seconds" (of this call)}; also written to
        ``<out>/summary.json``.

    Raises:
        ValueError: a folder holding a checkpoint of another configuration, or a dataset
            with no training or no validation unit.
    """
    from tqdm import tqdm

    config = config or VGNTrainConfig()
    out = pathlib.Path(out)
    out.mkdir(parents=True, exist_ok=True)
    units = sorted(int(u) for u in read_manifest(data)["units"])
    train_units, validation_units = split_units(units, config.validation_every)
    if not train_units or not validation_units:
        raise ValueError(
            f"{data} has {len(train_units)} training and {len(validation_units)} validation "
            f"units (one in {config.validation_every} validates): both are needed"
        )
    torch.manual_seed(config.seed)
    net = VGNNet(config.network)
    optimizer = torch.optim.Adam(net.parameters(), lr=config.lr)
    start = 0
    checkpoint = out / "checkpoint.pt"
    if checkpoint.exists():
        saved = read_torch_dict(checkpoint, "VGN checkpoint")
        if config_from_dict(VGNTrainConfig, saved["config"]) != config:
            raise ValueError(f"{checkpoint} is of another configuration: {saved['config']}")
        net.load_state_dict(saved["state_dict"])
        optimizer.load_state_dict(saved["optimizer"])
        start = int(saved["step"])
    train_views = load_views(data, train_units)
    validation_views = load_views(data, validation_units)
    log = out / "log.jsonl"
    if log.exists():  # a run stopped after a validation and before its checkpoint: redone
        rows = [line for line in log.read_text().splitlines() if line.strip()]
        kept = [line for line in rows if json.loads(line)["step"] <= start]
        log.write_text("".join(line + "\n" for line in kept))
    began = time.perf_counter()
    report: dict = {}
    net.train()
    stop = config.steps if max_steps is None else min(config.steps, start + int(max_steps))
    bar = tqdm(
        range(start, stop),
        initial=start,
        total=config.steps,
        disable=not progress,
        desc="vgn",
        dynamic_ncols=True,
    )
    for step in bar:
        samples = _draw(train_views, config, step)
        if samples:
            losses = _losses(net, _batch(samples), config)
            optimizer.zero_grad()
            losses["loss"].backward()
            optimizer.step()
            bar.set_postfix(loss=f"{losses['loss'].item():.3f}", refresh=False)
        done = step + 1
        if done % config.validate_every == 0 or done == config.steps:
            report = {"step": done, **validate(net, validation_views, config)}
            with log.open("a") as f:
                f.write(json.dumps(report) + "\n")
        if done % config.checkpoint_every == 0 or done in (config.steps, stop):
            save_torch_atomic(
                {
                    "config": config_to_dict(config),
                    "state_dict": net.state_dict(),
                    "optimizer": optimizer.state_dict(),
                    "step": done,
                },
                checkpoint,
            )
    summary = {
        "config": config_to_dict(config),
        "train_units": len(train_units),
        "validation_units": len(validation_units),
        "validation": report or validate(net, validation_views, config),
        "step": stop if stop > start else start,
        "complete": max(stop, start) >= config.steps,
        "seconds": round(time.perf_counter() - began, 1),
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    return summary


def planner_from_run(out: str | os.PathLike, readout: ReadoutConfig | None = None) -> VGNPlanner:
    """The planner of a run's last checkpoint (`train_vgn`), with a readout.

    Its card holds the training configuration, the step and the last validation at or before
    it (``log.jsonl``).
    """
    saved = read_torch_dict(pathlib.Path(out) / "checkpoint.pt", "VGN checkpoint")
    config = config_from_dict(VGNTrainConfig, saved["config"])
    net = VGNNet(config.network)
    net.load_state_dict(saved["state_dict"])
    card = {"train_config": saved["config"], "step": int(saved["step"])}
    log = pathlib.Path(out) / "log.jsonl"
    if log.is_file():
        rows = [json.loads(line) for line in log.read_text().splitlines() if line.strip()]
        done = [row for row in rows if row["step"] <= card["step"]]
        if done:
            card["validation"] = done[-1]
    return VGNPlanner(net, readout, card)
