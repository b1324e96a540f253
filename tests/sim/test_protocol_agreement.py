"""FAST labels agree with REFERENCE labels on a random sample of trials over all categories."""

import numpy as np
import pytest

from grasp_env.labels import compare_protocols, flip_rate, sample_trial_poses
from grasp_env.objects import CATEGORIES, get_object, list_objects
from grasp_env.sim import FAST, World


def _agreement(objects_per_category, trials_per_object, seed):
    rng = np.random.default_rng(seed)
    world = World(FAST)
    agree = n = successes = 0
    for category in CATEGORIES:
        for name in list_objects(category=category)[:objects_per_category]:
            world.load_object(str(get_object(name).urdf_path), (0.0, 0.0, 0.0005))
            world.settle()
            sample = sample_trial_poses(world, name, trials_per_object, rng)
            result = compare_protocols(world, sample)
            agree += result["agree"]
            n += result["n"]
            successes += result["successes"]["reference"]
    world.close()
    return agree, n, successes


def test_fast_agrees_with_reference_on_97_percent():
    agree, n, successes = _agreement(1, 15, seed=1)
    assert n == 7 * 15
    assert 0.2 < successes / n < 0.9  # a real mix of outcomes, not a trivial sample
    assert agree / n >= 0.97, f"agreement {agree}/{n}"


@pytest.mark.slow
def test_fast_agrees_with_reference_large_sample():
    agree, n, successes = _agreement(3, 30, seed=2)
    assert n == 3 * 7 * 30
    assert agree / n >= 0.97, f"agreement {agree}/{n}"


def test_labels_rarely_flip_under_tiny_pose_noise():
    rng = np.random.default_rng(3)
    world = World(FAST)
    world.load_object(str(get_object("mug_05").urdf_path), (0.0, 0.0, 0.0005))
    world.settle()
    sample = sample_trial_poses(world, "mug_05", 10, rng)
    result = flip_rate(world, sample, rng, repeats=3)
    # The measure must see flips when there are some: 3 cm / 20 degrees of noise flips many.
    coarse = flip_rate(world, sample, rng, repeats=3, position_noise=0.03, angle_noise_deg=20.0)
    world.close()
    assert result["trials"] == 30
    assert result["flip_rate"] <= 0.1
    assert coarse["flip_rate"] > result["flip_rate"] and coarse["flips"] >= 3
