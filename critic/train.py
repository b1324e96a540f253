r"""The critic's training room: the paper's two stages, resumable, on one process or under torchrun.

Stage 1 (`train_shape`) learns the shape network from 2D supervision only: for each training
scene one input view, and 4 random views of the same scene whose silhouettes and foreground
depth the projection layer renders from the predicted occupancy; loss
``lambda_M * L2(silhouette) + lambda_D * L1(foreground depth, metres)`` with the paper's
lambda_M = 10 and lambda_D = 0.5, Adam. Stage 2 (`train_outcome`) learns an outcome network
(baseline or geometry-aware) with binary cross-entropy, Adam, the shape network frozen
(default) or fine-tuned; seven tableware training objects (`grasp_env.objects.
VALIDATION_OBJECTS`) and 67 diverse-train ones (`grasp_env.objects.DIVERSE_VALIDATION_OBJECTS`)
are held out to pick its best step, their accuracies reported apart.

Both stages train on one dataset folder or on the union of several (``--data data/full
data/diverse``: each packed and cached on its own, then merged in the order given,
`critic.data.pack_datasets`); one folder trains exactly as before several were possible.

One process::

    vrgrasp critic train-shape --data data/full --out runs/shape
    vrgrasp critic train-outcome --model geometry-aware --shape runs/shape/checkpoint.pt \\
        --data data/full --out runs/geometry-aware
    vrgrasp critic train-shape --data data/full data/diverse --out runs/shape-generalist

Several processes (DistributedDataParallel; gloo on CPU, nccl on CUDA), unchanged::

    torchrun --standalone --nproc_per_node 2 -m vrgrasp.cli critic train-shape ...

Both stages run the one loop of `_fit`, which reads top to bottom: resume, then per step draw
the batch from ``default_rng([seed, step, rank])``, step the optimizer, log, validate, save a
checkpoint. A run killed and started again with the same command continues from its last
checkpoint and ends where an unbroken run would (the model, the optimizer and the step are in
the checkpoint). A checkpoint is one dict of plain values (`critic.checkpoint`): stage, model
kind, model config, training config, state dicts, step, metrics, elapsed time, package and
torch versions, the data digest, and the gripper and camera the data was made with.
"""

from __future__ import annotations

import hashlib
import os
import pathlib
import time
import warnings
from dataclasses import dataclass, field

import numpy as np
import torch
import torch.distributed as dist
import torch.nn.functional as F
from tqdm import tqdm

from critic.batches import draw_outcome_batch, outcome_batch, shape_batch, usable_scenes
from critic.checkpoint import config_to_dict, read_torch_dict, save_torch_atomic
from critic.data import SceneSet, load_scene_folder, merge_scenes, pack_datasets
from critic.inputs import PIXEL_OFFSET, PIXEL_STRIDE
from critic.models import OutcomeConfig, OutcomeNet, ShapeConfig, ShapeNet, build_outcome
from critic.projection import project
from grasp_env import __version__
from grasp_env.camera import TRAIN_ELEVATIONS_DEG
from grasp_env.dataset.units import CLUTTER_OBJECT
from grasp_env.depth_noise import DepthNoise
from grasp_env.objects import DIVERSE_VALIDATION_OBJECTS, VALIDATION_OBJECTS

__all__ = [
    "BEST_NAME",
    "CHECKPOINT_NAME",
    "COLLAPSE_STEPS",
    "OutcomeTrainConfig",
    "ShapeTrainConfig",
    "load_checkpoint",
    "outcome_logits",
    "outcome_loss",
    "shape_collapsed",
    "shape_loss",
    "train_outcome",
    "data_folders",
    "train_shape",
    "validation_accuracy",
]

CHECKPOINT_NAME = "checkpoint.pt"
BEST_NAME = "best.pt"
TRAIN_ELEVATIONS = TRAIN_ELEVATIONS_DEG


def _normalized_data(config: object) -> None:
    """Check a config's `data` and write one folder as a string (what runs recorded before).

    ``("data/full",)`` and ``"data/full"`` are the same run: both record ``"data/full"``, so a
    checkpoint written before several folders were possible resumes under either.
    """
    data = config.data
    if isinstance(data, (list, tuple)):
        folders = tuple(str(f) for f in data)
        if not folders:
            raise ValueError("data must name at least one dataset folder, got none")
        if len(set(folders)) != len(folders):
            raise ValueError(f"data names a folder twice: {list(folders)}")
        object.__setattr__(config, "data", folders[0] if len(folders) == 1 else folders)
    elif isinstance(data, (str, os.PathLike)):
        object.__setattr__(config, "data", str(data))
    else:
        raise TypeError(f"data must be a folder or a tuple of folders, got {type(data).__name__}")


