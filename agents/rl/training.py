"""RL training room: vec envs, the run's callbacks, `train` and resuming (torch, SB3, the envs).

Writes only inside the run folder `train` is given; see `train` for what lands there.
"""

from __future__ import annotations

import dataclasses
import functools
import io
import os
import pathlib
import shutil
import time
from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.utils import set_random_seed
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv

from agents.rl.config import RLConfig
from agents.rl.models import build_model, load_weights, model_settings, sb3_space
from agents.rl.records import (
    COUNTERS,
    check_recorded_settings,
    jsonable,
    monitor_stem,
    new_record,
    read_record,
    run_checkpoints,
    run_critic,
    trim_monitor_logs,
    versions,
    write_record,
)
from agents.rl.vec_envs import BatchedCriticReward, EnvMonitors
from grasp_env.envs.designs import wrap
from grasp_env.files import write_bytes_atomic

__all__ = [
    "START_METHOD",
    "env_spaces",
    "init_model_path",
    "make_env",
    "make_vec_env",
    "save_model",
    "start_weights",
    "train",
]

START_METHOD = "forkserver"
"""SubprocVecEnv's start method: workers fork from a clean server process, never from a parent
that holds a pybullet client or torch's thread pools (plain ``fork`` risks both). As with
``spawn``, a script that trains with ``vec="subproc"`` needs ``if __name__ == "__main__":``."""


def make_env(config: RLConfig, **env_kwargs: Any) -> gym.Env:
    """One env of ``config``'s reward, design and observation (not Monitor-wrapped).

    ``reward="sim"``: ``gym.make(config.env_id, ...)`` (``VRGrasp-v0``, or a design's id with
    ``observation=config.observation``; the full design's compact observation wraps
    ``VRGrasp-v0`` in `grasp_env.envs.designs.CompactObservation`). ``reward="critic"``:
    ``VRGraspCritic-v0`` with ``config.critic`` (loaded here) and ``mode="critic"``, wrapped in
    the design and observation (`grasp_env.envs.designs.wrap`), so the critic scores the pose
    the design's action means on the full observation.

    Args:
        config: The run's config.
        **env_kwargs: More `VRGraspEnv` arguments (``render_mode``, ``camera``, ...); ``split``
            defaults to ``config.split``.

    Returns:
        The env; close it when done.
    """
    import agents.wrappers  # noqa: F401 - registers VRGraspCritic-v0
    import grasp_env  # noqa: F401 - registers VRGrasp-v0 and the designs

    env_kwargs = {"split": config.split, **env_kwargs}
    if config.reward == "critic":
        env_kwargs.update(critic=config.critic, mode="critic")
        return wrap(gym.make(config.env_id, **env_kwargs), config.design, config.observation)
    if config.design == "full":
        return wrap(gym.make(config.env_id, **env_kwargs), "full", config.observation)
    return gym.make(config.env_id, observation=config.observation, **env_kwargs)


def _build_env(rank: int, config: RLConfig, monitor_dir: str | None, resumed_from: int) -> gym.Env:
    """One env of a vector env (module level, so SubprocVecEnv can pickle it)."""
    torch.set_num_threads(config.torch_threads)
    stem = monitor_stem(rank, resumed_from)
    filename = None if monitor_dir is None else os.path.join(monitor_dir, stem)
    return Monitor(make_env(config), filename=filename)


def _build_deferred_env(config: RLConfig) -> gym.Env:
    """One env of a batched critic reward's vector env: no critic, no physics, no Monitor.

    VRGrasp-v0 in `agents.wrappers.DeferredCriticReward`, wrapped in the design and the
    observation as `make_env` wraps ``VRGraspCritic-v0``; `BatchedCriticReward` scores it.
    """
    import grasp_env  # noqa: F401 - registers VRGrasp-v0
    from agents.wrappers import DeferredCriticReward

    torch.set_num_threads(config.torch_threads)
    env = DeferredCriticReward(gym.make("VRGrasp-v0", split=config.split))
    return wrap(env, config.design, config.observation)


