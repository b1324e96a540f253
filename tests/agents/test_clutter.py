"""agents.clutter: planning on one object of a scene, playing rounds, GSR/DR and paired rounds."""

import gymnasium as gym
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import grasp_env  # noqa: F401  registers the envs
from agents.clutter import (
    CLUTTER_RECORD_CODES,
    NO_GRASP,
    Round,
    RoundResult,
    ScenePlanner,
    TargetedPlanner,
    object_observation,
    paired_rounds,
    round_set,
    run_rounds,
    segment_centroids,
    summarize_rounds,
    visible_objects,
)
from agents.scoring import NoGraspFound
from grasp_env.observation import ObjectNotInView


@pytest.fixture(scope="module")
def scene():
    env = gym.make("VRGraspClutter-v0", split="kuka-test", num_objects=3)
    obs, info = env.reset(seed=1, options={"scene": "packed"})
    yield env, obs, info
    env.close()


class _Recorder:
    """A planner that records the masks it was given and returns a fixed pose."""

    def __init__(self, pose):
        self.pose = np.asarray(pose, dtype=np.float64)
        self.masks = []
        self.seeds = []

    def reseed(self, seed):
        self.seeds.append(seed)

    def plan(self, observation):
        assert "segmentation" not in observation
        self.masks.append(np.asarray(observation["mask"]).copy())
        return self.pose


def test_visible_objects_and_object_masks(scene):
    _, obs, info = scene
    ids = visible_objects(obs)
    assert ids and set(ids) <= set(info["objects"])
    for sid in ids:
        one = object_observation(obs, sid)
        assert np.array_equal(one["mask"][..., 0], obs["segmentation"][..., 0] == sid)
        assert np.array_equal(one["depth"], obs["depth"])
    assert visible_objects(obs, min_pixels=10**6) == []
    with pytest.raises(ValueError, match="segmentation"):
        visible_objects({"mask": obs["mask"]})


def test_segment_centroids_are_the_object_clouds_centroids(scene):
    from agents.geometry import ObjectCloud

    _, obs, _ = scene
    ids = visible_objects(obs)
    centroids = segment_centroids(obs, ids)
    for sid in ids:
        points = ObjectCloud.from_observation(object_observation(obs, sid)).points
        assert np.array_equal(centroids[sid], points.mean(axis=0))
    assert np.all(np.isnan(segment_centroids(obs, [99])[99]))


def test_targeted_planner_plans_on_the_object_nearest_the_centre(scene):
    env, obs, _ = scene
    poses = env.unwrapped.object_poses()
    nearest = min(poses, key=lambda sid: float(np.hypot(*poses[sid][0][:2])))
    planner = TargetedPlanner(_Recorder(np.r_[0.0, 0.0, 0.1, 0.0, 0.0, 0.0, 1.0]))
    planner.plan(obs)
    assert planner.last_target == nearest
    assert np.array_equal(planner.planner.masks[0][..., 0], obs["segmentation"][..., 0] == nearest)
    scene_planner = ScenePlanner(_Recorder(np.r_[0.0, 0.0, 0.1, 0.0, 0.0, 0.0, 1.0]))
    scene_planner.plan(obs)
    assert np.array_equal(scene_planner.planner.masks[0], obs["mask"])
    empty = {**obs, "segmentation": np.zeros_like(obs["segmentation"])}
    with pytest.raises(ObjectNotInView):
        planner.plan(empty)
    with pytest.raises(ValueError, match="target"):
        TargetedPlanner(planner.planner, target="largest")


def test_run_rounds_records_every_attempt():
    env = gym.make("VRGraspClutter-v0", split="kuka-test", num_objects=2)
    down = Rotation.from_euler("x", 180, degrees=True).as_quat()
    recorder = _Recorder(np.r_[0.24, 0.24, 0.3, down])  # over an empty corner: closes on air
    rounds = round_set(["packed", "pile"], "kuka-test", rounds=2, num_objects=2, seed=5)
    assert [r.seed for r in rounds] == [5, 6, 5, 6]
    results = run_rounds(env, ScenePlanner(recorder), rounds, progress=False)
    assert recorder.seeds == [5, 6, 5, 6]
    for result in results:
        assert result.record == "ee" and result.ended == "failures"
        assert result.attempts == 2 and result.successes == 0 and result.cleared == 0
        assert result.placed >= 1 and len(result.plan_s) == 2
    row = results[0].to_dict()
    assert row["record"] == "ee" and row["seed"] == 5 and len(row["plan_ms"]) == 2
    back = RoundResult.from_dict(row)
    assert back.round == results[0].round and back.record == "ee" and back.to_dict() == row
    env.close()


