"""Throughput of VRGrasp-v0 on one core, side by side with pybullet's KukaDiverseObjectEnv.

Run::

    python benchmarks/env_throughput.py                      # the full protocol
    python benchmarks/env_throughput.py --out docs/benchmarks/env_throughput.json
    python benchmarks/env_throughput.py --quick              # smoke test, tiny counts

The figures of a run live in `docs/benchmarks/env_throughput.json` (with the command that
produced them); this docstring says only what is measured and how. All in one process pinned
to one CPU core (`OMP_NUM_THREADS=1`):

* **VRGrasp episodes/s (the headline).** An episode is `env.reset(seed=k, options={"object":
  name})` (load the object, place it with a random yaw and jitter, settle it, render one
  RGBD observation, `config.camera`) plus one `env.step(action)` whose action is a grasp
  known to succeed on that object, so the trial runs the full close-lift-shake-hold sequence
  rather than exiting early. Known-good grasps are found first (not timed): antipodal grasps
  computed from the object's mesh are tried with `env.unwrapped.grasp` until a few succeed.
  Each timed episode maps one of them from the object frame to the world with the new object
  pose. The objects are the first test object of each category. The fraction of timed
  episodes whose grasp still succeeded is reported.
* **KukaDiverseObjectEnv episodes/s** (pybullet's own grasping env, loaded through
  `benchmarks/_kuka_shim.py` because it imports the old `gym`): reset plus random actions
  until its grasp attempt ends the episode. VRGrasp and Kuka run in alternating rounds
  (`benchmarks/_kuka_peer.py`), so a change in load on the machine hits both. The ratio is
  printed against the goal `GOAL_RATIO`.
* **The peer figure, both ways** (`peer`): Kuka at its defaults (five objects dropped into the
  tray at every reset) and with `numObjects=1` (one object per scene, as VRGrasp-v0 has), in
  the same rounds, alternating with VRGrasp. Like for like: *mixed outcomes* compares VRGrasp
  episodes with uniformly random actions (most end early, in collision or empty) with Kuka
  episodes with random actions; *successful only* compares VRGrasp episodes with known-good
  grasps (the full close-lift-shake-hold trial) with the Kuka episodes whose grasp held.
  Each figure is 1 / the median episode time over all rounds (robust to a burst of load on
  a shared machine), and each ratio is the ratio of those medians. Few random-action Kuka
  episodes succeed, so its successful-only median rests on few episodes: their number is
  reported (`episodes` of each `successful` figure).
* **Memory per episode** (`memory`): resident memory growth per reset/step cycle after a
  warm-up of two passes over every object, measured over further passes with random actions;
  the scene rebuilds in those passes and the world's rebuild budget are reported with it.
* **Pieces** (`benchmarks/_vrgrasp_pieces.py`): trials/s of `grasp()` on a settled scene,
  resets/s, milliseconds per observation, and where an episode's time goes (physics steps,
  rendering, everything else: Python, loading the URDF, saving/restoring state, contact
  queries), measured by timing wrappers around `World._step`, `World.render`,
  `World.load_object` in a separate pass.
* **Clutter** (`benchmarks/_clutter_pieces.py`): VRGraspClutter-v0's 5-object resets (packed
  and pile, Kuka's test objects and the novel tableware) and its attempts with a grasp that
  holds, against the single-object trial above (`clutter`).
* **Physics floor**: the physics steps a full successful FAST trial takes (the trial's
  `steps`) times the measured cost of one `stepSimulation` inside trials
  (`physics_floor_ms`), and, more conservatively, times the cost of one bare step with the
  gripper holding the lifted object (`held_step_floor_ms`): no trial can be faster than that
  without changing the protocol.

Output: one JSON object on stdout (and in `--out`, through `benchmarks/_report.py`), then a
summary.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")  # before numpy is first imported (below)

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _kuka_shim  # noqa: E402
from _clutter_pieces import (  # noqa: E402
    clutter_line,
    clutter_section,
    time_clutter_attempts,
    time_clutter_resets,
)
from _kuka_peer import (  # noqa: E402
    kuka_profile,
    kuka_totals,
    peer_line,
    peer_summary,
    run_rounds,
    vrgrasp_totals,
)
from _machine import (  # noqa: E402
    machine_info,
    pin_to_one_core,
    progress_bar,
    recorded_command,
    stdout_to_stderr,
)
from _report import emit  # noqa: E402
from _vrgrasp_episodes import (  # noqa: E402
    benchmark_objects,
    find_good_grasps,
    run_vrgrasp_episodes,
)
from _vrgrasp_pieces import (  # noqa: E402
    instrumented_episodes,
    mean,
    memory_per_episode,
    settled_trials,
    time_render,
    time_resets,
)

GOAL_RATIO = 25.0
MAX_TRIES = 3000  # candidate grasps tried per object while looking for good ones


# -- the counts ------------------------------------------------------------------------------
def piece_counts(quick: bool, n_objects: int) -> dict[str, int]:
    """How many calls time each piece after the rounds (tiny counts under `--quick`)."""
    return {
        "trial_repeats": 3 if quick else 10,
        "resets": 2 * n_objects if quick else 70,
        "renders": 20 if quick else 200,
        "instrumented_episodes": 7 if quick else 28,
        "kuka_profile_episodes": 1 if quick else 2,
    }


# -- the phases --------------------------------------------------------------------------------
def warm_up(env, kuka_env, by_category: dict, args: argparse.Namespace) -> tuple:
    """Find known-good grasps (`find_good_grasps`), then run one untimed episode per env.

    The untimed episodes (one per object for VRGrasp, one for Kuka) keep first-call costs
    (env checker, caches) out of the timed rounds.

    Returns:
        `good`, `skipped` and the seconds the grasp search took.
    """
    bar = progress_bar(len(by_category), "finding good grasps", not args.no_progress)
    t0 = time.perf_counter()
    want = 1 if args.quick else 3
    good, skipped = find_good_grasps(env, by_category, args.seed, want, MAX_TRIES, bar)
    if not good:
        raise RuntimeError(f"no successful grasp found on any object tried: {skipped}")
    warmup_s = time.perf_counter() - t0
    if bar is not None:
        bar.close()
    names = list(good)
    run_vrgrasp_episodes(env, good, names, 10_000_000, len(names), args.seed)
    _kuka_shim.run_kuka_episodes(1, args.seed + 999, env=kuka_env)
    return good, skipped, warmup_s


def time_rounds(env, kuka_env, good: dict, args: argparse.Namespace) -> dict:
    """The alternating VRGrasp / Kuka rounds (`run_rounds`), under one progress bar."""
    total = 2 * args.episodes + args.random_episodes
    total += args.kuka_episodes + args.kuka_one_object_episodes
    bar = progress_bar(total, "timing", not args.no_progress)
    runs = run_rounds(env, kuka_env, good, list(good), args, bar)
    if bar is not None:
        bar.close()
    return runs


def time_pieces(env, kuka_env, good: dict, args: argparse.Namespace) -> dict:
    """Trials, resets, rendering, the instrumented split, Kuka's profile and memory, in order."""
    names = list(good)
    n = piece_counts(args.quick, len(names))
    return {
        "trials": settled_trials(env, good, names, args.seed, n["trial_repeats"]),
        "reset_s": time_resets(env, names, args.seed, n["resets"]),
        "render": time_render(env, n["renders"]),
        "split": instrumented_episodes(env, good, names, args.seed, n["instrumented_episodes"]),
        "kuka_profile": kuka_profile(kuka_env, args.seed + 77, n["kuka_profile_episodes"]),
        "memory": (
            memory_per_episode(env, args.seed, 2, args.memory_passes)
            if args.memory_passes > 0
            else None
        ),
    }


