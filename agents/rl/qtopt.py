r"""A QT-Opt-style one-step agent: a learned grasp Q-function, acted on by CEM (torch, SB3).

QT-Opt (Kalashnikov et al. 2018) learns ``Q(s, a)``, the probability that grasp ``a`` succeeds
on image ``s``, from its own and scripted grasps, and acts by the cross-entropy method over
``a``. With one-step episodes (``gamma = 0``) the Bellman target is the reward itself, so
learning ``Q`` is supervised binary classification on the replay buffer; the agent still
collects its own data on SB3's off-policy loop (`QTOpt` is an SB3 `OffPolicyAlgorithm`, so
``train``, checkpoints, resuming and `load_policy` treat it as SAC).

It acts in an object-centric design (``"top-down"`` or ``"object-centric"``,
`grasp_env.envs.designs`, or the clutter rounds of ``"clutter-object-centric"``,
`grasp_env.envs.clutter_designs`, which act as ``"object-centric"``) on the ``"heightmap"``
observation: a top-down height map in the object frame and the action's scale in metres. The
network (`GraspQNetwork`) reads the map with a small CNN once per observation
(`GraspQNetwork.encode`), and scores each candidate action (`GraspQNetwork.score`) from the
features *at the gripper*: the action is decoded to its pose in the object frame
(`gripper_points`, the design's own formulas, tested against `grasp_env.envs.designs`), 15
points on the fingers, between them and on the palm are looked up in the feature map, and each
point's height over the surface under it is read from the map. So where an action puts the
fingers is a place in the image, as in action-image representations (Khansari et al. 2020),
and a CEM step costs a gather and an MLP, not a CNN pass per candidate.

Exploration: uniform random actions for ``learning_starts`` steps (SB3's warm-up), then CEM
with probability ``1 - exploration`` and a uniform random action otherwise.

In a clutter round each attempt is still learned as its own decision (``gamma = 0``: the target
is the attempt's reward, not what the round holds after it), so the replay buffer keeps the
round's attempts without their next observations (`OneStepReplayBuffer` with
``terminal_only=False``, which `QTOpt` asks for).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, NamedTuple

import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import Schedule
from torch import nn
from torch.nn import functional as F

from agents.rl.buffers import OneStepReplayBuffer
from agents.rl.features import HEIGHT_SCALE_M
from grasp_env.envs.heightmap import HEIGHTMAP_WINDOW_M

__all__ = [
    "ACTION_SIZES",
    "CEMSearch",
    "GraspQNetwork",
    "QTOpt",
    "QTOptPolicy",
    "cem_actions",
    "gripper_points",
    "local_pose",
]

ACTION_SIZES: Mapping[str, int] = {"top-down": 4, "object-centric": 6}
"""The designs the agent acts in and their action sizes."""
FEATURE_CHANNELS = 32
"""Channels of the feature map the gripper points read (at 2 cm cells)."""


def _rotation_z(angle: torch.Tensor) -> torch.Tensor:
    c, s = torch.cos(angle), torch.sin(angle)
    zero, one = torch.zeros_like(angle), torch.ones_like(angle)
    return torch.stack([c, -s, zero, s, c, zero, zero, zero, one], -1).reshape(*angle.shape, 3, 3)


def _rotation_y(angle: torch.Tensor) -> torch.Tensor:
    c, s = torch.cos(angle), torch.sin(angle)
    zero, one = torch.zeros_like(angle), torch.ones_like(angle)
    return torch.stack([c, zero, s, zero, one, zero, -s, zero, c], -1).reshape(*angle.shape, 3, 3)


def local_pose(design: str, action: torch.Tensor, scale: torch.Tensor) -> tuple[torch.Tensor, ...]:
    """Gripper pose of design actions in the object frame, as the design's wrapper decodes them.

    Args:
        design: ``"top-down"`` or ``"object-centric"``.
        action: (..., 4) or (..., 6) actions in [-1, 1].
        scale: (..., 5) the observation's ``scale``: reach, lowest and highest height, max
            opening, finger length (metres), broadcastable to ``action``'s batch shape.

    Returns:
        position (..., 3): x, y offsets from the visible centroid and height above the table,
        metres; rotation (..., 3, 3): the gripper axes (columns x, closing y, approach z).
    """
    reach, low, high = scale[..., 0], scale[..., 1], scale[..., 2]
    x, y = action[..., 0] * reach, action[..., 1] * reach
    z = low + 0.5 * (action[..., 2] + 1.0) * (high - low)
    position = torch.stack([x, y, z], -1)
    if design == "top-down":
        yaw = 0.5 * math.pi * action[..., 3]
        c, s = torch.cos(yaw), torch.sin(yaw)
        zero = torch.zeros_like(yaw)
        # columns: closing x approach, closing (cos, sin, 0), approach (0, 0, -1)
        rotation = torch.stack([-s, c, zero, c, s, zero, zero, zero, zero - 1.0], -1)
        return position, rotation.reshape(*yaw.shape, 3, 3).transpose(-1, -2)
    if design == "object-centric":
        azimuth = math.pi * action[..., 3]
        polar = 0.25 * math.pi * (action[..., 4] + 1.0)
        roll = 0.5 * math.pi * action[..., 5]
        rotation = _rotation_z(azimuth) @ _rotation_y(math.pi - polar) @ _rotation_z(roll)
        return position, rotation
    raise ValueError(f"design must be one of {tuple(ACTION_SIZES)}, got {design!r}")


def _gripper_offsets(opening: torch.Tensor, finger: torch.Tensor) -> torch.Tensor:
    """(..., 15, 3) points in the gripper frame: the pads, between them, the palm (metres)."""
    half, tip = 0.5 * opening, 0.5 * finger
    zero = torch.zeros_like(half)
    rows = []
    for side in (-1.0, 1.0):  # the two pads, from the palm face to the tip
        rows += [torch.stack([zero, side * half, depth], -1) for depth in (-tip, zero, tip)]
    for frac in (-0.5, 0.0, 0.5):  # between the pads, where the object should be
        rows += [torch.stack([zero, frac * half, depth], -1) for depth in (zero, tip)]
    for frac in (-1.0, 0.0, 1.0):  # the palm behind the fingers
        rows.append(torch.stack([zero, frac * half, -tip - 0.01], -1))
    return torch.stack(rows, -2)


def gripper_points(design: str, action: torch.Tensor, scale: torch.Tensor) -> torch.Tensor:
    """(..., 15, 3) gripper points of actions: object-frame x, y and height above the table.

    Args:
        design: ``"top-down"`` or ``"object-centric"``.
        action: (..., A) actions in [-1, 1].
        scale: (..., 5) the observation's ``scale`` (`local_pose`).

    Returns:
        The points of `_gripper_offsets` placed at the action's pose, metres.
    """
    position, rotation = local_pose(design, action, scale)
    offsets = _gripper_offsets(scale[..., 3], scale[..., 4])
    return position.unsqueeze(-2) + offsets @ rotation.transpose(-1, -2)


class Encoding(NamedTuple):
    """`GraspQNetwork.encode`'s output for B observations."""

    features: torch.Tensor  # (B, C, 16, 16) the feature map
    heightmap: torch.Tensor  # (B, 3, 64, 64) heights (metres), object, seen
    context: torch.Tensor  # (B, K) pooled features, scale and camera
    scale: torch.Tensor  # (B, 5) metres


