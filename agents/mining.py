r"""Mine the grasps a planner over-rates, to refine the critic it plans with.

Plan with a critic, label the plan's best poses in the simulator, and keep them as training
scenes for refining that critic.

A planner exploits its scorer's blind spots: it searches for the poses the critic rates
highest, and where the critic is wrong those are the poses it finds. The dataset's grasps are
perturbations of demonstrations, so they rarely sample the odd corners of pose space a CEM
search reaches (a thin plate's rim pinched from the wrong height, a teapot's spout). Mining
closes the loop as Dex-Net and 6-DOF GraspNet refine their evaluators::

    vrgrasp agents mine --critic geometry-aware --scenes 1200 --out data/mined/geometry-aware
    vrgrasp critic train-outcome --model geometry-aware --init geometry-aware --fine-tune \\
        --extra-data data/mined/geometry-aware --out runs/geometry-aware-refined

The critic mined with is always named (`mine`'s ``critic_spec``); the command line's default is
`MINING_CRITIC`, the critic the shipped refined critic was mined from, not
`critic.RECOMMENDED`.

Each mined scene is one VRGrasp-v0 episode on a training object (never a novel one, and
never one of the critic's validation objects) seen from a training elevation; the training
objects are the tableware's (``splits=("train",)``, the default) and, for a critic trained on
the diverse objects too, those (``splits=("train", "diverse-train")``, ``vrgrasp agents mine
--splits train diverse-train``; `grasp_env.objects.TRAINING_SPLITS`, never diverse-test or
the evaluation-only objects). A scene holds its observation at the critic's 64 x 64
(`critic.inputs.prepare_views`) and the ``grasps_per_scene`` best poses of the CEM search (the
robust selection's candidates, the chosen pose among them), each labelled by its own simulated
trial from the settled scene. Scenes are written in parts to a scene folder
(`critic.data.add_scene_part`); a killed run resumes after its last finished part, and every
scene is planned from its own seed, so the result does not depend on where a run was stopped.
"""

from __future__ import annotations

import hashlib
import json
import os
import pathlib
from collections import Counter
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from agents.cem import CEMConfig, CEMPlanner
from agents.evaluation import Episode, episode_set
from grasp_env.objects import DIVERSE_VALIDATION_OBJECTS, TRAINING_SPLITS, VALIDATION_OBJECTS
from grasp_env.validation import positive_int

__all__ = ["MINING_CRITIC", "MiningConfig", "mine", "mine_scene", "summarize_mining"]

MINING_CRITIC = "geometry-aware"
"""The critic ``vrgrasp agents mine`` plans with when none is named: the paper's critic.

Named explicitly rather than following `critic.RECOMMENDED`: the shipped
``"geometry-aware-refined"`` critic was fine-tuned on rounds mined with CEM over this critic
(``make critic-refined``), so the default reproduces those rounds. Mining refines the critic it
plans with; to refine another, mine with it (``--critic generalist --splits train
diverse-train``)."""


@dataclass(frozen=True)
class MiningConfig:
    """What to mine.

    Attributes:
        scenes: Episodes mined. Defaults to 1200.
        grasps_per_scene: Poses labelled per scene: the best of the search (CEM's
            `robust_candidates` when robust selection is on), best first. Defaults to 16.
        part_scenes: Scenes per part file (what a killed run can lose). Defaults to 50.
        elevations_deg: Camera elevations of the mined views, degrees. Defaults to the
            critic's training elevations (15, 45), so the novel elevations stay novel.
        exclude_objects: Training objects not mined. Defaults to the critic's validation
            objects (`grasp_env.objects.VALIDATION_OBJECTS`), which stay held out.
        splits: The object splits mined, each one of `grasp_env.objects.TRAINING_SPLITS`
            (``"train"``: the 80 tableware training objects; ``"diverse-train"``: the 1,224
            diverse ones). Defaults to ``("train",)``.
        exclude_diverse_objects: Diverse-train objects not mined. Defaults to the critic's
            diverse validation objects (`grasp_env.objects.DIVERSE_VALIDATION_OBJECTS`).
        seed: Which episodes (`agents.evaluation.episode_set` seed; the benchmark uses 0).
            Defaults to 1.
        cem: The planner's knobs.
    """

    scenes: int = 1200
    grasps_per_scene: int = 16
    part_scenes: int = 50
    elevations_deg: tuple[float, ...] = (15.0, 45.0)
    exclude_objects: tuple[str, ...] = VALIDATION_OBJECTS
    seed: int = 1
    cem: CEMConfig = field(default_factory=CEMConfig)
    splits: tuple[str, ...] = ("train",)
    exclude_diverse_objects: tuple[str, ...] = DIVERSE_VALIDATION_OBJECTS

    def __post_init__(self) -> None:
        for name in ("scenes", "grasps_per_scene", "part_scenes"):
            positive_int(f"MiningConfig.{name}", getattr(self, name))
        if self.cem.robust_candidates and self.grasps_per_scene > self.cem.robust_candidates:
            raise ValueError(
                f"grasps_per_scene ({self.grasps_per_scene}) exceeds the planner's "
                f"robust_candidates ({self.cem.robust_candidates})"
            )
        bad = [split for split in self.splits if split not in TRAINING_SPLITS]
        if bad or not self.splits or len(set(self.splits)) != len(self.splits):
            raise ValueError(
                f"MiningConfig.splits must be distinct splits of {TRAINING_SPLITS} (only "
                f"training objects are mined), got {self.splits!r}"
            )

    def episodes(self) -> tuple[Episode, ...]:
        """The mined episodes, in order."""
        from grasp_env.objects import list_objects

        excluded = {*self.exclude_objects, *self.exclude_diverse_objects}
        objects = [
            name for split in self.splits for name in list_objects(split) if name not in excluded
        ]
        return episode_set(objects, self.scenes, seed=self.seed, elevations_deg=self.elevations_deg)