def _check_noise(config: ShapeTrainConfig | OutcomeTrainConfig) -> None:
    """Check ``depth_noise``: a `DepthNoise` or None; a dict (a stored config's) becomes one."""
    noise = config.depth_noise
    if isinstance(noise, dict):
        object.__setattr__(config, "depth_noise", DepthNoise(**noise))
    elif noise is not None and not isinstance(noise, DepthNoise):
        raise ValueError(
            f"depth_noise must be a grasp_env.depth_noise.DepthNoise or None, got {noise!r}"
        )


def data_folders(config: ShapeTrainConfig | OutcomeTrainConfig) -> tuple[str, ...]:
    """The dataset folders a training config reads, in order."""
    return (config.data,) if isinstance(config.data, str) else tuple(config.data)


@dataclass(frozen=True)
class ShapeTrainConfig:
    """Stage 1: the shape network from silhouettes and depth.

    Attributes:
        data: The dataset folder, or several (a tuple) trained on as their union
            (`critic.data.pack_datasets`; one folder is stored as a string).
        out: Run folder (checkpoint, TensorBoard logs, metrics).
        steps: Optimizer steps.
        batch_scenes: Scenes per step (per process).
        supervision_views: Views per scene the prediction is projected to (the paper: 4).
        lr: Adam learning rate.
        lambda_mask: Weight of the silhouette L2 loss (the paper: 10).
        lambda_depth: Weight of the foreground depth L1 loss, metres (the paper: 0.5).
        target_stride: Supervision pixels: every n-th of the 64 x 64 views (2: 32 x 32).
        ray_samples: Occupancy samples per ray in the projection layer.
        elevations: Elevations (degrees) whose views are used.
        seed: Seed of the initialization and of every batch.
        checkpoint_every: Steps between checkpoints.
        log_every: Steps between logged metrics.
        allow_incomplete: Train on the finished units of an unfinished dataset.
        aim: Where views from other cameras are resampled to (`critic.data.pack_scenes`,
            `critic.views.AIMS`); the trained critic scores with the same aim.
        depth_noise: Train on input views whose depth a real sensor's noise corrupts
            (`grasp_env.depth_noise.DepthNoise`, drawn anew for every batch:
            `critic.batches`); None (the default) trains on the rendered depth. Validation
            stays on clean views.
        model: The shape network.
    """

    data: str | tuple[str, ...] = "data/full"
    out: str = "runs/shape"
    steps: int = 1500
    batch_scenes: int = 16
    supervision_views: int = 4
    lr: float = 1e-3
    lambda_mask: float = 10.0
    lambda_depth: float = 0.5
    target_stride: int = 2
    ray_samples: int = 32
    elevations: tuple[float, ...] = TRAIN_ELEVATIONS
    seed: int = 0
    checkpoint_every: int = 100
    log_every: int = 10
    allow_incomplete: bool = False
    aim: str = "view"
    model: ShapeConfig = field(default_factory=ShapeConfig)
    depth_noise: DepthNoise | None = None

    def __post_init__(self) -> None:
        _normalized_data(self)
        _check_noise(self)


