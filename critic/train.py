r"""The critic's training room: the paper's two stages, resumable, on one process or under torchrun.

Stage 1 (`train_shape`) learns the shape network from 2D supervision only: for each training
scene one input view, and 4 random views of the same scene whose silhouettes and foreground
depth the projection layer renders from the predicted occupancy; loss
``lambda_M * L2(silhouette) + lambda_D * L1(foreground depth, metres)`` with the paper's
lambda_M = 10 and lambda_D = 0.5, Adam. Stage 2 (`train_outcome`) learns an outcome network
(baseline or geometry-aware) with binary cross-entropy, Adam, the shape network frozen
(default) or fine-tuned.

One process::

    vrgrasp critic train-shape --data data/full --out runs/shape
    vrgrasp critic train-outcome --model geometry-aware --shape runs/shape/checkpoint.pt \\
        --data data/full --out runs/geometry-aware

Several processes (DistributedDataParallel; gloo on CPU, nccl on CUDA), unchanged::

    torchrun --standalone --nproc_per_node 2 -m vrgrasp.cli critic train-shape ...

Every step draws its batch from ``default_rng([seed, step, rank])``, so a run killed and
started again with the same command continues from its last checkpoint and ends where an
unbroken run would (the model, the optimizer and the step are in the checkpoint). A
checkpoint is one dict: stage, model kind, model config, training config, state dicts,
step, metrics, elapsed time, package and torch versions, and the data digest.
"""

from __future__ import annotations

import dataclasses
import json
import os
import pathlib
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import torch
import torch.distributed as dist
import torch.nn.functional as F
from tqdm import tqdm

from critic.data import (
    PIXEL_OFFSET,
    PIXEL_STRIDE,
    SceneSet,
    load_scene_folder,
    merge_scenes,
    pack_scenes,
    read_torch_dict,
)
from critic.inputs import pose_batch, pose_rotations, view_batch
from critic.models import GeometryAwareNet, OutcomeConfig, ShapeConfig, ShapeNet, build_outcome
from critic.projection import project, subsample
from grasp_env.camera import TRAIN_ELEVATIONS_DEG

__all__ = [
    "CHECKPOINT_NAME",
    "OutcomeTrainConfig",
    "ShapeTrainConfig",
    "load_checkpoint",
    "outcome_batch",
    "shape_batch",
    "train_outcome",
    "train_shape",
]

CHECKPOINT_NAME = "checkpoint.pt"
BEST_NAME = "best.pt"
TRAIN_ELEVATIONS = TRAIN_ELEVATIONS_DEG
VALIDATION_OBJECTS: tuple[str, ...] = (
    "bottle_00",
    "bowl_00",
    "cup_01",
    "plate_01",
    "mug_00",
    "sugarbowl_00",
    "teapot_00",
)
"""Training objects held out of stage 2 to choose its checkpoint (the first of each category);
the novel objects are never looked at during training."""


@dataclass(frozen=True)
class ShapeTrainConfig:
    """Stage 1: the shape network from silhouettes and depth.

    Attributes:
        data: The dataset folder.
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
        model: The shape network.
    """

    data: str = "data/full"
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
    model: ShapeConfig = field(default_factory=ShapeConfig)


@dataclass(frozen=True)
class OutcomeTrainConfig:
    """Stage 2: an outcome network from labelled grasps.

    Attributes:
        data: The dataset folder.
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
        validation_objects: Training objects held out to pick the best step (balanced accuracy
            on one view of each of their scenes); () trains on all and keeps the last step.
        val_every: Steps between validations (a multiple of `checkpoint_every` keeps resumed
            runs identical).
        init: Start from this outcome critic instead of from scratch: a shipped name
            (``"geometry-aware"``), a stage-2 checkpoint or an exported weights file of the
            same configuration (the geometry-aware network then needs no `shape_checkpoint`).
        extra_data: Scene folders (`critic.data.add_scene_part`, e.g. grasps a planner chose
            and the simulator labelled: ``vrgrasp agents mine``) trained on beside `data`.
        extra_fraction: Share of each batch's scenes drawn from `extra_data`, in (0, 1).
        model: The outcome network.
    """

    data: str = "data/full"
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
    val_every: int = 500
    init: str | None = None
    extra_data: tuple[str, ...] = ()
    extra_fraction: float = 0.5
    model: OutcomeConfig = field(default_factory=OutcomeConfig)

    def __post_init__(self) -> None:
        if not 0.0 < self.extra_fraction < 1.0:
            raise ValueError(f"extra_fraction must be in (0, 1), got {self.extra_fraction!r}")