def _search_poses(planner: CEMPlanner, observation: dict, k: int) -> np.ndarray:
    """(k, 7) the search's best poses, the chosen one first."""
    result = planner.search(observation)
    if result.robust is not None:
        order = np.argsort(-result.robust.values, kind="stable")
        return result.robust.candidates[order[:k]]
    samples = np.concatenate([it.samples for it in result.history])
    scores = np.concatenate([it.scores for it in result.history])
    return samples[np.argsort(-scores, kind="stable")[:k]]


def mine_scene(env: Any, planner: CEMPlanner, episode: Episode, k: int) -> dict[str, Any]:
    """Plan one episode and label the search's ``k`` best poses in simulation.

    Returns:
        ``observation`` (the episode's), ``object``, ``category``, ``object_pose`` (7,),
        ``poses`` (k, 7) and their ``success`` (k,) bool and ``outcome`` (k,) names.
    """
    obs, info = env.reset(
        seed=episode.seed, options={"object": episode.object, "elevation": episode.elevation_deg}
    )
    planner.reseed(episode.seed)
    poses = _search_poses(planner, obs, k)
    trials = [env.unwrapped.grasp(pose[:3], pose[3:]) for pose in poses]
    position, quaternion = env.unwrapped.object_pose()
    return {
        "observation": obs,
        "object": info["object"],
        "category": info["category"],
        "elevation_deg": float(info["elevation_deg"]),
        "object_pose": np.concatenate([position, quaternion]),
        "poses": poses,
        "success": np.array([t["success"] for t in trials], bool),
        "outcome": [t["outcome"] for t in trials],
    }


def _as_scenes(mined: list[dict[str, Any]], digest: str):
    """A `critic.data.SceneSet` of mined scenes (one view each)."""
    import torch

    from critic.data import SceneSet
    from critic.inputs import prepare_views
    from grasp_env.outcomes import OUTCOMES

    obs = [m["observation"] for m in mined]
    rgb, depth, mask = prepare_views(
        np.stack([o["rgb"] for o in obs]),
        np.stack([o["depth"][..., 0] for o in obs]),
        np.stack([o["mask"][..., 0] for o in obs]),
    )
    objects = sorted({m["object"] for m in mined})
    categories = [next(m["category"] for m in mined if m["object"] == name) for name in objects]
    grasps = np.concatenate([m["poses"] for m in mined])
    scene_of = np.repeat(np.arange(len(mined)), [len(m["poses"]) for m in mined])

    def t(array, dtype):
        return torch.from_numpy(np.ascontiguousarray(np.asarray(array, dtype=dtype)))

    return SceneSet(
        rgb=torch.from_numpy(rgb),
        depth=torch.from_numpy(depth),
        mask=torch.from_numpy(mask),
        view_matrix=t([o["view_matrix"] for o in obs], np.float32),
        projection_matrix=t([o["projection_matrix"] for o in obs], np.float32),
        view_elevation=t([m["elevation_deg"] for m in mined], np.float32),
        view_scene=t(np.arange(len(mined)), np.int64),
        scene_object=t([objects.index(m["object"]) for m in mined], np.int64),
        scene_pose=t([m["object_pose"] for m in mined], np.float64),
        grasp_pose=t(grasps, np.float32),
        grasp_success=t(np.concatenate([m["success"] for m in mined]), np.float32),
        grasp_scene=t(scene_of, np.int64),
        grasp_outcome=t([OUTCOMES.index(o) for m in mined for o in m["outcome"]], np.int64),
        grasp_perturb_m=torch.zeros(len(grasps)),
        grasp_perturb_deg=torch.zeros(len(grasps)),
        objects=objects,
        categories=categories,
        width=int(obs[0]["rgb"].shape[1]),
        height=int(obs[0]["rgb"].shape[0]),
        digest=digest,
    )