# -- the report --------------------------------------------------------------------------------
def headline_figures(vr: dict, kuka: dict) -> dict:
    """Episodes/s of both envs over all rounds (episodes / total seconds) and their ratio."""
    vr_eps = vr["episodes"] / vr["seconds"]
    kuka_eps = kuka["episodes"] / kuka["seconds"]
    ratio = vr_eps / kuka_eps
    return {
        "vrgrasp_episodes_per_s": vr_eps,
        "kuka_episodes_per_s": kuka_eps,
        "ratio": ratio,
        "goal_ratio": GOAL_RATIO,
        "meets_goal": bool(ratio >= GOAL_RATIO),
        "vrgrasp_success_fraction": vr["successes"] / vr["episodes"],
        "vrgrasp_episode_ms": 1000.0 * vr["seconds"] / vr["episodes"],
        "vrgrasp_episode_reset_ms": 1000.0 * vr["reset_seconds"] / vr["episodes"],
        "vrgrasp_episode_step_ms": 1000.0 * vr["step_seconds"] / vr["episodes"],
    }


def piece_figures(pieces: dict) -> dict:
    """The per-piece costs and the physics floors derived from them.

    The floor is the time of the trial's own stepSimulation calls (measured inside
    `run_trial` in the instrumented pass), scaled to the settled-scene trials' step count;
    `held_step_floor_ms` is the conservative version, every step costing as much as one with
    the lifted object held.
    """
    trials, render, detail = pieces["trials"], pieces["render"], pieces["split"]["detail"]
    trial_ms = mean(t["trial_ms"] for t in trials.values())
    steps_per_trial = mean(t["steps"] for t in trials.values())
    rest_step_us = mean(t["rest_step_us"] for t in trials.values())
    trial_step_us = 1000.0 * detail["trial_physics_ms"] / detail["trial_steps"]
    trial_physics_ms = steps_per_trial * trial_step_us / 1000.0
    episode_floor_ms = trial_physics_ms + detail["settle_steps"] * rest_step_us / 1000.0
    return {
        "vrgrasp_trials_per_s": 1000.0 / trial_ms,
        "vrgrasp_resets_per_s": 1.0 / pieces["reset_s"],
        "trial_ms": trial_ms,
        "render_ms": render["observation_ms"],
        "reset_ms": 1000.0 * pieces["reset_s"],
        "steps_per_trial": steps_per_trial,
        "trial_step_us": trial_step_us,
        "held_step_us": mean(t["held_step_us"] for t in trials.values()),
        "rest_step_us": rest_step_us,
        "physics_floor_ms": trial_physics_ms,
        "trial_over_floor": trial_ms / trial_physics_ms,
        "held_step_floor_ms": mean(t["floor_ms"] for t in trials.values()),
        "settle_steps_per_reset": detail["settle_steps"],
        "episode_physics_floor_ms": episode_floor_ms,
        "episode_floor_per_s": 1000.0 / (episode_floor_ms + render["get_camera_image_ms"]),
    }