@dataclass(frozen=True)
class OutcomeTrainConfig:
    """Stage 2: an outcome network from labelled grasps.

    Attributes:
        data: The dataset folder, or several (a tuple) trained on as their union
            (`critic.data.pack_datasets`; one folder is stored as a string).
        out: Run folder.
        shape_checkpoint: Stage 1's checkpoint (geometry-aware only).
        fine_tune: Train the shape network too (at `shape_lr_scale` of the learning rate).
        steps: Optimizer steps.
        batch_scenes: Scenes per step (per process); all their grasps are scored.
        grasps_per_scene: Grasps drawn per scene (with replacement only if it has fewer).
        lr: Adam learning rate.
        shape_lr_scale: Learning-rate factor of the shape network when fine-tuned.
        weight_decay: Adam weight decay.
        balance: Weight the loss so both classes count equally (the evaluation is balanced).
        elevations: Elevations (degrees) whose views are used.
        seed: Seed of the initialization and of every batch.
        checkpoint_every: Steps between checkpoints.
        log_every: Steps between logged metrics.
        allow_incomplete: Train on the finished units of an unfinished dataset.
        validation_objects: Tableware training objects held out to pick the best step
            (balanced accuracy on one view of each of their scenes); () holds none out.
        diverse_validation_objects: Diverse-train objects held out beside them
            (`grasp_env.objects.DIVERSE_VALIDATION_OBJECTS`). Where the data holds some of
            them, validation reports each group apart (``tableware_balanced_accuracy``,
            ``diverse_balanced_accuracy``) and picks the best step by their mean
            (``balanced_accuracy``); a tableware-only run validates exactly as before. With
            neither group in the data, training keeps the last step.
        clutter_validation_every: Of a clutter dataset's scenes (`grasp_env.dataset.clutter`:
            every object of a packed or pile scene under one mask), one in this many, in the
            data's order, is held out as the ``clutter`` validation group (reported apart and
            averaged with the others into ``balanced_accuracy``, as the diverse group is).
        val_every: Steps between validations (a multiple of `checkpoint_every` keeps resumed
            runs identical).
        init: Start from this outcome critic instead of from scratch: a shipped name
            (``"geometry-aware"``), a stage-2 checkpoint or an exported weights file of the
            same configuration (the geometry-aware network then needs no `shape_checkpoint`).
        extra_data: Scene folders (`critic.data.add_scene_part`, e.g. grasps a planner chose
            and the simulator labelled: ``vrgrasp agents mine``) trained on beside `data`.
        extra_fraction: Share of each batch's scenes drawn from `extra_data`, in (0, 1).
        aim: Where views from other cameras are resampled to (`critic.data.pack_scenes`,
            `critic.views.AIMS`); the trained critic scores with the same aim.
        depth_noise: Train on input views whose depth a real sensor's noise corrupts
            (`grasp_env.depth_noise.DepthNoise`, drawn anew for every batch:
            `critic.batches`); None (the default) trains on the rendered depth. Validation
            stays on clean views.
        depth_noise_share: With `depth_noise`, the share of input views it corrupts, in
            (0, 1]: each view is drawn noisy with this probability (`critic.batches`), so
            the critic learns noisy frames without forgetting clean ones. 1 (the default)
            corrupts every view, as before shares existed.
        model: The outcome network.
    """

    data: str | tuple[str, ...] = "data/full"
    out: str = "runs/geometry-aware"
    shape_checkpoint: str | None = None
    fine_tune: bool = False
    steps: int = 2000
    batch_scenes: int = 16
    grasps_per_scene: int = 30
    lr: float = 1e-3
    shape_lr_scale: float = 0.1
    weight_decay: float = 0.0
    balance: bool = True
    elevations: tuple[float, ...] = TRAIN_ELEVATIONS
    seed: int = 0
    checkpoint_every: int = 100
    log_every: int = 10
    allow_incomplete: bool = False
    validation_objects: tuple[str, ...] = VALIDATION_OBJECTS
    diverse_validation_objects: tuple[str, ...] = DIVERSE_VALIDATION_OBJECTS
    clutter_validation_every: int = 10
    val_every: int = 500
    init: str | None = None
    extra_data: tuple[str, ...] = ()
    extra_fraction: float = 0.5
    aim: str = "view"
    model: OutcomeConfig = field(default_factory=OutcomeConfig)
    depth_noise: DepthNoise | None = None
    depth_noise_share: float = 1.0

    def __post_init__(self) -> None:
        _normalized_data(self)
        _check_noise(self)
        share = self.depth_noise_share
        if isinstance(share, bool) or not isinstance(share, (int, float)) or not 0 < share <= 1:
            raise ValueError(f"depth_noise_share must be in (0, 1], got {share!r}")
        object.__setattr__(self, "depth_noise_share", float(share))
        every = self.clutter_validation_every
        if isinstance(every, bool) or not isinstance(every, int) or every < 2:
            raise ValueError(f"clutter_validation_every must be an integer >= 2, got {every!r}")
        if not 0.0 < self.extra_fraction < 1.0:
            raise ValueError(f"extra_fraction must be in (0, 1), got {self.extra_fraction!r}")
        if self.shape_checkpoint is not None and not self.model.reads_shape:
            raise ValueError(f"the {self.model.kind} network reads no shape network; drop --shape")


# -- losses and validation -------------------------------------------------------------------


