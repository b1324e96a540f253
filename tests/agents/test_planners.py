"""The planner registry: every name in one place, CEM over any scorer, a user's own in one call."""

import numpy as np
import pytest

from agents import AntipodalScorer, CEMPlanner, RandomPlanner, planners
from agents.evaluation import episode_set, run_episodes
from agents.scoring import Planner, Scorer
from grasp_env.outcomes import OUTCOMES


def test_the_benchmark_names_build_and_carry_their_table_labels():
    assert planners.BENCHMARK == (
        "random",
        "antipodal",
        "cem-baseline",
        "cem-geometry-aware",
        "cem-geometry-aware-refined",
        "cem-generalist",
        "cem-generalist-antipodal",
    )
    assert set(planners.BENCHMARK) <= set(planners.names())
    labels = {name: planners.describe(name)["label"] for name in planners.BENCHMARK}
    assert labels == {
        "random": "random poses near the object",
        "antipodal": "antipodal heuristic (1,000 proposals ranked)",
        "cem-baseline": "CEM, baseline critic",
        "cem-geometry-aware": "CEM, geometry-aware critic",
        "cem-geometry-aware-refined": "CEM, geometry-aware critic refined on mined failures",
        "cem-generalist": "CEM, generalist critic (tableware + diverse objects)",
        "cem-generalist-antipodal": "CEM, generalist critic, a fifth of the first round from "
        "the antipodal heuristic",
    }
    assert planners.describe("cem-baseline")["budget"] == {"poses_scored_per_plan": 1756}
    assert isinstance(planners.build("random", seed=2), RandomPlanner)
    mixed = planners.build("cem-generalist-antipodal", seed=0)
    assert (mixed.config.prior_fraction, mixed.config.antipodal_fraction) == (0.6, 0.2)
    assert mixed.scorer.meta["path"].endswith("generalist.pt")


def test_cem_combines_with_any_scorer_by_name():
    planner = planners.build("cem-antipodal", seed=0)
    assert isinstance(planner, CEMPlanner) and isinstance(planner.scorer, AntipodalScorer)
    assert "cem-antipodal" in planners.names()
    assert set(planners.scorer_names()) >= {
        "antipodal",
        "baseline",
        "geometry-aware",
        "geometry-aware-refined",
        "generalist",
    }


def test_cem_knobs_change_by_name_and_bad_ones_are_refused():
    mixed = planners.build("cem-generalist-antipodal", seed=0, cem={"robust_spacing": [0.01, 0.25]})
    assert mixed.config.robust_spacing == (0.01, 0.25)  # the JSON list became the tuple
    assert (mixed.config.prior_fraction, mixed.config.antipodal_fraction) == (0.6, 0.2)  # kept
    assert mixed.scorer.meta["path"].endswith("generalist.pt") and mixed.prior is not None
    plain = planners.build("cem-antipodal", seed=0, cem={})
    assert plain.config == planners.build("cem-antipodal").config
    with pytest.raises(ValueError, match=r"not CEMConfig fields: \['robust_spread'\]"):
        planners.build("cem-antipodal", cem={"robust_spread": 0.01})
    with pytest.raises(ValueError, match="CEMConfig.iterations"):
        planners.build("cem-antipodal", cem={"iterations": -1})
    with pytest.raises(ValueError, match="'antipodal' is not one"):
        planners.build("antipodal", cem={"iterations": 2})


def test_unknown_names_list_what_is_known():
    with pytest.raises(ValueError, match="unknown planner 'dexnet'.*'random'"):
        planners.build("dexnet")
    with pytest.raises(ValueError, match="unknown planner"):
        planners.build("cem-nothing")
    with pytest.raises(ValueError, match="unknown scorer"):
        planners.build_scorer("nothing")


class _Centre:
    """Grasps straight down at the object's placement point: a user's planner."""

    def __init__(self, seed: int = 0) -> None:
        self.rng = np.random.default_rng(seed)

    def reseed(self, seed: int) -> None:
        self.rng = np.random.default_rng(seed)

    def plan(self, observation) -> np.ndarray:
        from agents.geometry import ObjectCloud

        cloud = ObjectCloud.from_observation(observation)
        x, y, _ = cloud.points.mean(axis=0)
        return np.array([x, y, cloud.upper[2] - 0.02, 1.0, 0.0, 0.0, 0.0])


def test_a_user_planner_is_registered_in_one_call_and_runs_in_the_benchmark_loop(env):
    planners.register_planner("test-centre", lambda seed=0, device="cpu": _Centre(seed))
    try:
        planner = planners.build("test-centre", seed=3)
        assert isinstance(planner, Planner) and "test-centre" in planners.names()
        assert planners.describe("test-centre")["label"] == "test-centre"
        results = run_episodes(env, planner, episode_set(["bottle_06"], 1), progress=False)
        assert len(results) == 1 and results[0].outcome in OUTCOMES
        with pytest.raises(ValueError, match="already registered"):
            planners.register_planner("test-centre", lambda seed=0, device="cpu": _Centre(seed))
        with pytest.raises(ValueError, match="without ':'"):
            planners.register_planner("cem:x", lambda seed=0, device="cpu": _Centre(seed))
    finally:
        planners._PLANNERS.pop("test-centre", None)


def test_a_user_scorer_plans_with_cem_by_name():
    class Flat:
        def score(self, observation, poses):
            return np.full(len(poses), 0.5)

    planners.register_scorer("test-flat", lambda device="cpu": Flat())
    try:
        planner = planners.build("cem-test-flat")
        assert isinstance(planner, CEMPlanner) and isinstance(planner.scorer, Scorer)
        assert planners.describe("cem-test-flat")["label"] == "CEM, test-flat"
    finally:
        planners._SCORERS.pop("test-flat", None)


def test_the_clutter_planners_are_named():
    from agents.clutter_cem import SceneCEMPlanner
    from agents.vgn import VGNPlanner

    assert {"cem-clutter", "vgn"} <= set(planners.names())
    scene = planners.build("cem-clutter", seed=3)
    assert isinstance(scene, SceneCEMPlanner) and scene.stop_below == planners.CEM_CLUTTER_STOP
    assert scene.scorer.aim == "view"  # the grid over the workspace, not one object
    assert scene.scorer.meta["path"].endswith("generalist.pt")
    changed = planners.build("cem-clutter", seed=3, cem={"iterations": 1})
    assert isinstance(changed, SceneCEMPlanner) and changed.stop_below == scene.stop_below
    vgn = planners.build("vgn")
    assert isinstance(vgn, VGNPlanner) and vgn.card["data"]["preset"] == "clutter"
    assert 0.0 < vgn.readout.threshold < 1.0