def breakdown_section(split: dict) -> dict:
    """The instrumented pass's per-episode split (without its reset time and count)."""
    keys = ("physics_ms", "render_ms", "other_ms", "episode_ms", "success_fraction", "detail")
    return {key: split[key] for key in keys}


def kuka_section(kuka: dict, profile: dict) -> dict:
    """Kuka at its defaults over all rounds, per episode, with its physics profile."""
    n = kuka["episodes"]
    return {
        "episodes": n,
        "seconds": kuka["seconds"],
        "episode_ms": 1000.0 * kuka["seconds"] / n,
        "reset_ms": 1000.0 * kuka["reset_s"] / n,
        "steps_per_episode": kuka["steps"] / n,
        "grasp_success_rate": kuka["successes"] / n,
        "profile": profile,
    }


def vrgrasp_section(vr: dict, good: dict, skipped: dict, warmup_s: float) -> dict:
    """VRGrasp's known-good-grasp rounds in total, and what the grasp search cost."""
    return {
        "episodes": vr["episodes"],
        "seconds": vr["seconds"],
        "mean_trial_steps": vr["trial_steps"] / vr["episodes"],
        "warmup_seconds": warmup_s,
        "warmup_tries": {name: g["tries"] for name, g in good.items()},
        "skipped_objects_no_grasp_found": skipped,
    }


def config_section(args: argparse.Namespace, u, by_category: dict, good: dict) -> dict:
    """The run's configuration: env, camera, objects, episode counts, Kuka settings, seed."""
    return {
        "env_id": "VRGrasp-v0",
        "protocol": u.protocol.name,
        "camera": {
            "width": u.camera.width,
            "height": u.camera.height,
            "renderer": u.camera.renderer,
        },
        "objects": list(good),
        "categories_without_a_grasp": sorted(
            set(by_category) - {g["category"] for g in good.values()}
        ),
        "good_grasps_per_object": {name: len(g["grasps"]) for name, g in good.items()},
        "episodes": args.episodes,
        "random_episodes": args.random_episodes,
        "rounds": max(1, args.rounds),
        "kuka_episodes": args.kuka_episodes,
        "kuka_one_object_episodes": args.kuka_one_object_episodes,
        "kuka_env": {**_kuka_shim.KUKA_CONFIG, "actions": "uniform random in [-1, 1]^3"},
        "seed": args.seed,
        "quick": bool(args.quick),
        "memory_passes": args.memory_passes,
    }


def summary_text(report: dict) -> str:
    """The human summary: headline, trial and its floor, render, reset; peer; memory."""
    r, memory = report, report["memory"]
    text = (
        f"VRGrasp-v0: {r['vrgrasp_episodes_per_s']:.1f} episodes/s/core (full trials, "
        f"{100 * r['vrgrasp_success_fraction']:.0f}% held) vs KukaDiverseObjectEnv "
        f"{r['kuka_episodes_per_s']:.2f} -> {r['ratio']:.1f}x (goal {GOAL_RATIO:.0f}x); trial "
        f"{r['trial_ms']:.1f} ms (physics floor {r['physics_floor_ms']:.1f} ms = "
        f"{r['steps_per_trial']:.0f} steps x {r['trial_step_us']:.0f} us), "
        f"render {r['render_ms']:.1f} ms, reset {r['reset_ms']:.1f} ms\n" + peer_line(r["peer"])
    )
    if r.get("clutter"):
        text += "\n" + clutter_line(r["clutter"])
    if memory:
        text += (
            f"\nmemory: {memory['growth_per_episode_kb']:.2f} kB per episode after warm-up "
            f"({memory['rss_growth_mb']:.2f} MB over {memory['episodes']} episodes, "
            f"{memory['scene_rebuilds']} scene rebuilds)"
        )
    return text