class _StopsAfter(_Recorder):
    """A recorder that finds no grasp after its first `n` plans."""

    def __init__(self, pose, n):
        super().__init__(pose)
        self.n = n

    def plan(self, observation):
        if len(self.masks) >= self.n:
            raise NoGraspFound("nothing above the threshold")
        return super().plan(observation)


def test_a_planner_that_finds_no_grasp_ends_its_round_without_an_attempt():
    env = gym.make("VRGraspClutter-v0", split="kuka-test", num_objects=2)
    down = Rotation.from_euler("x", 180, degrees=True).as_quat()
    rounds = round_set(["packed"], "kuka-test", rounds=1, num_objects=2, seed=5)
    results = []
    for n, record in ((0, ""), (1, "e")):
        planner = _StopsAfter(np.r_[0.24, 0.24, 0.3, down], n)
        (result,) = run_rounds(env, ScenePlanner(planner), rounds, progress=False)
        assert result.ended == NO_GRASP and result.record == record
        assert result.attempts == n and result.cleared == 0 and len(result.plan_s) == n
        assert result.dr == 0.0
        results.append(result)
    env.close()
    assert summarize_rounds(results[:1])["plan_ms"]["median"] is None  # no plan gave a pose
    assert summarize_rounds(results)["plan_ms"]["median"] > 0
    assert summarize_rounds(results)["ended"] == {NO_GRASP: 2}


class _Scored(_Recorder):
    """A recorder that keeps a fixed score for its pose."""

    def __init__(self, pose, score):
        super().__init__(pose)
        self.last_score = score


def test_a_scene_planner_stops_below_its_threshold(scene):
    _, obs, _ = scene
    pose = np.r_[0.0, 0.0, 0.1, 0.0, 0.0, 0.0, 1.0]
    assert np.array_equal(ScenePlanner(_Scored(pose, 0.6), stop_below=0.5).plan(obs), pose)
    with pytest.raises(NoGraspFound, match="under 0.7"):
        ScenePlanner(_Scored(pose, 0.6), stop_below=0.7).plan(obs)
    with pytest.raises(NoGraspFound):
        TargetedPlanner(_Scored(pose, 0.2), stop_below=0.5).plan(obs)
    assert np.array_equal(TargetedPlanner(_Scored(pose, 0.2)).plan(obs), pose)  # never stops
    with pytest.raises(ValueError, match="last_score"):
        ScenePlanner(_Recorder(pose), stop_below=0.5)
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        ScenePlanner(_Scored(pose, 0.5), stop_below=1.5)


def test_a_round_plays_the_same_whatever_was_played_before_it():
    from agents import planners

    def antipodal_round(env):
        planner = ScenePlanner(planners.build("antipodal", seed=0))
        rounds = round_set(["packed"], "test", rounds=1, num_objects=5, seed=0)
        return run_rounds(env, planner, rounds, progress=False)[0]

    env = gym.make("VRGraspClutter-v0")
    alone = antipodal_round(env)
    env.close()
    env = gym.make("VRGraspClutter-v0")
    pile = round_set(["pile"], "test", rounds=1, num_objects=5, seed=0)
    run_rounds(env, ScenePlanner(planners.build("random", seed=0)), pile, progress=False)
    after = antipodal_round(env)  # the pile's walls, other bodies and ids came before it
    env.close()
    assert after.record == alone.record and after.cleared == alone.cleared
    assert len(alone.record) >= 2


def _result(seed, placed, cleared, record):
    successes = record.count(CLUTTER_RECORD_CODES["success"])
    return RoundResult(
        round=Round("pile", "test", 5, seed),
        placed=placed,
        cleared=cleared,
        attempts=len(record),
        successes=successes,
        record=record,
        ended="clear" if cleared == placed else "failures",
        plan_s=tuple(0.1 for _ in record),
    )


def test_summaries_pool_and_average_rounds():
    results = [_result(0, 5, 5, "sssss"), _result(1, 4, 2, "scsee"), _result(2, 5, 3, "smcc")]
    summary = summarize_rounds(results)
    assert summary["rounds"] == 3 and summary["attempts"] == 14 and summary["placed"] == 14
    assert summary["gsr"] == pytest.approx(8 / 14) and summary["dr"] == pytest.approx(10 / 14)
    per_round = summary["per_round"]
    assert per_round["gsr"]["mean"] == pytest.approx(np.mean([1.0, 2 / 5, 1 / 4]))
    assert per_round["dr"]["mean"] == pytest.approx(np.mean([1.0, 0.5, 0.6]))
    low, high = per_round["dr"]["ci95"]
    assert low < per_round["dr"]["mean"] < high
    assert summary["outcomes"] == {
        "success": 8,
        "collision": 3,
        "empty": 2,
        "dropped": 0,
        "multiple": 1,
    }
    assert summary["ended"] == {"clear": 1, "failures": 2}
    assert summary["plan_ms"]["median"] == pytest.approx(100.0)
    with pytest.raises(ValueError):
        summarize_rounds([])