class GraspQNetwork(nn.Module):
    """Success logit of design actions on height-map observations.

    Args:
        design: The action design (`ACTION_SIZES`).
        hidden: Width of the scoring MLP. Defaults to 256.
    """

    def __init__(self, design: str, hidden: int = 256) -> None:
        super().__init__()
        if design not in ACTION_SIZES:
            raise ValueError(f"design must be one of {tuple(ACTION_SIZES)}, got {design!r}")
        self.design = design
        c = FEATURE_CHANNELS
        # 4 x 4 patches, then two 3 x 3 convolutions: 16 x 16 cells of 2 cm that see 10 cm
        # around them. The 5 mm map itself is read at every gripper point (its clearance).
        # A 1 cm map (stride 2) was tried first: several times slower per gradient step.
        self.trunk = nn.Sequential(
            nn.Conv2d(3, 16, 4, stride=4),
            nn.ReLU(),
            nn.Conv2d(16, c, 3, padding=1),
            nn.ReLU(),
            nn.Conv2d(c, c, 3, padding=1),
            nn.ReLU(),
        )
        n_points = 15
        context = c + 5 + 6
        per_point = c + 2  # features, clearance over the surface, seen
        self.head = nn.Sequential(
            nn.Linear(n_points * per_point + context + 2 * ACTION_SIZES[design], hidden),
            nn.ReLU(),
            nn.Linear(hidden, hidden),
            nn.ReLU(),
            nn.Linear(hidden, 1),
        )

    def encode(self, observations: Mapping[str, torch.Tensor]) -> Encoding:
        """The per-observation part: the CNN over the map, once per image."""
        heightmap = observations["heightmap"].float()
        if heightmap.shape[-1] == 3:  # channel-last as the env gives it
            heightmap = heightmap.permute(0, 3, 1, 2)
        image = torch.cat([heightmap[:, :1] / HEIGHT_SCALE_M, heightmap[:, 1:]], 1)
        features = self.trunk(image)
        scale = observations["scale"].float()
        camera = observations["camera"].float()
        pooled = features.mean(dim=(2, 3))
        context = torch.cat([pooled, scale / HEIGHT_SCALE_M, camera], 1)
        return Encoding(features, heightmap, context, scale)

    def score(self, encoding: Encoding, actions: torch.Tensor) -> torch.Tensor:
        """(B, N) success logits of (B, N, A) actions."""
        b, n = actions.shape[:2]
        points = gripper_points(self.design, actions, encoding.scale[:, None, :])  # (B,N,P,3)
        # grid_sample's (x, y) are (column, row) in [-1, 1]: column is object-frame y.
        grid = torch.stack([points[..., 1], points[..., 0]], -1) / (0.5 * HEIGHTMAP_WINDOW_M)
        grid = grid.reshape(b, n * points.shape[2], 1, 2)
        feats = F.grid_sample(encoding.features, grid, align_corners=False)  # (B, C, N*P, 1)
        maps = F.grid_sample(encoding.heightmap, grid, mode="nearest", align_corners=False)
        feats = feats.squeeze(-1).reshape(b, -1, n, points.shape[2]).permute(0, 2, 3, 1)
        maps = maps.squeeze(-1).reshape(b, 3, n, points.shape[2]).permute(0, 2, 3, 1)
        clearance = (points[..., 2] - maps[..., 0]) / HEIGHT_SCALE_M
        per_point = torch.cat([feats, clearance[..., None], maps[..., 2:3]], -1)
        angles = torch.cat([torch.sin(math.pi * actions), torch.cos(math.pi * actions)], -1)
        context = encoding.context[:, None, :].expand(b, n, -1)
        inputs = torch.cat([per_point.flatten(2), context, angles], -1)
        return self.head(inputs).squeeze(-1)

    def forward(
        self, observations: Mapping[str, torch.Tensor], actions: torch.Tensor
    ) -> torch.Tensor:
        """(B,) success logits of one (B, A) action per observation."""
        return self.score(self.encode(observations), actions[:, None, :])[:, 0]


