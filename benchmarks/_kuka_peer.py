"""KukaDiverseObjectEnv as VRGrasp-v0's peer: the alternating rounds and the peer figures.

Used only by `benchmarks/env_throughput.py`. The Kuka env comes from `_kuka_shim.py` (it
must own pybullet client 0); the VRGrasp episodes from `_vrgrasp_episodes.py`. Rounds
alternate the two envs in one process, so a change in load on the machine hits both.
"""

from __future__ import annotations

import time

import _kuka_shim
import numpy as np
from _vrgrasp_episodes import (
    PERTURB_ANGLE_DEG,
    PERTURB_POSITION_M,
    run_vrgrasp_episodes,
    run_vrgrasp_perturbed,
    run_vrgrasp_random,
)

PEER_METHOD = (
    "rounds alternate VRGrasp (known-good grasps), Kuka at its defaults, "
    "VRGrasp (random actions), VRGrasp (perturbed known-good grasps), Kuka with "
    "numObjects=1, in one process on one core; each figure is 1 / median episode time over "
    "all rounds; each ratio is Kuka's median episode time over VRGrasp's: mixed outcomes "
    "(random actions on both sides; random 6-DoF poses almost never hold, so "
    "`mixed_perturbed` also compares Kuka's random episodes with perturbed known-good "
    "grasps, a dataset-like mix) and successful only (VRGrasp known-good grasps vs the "
    "Kuka episodes whose grasp held)"
)


# -- the rounds --------------------------------------------------------------------------------
def share(total: int, rounds: int, r: int) -> int:
    """Round `r`'s share of `total` episodes split as evenly as possible over `rounds`."""
    return total // rounds + (1 if r < total % rounds else 0)


def run_rounds(env, kuka_env, good, names, args, bar) -> dict[str, list[dict]]:
    """Time VRGrasp and Kuka episodes in `args.rounds` alternating rounds.

    Each round runs, in order: VRGrasp with known-good grasps, Kuka at its defaults (five
    objects), VRGrasp with random actions, VRGrasp with perturbed known-good grasps, Kuka with
    `numObjects=1`. `args` gives the episode counts (`episodes`, `random_episodes`,
    `kuka_episodes`, `kuka_one_object_episodes`), shared out over the rounds, and `seed`.

    Returns:
        {configuration: [one run record per round]}.
    """
    rounds, seed = max(1, args.rounds), args.seed
    runs: dict[str, list[dict]] = {
        "vrgrasp_good": [],
        "kuka_defaults": [],
        "vrgrasp_random": [],
        "vrgrasp_perturbed": [],
        "kuka_one_object": [],
    }
    tick = (lambda: bar.update(1)) if bar is not None else None
    start = random_start = 0
    for r in range(rounds):
        n_vr = share(args.episodes, rounds, r)
        n_random = share(args.random_episodes, rounds, r)
        runs["vrgrasp_good"].append(run_vrgrasp_episodes(env, good, names, start, n_vr, seed))
        start += n_vr
        if bar is not None:
            bar.update(n_vr)
        _kuka_shim.set_num_objects(kuka_env, 5)
        n_kuka = share(args.kuka_episodes, rounds, r)
        runs["kuka_defaults"].append(
            _kuka_shim.run_kuka_episodes(n_kuka, seed + 1000 * (r + 1), env=kuka_env, progress=tick)
        )
        runs["vrgrasp_random"].append(run_vrgrasp_random(env, names, random_start, n_random, seed))
        runs["vrgrasp_perturbed"].append(
            run_vrgrasp_perturbed(env, good, names, random_start, n_vr, seed)
        )
        random_start += n_random
        if bar is not None:
            bar.update(n_random + n_vr)
        _kuka_shim.set_num_objects(kuka_env, 1)
        n_one = share(args.kuka_one_object_episodes, rounds, r)
        runs["kuka_one_object"].append(
            _kuka_shim.run_kuka_episodes(
                n_one, seed + 1000 * (r + 1) + 500, env=kuka_env, progress=tick
            )
        )
    _kuka_shim.set_num_objects(kuka_env, 5)
    return runs


def vrgrasp_totals(parts: list[dict]) -> dict:
    """The sums over the rounds of `run_vrgrasp_episodes` records (episodes, seconds, ...)."""
    keys = ("episodes", "seconds", "reset_seconds", "step_seconds", "successes", "trial_steps")
    return {key: sum(part[key] for part in parts) for key in keys}


def kuka_totals(parts: list[dict]) -> dict:
    """The sums over the rounds of `run_kuka_episodes` records, rates turned back to counts."""
    return {
        "episodes": sum(p["episodes"] for p in parts),
        "seconds": sum(p["seconds"] for p in parts),
        "steps": sum(p["steps_per_episode"] * p["episodes"] for p in parts),
        "successes": sum(p["grasp_success_rate"] * p["episodes"] for p in parts),
        "reset_s": sum(p["reset_ms"] / 1000.0 * p["episodes"] for p in parts),
    }


# -- the peer figures --------------------------------------------------------------------------
def median_figure(seconds: list[float], per_round: list[list[float]]) -> dict:
    """1 / median episode time, with the per-round rates for the spread."""
    if not seconds:
        return {"episodes": 0, "median_episode_ms": None, "episodes_per_s": None}
    median = float(np.median(seconds))
    return {
        "episodes": len(seconds),
        "median_episode_ms": 1000.0 * median,
        "episodes_per_s": 1.0 / median,
        "mean_episodes_per_s": len(seconds) / float(np.sum(seconds)),
        "per_round_episodes_per_s": [len(r) / float(np.sum(r)) if r else None for r in per_round],
    }