def _target_pixels(target_stride: int) -> tuple[int, int]:
    """Stride and offset in the full image of the supervision pixels."""
    return PIXEL_STRIDE * target_stride, PIXEL_STRIDE * (target_stride // 2) + PIXEL_OFFSET


def shape_loss(
    net: torch.nn.Module, batch: dict, config: ShapeTrainConfig, width: int, height: int
) -> tuple[torch.Tensor, dict[str, float]]:
    """Stage-1 loss of a `critic.batches.shape_batch` and its metrics (IoU, depth error, mm)."""
    views = batch["views"]
    _, volume = net(views["image"], views["camera"], views["lifted"])
    stride, offset = _target_pixels(config.target_stride)
    silhouette, depth = project(
        ShapeNet.occupancy(volume),
        views["lower"],
        batch["target_view"],
        batch["target_projection"],
        width,
        height,
        stride=stride,
        offset=offset,
        n_samples=config.ray_samples,
    )
    mask, target_depth = batch["target_mask"], batch["target_depth"]
    mask_loss = F.mse_loss(silhouette, mask)
    fg = mask.sum().clamp(min=1.0)
    depth_err = ((depth - target_depth).abs() * mask).sum() / fg
    loss = config.lambda_mask * mask_loss + config.lambda_depth * depth_err
    with torch.no_grad():
        pred = silhouette > 0.5
        truth = mask > 0.5
        iou = (pred & truth).sum() / (pred | truth).sum().clamp(min=1)
    return loss, {
        "loss": float(loss.detach()),
        "mask_l2": float(mask_loss.detach()),
        "depth_l1_mm": 1000.0 * float(depth_err.detach()),
        "silhouette_iou": float(iou),
    }


def outcome_logits(net: torch.nn.Module, batch: dict) -> torch.Tensor:
    """(B, G) success logits of a `critic.batches.outcome_batch`."""
    return net(batch["views"], batch["position"], batch["rotation"])


def outcome_loss(
    net: torch.nn.Module, batch: dict, weights: tuple[float, float] | None
) -> tuple[torch.Tensor, dict[str, float]]:
    """Stage-2 loss (BCE, optionally class-weighted) of an outcome batch and its metrics."""
    logits = outcome_logits(net, batch)
    target = batch["success"]
    w = None
    if weights is not None:
        w = target * weights[0] + (1.0 - target) * weights[1]
    loss = F.binary_cross_entropy_with_logits(logits, target, weight=w)
    with torch.no_grad():
        acc = ((logits > 0).float() == target).float().mean()
    return loss, {"loss": float(loss.detach()), "accuracy": float(acc)}


def validation_accuracy(
    net: torch.nn.Module, scenes: SceneSet, scene_ids: np.ndarray, elevations
) -> dict[str, float]:
    """Balanced accuracy (%) of an outcome network on one view of each scene, all its grasps."""
    probs, labels = [], []
    with torch.inference_mode():
        for s in scene_ids:
            view = scenes.views_of(int(s), elevations)[:1]
            batch = outcome_batch(scenes, view, scenes.grasps_of(int(s))[None])
            probs.append(torch.sigmoid(outcome_logits(net, batch))[0].numpy())
            labels.append(batch["success"][0].numpy())
    p, y = np.concatenate(probs), np.concatenate(labels) > 0.5
    pred = p > 0.5
    tpr = float((pred & y).sum() / max(y.sum(), 1))
    tnr = float((~pred & ~y).sum() / max((~y).sum(), 1))
    return {"balanced_accuracy": 100.0 * (tpr + tnr) / 2, "n": int(len(p))}


# -- the two stages: what a step's loss is, and what validation measures ------------------------


@dataclass
class _ShapeStage:
    """Stage 1's batches and loss."""

    config: ShapeTrainConfig
    scenes: SceneSet
    pool: np.ndarray
    validates = False

    def loss(self, net: torch.nn.Module, rng: np.random.Generator):
        c = self.config
        batch = shape_batch(
            self.scenes,
            self.pool,
            rng,
            c.batch_scenes,
            c.supervision_views,
            c.target_stride,
            c.elevations,
            c.depth_noise,
        )
        return shape_loss(net, batch, c, self.scenes.width, self.scenes.height)


@dataclass
class _OutcomeStage:
    """Stage 2's batches, loss and validation on the held-out training objects."""

    config: OutcomeTrainConfig
    scenes: SceneSet
    pool: np.ndarray
    extra_pool: np.ndarray
    val_groups: dict[str, np.ndarray]
    weights: tuple[float, float] | None

    @property
    def validates(self) -> bool:
        return any(len(ids) for ids in self.val_groups.values())

    def loss(self, net: torch.nn.Module, rng: np.random.Generator):
        c = self.config
        batch = draw_outcome_batch(
            self.scenes,
            rng,
            self.pool,
            self.extra_pool,
            c.batch_scenes,
            c.grasps_per_scene,
            c.extra_fraction,
            c.elevations,
            c.depth_noise,
            c.depth_noise_share,
        )
        return outcome_loss(net, batch, self.weights)

    def validate(self, net: torch.nn.Module) -> dict[str, float]:
        """Balanced accuracy per held-out group, and the mean that picks the best step.

        With the tableware's validation scenes alone this is `validation_accuracy` on them
        (as before groups existed); with other groups (diverse, clutter), each group's figures
        are reported too.
        """
        elevations = self.config.elevations
        groups = {g: ids for g, ids in self.val_groups.items() if len(ids)}
        if set(groups) == {"tableware"}:
            return validation_accuracy(net, self.scenes, groups["tableware"], elevations)
        out: dict[str, float] = {}
        for group, ids in groups.items():
            val = validation_accuracy(net, self.scenes, ids, elevations)
            out[f"{group}_balanced_accuracy"] = val["balanced_accuracy"]
            out[f"{group}_n"] = val["n"]
        accuracies = [out[f"{g}_balanced_accuracy"] for g in groups]
        out["balanced_accuracy"] = float(np.mean(accuracies))
        out["n"] = int(sum(out[f"{g}_n"] for g in groups))
        return out


@dataclass
class _Run:
    """What `_fit` trains: a stage's model, optimizer, data and what the checkpoint records."""

    stage: str
    kind: str
    config: ShapeTrainConfig | OutcomeTrainConfig
    model_config: ShapeConfig | OutcomeConfig
    model: torch.nn.Module
    optimizer: torch.optim.Optimizer
    task: _ShapeStage | _OutcomeStage
    record: dict = field(default_factory=dict)


@dataclass
class _State:
    """Where a run stands; saved in every checkpoint."""

    step: int = 0
    elapsed_s: float = 0.0
    history: list = field(default_factory=list)
    best: dict = field(default_factory=dict)
    metrics: dict = field(default_factory=dict)


# -- the loop ----------------------------------------------------------------------------------


def _fit(run: _Run, progress: bool) -> dict:
    """Train `run` to ``config.steps``, resuming from its checkpoint; the one training loop."""
    config = run.config
    rank, world = _distributed()
    out = pathlib.Path(config.out)
    state = _resume(run, out / CHECKPOINT_NAME, world)
    net = torch.nn.parallel.DistributedDataParallel(run.model) if world > 1 else run.model
    logger = _Logger(run, rank, state.step, progress)
    running: dict[str, float] = {}
    warned = False
    for step in range(state.step, config.steps):
        t0 = time.perf_counter()
        rng = np.random.default_rng([config.seed, step, rank])
        net.train()
        loss, values = run.task.loss(net, rng)
        run.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        run.optimizer.step()
        state.elapsed_s += time.perf_counter() - t0
        for k, v in values.items():
            running[k] = running.get(k, 0.0) + v
        logger.bar.update(1)
        if _due(step, config.log_every, config.steps):
            _log_metrics(state, running, step, config.log_every, logger)
            running = {}
            if rank == 0 and not warned:
                warned = _warn_if_collapsed(state.history, config)
        if rank == 0 and run.task.validates and _due(step, config.val_every, config.steps):
            _validate(run, net, state, step, logger, out / BEST_NAME, world)
        if _due(step, config.checkpoint_every, config.steps):
            state.step = step + 1
            _save_checkpoint(run, state, out / CHECKPOINT_NAME, rank, world)
    logger.close()
    if world > 1:
        dist.barrier()
    result = {"checkpoint": str(out / CHECKPOINT_NAME), "metrics": state.metrics}
    result["elapsed_s"] = state.elapsed_s
    if state.best:
        result.update(best=str(out / BEST_NAME), best_val=state.best)
    return result


def _due(step: int, every: int, steps: int) -> bool:
    """Whether something done every `every` steps (and at the end) is due after `step`."""
    return (step + 1) % every == 0 or step + 1 == steps


def _distributed() -> tuple[int, int]:
    """This process's rank and the world size (torchrun's variables); joins the group."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world > 1 and not dist.is_initialized():
        dist.init_process_group("nccl" if torch.cuda.is_available() else "gloo")
    rank = dist.get_rank() if dist.is_initialized() else 0
    if world > 1:
        local = int(os.environ.get("LOCAL_WORLD_SIZE", str(world)))
        torch.set_num_threads(max(1, (os.cpu_count() or 1) // local))
    return rank, world


def _resume(run: _Run, path: pathlib.Path, world: int) -> _State:
    """The state of the run's checkpoint (model and optimizer loaded), or a fresh state."""
    if not path.is_file():
        return _State()
    ckpt = load_checkpoint(path)
    if not _same_run(ckpt["train_config"], config_to_dict(run.config), run.config) or (
        ckpt["world_size"] != world
    ):
        raise ValueError(
            f"{path} was written by another configuration; resume with the same "
            "command (only --steps may grow), or choose another --out"
        )
    digest = run.task.scenes.digest
    if ckpt["data_digest"] != digest:
        raise ValueError(
            f"{path} was trained on other data (digest {ckpt['data_digest'][:12]}..., "
            f"this data {digest[:12]}...); choose another --out"
        )
    if ckpt["step"] > run.config.steps:
        raise ValueError(f"{path} is at step {ckpt['step']}, past --steps {run.config.steps}")
    run.model.load_state_dict(ckpt["model"])
    run.optimizer.load_state_dict(ckpt["optimizer"])
    history = ckpt["history"]
    return _State(
        step=ckpt["step"],
        elapsed_s=ckpt["elapsed_s"],
        history=history,
        best=ckpt.get("best", {}),
        metrics=history[-1] if history else {},
    )


def _same_run(recorded: dict, wanted: dict, config: object) -> bool:
    """Whether a checkpoint continues into this run: everything but `steps` must match.

    The learning rate is constant and every batch depends only on (seed, step, rank), so a run
    extended from N to M steps ends where an unbroken M-step run would. A field the checkpoint
    predates counts as matching where this run leaves it at its default.
    """
    defaults = config_to_dict(type(config)())
    wanted = {
        k: v
        for k, v in wanted.items()
        if k != "steps" and not (k not in recorded and v == defaults.get(k))
    }
    return {k: v for k, v in recorded.items() if k != "steps"} == wanted


class _Logger:
    """The progress bar and, on rank 0, TensorBoard (the config as a table at the start)."""

    def __init__(self, run: _Run, rank: int, start: int, progress: bool) -> None:
        self.stage = run.stage
        self.writer = None
        if rank == 0:
            from torch.utils.tensorboard import SummaryWriter

            out = pathlib.Path(run.config.out)
            out.mkdir(parents=True, exist_ok=True)
            self.writer = SummaryWriter(str(out / "tb"), purge_step=start)
            if start == 0:
                rows = "\n".join(f"|{k}|{v}|" for k, v in config_to_dict(run.config).items())
                self.writer.add_text("config", "|key|value|\n|-|-|\n" + rows)
        self.bar = tqdm(
            total=run.config.steps,
            initial=start,
            desc=f"{run.stage} {run.kind}",
            disable=not progress or rank,
        )

    def scalars(self, values: dict, step: int, prefix: str = "") -> None:
        if self.writer is not None:
            for k, v in values.items():
                if k != "step":
                    self.writer.add_scalar(f"{self.stage}/{prefix}{k}", v, step)

    def close(self) -> None:
        self.bar.close()
        if self.writer is not None:
            self.writer.close()


def _log_metrics(
    state: _State, running: dict[str, float], step: int, every: int, logger: _Logger
) -> None:
    """Average the metrics since the last log into the history, the bar and TensorBoard."""
    n = (step % every) + 1
    metrics = {k: v / n for k, v in running.items()}
    metrics.update(step=step + 1, elapsed_s=round(state.elapsed_s, 1))
    state.metrics = metrics
    state.history.append(metrics)
    logger.bar.set_postfix({k: f"{v:.3g}" for k, v in metrics.items() if k != "step"})
    logger.scalars(metrics, step + 1)


COLLAPSE_STEPS = 100
"""Steps of silhouette IoU 0 after which stage 1 counts as collapsed (`shape_collapsed`)."""


def shape_collapsed(history: list[dict], log_every: int) -> bool:
    """Whether stage 1 has predicted empty silhouettes for the last `COLLAPSE_STEPS` steps.

    Seen once on data/full + data/diverse (seed 0): the early dip every run shows turned into
    a grid carved away everywhere, which gets no gradient back (no recovery in 800 steps).
    Training warns when this holds (`train_shape`).

    Args:
        history: Logged metrics, oldest first (each with ``step`` and ``silhouette_iou``,
            averaged over the ``log_every`` steps before it).
        log_every: Steps each entry averages.
    """
    if not history or "silhouette_iou" not in history[-1]:
        return False  # not a shape run (or nothing logged yet)
    last, first = history[-1]["step"], None
    for m in reversed(history):  # only the tail: this runs at every log
        if m["step"] <= last - COLLAPSE_STEPS:
            break
        if m["silhouette_iou"] > 0.0:
            return False
        first = m["step"]
    return last - first + log_every >= COLLAPSE_STEPS


def _warn_if_collapsed(history: list[dict], config: object) -> bool:
    """Warn of a collapsed stage 1 (`shape_collapsed`); returns whether it warned."""
    if not shape_collapsed(history, config.log_every):
        return False
    warnings.warn(
        f"stage 1 has collapsed: the predicted silhouettes have been empty (IoU 0) for "
        f"{COLLAPSE_STEPS} steps, up to step {history[-1]['step']}. Such a run does not "
        f"recover; stop it and train again with another --seed (now {config.seed}) or a "
        f"lower --lr (now {config.lr:g}).",
        RuntimeWarning,
        stacklevel=2,
    )
    return True


def _validate(
    run: _Run,
    net: torch.nn.Module,
    state: _State,
    step: int,
    logger: _Logger,
    best_path: pathlib.Path,
    world: int,
) -> None:
    """Validate (rank 0); a new best balanced accuracy saves the model as ``best.pt``."""
    net.eval()
    val = run.task.validate(_unwrap(net))
    val["step"] = step + 1
    state.metrics = {**state.metrics, **{f"val_{k}": v for k, v in val.items() if k != "step"}}
    state.history.append({"step": step + 1, **{f"val_{k}": v for k, v in val.items()}})
    logger.scalars(val, step + 1, prefix="val_")
    if not state.best or val["balanced_accuracy"] > state.best["balanced_accuracy"]:
        state.best = dict(val)
        best = _checkpoint_dict(run, state, world, step + 1)
        save_torch_atomic({**best, "optimizer": None}, best_path)


def _save_checkpoint(run: _Run, state: _State, path: pathlib.Path, rank: int, world: int) -> None:
    """Save the checkpoint (rank 0), with every rank's parameter digest to check they agree."""
    digests = [_state_digest(run.model)]
    if world > 1:
        digests = [None] * world
        dist.all_gather_object(digests, _state_digest(run.model))
    if rank == 0:
        data = _checkpoint_dict(run, state, world, state.step)
        save_torch_atomic({**data, "rank_digests": digests}, path)


def _checkpoint_dict(run: _Run, state: _State, world: int, step: int) -> dict:
    """A checkpoint: plain values only, so it loads with ``weights_only=True``."""
    return {
        "format": "vrgrasp-critic",
        "stage": run.stage,
        "kind": run.kind,
        "model_config": config_to_dict(run.model_config),
        "train_config": config_to_dict(run.config),
        "model": _unwrap(run.model).state_dict(),
        "optimizer": run.optimizer.state_dict(),
        "step": step,
        "metrics": state.metrics,
        "history": state.history,
        "best": state.best,
        "elapsed_s": state.elapsed_s,
        "world_size": world,
        "version": __version__,
        "torch": str(torch.__version__),
        "data_digest": run.task.scenes.digest,
        "gripper": run.task.scenes.meta.get("gripper"),
        "camera": run.task.scenes.meta.get("camera"),
        **run.record,
    }


def _unwrap(model: torch.nn.Module) -> torch.nn.Module:
    return model.module if hasattr(model, "module") else model


def _state_digest(model: torch.nn.Module) -> str:
    h = hashlib.sha256()
    for name, tensor in sorted(model.state_dict().items()):
        h.update(name.encode())
        h.update(tensor.detach().cpu().contiguous().numpy().tobytes())
    return h.hexdigest()


def load_checkpoint(path: str | os.PathLike) -> dict:
    """Read a checkpoint written by this module (nothing in the file runs).

    Raises:
        FileNotFoundError: if it does not exist.
        ValueError: naming the file, if it is corrupt or not a VRGrasp critic checkpoint.
    """
    ckpt = read_torch_dict(path, "checkpoint")
    if ckpt.get("format") != "vrgrasp-critic":
        raise ValueError(f"{path} is not a VRGrasp critic checkpoint")
    return ckpt


# -- stage 1 -----------------------------------------------------------------------------------


def _load_scenes(config: ShapeTrainConfig | OutcomeTrainConfig, progress: bool) -> SceneSet:
    """The training split of each data folder, packed once and merged (their union).

    Under torchrun rank 0 writes the caches, then the rest read them.
    """
    rank = int(os.environ.get("RANK", "0"))
    if int(os.environ.get("WORLD_SIZE", "1")) > 1:
        _distributed()
        if rank != 0:
            dist.barrier()
    scenes = pack_datasets(
        data_folders(config),
        "train",
        config.elevations,
        allow_incomplete=config.allow_incomplete,
        progress=progress and rank == 0,
        aim=config.aim,
    )
    if dist.is_initialized() and rank == 0:
        dist.barrier()
    return scenes


def train_shape(config: ShapeTrainConfig, progress: bool = True) -> dict:
    """Run (or resume) stage 1; returns {"checkpoint", "metrics", "elapsed_s"}."""
    scenes = _load_scenes(config, progress)
    task = _ShapeStage(config, scenes, usable_scenes(scenes, config.elevations))
    torch.manual_seed(config.seed)
    model = ShapeNet(config.model)
    optimizer = torch.optim.Adam(model.parameters(), lr=config.lr)
    run = _Run("shape", "shape", config, config.model, model, optimizer, task)
    return _fit(run, progress)


# -- stage 2 -----------------------------------------------------------------------------------


def train_outcome(config: OutcomeTrainConfig, progress: bool = True) -> dict:
    """Run (or resume) stage 2 for an outcome network; returns as `train_shape` (+ the best)."""
    torch.manual_seed(config.seed)
    model = build_outcome(config.model)
    record: dict = {}
    if config.init is not None:
        record["init_source"] = _init_from(model, config)
    elif config.shape_checkpoint is not None:
        record["shape_source"] = _load_shape(model, config.shape_checkpoint, config.model.shape)
    elif config.model.reads_shape:
        raise ValueError(f"the {config.model.kind} network needs --shape (a stage-1 checkpoint)")
    groups = model.parameter_groups(config.lr, config.fine_tune, config.shape_lr_scale)
    optimizer = torch.optim.Adam(groups, lr=config.lr, weight_decay=config.weight_decay)
    dataset = _load_scenes(config, progress)
    usable = usable_scenes(dataset, config.elevations)
    # A clutter scene may hold no grasp (no object in it had a demonstration): nothing to score.
    usable = usable[[len(dataset.grasps_of(int(s))) > 0 for s in usable]]
    pool, val_groups = _split_validation(
        dataset,
        usable,
        {"tableware": config.validation_objects, "diverse": config.diverse_validation_objects},
        config.clutter_validation_every,
    )
    if not len(pool):
        raise ValueError("no training scenes are left after holding out the validation objects")
    weights = _balance_weights(dataset, pool) if config.balance else None
    scenes, extra_pool = _load_extra(config, dataset)
    if config.extra_data:
        record["extra_data"] = {
            "folders": list(config.extra_data),
            "scenes": len(extra_pool),
            "grasps": int(sum(len(scenes.grasps_of(int(s))) for s in extra_pool)),
        }
    task = _OutcomeStage(config, scenes, pool, extra_pool, val_groups, weights)
    run = _Run("outcome", config.model.kind, config, config.model, model, optimizer, task, record)
    return _fit(run, progress)


def _init_from(model: OutcomeNet, config: OutcomeTrainConfig) -> dict:
    """Load `config.init`'s weights into the model; returns where they came from."""
    from critic.api import outcome_config, resolve_weights

    path, data = resolve_weights(config.init)
    if outcome_config(data) != config.model:
        raise ValueError(f"{path} holds a critic of another configuration than --model's")
    model.load_state_dict({k: v.float() for k, v in data["model"].items()})
    return {"path": str(path), "kind": data["kind"], "data_digest": data["data_digest"]}


def _load_shape(model: OutcomeNet, path: str, shape_config: ShapeConfig) -> dict:
    """Load stage 1's shape network into the model; returns where it came from."""
    shape = load_checkpoint(path)
    if shape["stage"] != "shape" or shape["model_config"] != config_to_dict(shape_config):
        raise ValueError(f"{path} is not a shape checkpoint of this configuration")
    model.load_shape(shape["model"])
    return {
        "path": str(path),
        "step": shape["step"],
        "metrics": shape["metrics"],
        "elapsed_s": shape["elapsed_s"],
    }


def _split_validation(
    scenes: SceneSet,
    pool: np.ndarray,
    groups: dict[str, tuple[str, ...]],
    clutter_every: int = 10,
) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """The pool without the validation scenes, and those scenes per group (pool order).

    The groups' objects' scenes are held out; of the clutter scenes (`CLUTTER_OBJECT`'s), one
    in `clutter_every`, as the ``"clutter"`` group.
    """
    scene_object = scenes.scene_object.numpy()[pool]
    is_held = np.zeros(len(pool), bool)
    held_groups = {}
    for group, objects in groups.items():
        held = [i for i, name in enumerate(scenes.objects) if name in objects]
        in_group = np.isin(scene_object, held) & ~is_held
        held_groups[group] = pool[in_group]
        is_held |= in_group
    if CLUTTER_OBJECT in scenes.objects:
        clutter = np.flatnonzero(scene_object == scenes.objects.index(CLUTTER_OBJECT))
        held = clutter[np.arange(len(clutter)) % int(clutter_every) == 0]
        held_groups["clutter"] = pool[held]
        is_held[held] = True
    return pool[~is_held], held_groups


def _balance_weights(scenes: SceneSet, pool: np.ndarray) -> tuple[float, float]:
    """Loss weights of successes and failures that make the training scenes' classes equal."""
    grasps = np.concatenate([scenes.grasps_of(int(s)) for s in pool])
    p = float(scenes.grasp_success[torch.from_numpy(grasps)].mean())
    return 0.5 / max(p, 1e-6), 0.5 / max(1.0 - p, 1e-6)


def _load_extra(config: OutcomeTrainConfig, scenes: SceneSet) -> tuple[SceneSet, np.ndarray]:
    """The dataset's scenes merged with `extra_data`'s, and the usable extra scenes' indices."""
    if not config.extra_data:
        return scenes, np.zeros(0, np.int64)
    merged = merge_scenes(scenes, *(load_scene_folder(folder) for folder in config.extra_data))
    merged.meta.update(gripper=scenes.meta.get("gripper"), camera=scenes.meta.get("camera"))
    extra = [
        s
        for s in range(scenes.n_scenes, merged.n_scenes)
        if len(merged.views_of(s, config.elevations))
    ]
    if not extra:
        raise ValueError(f"extra_data holds no scenes with views at {config.elevations}")
    return merged, np.array(extra, np.int64)