class CEMSearch(NamedTuple):
    """The cross-entropy method's budget over a network's actions."""

    samples: int = 64
    iterations: int = 3
    elites: int = 6
    min_std: float = 0.05


def cem_actions(
    network: GraspQNetwork,
    encoding: Encoding,
    action_size: int,
    search: CEMSearch,
    generator: torch.Generator | None = None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """The best action CEM finds for each observation, and its logit.

    Returns:
        actions (B, A) in [-1, 1] and their logits (B,).
    """
    b = encoding.context.shape[0]
    candidates = torch.rand(b, search.samples, action_size, generator=generator) * 2.0 - 1.0
    best, best_logit = candidates[:, 0], torch.full((b,), -math.inf)
    for step in range(search.iterations):
        logits = network.score(encoding, candidates)
        top = logits.argmax(1)
        better = logits[torch.arange(b), top] > best_logit
        best = torch.where(better[:, None], candidates[torch.arange(b), top], best)
        best_logit = torch.maximum(best_logit, logits[torch.arange(b), top])
        if step == search.iterations - 1:
            break
        elite_idx = logits.topk(search.elites, dim=1).indices
        elites = torch.gather(candidates, 1, elite_idx[..., None].expand(-1, -1, action_size))
        mean, std = elites.mean(1), elites.std(1).clamp_min(search.min_std)
        noise = torch.randn(b, search.samples, action_size, generator=generator)
        candidates = (mean[:, None] + std[:, None] * noise).clamp(-1.0, 1.0)
        candidates[:, : search.elites] = elites  # keep the elites in the next round
    return best, best_logit


class QTOptPolicy(BasePolicy):
    """SB3 policy of `QTOpt`: the Q-network and CEM over it.

    Args:
        observation_space: The heightmap observation's Dict space.
        action_space: The design's ``Box(-1, 1, (A,))``.
        lr_schedule: SB3's learning-rate schedule (Adam).
        design: The action design, read from the action size when None. Defaults to None.
        hidden: The scoring MLP's width. Defaults to 256.
        cem_samples, cem_iterations, cem_elites: CEM's budget (`CEMSearch`). Defaults to 64,
            3, 6.
        exploration: While training, the chance of a uniform random action instead of CEM's.
            Defaults to 0.1.
    """

    def __init__(
        self,
        observation_space: spaces.Dict,
        action_space: spaces.Box,
        lr_schedule: Schedule,
        design: str | None = None,
        hidden: int = 256,
        cem_samples: int = 64,
        cem_iterations: int = 3,
        cem_elites: int = 6,
        exploration: float = 0.1,
    ) -> None:
        super().__init__(observation_space, action_space, normalize_images=False)
        keys = ("heightmap", "scale", "camera")
        if not isinstance(observation_space, spaces.Dict) or any(
            k not in observation_space.spaces for k in keys
        ):
            raise ValueError(
                f"qtopt reads the heightmap observation (keys {keys}), got {observation_space}"
            )
        size = int(np.prod(action_space.shape))
        by_size = {v: k for k, v in ACTION_SIZES.items()}
        design = design if design is not None else by_size.get(size)
        if design not in ACTION_SIZES or ACTION_SIZES[design] != size:
            raise ValueError(
                f"qtopt acts in {dict(ACTION_SIZES)} (design: action size), got design "
                f"{design!r} with action size {size}"
            )
        if not 0.0 <= exploration <= 1.0:
            raise ValueError(f"exploration must be in [0, 1], got {exploration!r}")
        if not 1 <= cem_elites <= cem_samples:
            raise ValueError(
                f"need 1 <= cem_elites <= cem_samples, got {cem_elites}, {cem_samples}"
            )
        self.design = design
        self.search = CEMSearch(int(cem_samples), int(cem_iterations), int(cem_elites))
        self.exploration = float(exploration)
        self.q_net = GraspQNetwork(design, hidden)
        self.optimizer = self.optimizer_class(
            self.parameters(), lr=lr_schedule(1), **self.optimizer_kwargs
        )

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(
            design=self.design,
            hidden=self.q_net.head[0].out_features,
            cem_samples=self.search.samples,
            cem_iterations=self.search.iterations,
            cem_elites=self.search.elites,
            exploration=self.exploration,
        )
        return data

    def forward(self, obs: Mapping[str, torch.Tensor], deterministic: bool = False) -> torch.Tensor:
        """Actions for a batch of observations (`_predict`)."""
        return self._predict(obs, deterministic)

    def _predict(self, observation: Any, deterministic: bool = False) -> torch.Tensor:
        size = ACTION_SIZES[self.design]
        encoding = self.q_net.encode(observation)
        # Acting deterministically draws CEM's samples from a fixed seed: the same observation
        # always gets the same action.
        generator = torch.Generator().manual_seed(0) if deterministic else None
        actions, _ = cem_actions(self.q_net, encoding, size, self.search, generator)
        if not deterministic and self.exploration > 0.0:
            b = actions.shape[0]
            explore = torch.rand(b) < self.exploration
            uniform = torch.rand(b, size) * 2.0 - 1.0
            actions = torch.where(explore[:, None], uniform, actions)
        return actions


class QTOpt(OffPolicyAlgorithm):
    """QT-Opt with the reward as its target on SB3's off-policy loop (module docstring).

    Args:
        policy: ``"MultiInputPolicy"`` (`QTOptPolicy`) or the class.
        env: The vec env (a design env with the heightmap observation).
        learning_rate: Adam's learning rate. Defaults to 1e-3.
        buffer_size: Replay transitions kept. Defaults to 30 000 (about 50 kB each).
        learning_starts: Uniform random steps before the first update. Defaults to 1 000.
        batch_size: Minibatch size. Defaults to 64.
        gamma: Must be 0: one-step episodes (the target is the reward). Defaults to 0.
        train_freq: Update every ``train_freq`` vec-env steps. Defaults to 1.
        gradient_steps: Gradient steps per update. Defaults to 1.
        replay_buffer_class: Defaults to SB3's choice (`agents.rl.OneStepReplayBuffer` in the
            registry's settings, given ``terminal_only=False`` unless
            ``replay_buffer_kwargs`` says: the target never reads ``s'``).
        policy_kwargs: `QTOptPolicy`'s arguments.
        Others: as SB3's `OffPolicyAlgorithm`.

    Raises:
        ValueError: If ``gamma`` is not 0.
    """

    policy_aliases = {"MultiInputPolicy": QTOptPolicy}  # noqa: RUF012 - SB3's class attribute
    policy: QTOptPolicy

    def __init__(
        self,
        policy: str | type[QTOptPolicy],
        env: Any,
        learning_rate: float = 1e-3,
        buffer_size: int = 30_000,
        learning_starts: int = 1_000,
        batch_size: int = 64,
        gamma: float = 0.0,
        train_freq: int | tuple[int, str] = 1,
        gradient_steps: int = 1,
        replay_buffer_class: Any = None,
        replay_buffer_kwargs: dict[str, Any] | None = None,
        policy_kwargs: dict[str, Any] | None = None,
        stats_window_size: int = 100,
        tensorboard_log: str | None = None,
        verbose: int = 0,
        seed: int | None = None,
        device: torch.device | str = "auto",
        _init_setup_model: bool = True,
    ) -> None:
        if gamma != 0.0:
            raise ValueError(
                "qtopt learns each attempt as its own decision: gamma must be 0 (the target is "
                f"the reward), got {gamma!r}"
            )
        if isinstance(replay_buffer_class, type) and issubclass(
            replay_buffer_class, OneStepReplayBuffer
        ):
            replay_buffer_kwargs = {"terminal_only": False, **(replay_buffer_kwargs or {})}
        super().__init__(
            policy,
            env,
            learning_rate,
            buffer_size=buffer_size,
            learning_starts=learning_starts,
            batch_size=batch_size,
            gamma=gamma,
            train_freq=train_freq,
            gradient_steps=gradient_steps,
            replay_buffer_class=replay_buffer_class,
            replay_buffer_kwargs=replay_buffer_kwargs,
            policy_kwargs=policy_kwargs,
            stats_window_size=stats_window_size,
            tensorboard_log=tensorboard_log,
            verbose=verbose,
            device=device,
            seed=seed,
            support_multi_env=True,
            sde_support=False,
            supported_action_spaces=(spaces.Box,),
        )
        if _init_setup_model:
            self._setup_model()

    def train(self, gradient_steps: int, batch_size: int = 64) -> None:
        """Binary cross-entropy of Q's logits against the rewards, on replayed grasps.

        The rewards are the targets: 0/1 from the simulator, or the critic's success
        probability with ``reward="critic"`` (cross-entropy with soft targets).
        """
        self.policy.set_training_mode(True)
        self._update_learning_rate(self.policy.optimizer)
        losses = []
        for _ in range(gradient_steps):
            batch = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)
            logits = self.policy.q_net(batch.observations, batch.actions)
            # The simulated reward is 0 or 1; the critic's is a probability (a soft target).
            target = batch.rewards.flatten().clamp(0.0, 1.0)
            loss = F.binary_cross_entropy_with_logits(logits, target)
            self.policy.optimizer.zero_grad()
            loss.backward()
            self.policy.optimizer.step()
            losses.append(loss.item())
        self._n_updates += gradient_steps
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/loss", float(np.mean(losses)))

    def _get_torch_save_params(self) -> tuple[list[str], list[str]]:
        return ["policy", "policy.optimizer"], []