def round_figure(rounds: list[dict], successful_only: bool) -> dict:
    """The `median_figure` of one configuration's rounds, and its success fraction.

    With `successful_only`, only the episodes whose grasp held count towards the median.
    """
    per_round = [
        [
            t
            for t, ok in zip(r["episode_seconds"], r["episode_success"], strict=True)
            if ok or not successful_only
        ]
        for r in rounds
    ]
    out = median_figure([t for r in per_round for t in r], per_round)
    total = sum(len(r["episode_seconds"]) for r in rounds)
    wins = sum(sum(r["episode_success"]) for r in rounds)
    out["success_fraction"] = wins / total if total else None
    return out


def outcome_counts(rounds: list[dict]) -> dict[str, int]:
    """How many episodes of the rounds ended in each outcome, sorted by outcome name."""
    outcomes: dict[str, int] = {}
    for r in rounds:
        for o in r["outcomes"]:
            outcomes[o] = outcomes.get(o, 0) + 1
    return dict(sorted(outcomes.items()))


def peer_configs(runs: dict[str, list[dict]]) -> dict:
    """The figures of VRGrasp and the two Kuka configurations, mixed and successful only."""
    mixed = round_figure(runs["vrgrasp_random"], False)
    mixed["outcomes"] = outcome_counts(runs["vrgrasp_random"])
    perturbed = round_figure(runs["vrgrasp_perturbed"], False)
    perturbed["outcomes"] = outcome_counts(runs["vrgrasp_perturbed"])
    configs: dict = {
        "vrgrasp": {
            "mixed": mixed,
            "mixed_perturbed": perturbed,
            "successful": round_figure(runs["vrgrasp_good"], True),
        }
    }
    for name, n_objects in (("kuka_defaults", 5), ("kuka_one_object", 1)):
        configs[name] = {
            "numObjects": n_objects,
            "mixed": round_figure(runs[name], False),
            "successful": round_figure(runs[name], True),
        }
    return configs


def peer_ratios(configs: dict) -> dict:
    """Kuka's median episode time over VRGrasp's, per Kuka configuration and comparison."""

    def ratio(kuka: str, kind: str, ours_kind: str) -> float | None:
        ours, theirs = configs["vrgrasp"][ours_kind], configs[kuka][kind]
        if ours["median_episode_ms"] is None or theirs["median_episode_ms"] is None:
            return None
        return theirs["median_episode_ms"] / ours["median_episode_ms"]

    return {
        label: {
            "mixed": ratio(kuka, "mixed", "mixed"),
            "mixed_perturbed": ratio(kuka, "mixed", "mixed_perturbed"),
            "successful": ratio(kuka, "successful", "successful"),
        }
        for label, kuka in (("defaults", "kuka_defaults"), ("one_object", "kuka_one_object"))
    }


def peer_summary(runs: dict[str, list[dict]]) -> dict:
    """The peer figures from the alternating rounds of `run_rounds`."""
    configs = peer_configs(runs)
    return {
        "method": PEER_METHOD,
        "perturbation": {"position_m": PERTURB_POSITION_M, "angle_deg": PERTURB_ANGLE_DEG},
        "rounds": len(runs["vrgrasp_good"]),
        **configs,
        "ratios": peer_ratios(configs),
    }


def peer_line(peer: dict) -> str:
    """One line with the four peer ratios (ratio of median episode times)."""

    def fmt(value) -> str:
        return "n/a" if value is None else f"{value:.1f}x"

    def eps(config: str, kind: str) -> str:
        value = peer[config][kind]["episodes_per_s"]
        return "n/a" if value is None else f"{value:.2f}"

    r = peer["ratios"]
    return (
        "peer (1/median episode time, episodes/s): KukaDiverseObjectEnv defaults (5 objects) "
        f"mixed {eps('kuka_defaults', 'mixed')} -> {fmt(r['defaults']['mixed'])}, successful "
        f"{eps('kuka_defaults', 'successful')} -> {fmt(r['defaults']['successful'])}; "
        f"numObjects=1 mixed {eps('kuka_one_object', 'mixed')} -> "
        f"{fmt(r['one_object']['mixed'])}, successful {eps('kuka_one_object', 'successful')} "
        f"-> {fmt(r['one_object']['successful'])}; VRGrasp mixed {eps('vrgrasp', 'mixed')} "
        f"(perturbed grasps {eps('vrgrasp', 'mixed_perturbed')}: "
        f"{fmt(r['defaults']['mixed_perturbed'])} / {fmt(r['one_object']['mixed_perturbed'])}), "
        f"successful {eps('vrgrasp', 'successful')}"
    )


# -- Kuka's own profile ------------------------------------------------------------------------
def kuka_profile(env, seed: int, n: int) -> dict:
    """Physics steps and time per Kuka episode, with `pybullet.stepSimulation` wrapped.

    The Kuka modules call `p.stepSimulation()` on the pybullet module object itself, so the
    wrapper goes there for the `n` episodes of `_kuka_shim.run_kuka_episodes`.
    """
    import pybullet

    calls = [0, 0.0]
    raw = pybullet.stepSimulation

    def step(*args, **kwargs):
        t0 = time.perf_counter()
        out = raw(*args, **kwargs)
        calls[1] += time.perf_counter() - t0
        calls[0] += 1
        return out

    pybullet.stepSimulation = step
    try:
        result = _kuka_shim.run_kuka_episodes(n, seed, env=env)
    finally:
        pybullet.stepSimulation = raw
    return {
        "episodes": n,
        "episode_ms": 1000.0 * result["seconds"] / n,
        "physics_steps_per_episode": calls[0] / n,
        "physics_ms": 1000.0 * calls[1] / n,
        "step_us": 1e6 * calls[1] / max(calls[0], 1),
    }