def test_paired_rounds_sign_test():
    better = [_result(k, 5, 5, "sssss").to_dict() for k in range(6)]
    worse = [_result(k, 5, 2, "ssee").to_dict() for k in range(5)]
    worse.append(_result(5, 5, 5, "sssss").to_dict())
    test = paired_rounds(better, worse)
    assert test["dr"] == {"wins": 5, "losses": 0, "ties": 1, "p_one_sided": pytest.approx(1 / 32)}
    assert paired_rounds(worse, better)["dr"]["p_one_sided"] == pytest.approx(1.0)
    with pytest.raises(ValueError, match="same rounds"):
        paired_rounds(better, worse[::-1])


def test_pooled_interval_resamples_rounds_reproducibly():
    from agents.clutter import pooled_interval

    successes, attempts = [5, 2, 1, 3] * 5, [5, 5, 4, 4] * 5
    low, high = pooled_interval(successes, attempts)
    assert low < sum(successes) / sum(attempts) < high
    assert pooled_interval(successes, attempts) == [low, high]  # seeded: the same every time
    wide = pooled_interval(successes[:4], attempts[:4])
    assert wide[1] - wide[0] > high - low  # fewer rounds, a wider interval
    assert pooled_interval([3, 3], [3, 3]) == [1.0, 1.0]


def _played(record, scores, carried, placed=4, ended="failures"):
    return RoundResult(
        round=Round("pile", "test", placed, 0),
        placed=placed,
        cleared=sum(carried),
        attempts=len(record),
        successes=record.count("s"),
        record=record,
        ended=ended,
        plan_s=(0.1,) * len(record),
        scores=tuple(scores),
        carried=tuple(carried),
    )


def test_a_stopped_round_is_the_prefix_before_its_first_low_score():
    played = _played("smscc", [0.9, 0.8, 0.4, 0.7, 0.2], [1, 2, 1, 0, 0])
    assert played.stopped_below(0.1) is played  # nothing under 0.1
    cut = played.stopped_below(0.5)
    assert (cut.record, cut.attempts, cut.successes, cut.cleared) == ("sm", 2, 1, 3)
    assert cut.ended == NO_GRASP and cut.scores == (0.9, 0.8) and cut.placed == 4
    assert played.stopped_below(0.95).attempts == 0 and played.stopped_below(0.95).dr == 0.0
    row = played.to_dict()
    assert row["scores"] == [0.9, 0.8, 0.4, 0.7, 0.2] and row["carried"] == [1, 2, 1, 0, 0]
    assert RoundResult.from_dict(row) == played
    unscored = _played("sc", [], [])
    with pytest.raises(ValueError, match="per-attempt scores"):
        unscored.stopped_below(0.5)


def test_stop_sweep_and_the_threshold_it_chooses():
    from agents.clutter import choose_stop, stop_sweep

    rounds = [
        _played("sscc", [0.9, 0.8, 0.3, 0.2], [1, 1, 0, 0]),  # a stop at 0.5 saves 2 failures
        _played("ss", [0.9, 0.6], [1, 1], placed=2, ended="clear"),
    ]
    sweep = stop_sweep(rounds, thresholds=(0.0, 0.5, 0.7))
    assert [row["threshold"] for row in sweep] == [0.0, 0.5, 0.7]
    assert sweep[0]["gsr"] == pytest.approx(4 / 6) and sweep[0]["dr"] == pytest.approx(4 / 6)
    assert sweep[1]["gsr"] == 1.0 and sweep[1]["dr"] == pytest.approx(4 / 6)
    assert sweep[1]["stopped"] == 1 and sweep[1]["attempts"] == 4
    assert sweep[2]["dr"] == pytest.approx(3 / 6) and sweep[2]["stopped"] == 2
    assert choose_stop(sweep) == 0.5
    tie = [{"threshold": 0.3, "gsr": 0.5, "dr": 0.5}, {"threshold": 0.1, "gsr": 0.6, "dr": 0.4}]
    assert choose_stop(tie) == 0.1  # the lowest of equals
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        stop_sweep(rounds, thresholds=(1.5,))
    with pytest.raises(ValueError, match="at least one round"):
        stop_sweep([])
