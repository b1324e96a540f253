"""The critic's batch room: what training and evaluation draw from packed scenes (numpy, torch).

A batch is drawn from `critic.data.SceneSet` by index arrays and a `numpy.random.Generator`
(training draws each step's batch from ``default_rng([seed, step, rank])``, so a batch depends
on nothing but those three numbers). Views become network inputs through
`critic.inputs.view_batch`; poses stay world positions and rotation matrices, which each
outcome network turns into its own per-pose inputs (`critic.models.OutcomeNet.score`).

Training under sensor noise: given a `grasp_env.depth_noise.DepthNoise`, the input views'
depth is corrupted as a real RGB-D sensor would corrupt it (`apply_depth_noise`) before the
networks' inputs are built, with draws from the step's generator taken after every other draw
of the batch (a batch without noise is what it was before noise existed). With a share below 1
(``noise_share``), each view is corrupted only if a uniform draw falls below it, so a batch
mixes clean and noisy views, as a critic that must stay exact on clean frames needs; a share
of 1 draws nothing more than before shares existed. The packed views are
64 x 64 (pixel ``(2 i + 1, 2 j + 1)`` of the 128 x 128 render), so pixel-sized effects (edge
holes, lateral jitter, specks) are twice as coarse in the world as at the camera's own
resolution. Stage 1's supervision views stay clean.
"""

from __future__ import annotations

import numpy as np
import torch

from critic.data import SceneSet
from critic.inputs import pose_rotations, view_batch
from critic.projection import subsample
from grasp_env.depth_noise import DepthNoise, apply_depth_noise

__all__ = [
    "draw_outcome_batch",
    "outcome_batch",
    "pick_views",
    "scene_views",
    "shape_batch",
    "usable_scenes",
]


def usable_scenes(scenes: SceneSet, elevations: tuple[float, ...]) -> np.ndarray:
    """(S',) int64 indices of the scenes that have views at the elevations (degrees)."""
    return np.array(
        [s for s in range(scenes.n_scenes) if len(scenes.views_of(s, elevations))], np.int64
    )


def pick_views(
    scenes: SceneSet,
    scene_ids: np.ndarray,
    elevations: tuple[float, ...],
    rng: np.random.Generator,
    k: int,
) -> np.ndarray:
    """(B, k) view indices per scene, drawn without replacement where the scene has enough."""
    out = np.empty((len(scene_ids), k), np.int64)
    for b, s in enumerate(scene_ids):
        views = scenes.views_of(int(s), elevations)
        out[b] = rng.choice(views, size=k, replace=len(views) < k)
    return out


def scene_views(
    scenes: SceneSet,
    view_ids: np.ndarray,
    noise: DepthNoise | None = None,
    rng: np.random.Generator | None = None,
    noise_share: float = 1.0,
) -> dict[str, torch.Tensor]:
    """`critic.inputs.view_batch` of packed views (B,) -> the networks' per-view inputs.

    Args:
        scenes: The packed scenes.
        view_ids: (B,) views.
        noise: Corrupt each view's depth with this sensor model first (`apply_depth_noise`,
            the mask kept: the module doc). None: the views as packed.
        rng: The draws of the noise, view after view; needed with `noise`.
        noise_share: Corrupt each view with this probability, in (0, 1] (the module doc).

    Raises:
        ValueError: For `noise` without `rng`, or a share outside (0, 1].
    """
    ix = torch.from_numpy(np.asarray(view_ids))
    depth = scenes.depth[ix].float()
    if noise is not None:
        if rng is None:
            raise ValueError("scene_views with noise needs the step's rng")
        if not 0.0 < noise_share <= 1.0:
            raise ValueError(f"noise_share must be in (0, 1], got {noise_share!r}")
        projections = scenes.projection_matrix[ix].numpy()
        views = depth.numpy()
        noisy = [
            apply_depth_noise(views[b], projections[b], noise, rng)
            if noise_share == 1.0 or rng.random() < noise_share
            else views[b]
            for b in range(len(views))
        ]
        depth = torch.from_numpy(np.stack(noisy).astype(np.float32))
    return view_batch(
        scenes.rgb[ix],
        depth,
        scenes.mask[ix],
        scenes.view_matrix[ix],
        scenes.projection_matrix[ix],
        scenes.width,
        scenes.height,
    )