# -- batches ---------------------------------------------------------------------------------


def _pick_views(
    scenes: SceneSet, scene_ids: np.ndarray, elevations, rng: np.random.Generator, k: int
) -> np.ndarray:
    """(B, k) view indices per scene, drawn without replacement where the scene has enough."""
    out = np.empty((len(scene_ids), k), np.int64)
    for b, s in enumerate(scene_ids):
        views = scenes.views_of(int(s), elevations)
        out[b] = rng.choice(views, size=k, replace=len(views) < k)
    return out


def _views(scenes: SceneSet, index: np.ndarray) -> dict[str, torch.Tensor]:
    ix = torch.from_numpy(index)
    return view_batch(
        scenes.rgb[ix],
        scenes.depth[ix].float(),
        scenes.mask[ix],
        scenes.view_matrix[ix],
        scenes.projection_matrix[ix],
        scenes.width,
        scenes.height,
    )


def _usable_scenes(scenes: SceneSet, elevations) -> np.ndarray:
    return np.array(
        [s for s in range(scenes.n_scenes) if len(scenes.views_of(s, elevations))], np.int64
    )


def shape_batch(
    scenes: SceneSet, config: ShapeTrainConfig, rng: np.random.Generator, pool: np.ndarray
) -> dict[str, torch.Tensor]:
    """One stage-1 batch: input views and the supervision views of the same scenes.

    Returns:
        `view_batch` of the B input views plus "target_view" and "target_projection" (B, K, 16)
        and "target_mask", "target_depth" (B, K, h, w) at the projection layer's pixels.
    """
    scene_ids = rng.choice(pool, size=config.batch_scenes, replace=len(pool) < config.batch_scenes)
    inputs = _pick_views(scenes, scene_ids, config.elevations, rng, 1)[:, 0]
    targets = _pick_views(scenes, scene_ids, config.elevations, rng, config.supervision_views)
    batch = _views(scenes, inputs)
    t = torch.from_numpy(targets)
    batch["target_view"] = scenes.view_matrix[t]
    batch["target_projection"] = scenes.projection_matrix[t]
    batch["target_mask"] = subsample(scenes.mask[t], config.target_stride).float()
    batch["target_depth"] = subsample(scenes.depth[t], config.target_stride).float()
    return batch