# -- main --------------------------------------------------------------------------------------
def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """The command line (see `--help`); `--quick` overrides the counts in `apply_quick`."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    add = parser.add_argument
    add(
        "--episodes",
        type=int,
        default=210,
        help="timed VRGrasp episodes (default 210, 30 per object)",
    )
    add(
        "--random-episodes",
        type=int,
        default=210,
        help="timed VRGrasp episodes with random actions, mixed outcomes (default 210)",
    )
    add(
        "--kuka-episodes",
        type=int,
        default=60,
        help="timed KukaDiverseObjectEnv episodes at its defaults, 5 objects (default 60)",
    )
    add(
        "--kuka-one-object-episodes",
        type=int,
        default=180,
        help="timed KukaDiverseObjectEnv episodes with numObjects=1 (default 180: few "
        "random-action episodes hold, so this many give a few successful ones)",
    )
    add(
        "--rounds",
        type=int,
        default=6,
        help="alternate VRGrasp and the two Kuka configurations in this many rounds (default 6)",
    )
    add(
        "--memory-passes",
        type=int,
        default=5,
        help="passes over every object measuring memory per episode, after two of "
        "warm-up (default 5; 0 skips)",
    )
    add(
        "--clutter-rounds",
        type=int,
        default=20,
        help="VRGraspClutter-v0 rounds per set and scene for the clutter row (default 20; 0 skips)",
    )
    add("--seed", type=int, default=0)
    add("--cpu", type=int, default=None, help="CPU to pin to (default: first)")
    add("--out", default=None, help="also write the JSON to this path")
    add("--quick", action="store_true", help="tiny counts, a smoke test")
    add("--no-progress", action="store_true", help="no progress bars")
    return parser.parse_args(argv)


def apply_quick(args: argparse.Namespace) -> None:
    """Under `--quick`, replace the episode counts with tiny ones (the report records them)."""
    if args.quick:
        args.episodes, args.random_episodes, args.kuka_episodes, args.rounds = 14, 14, 2, 1
        args.kuka_one_object_episodes = 2
        args.memory_passes = min(args.memory_passes, 1)
        args.clutter_rounds = min(args.clutter_rounds, 2)


def measure(args: argparse.Namespace) -> tuple[dict, str]:
    """Run every phase in order and return the report and its summary."""
    command = recorded_command(sys.argv[:1] + (sys.argv[1:] if args.argv is None else args.argv))
    apply_quick(args)
    cpu = pin_to_one_core(args.cpu)
    # KukaDiverseObjectEnv talks to pybullet's default client 0: create it first.
    kuka_env = _kuka_shim.make_kuka_env(args.seed)

    import gymnasium as gym

    import grasp_env  # noqa: F401  registers VRGrasp-v0

    env = gym.make("VRGrasp-v0")
    by_category = benchmark_objects()
    good, skipped, warmup_s = warm_up(env, kuka_env, by_category, args)
    runs = time_rounds(env, kuka_env, good, args)
    pieces = time_pieces(env, kuka_env, good, args)
    env.close()
    kuka_env.close()
    clutter = None
    if args.clutter_rounds > 0:
        clutter = clutter_section(
            time_clutter_resets(args.clutter_rounds, args.seed),
            time_clutter_attempts(args.clutter_rounds, args.seed),
            piece_figures(pieces)["trial_ms"],
        )
    vr, kuka = vrgrasp_totals(runs["vrgrasp_good"]), kuka_totals(runs["kuka_defaults"])
    report = {
        **headline_figures(vr, kuka),
        **piece_figures(pieces),
        "breakdown": breakdown_section(pieces["split"]),
        "peer": peer_summary(runs),
        "memory": pieces["memory"],
        "clutter": clutter,
        "render": pieces["render"],
        "trials_per_object": pieces["trials"],
        "kuka": kuka_section(kuka, pieces["kuka_profile"]),
        "vrgrasp": vrgrasp_section(vr, good, skipped, warmup_s),
        "machine": machine_info(cpu),
        "config": config_section(args, env.unwrapped, by_category, good),
        "command": command,
    }
    return report, summary_text(report)


def main(argv: list[str] | None = None) -> dict:
    """Measure, then write and print the JSON (`_report.emit`) and print the summary."""
    args = parse_args(argv)
    args.argv = argv
    with stdout_to_stderr():
        report, summary = measure(args)
    emit(report, args.out)
    print(summary)
    return report


if __name__ == "__main__":
    main()
