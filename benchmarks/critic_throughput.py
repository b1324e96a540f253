r"""Critic throughput on the CPU: poses scored per second, encoding, training, memory.

Poses scored per second with one image, image encoding latency, training samples per second
in each stage, peak memory. Prints JSON, then one line::

    python benchmarks/critic_throughput.py --data data/full \
        --out docs/benchmarks/critic_throughput.json

Uses the shipped weights (`critic.load`); speed does not depend on the weights' values, so
before weights exist it falls back to freshly initialized networks (and says so).
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import platform
import resource
import statistics
import time

import numpy as np
import torch
from scipy.spatial.transform import Rotation

import critic
from critic.api import GraspCritic
from critic.models import OutcomeConfig, build_outcome


def _critic(kind: str) -> tuple[GraspCritic, str]:
    try:
        return critic.load(kind), "shipped weights"
    except FileNotFoundError:
        torch.manual_seed(0)
        model = build_outcome(OutcomeConfig(kind=kind))
        return GraspCritic(model, {"kind": kind}), "random initialization"


def _observation() -> dict:
    import gymnasium as gym

    import grasp_env  # noqa: F401 - registers the env

    env = gym.make("VRGrasp-v0")
    obs, _ = env.reset(seed=0, options={"object": "mug_04", "elevation": 30})
    env.close()
    return obs


def _poses(n: int, rng: np.random.Generator) -> np.ndarray:
    position = rng.uniform([-0.1, -0.1, 0.0], [0.1, 0.1, 0.25], size=(n, 3))
    quaternion = Rotation.random(n, random_state=int(rng.integers(1 << 31))).as_quat()
    return np.concatenate([position, quaternion], axis=1)


def _median_time(fn, repeats: int) -> float:
    fn()  # warm-up
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def scoring(kind: str, obs: dict, n_poses: int, repeats: int) -> dict:
    c, source = _critic(kind)
    poses = _poses(n_poses, np.random.default_rng(0))
    c.score(obs, poses[:1])  # encode once; score() reuses the encoding for this observation
    per_call = _median_time(lambda: c.score(obs, poses), repeats)

    def encode_fresh():
        c._cache_key = None
        c.score(obs, poses[:1])

    encode = _median_time(encode_fresh, repeats)
    return {
        "weights": source,
        "poses_per_call": n_poses,
        "poses_per_s": n_poses / per_call,
        "score_call_ms": 1000 * per_call,
        "encode_ms": 1000 * encode,
    }


def training(data: str, steps: int) -> dict:
    from critic import batches as B
    from critic import train as T
    from critic.data import pack_scenes

    scenes = pack_scenes(data, "train", T.TRAIN_ELEVATIONS, progress=False)
    out = {}
    shape_cfg = T.ShapeTrainConfig()
    pool = B.usable_scenes(scenes, shape_cfg.elevations)
    torch.manual_seed(0)
    net = T.ShapeNet(shape_cfg.model)
    opt = torch.optim.Adam(net.parameters())

    def shape_step(i=[0]):  # noqa: B006 - a step counter across calls
        i[0] += 1
        c = shape_cfg
        rng = np.random.default_rng(i[0])
        batch = B.shape_batch(
            scenes, pool, rng, c.batch_scenes, c.supervision_views, c.target_stride, c.elevations
        )
        loss, _ = T.shape_loss(net, batch, shape_cfg, scenes.width, scenes.height)
        opt.zero_grad()
        loss.backward()
        opt.step()

    t = _median_time(shape_step, steps)
    out["shape"] = {
        "step_s": t,
        "scenes_per_s": shape_cfg.batch_scenes / t,
        "batch_scenes": shape_cfg.batch_scenes,
        "views_projected_per_scene": shape_cfg.supervision_views,
    }
    for kind in ("baseline", "geometry-aware"):
        cfg = T.OutcomeTrainConfig(model=OutcomeConfig(kind=kind))
        model = build_outcome(cfg.model)
        opt2 = torch.optim.Adam(model.parameter_groups(1e-3, False, 0.1))  # shape frozen

        def outcome_step(i=[0], model=model, opt2=opt2, cfg=cfg):  # noqa: B006
            i[0] += 1
            batch = B.draw_outcome_batch(
                scenes,
                np.random.default_rng(i[0]),
                pool,
                np.zeros(0, np.int64),
                cfg.batch_scenes,
                cfg.grasps_per_scene,
                cfg.extra_fraction,
                cfg.elevations,
            )
            loss, _ = T.outcome_loss(model, batch, None)
            opt2.zero_grad()
            loss.backward()
            opt2.step()

        t = _median_time(outcome_step, steps)
        grasps = cfg.batch_scenes * cfg.grasps_per_scene
        out[kind] = {
            "step_s": t,
            "grasps_per_s": grasps / t,
            "batch_grasps": grasps,
            "shape_network": "frozen" if kind == "geometry-aware" else None,
        }
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", default="data/small", help="dataset for the training figures")
    parser.add_argument("--poses", type=int, default=4096, help="poses per score() call")
    parser.add_argument("--repeats", type=int, default=10)
    parser.add_argument("--train-steps", type=int, default=5)
    parser.add_argument("--threads", type=int, default=0, help="torch threads (0: default)")
    parser.add_argument("--out", default=None, help="write the JSON here too")
    args = parser.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    obs = _observation()
    result = {
        "command": "python benchmarks/critic_throughput.py "
        + f"--data {args.data} --poses {args.poses}",
        "machine": {
            "cpus": os.cpu_count(),
            "processor": platform.processor() or platform.machine(),
            "torch": torch.__version__,
            "threads": torch.get_num_threads(),
        },
        "scoring": {
            k: scoring(k, obs, args.poses, args.repeats) for k in ("geometry-aware", "baseline")
        },
        "training": training(args.data, args.train_steps),
    }
    result["peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    text = json.dumps(result, indent=1)
    print(text)
    if args.out:
        pathlib.Path(args.out).write_text(text + "\n")
    ga, tr = result["scoring"]["geometry-aware"], result["training"]
    print(
        f"geometry-aware: {ga['poses_per_s']:,.0f} poses/s ({args.poses} per call), encode "
        f"{ga['encode_ms']:.0f} ms; baseline {result['scoring']['baseline']['poses_per_s']:,.0f} "
        f"poses/s; training: shape {tr['shape']['scenes_per_s']:.1f} scenes/s, geometry-aware "
        f"{tr['geometry-aware']['grasps_per_s']:,.0f} grasps/s, baseline "
        f"{tr['baseline']['grasps_per_s']:,.0f} grasps/s; peak RSS {result['peak_rss_mb']:.0f} MB"
    )


if __name__ == "__main__":
    main()