def _mine_part(task: tuple) -> tuple[str, Any, dict]:
    """Worker: mine one part's episodes; returns its name, scenes and tallies."""
    critic_spec, config, name, episodes = task
    import gymnasium as gym
    import torch

    import critic
    import grasp_env  # noqa: F401 - registers VRGrasp-v0

    torch.set_num_threads(1)
    planner = CEMPlanner(critic.load(critic_spec), config.cem)
    env = gym.make("VRGrasp-v0")
    try:
        mined = [mine_scene(env, planner, e, config.grasps_per_scene) for e in episodes]
    finally:
        env.close()
    digest = hashlib.sha256(json.dumps([asdict(e) for e in episodes]).encode()).hexdigest()
    tallies = {
        "chosen_success": int(sum(m["success"][0] for m in mined)),
        "candidate_success": int(sum(m["success"].sum() for m in mined)),
        "candidates": int(sum(len(m["success"]) for m in mined)),
        "outcomes": dict(Counter(o for m in mined for o in m["outcome"])),
        "chosen_outcomes": dict(Counter(m["outcome"][0] for m in mined)),
    }
    return name, _as_scenes(mined, digest), tallies


def mine(
    critic_spec: str | os.PathLike,
    out: str | os.PathLike,
    config: MiningConfig | None = None,
    workers: int = 1,
    progress: bool = True,
) -> dict[str, Any]:
    """Mine scenes into a scene folder (resumes after its finished parts).

    Args:
        critic_spec: The critic the planner ranks with: a shipped name or a path
            (`critic.load`); each worker loads its own.
        out: The scene folder.
        config: What to mine; defaults to `MiningConfig()`.
        workers: Processes, each planning and simulating its own parts with 1 torch thread.
        progress: Show a progress bar over parts.

    Returns:
        The folder's summary: parts, scenes, how often the planner's chosen pose succeeded,
        how often any labelled candidate did, their outcomes.
    """
    from tqdm import tqdm

    from critic.data import add_scene_part, scene_folder_parts

    config = MiningConfig() if config is None else config
    positive_int("workers", workers)
    out = pathlib.Path(out)
    episodes = config.episodes()
    meta = {
        "critic": str(critic_spec),
        "config": json_ready(asdict(config)),
        "tallies": {},
    }
    done = scene_folder_parts(out)
    if done:
        recorded = _read_meta(out)
        if recorded.get("critic") != meta["critic"] or not _same_config(
            recorded.get("config", {}), meta["config"]
        ):
            raise ValueError(
                f"{out} was mined with another critic or configuration; resume with the same "
                "command, or choose another --out"
            )
        meta["tallies"] = recorded.get("tallies", {})
    size = config.part_scenes
    tasks = [
        (str(critic_spec), config, f"part-{k:05d}", episodes[start : start + size])
        for k, start in enumerate(range(0, len(episodes), size))
        if f"part-{k:05d}" not in done
    ]
    left = sum(len(task[3]) for task in tasks)
    bar = tqdm(
        total=len(episodes),
        initial=len(episodes) - left,
        desc="mining",
        unit="scene",
        disable=not progress,
    )
    if workers == 1:
        results = map(_mine_part, tasks)
        pool = None
    else:
        import multiprocessing

        pool = multiprocessing.get_context("spawn").Pool(workers)
        results = pool.imap(_mine_part, tasks)
    try:
        for (name, scenes, tallies), task in zip(results, tasks, strict=True):
            meta["tallies"][name] = tallies
            add_scene_part(out, name, scenes, meta)
            bar.update(len(task[3]))
    finally:
        if pool is not None:
            pool.terminate()
        bar.close()
    return summarize_mining(out)


def _same_config(recorded: dict, wanted: dict) -> bool:
    """Whether a folder's recorded mining config is this one.

    A field the record predates counts as matching where this config leaves it at its default
    (folders mined before `splits` existed resume as they were).
    """
    defaults = json_ready(asdict(MiningConfig()))
    wanted = {k: v for k, v in wanted.items() if k in recorded or v != defaults[k]}
    return recorded == wanted


def json_ready(value: Any) -> Any:
    """Tuples to lists, recursively (what a JSON round trip gives)."""
    if isinstance(value, dict):
        return {k: json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_ready(v) for v in value]
    return value


def _read_meta(folder: pathlib.Path) -> dict:
    from critic.data import SCENE_FOLDER_MANIFEST

    return json.loads((folder / SCENE_FOLDER_MANIFEST).read_text()).get("meta", {})


def summarize_mining(folder: str | os.PathLike) -> dict[str, Any]:
    """What a scene folder's mining found: scenes, chosen-pose and candidate success, outcomes."""
    from critic.data import scene_folder_parts

    folder = pathlib.Path(folder)
    parts = scene_folder_parts(folder)
    tallies = _read_meta(folder).get("tallies", {})
    scenes = sum(p["scenes"] for p in parts.values())
    total: Counter = Counter()
    outcomes: Counter = Counter()
    chosen_outcomes: Counter = Counter()
    for name in parts:
        t = tallies.get(name, {})
        total.update(
            {k: t.get(k, 0) for k in ("chosen_success", "candidate_success", "candidates")}
        )
        outcomes.update(t.get("outcomes", {}))
        chosen_outcomes.update(t.get("chosen_outcomes", {}))
    return {
        "folder": str(folder),
        "parts": len(parts),
        "scenes": scenes,
        "chosen_success": total["chosen_success"] / max(scenes, 1),
        "candidate_success": total["candidate_success"] / max(total["candidates"], 1),
        "candidates": total["candidates"],
        "outcomes": dict(outcomes),
        "chosen_outcomes": dict(chosen_outcomes),
    }
