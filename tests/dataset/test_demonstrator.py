import numpy as np
import pytest

from grasp_env.dataset.augment import perturb_demo
from grasp_env.dataset.demonstrator import STYLES, candidate_features, style_candidates
from grasp_env.gripper import GripperConfig
from grasp_env.objects import load_mesh


@pytest.fixture(scope="module")
def mug_styles():
    mesh = load_mesh("mug_00")
    return mesh, {
        s: style_candidates(mesh, s, np.random.default_rng(0), n_samples=1500) for s in STYLES
    }


def _features(mesh, cands):
    return candidate_features(cands.grasps[cands.strict], mesh, seed=0)


def test_styles_are_different_priors(mug_styles):
    mesh, styles = mug_styles
    f = {s: _features(mesh, c) for s, c in styles.items()}
    assert not any(c.fallback for c in styles.values())
    assert np.max(f["top_down"].tilt_deg) <= 35 + 1e-6
    assert np.min(f["side"].tilt_deg) >= 60 - 1e-6
    assert np.min(f["rim"].height) >= 0.8 - 1e-6
    assert np.all((f["oblique"].tilt_deg >= 30 - 1e-6) & (f["oblique"].tilt_deg <= 65 + 1e-6))
    # The mug's handle sticks out of the body: the handle style grasps it.
    assert np.min(f["handle_or_neck"].protrusion) > 0.012


def test_style_draws_vary_but_prefer_high_scores(mug_styles):
    _, styles = mug_styles
    cands = styles["top_down"]
    a = cands.order(np.random.default_rng(1), 20)
    b = cands.order(np.random.default_rng(2), 20)
    assert len(set(a) | set(b)) > 20  # different demonstrations draw different grasps
    assert cands.strict[a].all()
    assert np.mean(cands.scores[a]) > np.mean(cands.scores[cands.strict])
    banned = np.zeros(len(cands), bool)
    banned[a] = True
    c = cands.order(np.random.default_rng(1), 20, allowed=~banned)
    assert not set(c) & set(a)
    relaxed = cands.order(np.random.default_rng(1), 50, allowed=~cands.strict, strict=False)
    assert len(relaxed) == 50 and not cands.strict[relaxed].any()


def test_handle_style_falls_back_on_a_bowl():
    mesh = load_mesh("bowl_01")
    cands = style_candidates(mesh, "handle_or_neck", np.random.default_rng(0), n_samples=1000)
    assert cands.strict.sum() > 0
    f = candidate_features(cands.grasps[cands.strict], mesh, seed=0)
    assert np.min(f.height) >= 0.66 - 1e-6  # the narrowest sections of the upper third


def test_unknown_style():
    with pytest.raises(ValueError, match="top_down"):
        style_candidates(load_mesh("bottle_00"), "karate", np.random.default_rng(0))


def test_perturbations_cycle_scales_and_grow():
    pose = np.array([0.0, 0.0, 0.1, 0.0, 0.0, 0.0, 1.0])
    scales = ((0.002, 2.0), (0.02, 15.0))
    p = perturb_demo(pose, np.random.default_rng(0), scales, 400)
    assert p.poses.shape == (400, 7) and list(p.scale[:4]) == [0, 1, 0, 1]
    small, large = p.scale == 0, p.scale == 1
    assert np.median(p.position_m[small]) < 0.005 < np.median(p.position_m[large])
    assert np.median(p.angle_deg[small]) < 4 < np.median(p.angle_deg[large])
    np.testing.assert_allclose(np.linalg.norm(p.poses[:, 3:], axis=1), 1.0)


def test_widths_come_from_the_gripper():
    mesh = load_mesh("mug_00")

    def cands(**kwargs):
        return style_candidates(mesh, "side", np.random.default_rng(0), n_samples=800, **kwargs)

    default, explicit = cands(), cands(max_width=0.095)
    assert np.array_equal(default.grasps.positions, explicit.grasps.positions)
    assert np.array_equal(default.scores, explicit.scores)
    narrow = cands(gripper=GripperConfig(max_opening=0.06))
    assert narrow.grasps.widths.max() <= 0.045 < default.grasps.widths.max()
    assert len(narrow) < len(default)
