"""Median plan time of ``cem-generalist`` in two checkouts of VRGrasp, side by side, one core each.

The question a change to the planner or the critic asks: is it faster, and are its plans the
same? Two worker processes (one per checkout, `PYTHONPATH` pointing at it, one torch thread
each) plan on the same observations: the grasp-success benchmark's novel episodes
(`agents.evaluation.episode_set`), rendered once by this checkout. Calls alternate between the
two workers episode by episode (which goes first alternates too), so a change in the machine's
load hits both alike. Reported: each side's median and mean plan, and whether every plan was
byte-identical.

    git worktree add /tmp/vrgrasp-before <commit>
    python experiments/plan_times.py --before /tmp/vrgrasp-before --repeats 5 \
        --out experiments/records/plan_times.json
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
KEYS = ("rgb", "depth", "mask", "view_matrix", "projection_matrix")


def render(path: pathlib.Path, episodes: int) -> list[int]:
    """Render the episodes' observations into one ``.npz`` (no pickles); return their seeds."""
    import gymnasium as gym
    import numpy as np

    import grasp_env  # noqa: F401  registers the envs
    from agents.evaluation import episode_set, evaluation_objects

    env = gym.make("VRGrasp-v0")
    arrays, seeds = {}, []
    for k, episode in enumerate(episode_set(evaluation_objects("novel"), episodes, seed=0)):
        obs, _ = env.reset(
            seed=episode.seed,
            options={"object": episode.object, "elevation": episode.elevation_deg},
        )
        arrays.update({f"{k}_{key}": obs[key] for key in KEYS})
        seeds.append(episode.seed)
    env.close()
    np.savez(path, **arrays)
    return seeds


def worker(observations: str, seeds: list[int]) -> None:
    """Plan on request: read an episode index per line, print the plan's ms and its bytes."""
    import numpy as np
    import torch

    torch.set_num_threads(1)
    from agents import planners

    data = np.load(observations, allow_pickle=False)
    obs = [{key: data[f"{k}_{key}"] for key in KEYS} for k in range(len(seeds))]
    planner = planners.build("cem-generalist", seed=0)
    planner.plan(obs[0])  # warm-up: weights, caches
    print("ready", flush=True)
    for line in sys.stdin:
        k = int(line)
        planner.reseed(seeds[k])
        start = time.perf_counter()
        pose = planner.plan(obs[k])
        print(f"{1000 * (time.perf_counter() - start):.3f} {pose.tobytes().hex()}", flush=True)


def describe(path: str) -> dict:
    """A checkout as its commit and whether its tracked files have uncommitted changes."""

    def git(*argv: str) -> str:
        return subprocess.run(
            ["git", "-C", path, *argv], capture_output=True, text=True, check=True
        ).stdout.strip()

    return {
        "commit": git("rev-parse", "HEAD"),
        "uncommitted_changes": bool(git("status", "-s", "-uno")),
    }


def compare(args: argparse.Namespace) -> dict:
    """Run both workers interleaved and return the report."""
    import numpy as np

    with tempfile.TemporaryDirectory() as tmp:
        observations = pathlib.Path(tmp) / "observations.npz"
        seeds = render(observations, args.episodes)
        env = dict(os.environ, OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
        workers = {}
        for name, path in (("before", args.before), ("after", args.after)):
            workers[name] = subprocess.Popen(
                [sys.executable, __file__, "--worker", str(observations), json.dumps(seeds)],
                cwd=path,
                env=dict(env, PYTHONPATH=str(pathlib.Path(path).resolve())),
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                text=True,
            )
        for w in workers.values():
            while "ready" not in w.stdout.readline():
                pass
        times: dict[str, list[float]] = {name: [] for name in workers}
        poses: dict[str, dict[int, str]] = {name: {} for name in workers}
        for r in range(args.repeats):
            for k in range(len(seeds)):
                order = ("before", "after") if (k + r) % 2 == 0 else ("after", "before")
                for name in order:
                    w = workers[name]
                    w.stdin.write(f"{k}\n")
                    w.stdin.flush()
                    ms, pose = w.stdout.readline().split()
                    times[name].append(float(ms))
                    poses[name][k] = pose
        for w in workers.values():
            w.stdin.close()
            w.wait()
    return {
        **{
            name: {
                **describe(path),
                "median_ms": float(np.median(times[name])),
                "mean_ms": float(np.mean(times[name])),
                "plans": len(times[name]),
            }
            for name, path in (("before", args.before), ("after", args.after))
        },
        "identical_plans": all(poses["before"][k] == poses["after"][k] for k in poses["before"]),
        "load_average": list(os.getloadavg()),
        "episodes": args.episodes,
        "repeats": args.repeats,
    }


def main(argv: list[str] | None = None) -> dict:
    """Parse the command line, compare, print (and write) the JSON and a summary line."""
    if argv is None and len(sys.argv) > 1 and sys.argv[1] == "--worker":
        worker(sys.argv[2], json.loads(sys.argv[3]))
        return {}
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--before", required=True, help="the checkout to compare against")
    parser.add_argument("--after", default=str(ROOT), help="the checkout measured (default: this)")
    parser.add_argument("--episodes", type=int, default=21, help="novel episodes (default 21)")
    parser.add_argument("--repeats", type=int, default=3, help="passes over them (default 3)")
    parser.add_argument("--out", default=None, help="also write the JSON here")
    args = parser.parse_args(argv)
    report = compare(args)
    text = json.dumps(report, indent=1)
    if args.out:
        pathlib.Path(args.out).write_text(text)
    print(text)
    print(
        f"plan (median, one core): before {report['before']['median_ms']:.1f} ms, after "
        f"{report['after']['median_ms']:.1f} ms over {report['after']['plans']} plans each; "
        f"identical plans: {report['identical_plans']}"
    )
    return report


if __name__ == "__main__":
    main()