def _target_pixels(target_stride: int) -> tuple[int, int]:
    """Stride and offset in the full image of the supervision pixels."""
    return PIXEL_STRIDE * target_stride, PIXEL_STRIDE * (target_stride // 2) + PIXEL_OFFSET


def shape_loss(
    net: torch.nn.Module, batch: dict, config: ShapeTrainConfig, width: int, height: int
) -> tuple[torch.Tensor, dict[str, float]]:
    """Stage-1 loss of a batch and its metrics (silhouette IoU, depth error in mm)."""
    _, volume = net(batch["image"], batch["camera"], batch["lifted"])
    occupancy = ShapeNet.occupancy(volume)
    stride, offset = _target_pixels(config.target_stride)
    silhouette, depth = project(
        occupancy,
        batch["lower"],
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


def outcome_batch(
    scenes: SceneSet,
    view_ids: np.ndarray,
    grasp_ids: np.ndarray,
) -> dict[str, torch.Tensor]:
    """Views, poses and labels for scoring grasps (B scenes x G grasps).

    Args:
        scenes: The packed scenes.
        view_ids: (B,) the view each scene is scored from.
        grasp_ids: (B, G) grasps of those scenes.

    Returns:
        `view_batch` + `pose_batch` + "success" (B, G) float32.
    """
    batch = _views(scenes, view_ids)
    g = torch.from_numpy(grasp_ids)
    pose = scenes.grasp_pose[g]
    rotation = torch.from_numpy(pose_rotations(pose[..., 3:].reshape(-1, 4).numpy()))
    batch.update(pose_batch(pose[..., :3], rotation.reshape(*g.shape, 3, 3), batch))
    batch["success"] = scenes.grasp_success[g]
    return batch


def _draw_scenes(pool: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    return rng.choice(pool, size=n, replace=len(pool) < n)


def _train_outcome_batch(
    scenes: SceneSet,
    config: OutcomeTrainConfig,
    rng: np.random.Generator,
    pool: np.ndarray,
    extra_pool: np.ndarray | None = None,
) -> dict[str, torch.Tensor]:
    if extra_pool is not None and len(extra_pool):
        n_extra = max(1, round(config.batch_scenes * config.extra_fraction))
        scene_ids = np.concatenate(
            [
                _draw_scenes(pool, config.batch_scenes - n_extra, rng),
                _draw_scenes(extra_pool, n_extra, rng),
            ]
        )
    else:
        scene_ids = _draw_scenes(pool, config.batch_scenes, rng)
    views = _pick_views(scenes, scene_ids, config.elevations, rng, 1)[:, 0]
    grasps = np.empty((len(scene_ids), config.grasps_per_scene), np.int64)
    for b, s in enumerate(scene_ids):
        own = scenes.grasps_of(int(s))
        grasps[b] = rng.choice(
            own, size=config.grasps_per_scene, replace=len(own) < config.grasps_per_scene
        )
    return outcome_batch(scenes, views, grasps)


def outcome_logits(net: torch.nn.Module, batch: dict) -> torch.Tensor:
    """(B, G) success logits of a `outcome_batch`."""
    return net(
        image=batch["image"],
        camera=batch["camera"],
        pose=batch["pose"],
        lifted=batch["lifted"],
        crop=batch["crop"],
    )


# -- the loop --------------------------------------------------------------------------------


def _distributed() -> tuple[int, int]:
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world > 1 and not dist.is_initialized():
        backend = "nccl" if torch.cuda.is_available() else "gloo"
        dist.init_process_group(backend)
    rank = dist.get_rank() if dist.is_initialized() else 0
    if world > 1:
        local = int(os.environ.get("LOCAL_WORLD_SIZE", str(world)))
        torch.set_num_threads(max(1, (os.cpu_count() or 1) // local))
    return rank, world


def _unwrap(model: torch.nn.Module) -> torch.nn.Module:
    return model.module if hasattr(model, "module") else model


def _save_atomic(obj: dict, path: pathlib.Path) -> None:
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    torch.save(obj, tmp)
    os.replace(tmp, path)


def _same_run(recorded: dict, wanted: dict) -> bool:
    """Whether a checkpoint continues into this run: everything but `steps` must match.

    The learning rate is constant and every batch depends only on (seed, step, rank), so a run
    extended from N to M steps ends where an unbroken M-step run would.
    """
    return {k: v for k, v in recorded.items() if k != "steps"} == {
        k: v for k, v in wanted.items() if k != "steps"
    }


def _state_digest(model: torch.nn.Module) -> str:
    import hashlib

    h = hashlib.sha256()
    for name, tensor in sorted(model.state_dict().items()):
        h.update(name.encode())
        h.update(tensor.detach().cpu().contiguous().numpy().tobytes())
    return h.hexdigest()


def load_checkpoint(path: str | os.PathLike) -> dict:
    """Read a checkpoint written by this module.

    Raises:
        FileNotFoundError: if it does not exist.
        ValueError: naming the file, if it is corrupt or not a VRGrasp critic checkpoint.
    """
    ckpt = read_torch_dict(path, "checkpoint")
    if ckpt.get("format") != "vrgrasp-critic":
        raise ValueError(f"{path} is not a VRGrasp critic checkpoint")
    return ckpt


def _config_dict(config) -> dict:
    return json.loads(json.dumps(dataclasses.asdict(config)))


def _run(
    stage: str,
    kind: str,
    config,
    model: torch.nn.Module,
    optimizer: torch.optim.Optimizer,
    scenes: SceneSet,
    step_fn: Callable[[torch.nn.Module, np.random.Generator], tuple[torch.Tensor, dict]],
    model_config,
    progress: bool,
    extra: dict | None = None,
    validate: Callable[[torch.nn.Module], dict] | None = None,
    val_every: int = 0,
) -> dict:
    rank, world = _distributed()
    out = pathlib.Path(config.out)
    ckpt_path = out / CHECKPOINT_NAME
    start, elapsed, history, best = 0, 0.0, [], {}
    if ckpt_path.is_file():
        ckpt = load_checkpoint(ckpt_path)
        if not _same_run(ckpt["train_config"], _config_dict(config)) or ckpt["world_size"] != world:
            raise ValueError(
                f"{ckpt_path} was written by another configuration; resume with the same "
                "command (only --steps may grow), or choose another --out"
            )
        if ckpt["data_digest"] != scenes.digest:
            raise ValueError(
                f"{ckpt_path} was trained on other data (digest {ckpt['data_digest'][:12]}..., "
                f"this data {scenes.digest[:12]}...); choose another --out"
            )
        if ckpt["step"] > config.steps:
            raise ValueError(f"{ckpt_path} is at step {ckpt['step']}, past --steps {config.steps}")
        model.load_state_dict(ckpt["model"])
        optimizer.load_state_dict(ckpt["optimizer"])
        start, elapsed, history = ckpt["step"], ckpt["elapsed_s"], ckpt["history"]
        best = ckpt.get("best", {})
    net: torch.nn.Module = model
    if world > 1:
        net = torch.nn.parallel.DistributedDataParallel(model)
    writer = None
    if rank == 0:
        out.mkdir(parents=True, exist_ok=True)
        from torch.utils.tensorboard import SummaryWriter

        writer = SummaryWriter(str(out / "tb"), purge_step=start)
        if start == 0:
            table = "\n".join(f"|{k}|{v}|" for k, v in _config_dict(config).items())
            writer.add_text("config", "|key|value|\n|-|-|\n" + table)

    def record(
        step: int,
        metrics: dict,
        path: pathlib.Path,
        optimizer_state: bool,
        more: dict | None = None,
    ) -> None:
        import critic

        _save_atomic(
            {
                "format": "vrgrasp-critic",
                "stage": stage,
                "kind": kind,
                "model_config": _config_dict(model_config),
                "train_config": _config_dict(config),
                "model": _unwrap(net).state_dict(),
                "optimizer": optimizer.state_dict() if optimizer_state else None,
                "step": step,
                "metrics": metrics,
                "history": history,
                "best": best,
                "elapsed_s": elapsed,
                "world_size": world,
                "version": critic.__version__,
                "torch": torch.__version__,
                "data_digest": scenes.digest,
                **(extra or {}),
                **(more or {}),
            },
            path,
        )

    def checkpoint(step: int, metrics: dict) -> None:
        digests = [_state_digest(model)]
        if world > 1:  # every rank's parameters, so a reader can check that they agree
            digests = [None] * world
            dist.all_gather_object(digests, _state_digest(model))
        if rank != 0:
            return
        record(step, metrics, ckpt_path, True, {"rank_digests": digests})

    bar = tqdm(
        total=config.steps, initial=start, desc=f"{stage} {kind}", disable=not progress or rank
    )
    running: dict[str, float] = {}
    metrics: dict = history[-1] if history else {}
    for step in range(start, config.steps):
        t0 = time.perf_counter()
        rng = np.random.default_rng([config.seed, step, rank])
        net.train()
        loss, values = step_fn(net, rng)
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        elapsed += time.perf_counter() - t0
        for k, v in values.items():
            running[k] = running.get(k, 0.0) + v
        bar.update(1)
        if (step + 1) % config.log_every == 0 or step + 1 == config.steps:
            n = (step % config.log_every) + 1
            metrics = {k: v / n for k, v in running.items()}
            metrics.update(step=step + 1, elapsed_s=round(elapsed, 1))
            running = {}
            history.append(metrics)
            bar.set_postfix({k: f"{v:.3g}" for k, v in metrics.items() if k != "step"})
            if writer is not None:
                for k, v in metrics.items():
                    if k != "step":
                        writer.add_scalar(f"{stage}/{k}", v, step + 1)
        if (
            validate is not None
            and rank == 0
            and ((step + 1) % val_every == 0 or step + 1 == config.steps)
        ):
            net.eval()
            val = validate(_unwrap(net))
            val["step"] = step + 1
            metrics = {**metrics, **{f"val_{k}": v for k, v in val.items() if k != "step"}}
            history.append({"step": step + 1, **{f"val_{k}": v for k, v in val.items()}})
            if writer is not None:
                for k, v in val.items():
                    if k != "step":
                        writer.add_scalar(f"{stage}/val_{k}", v, step + 1)
            if not best or val["balanced_accuracy"] > best["balanced_accuracy"]:
                best = dict(val)
                record(step + 1, metrics, out / BEST_NAME, False)
        if (step + 1) % config.checkpoint_every == 0 or step + 1 == config.steps:
            checkpoint(step + 1, metrics)
    bar.close()
    if writer is not None:
        writer.close()
    if world > 1:
        dist.barrier()
    result = {"checkpoint": str(ckpt_path), "metrics": metrics, "elapsed_s": elapsed}
    if best:
        result.update(best=str(out / BEST_NAME), best_val=best)
    return result


def _load_scenes(config, progress: bool) -> SceneSet:
    rank = int(os.environ.get("RANK", "0"))
    if int(os.environ.get("WORLD_SIZE", "1")) > 1:
        _distributed()
        if rank != 0:
            dist.barrier()  # rank 0 writes the pack cache first
    scenes = pack_scenes(
        config.data,
        "train",
        config.elevations,
        allow_incomplete=config.allow_incomplete,
        progress=progress and rank == 0,
    )
    if dist.is_initialized() and rank == 0:
        dist.barrier()
    return scenes


def train_shape(config: ShapeTrainConfig, progress: bool = True) -> dict:
    """Run (or resume) stage 1; returns {"checkpoint", "metrics", "elapsed_s"}."""
    scenes = _load_scenes(config, progress)
    pool = _usable_scenes(scenes, config.elevations)
    torch.manual_seed(config.seed)
    model = ShapeNet(config.model)
    optimizer = torch.optim.Adam(model.parameters(), lr=config.lr)

    def step(net, rng):
        batch = shape_batch(scenes, config, rng, pool)
        return shape_loss(net, batch, config, scenes.width, scenes.height)

    return _run("shape", "shape", config, model, optimizer, scenes, step, config.model, progress)


def _balance_weights(scenes: SceneSet, pool: np.ndarray) -> tuple[float, float]:
    """Loss weights of successes and failures that make the training scenes' classes equal."""
    grasps = np.concatenate([scenes.grasps_of(int(s)) for s in pool])
    p = float(scenes.grasp_success[torch.from_numpy(grasps)].mean())
    return 0.5 / max(p, 1e-6), 0.5 / max(1.0 - p, 1e-6)


def outcome_loss(
    net: torch.nn.Module, batch: dict, weights: tuple[float, float] | None
) -> tuple[torch.Tensor, dict[str, float]]:
    """Stage-2 loss (weighted BCE) of a batch and its metrics."""
    logits = outcome_logits(net, batch)
    target = batch["success"]
    w = None
    if weights is not None:
        w = target * weights[0] + (1.0 - target) * weights[1]
    loss = F.binary_cross_entropy_with_logits(logits, target, weight=w)
    with torch.no_grad():
        acc = ((logits > 0).float() == target).float().mean()
    return loss, {"loss": float(loss.detach()), "accuracy": float(acc)}


def _split_validation(
    scenes: SceneSet, pool: np.ndarray, objects: tuple[str, ...]
) -> tuple[np.ndarray, np.ndarray]:
    held = [i for i, name in enumerate(scenes.objects) if name in objects]
    is_held = np.isin(scenes.scene_object.numpy()[pool], held)
    return pool[~is_held], pool[is_held]


def validation_accuracy(
    net: torch.nn.Module, scenes: SceneSet, scene_ids: np.ndarray, elevations
) -> dict[str, float]:
    """Balanced accuracy and loss of an outcome network on one view of each scene."""
    probs, labels = [], []
    with torch.inference_mode():
        for chunk in np.array_split(scene_ids, max(1, len(scene_ids) // 16)):
            for s in chunk:
                view = scenes.views_of(int(s), elevations)[:1]
                grasps = scenes.grasps_of(int(s))[None]
                batch = outcome_batch(scenes, view, grasps)
                probs.append(torch.sigmoid(outcome_logits(net, batch))[0].numpy())
                labels.append(batch["success"][0].numpy())
    p, y = np.concatenate(probs), np.concatenate(labels) > 0.5
    pred = p > 0.5
    tpr = float((pred & y).sum() / max(y.sum(), 1))
    tnr = float((~pred & ~y).sum() / max((~y).sum(), 1))
    return {"balanced_accuracy": 100.0 * (tpr + tnr) / 2, "n": int(len(p))}


def _init_from(model: torch.nn.Module, config: OutcomeTrainConfig) -> dict:
    """Load `config.init`'s weights into the model; returns where they came from."""
    from critic.api import resolve_weights

    path, data = resolve_weights(config.init)
    if data["model_config"] != _config_dict(config.model):
        raise ValueError(f"{path} holds a critic of another configuration than --model's")
    model.load_state_dict({k: v.float() for k, v in data["model"].items()})
    return {"path": str(path), "kind": data["kind"], "data_digest": data["data_digest"]}


def _load_shape(model: GeometryAwareNet, config: OutcomeTrainConfig) -> dict:
    """Load stage 1's shape network into the model; returns where it came from."""
    if config.shape_checkpoint is None:
        raise ValueError("the geometry-aware network needs --shape (a stage-1 checkpoint)")
    shape = load_checkpoint(config.shape_checkpoint)
    if shape["stage"] != "shape" or shape["model_config"] != _config_dict(config.model.shape):
        raise ValueError(
            f"{config.shape_checkpoint} is not a shape checkpoint of this configuration"
        )
    model.shape.load_state_dict(shape["model"])
    return {
        "path": str(config.shape_checkpoint),
        "step": shape["step"],
        "metrics": shape["metrics"],
        "elapsed_s": shape["elapsed_s"],
    }


def _load_extra(config: OutcomeTrainConfig, scenes: SceneSet) -> tuple[SceneSet, np.ndarray]:
    """The dataset's scenes merged with `extra_data`'s, and the usable extra scenes' indices."""
    if not config.extra_data:
        return scenes, np.zeros(0, np.int64)
    merged = merge_scenes(scenes, *(load_scene_folder(folder) for folder in config.extra_data))
    extra = [
        s
        for s in range(scenes.n_scenes, merged.n_scenes)
        if len(merged.views_of(s, config.elevations))
    ]
    if not extra:
        raise ValueError(f"extra_data holds no scenes with views at {config.elevations}")
    return merged, np.array(extra, np.int64)


def train_outcome(config: OutcomeTrainConfig, progress: bool = True) -> dict:
    """Run (or resume) stage 2 for the baseline or the geometry-aware network."""
    torch.manual_seed(config.seed)
    model = build_outcome(config.model)
    extra: dict = {}
    if config.init is not None:
        extra["init_source"] = _init_from(model, config)
    params: list = [{"params": list(model.parameters())}]
    if isinstance(model, GeometryAwareNet):
        if config.init is None:
            extra["shape_source"] = _load_shape(model, config)
        model.shape.requires_grad_(config.fine_tune)
        rest = [p for n, p in model.named_parameters() if not n.startswith("shape.")]
        params = [{"params": rest}]
        if config.fine_tune:
            params.append(
                {"params": list(model.shape.parameters()), "lr": config.lr * config.shape_lr_scale}
            )
    optimizer = torch.optim.Adam(params, lr=config.lr, weight_decay=config.weight_decay)
    dataset = _load_scenes(config, progress)
    pool, val_scenes = _split_validation(
        dataset, _usable_scenes(dataset, config.elevations), config.validation_objects
    )
    if not len(pool):
        raise ValueError("no training scenes are left after holding out validation_objects")
    weights = _balance_weights(dataset, pool) if config.balance else None
    scenes, extra_pool = _load_extra(config, dataset)
    if config.extra_data:
        extra["extra_data"] = {
            "folders": list(config.extra_data),
            "scenes": len(extra_pool),
            "grasps": int(sum(len(scenes.grasps_of(int(s))) for s in extra_pool)),
        }

    def step(net, rng):
        if isinstance(_unwrap(net), GeometryAwareNet) and not config.fine_tune:
            _unwrap(net).shape.eval()
        batch = _train_outcome_batch(scenes, config, rng, pool, extra_pool)
        return outcome_loss(net, batch, weights)

    validate = None
    if len(val_scenes):

        def validate(net):
            return validation_accuracy(net, scenes, val_scenes, config.elevations)

    return _run(
        "outcome",
        config.model.kind,
        config,
        model,
        optimizer,
        scenes,
        step,
        config.model,
        progress,
        extra,
        validate,
        config.val_every,
    )