def shape_batch(
    scenes: SceneSet,
    pool: np.ndarray,
    rng: np.random.Generator,
    batch_scenes: int,
    supervision_views: int,
    target_stride: int,
    elevations: tuple[float, ...],
    noise: DepthNoise | None = None,
) -> dict:
    """One stage-1 batch: input views and the supervision views of the same scenes.

    Args:
        scenes: The packed scenes.
        pool: Scenes to draw from (`usable_scenes`).
        rng: The step's generator.
        batch_scenes: B, scenes drawn.
        supervision_views: K, views per scene the prediction is projected to.
        target_stride: Supervision pixels: every n-th pixel of the 64 x 64 views.
        elevations: Elevations (degrees) whose views are used.
        noise: Sensor noise on the input views' depth (`scene_views`); None for none.

    Returns:
        {"views": `scene_views` of the B input views, "target_view" and "target_projection"
        (B, K, 16), "target_mask" and "target_depth" (B, K, h, w) at the projection layer's
        pixels}.
    """
    scene_ids = rng.choice(pool, size=batch_scenes, replace=len(pool) < batch_scenes)
    inputs = pick_views(scenes, scene_ids, elevations, rng, 1)[:, 0]
    targets = torch.from_numpy(pick_views(scenes, scene_ids, elevations, rng, supervision_views))
    return {
        "views": scene_views(scenes, inputs, noise, rng),
        "target_view": scenes.view_matrix[targets],
        "target_projection": scenes.projection_matrix[targets],
        "target_mask": subsample(scenes.mask[targets], target_stride).float(),
        "target_depth": subsample(scenes.depth[targets], target_stride).float(),
    }


def outcome_batch(
    scenes: SceneSet,
    view_ids: np.ndarray,
    grasp_ids: np.ndarray,
    noise: DepthNoise | None = None,
    rng: np.random.Generator | None = None,
    noise_share: float = 1.0,
) -> dict:
    """Views, poses and labels for scoring grasps (B scenes x G grasps).

    Args:
        scenes: The packed scenes.
        view_ids: (B,) the view each scene is scored from.
        grasp_ids: (B, G) grasps of those scenes.
        noise: Sensor noise on the views' depth (`scene_views`); None for none.
        rng: The noise's draws; needed with `noise`.
        noise_share: Share of the views corrupted (`scene_views`).

    Returns:
        {"views": `scene_views`, "position" (B, G, 3), "rotation" (B, G, 3, 3) world,
        "success" (B, G) float32}.
    """
    g = torch.from_numpy(grasp_ids)
    pose = scenes.grasp_pose[g]
    rotation = torch.from_numpy(pose_rotations(pose[..., 3:].reshape(-1, 4).numpy()))
    return {
        "views": scene_views(scenes, view_ids, noise, rng, noise_share),
        "position": pose[..., :3],
        "rotation": rotation.reshape(*g.shape, 3, 3),
        "success": scenes.grasp_success[g],
    }


def _draw_scenes(pool: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    return rng.choice(pool, size=n, replace=len(pool) < n)


def draw_outcome_batch(
    scenes: SceneSet,
    rng: np.random.Generator,
    pool: np.ndarray,
    extra_pool: np.ndarray,
    batch_scenes: int,
    grasps_per_scene: int,
    extra_fraction: float,
    elevations: tuple[float, ...],
    noise: DepthNoise | None = None,
    noise_share: float = 1.0,
) -> dict:
    """One stage-2 training batch: scenes, one view each, grasps drawn from each scene.

    Args:
        scenes: The packed scenes (the dataset's, then any extra scene folders').
        rng: The step's generator.
        pool: The dataset's training scenes.
        extra_pool: The extra scenes (mined grasps); empty for none.
        batch_scenes: Scenes per batch.
        grasps_per_scene: Grasps drawn per scene (with replacement only if it has fewer).
        extra_fraction: Share of the scenes drawn from `extra_pool` when it is not empty.
        elevations: Elevations (degrees) whose views are used.
        noise: Sensor noise on the views' depth (`scene_views`), drawn after the scenes, views
            and grasps; None for none.
        noise_share: Share of the views corrupted (`scene_views`).

    Returns:
        `outcome_batch` of the drawn scenes and grasps.
    """
    if len(extra_pool):
        n_extra = max(1, round(batch_scenes * extra_fraction))
        scene_ids = np.concatenate(
            [
                _draw_scenes(pool, batch_scenes - n_extra, rng),
                _draw_scenes(extra_pool, n_extra, rng),
            ]
        )
    else:
        scene_ids = _draw_scenes(pool, batch_scenes, rng)
    views = pick_views(scenes, scene_ids, elevations, rng, 1)[:, 0]
    grasps = np.empty((len(scene_ids), grasps_per_scene), np.int64)
    for b, s in enumerate(scene_ids):
        own = scenes.grasps_of(int(s))
        grasps[b] = rng.choice(own, size=grasps_per_scene, replace=len(own) < grasps_per_scene)
    return outcome_batch(scenes, views, grasps, noise, rng, noise_share)