def make_vec_env(
    config: RLConfig,
    monitor_dir: str | os.PathLike | None = None,
    batch_critic: bool = True,
    resumed_from: int = 0,
) -> VecEnv:
    """``config.n_envs`` envs (`make_env`) in a `SubprocVecEnv` or a `DummyVecEnv`, monitored.

    Env ``k`` resets first with ``config.seed + k``; every env's episodes are logged as SB3's
    `Monitor` logs them. For ``reward="critic"`` with ``batch_critic`` (the default) the envs
    run no critic and no physics (`agents.wrappers.DeferredCriticReward` in the design and
    observation) and this process loads ``config.critic`` once and scores all envs' episodes
    with one batched critic call per step (`agents.rl.vec_envs.BatchedCriticReward`): the
    rewards equal ``VRGraspCritic-v0``'s within 1e-5, at a fraction of the cost
    (docs/benchmarks/rl_throughput.json). With ``batch_critic=False`` each env (each process
    with ``vec="subproc"``) is ``VRGraspCritic-v0`` and loads the critic itself. Torch runs on
    ``config.torch_threads`` threads in the env processes.

    Args:
        config: The run's config.
        monitor_dir: Folder for the Monitor CSVs (``{rank}.monitor.csv``: reward, length,
            time of every episode); None writes none.
        batch_critic: For ``reward="critic"``: score in this process, batched over the envs.
            Ignored for ``reward="sim"``. Defaults to True.
        resumed_from: For a run resumed from a checkpoint at this many timesteps: its Monitor
            CSVs are ``{rank}.from{resumed_from}.monitor.csv``
            (`agents.rl.records.monitor_stem`). Defaults to 0, a new run.

    Returns:
        The vector env; close it when done.
    """
    if monitor_dir is not None:
        os.makedirs(monitor_dir, exist_ok=True)
    folder = None if monitor_dir is None else os.fspath(monitor_dir)
    batched = config.reward == "critic" and batch_critic
    if batched:
        fns = [functools.partial(_build_deferred_env, config)] * config.n_envs
    else:
        fns = [
            functools.partial(_build_env, k, config, folder, resumed_from)
            for k in range(config.n_envs)
        ]
    venv: VecEnv = (
        SubprocVecEnv(fns, start_method=START_METHOD)
        if config.vec == "subproc"
        else DummyVecEnv(fns)
    )
    if batched:
        import critic  # torch is imported already; the critic package only here

        try:
            scorer = critic.load(config.critic)
            venv = EnvMonitors(
                BatchedCriticReward(venv, scorer), folder, config.env_id, resumed_from
            )
        except BaseException:
            venv.close()
            raise
    venv.seed(config.seed)
    return venv


def env_spaces(config: RLConfig) -> tuple[spaces.Dict, spaces.Space]:
    """The (observation, action) spaces a policy of ``config`` trains on, as SB3 sees them.

    Read from one env of ``config``'s design and observation on the simulated reward (the
    critic's reward keeps the spaces), observation as `agents.rl.models.sb3_space` turns it;
    for model files without a recorded run.
    """
    env = make_env(dataclasses.replace(config, reward="sim"))
    try:
        return sb3_space(env.observation_space), env.action_space
    finally:
        env.close()


def save_model(model: BaseAlgorithm, path: pathlib.Path) -> None:
    """SB3's ``model.save`` into ``path`` atomically (a killed run leaves no half file)."""
    buffer = io.BytesIO()
    model.save(buffer)
    write_bytes_atomic(path, buffer.getvalue())


class _RunStats(BaseCallback):
    """Counts Monitor's finished episodes, logs the config table, shows a tqdm bar."""

    def __init__(self, config: RLConfig, settings: Mapping[str, Any], progress: bool) -> None:
        super().__init__()
        self.config = config
        self.settings = settings
        self.progress = progress
        self.episodes = 0
        self.reward_sum = 0.0
        self._bar: Any = None

    def _on_training_start(self) -> None:
        fields = {k: v for k, v in self.config.to_dict().items() if k != "algo_kwargs"}
        fields.update({f"{self.config.algo}.{k}": v for k, v in self.settings.items()})
        rows = "\n".join(f"|{k}|{v}|" for k, v in fields.items())
        self.logger.record(
            "config", f"|field|value|\n|-|-|\n{rows}", exclude=("stdout", "log", "json", "csv")
        )
        self.logger.dump(self.num_timesteps)
        if self.progress:
            from tqdm import tqdm

            total = self.locals["total_timesteps"] - self.model.num_timesteps
            label = f"{self.config.algo}-{self.config.reward}"
            self._bar = tqdm(total=total, unit="ep", desc=label, dynamic_ncols=True)

    def _on_step(self) -> bool:
        for info in self.locals["infos"]:
            episode = info.get("episode")
            if episode is not None:
                self.episodes += 1
                self.reward_sum += float(episode["r"])
        if self._bar is not None:
            self._bar.update(self.training_env.num_envs)
            recent = [float(e["r"]) for e in self.model.ep_info_buffer]
            if recent:
                self._bar.set_postfix(reward=f"{np.mean(recent):.3f}", refresh=False)
        return True

    def _on_training_end(self) -> None:
        if self._bar is not None:
            self._bar.close()


class _Checkpoints(BaseCallback):
    """Saves ``model_{steps}_steps.zip`` every ``every`` env steps, after the updates.

    SB3's `CheckpointCallback` saves from ``_on_step``, before the update that follows the
    rollout (its PPO checkpoint at step N lacks the update on steps up to N). This one saves when
    the next rollout starts, so a checkpoint holds every update its step count implies.
    """

    def __init__(self, folder: pathlib.Path, every: int) -> None:
        super().__init__()
        self.folder = folder
        self.every = every
        self._next = every

    def _on_training_start(self) -> None:
        self.folder.mkdir(parents=True, exist_ok=True)
        self._next = (self.num_timesteps // self.every + 1) * self.every

    def _on_rollout_start(self) -> None:
        if self.num_timesteps >= self._next:
            save_model(self.model, self.folder / f"model_{self.num_timesteps}_steps.zip")
            self._next = (self.num_timesteps // self.every + 1) * self.every

    def _on_step(self) -> bool:
        return True


def init_model_path(init: str) -> pathlib.Path:
    """The model file `RLConfig.init` names: a shipped policy's, a run folder's or a zip.

    Raises:
        FileNotFoundError: If there is no such policy or file.
    """
    from agents.rl.shipped import SHIPPED, shipped_path

    path = pathlib.Path(init)
    if init in SHIPPED and not path.exists():
        path = shipped_path(init)
    if path.is_dir():
        path = path / "model.zip"
    if not path.is_file():
        raise FileNotFoundError(
            f"RLConfig.init {init!r} is neither a shipped policy ({', '.join(SHIPPED)}) nor a "
            "run folder or model file"
        )
    return path


def start_weights(model: BaseAlgorithm, init: str) -> None:
    """Fill a new run's ``model`` with the weights of the policy ``init`` names; counters at 0.

    The weights are read as `load_weights` reads them (tensors only); the optimizer keeps a
    fresh state when the file has none (a shipped policy's).

    Raises:
        FileNotFoundError: If ``init`` names no model (`init_model_path`).
        ValueError: If its weights do not fit ``model``.
    """
    load_weights(model, init_model_path(init))
    for name in COUNTERS:
        setattr(model, name, 0)


def _config_changes(saved: RLConfig, config: RLConfig) -> list[str]:
    """The fields (``algo_kwargs.<key>`` for settings) in which a resumed run would differ."""
    fields = [
        f.name for f in dataclasses.fields(RLConfig) if f.name not in ("steps", "algo_kwargs")
    ]
    changed = [k for k in fields if getattr(saved, k) != getattr(config, k)]
    if not changed:
        then, now = jsonable(saved.settings()), jsonable(config.settings())
        changed = [
            f"algo_kwargs.{k}" for k in sorted(set(then) | set(now)) if then.get(k) != now.get(k)
        ]
    return changed


def _resume_point(
    config: RLConfig, out: pathlib.Path, resume: bool
) -> tuple[int, pathlib.Path | None]:
    """Timesteps already done and the model file to continue from (0, None for a new run)."""
    config_path, model_path = out / "config.json", out / "model.zip"
    candidates = run_checkpoints(out)
    if not (config_path.exists() or model_path.exists() or candidates):
        return 0, None
    if not resume:
        raise FileExistsError(
            f"{out} already holds an RL run; resume it (resume=True, --resume) or pick another "
            "output folder"
        )
    previous = read_record(config_path)
    changed = _config_changes(RLConfig.from_dict(previous["config"]), config)
    if changed:
        raise ValueError(f"cannot resume {out}: the config differs in {changed} (only steps may)")
    check_recorded_settings(previous, config, model_settings(config), str(config_path))
    if previous.get("status") == "complete" and model_path.exists():
        candidates.append((int(previous["timesteps"]), model_path))
    # The newest; on a tie the final model.zip (appended last) wins over its checkpoint.
    return max(candidates, default=(0, None), key=lambda c: (c[0], c[1] == model_path))


def train(
    config: RLConfig, out_dir: str | os.PathLike, progress: bool = True, resume: bool = False
) -> pathlib.Path:
    """Train ``config``'s algorithm on its env and save the model beside its config and figures.

    Writes into ``out_dir``: ``tb/`` (TensorBoard: SB3's losses and episode rewards, the config
    and settings as a table), ``monitor/`` (every episode's reward),
    ``checkpoints/model_{steps}_steps.zip`` every ``config.checkpoint_every`` steps (a killed
    run keeps them), ``model.zip`` and ``config.json``: ``config`` (`RLConfig.to_dict`),
    ``algorithm`` (``name``, ``class`` and the full effective ``kwargs`` the class was built
    with), ``spaces`` (the policy's observation and action spaces), ``status`` (``"running"``
    until the run completes; then also ``algo``, versions, ``timesteps`` (in all),
    ``resumed_from``, and for this call ``wall_s`` (of SB3's ``learn``: collection and
    updates, not the env processes' start), ``episodes``, ``episodes_per_s`` (env steps per
    second including learning), ``mean_reward``, and ``mean_reward_last_100``, Monitor's mean
    over the last (up to) 100 episodes of this call).

    Args:
        config: The run.
        out_dir: Output folder.
        progress: Show a tqdm progress bar.
        resume: Continue the run in ``out_dir`` from its newest checkpoint (its config must
            equal ``config`` except ``steps``, which may grow). The model is rebuilt from the
            config and its weights, optimizer states and step counts are read from the
            checkpoint (no unpickling); resumed runs do not repeat an uninterrupted run bit for
            bit, and SAC restarts with an empty replay buffer. The Monitor logs are cut back to
            the checkpoint and the resumed episodes go to files of their own
            (`agents.rl.records.trim_monitor_logs`, `agents.rl.records.episode_clock`). A
            finished run that goes on to more ``steps`` keeps its final model as the checkpoint
            ``model_{timesteps}_steps.zip``.

    Returns:
        The path of ``model.zip``.

    Raises:
        FileExistsError: If ``out_dir`` holds a run and ``resume`` is false.
        ValueError: If the run to resume has another config or settings, or a run reading a
            critic's encoder (``features="critic-encoder"``) names a critic that is neither
            shipped nor a checkpoint inside ``out_dir`` (relative to it;
            `agents.rl.records.run_critic`), so that `load_policy` can read it back.
    """
    out = pathlib.Path(out_dir)
    built = run_critic(config, out)  # the encoder's critic: shipped, or a file in the run folder
    done, start_from = _resume_point(config, out, resume)
    model_path, config_path = out / "model.zip", out / "config.json"
    if start_from == model_path and done >= config.steps:
        return model_path
    out.mkdir(parents=True, exist_ok=True)
    if start_from == model_path:  # a finished run goes on: its final model stays a checkpoint
        kept = out / "checkpoints" / f"model_{done}_steps.zip"
        if not kept.exists():
            kept.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(model_path, kept)
    threads = torch.get_num_threads()
    torch.set_num_threads(config.torch_threads)
    set_random_seed(config.seed)
    if start_from is not None:
        trim_monitor_logs(out / "monitor", config.n_envs, done)
    venv = make_vec_env(config, monitor_dir=out / "monitor", resumed_from=done)
    try:
        model = build_model(built, env=venv, tensorboard_log=str(out / "tb"))
        if start_from is not None:
            load_weights(model, start_from)
            venv.seed(config.seed + done)  # fresh episodes, not a replay of the first ones
        elif config.init is not None:
            start_weights(model, config.init)
        settings = jsonable(model_settings(config))
        record = new_record(config, settings, model.observation_space, model.action_space)
        write_record(config_path, record)
        stats = _RunStats(config, settings, progress)
        saver = _Checkpoints(out / "checkpoints", config.checkpoint_every)
        start = time.perf_counter()
        model.learn(
            total_timesteps=max(config.steps - model.num_timesteps, 0),
            callback=[stats, saver],
            tb_log_name=config.algo,
            reset_num_timesteps=start_from is None,
        )
        wall = time.perf_counter() - start
        save_model(model, model_path)
        steps_now = int(model.num_timesteps) - done
        recent = [float(e["r"]) for e in model.ep_info_buffer]
        record.update(
            status="complete",
            algo=config.algo,
            versions=versions(),
            wall_s=round(wall, 3),
            timesteps=int(model.num_timesteps),
            resumed_from=done,
            episodes=stats.episodes,
            episodes_per_s=round(steps_now / wall, 3) if wall > 0 else None,
            mean_reward=stats.reward_sum / stats.episodes if stats.episodes else None,
            mean_reward_last_100=float(np.mean(recent)) if recent else None,
        )
        write_record(config_path, record)
    finally:
        venv.close()
        torch.set_num_threads(threads)
    return model_path
