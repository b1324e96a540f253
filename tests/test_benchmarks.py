"""The standing benchmarks run end to end on tiny budgets and write what they promise.

These scripts back the README's and the docs' figures; their records are docs/benchmarks/.
The studies (candidates, ablations, the selection rule) and their tests live in experiments/ and
tests/experiments/: nothing here reads a study's record.
"""

import importlib.util
import json
import pathlib
import sys

import numpy as np
import pytest

from grasp_env.dataset.storage import read_manifest

BENCHMARKS = pathlib.Path(__file__).resolve().parents[1] / "benchmarks"


def _script(name):
    sys.path.insert(0, str(BENCHMARKS))  # the scripts import their sibling _report
    try:
        spec = importlib.util.spec_from_file_location(f"bench_{name}", BENCHMARKS / f"{name}.py")
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
    finally:
        sys.path.remove(str(BENCHMARKS))
    return module


def test_grasp_success_writes_table_json_and_plot(tmp_path, capsys):
    bench = _script("grasp_success")
    argv = ["--methods", "random", "antipodal", "--novel", "2", "--train", "1"]
    argv += ["--kuka", "2", "--extra", "1"]
    assert bench.main([*argv, "--quiet", "--out", str(tmp_path)]) == 0
    report = json.loads((tmp_path / "benchmarks" / "grasp_success.json").read_text())
    assert report["sets"] == {"novel": 2, "train": 1, "kuka-test": 2, "extra": 1}
    extra = {"pybullet_duck", "pybullet_teddy", "pybullet_mug"}
    for method, row in report["methods"].items():
        novel = row["sets"]["novel"]
        assert novel["episodes"] == 2 and sum(novel["outcomes"].values()) == 2
        assert 0.0 <= novel["ci95"][0] <= novel["success"] <= novel["ci95"][1] <= 1.0
        kuka = row["sets"]["kuka-test"]["by_object"]  # drawn from Kuka's test split only
        assert all(name.startswith("kuka_") and name.endswith("0") for name in kuka)
        assert set(row["sets"]["extra"]["by_object"]) <= extra
        for set_name, summary in row["sets"].items():  # every failed episode is someone's
            failed = summary["episodes"] - sum(held for held, _ in summary["by_object"].values())
            split = bench.failure_split(report, set_name, method)
            assert split["planner"] + split["object"] == failed
    table = (tmp_path / "grasp_success.md").read_text()
    assert "antipodal heuristic" in table and "[" in table and "## Failures by set" in table
    assert (tmp_path / "images" / "grasp_success.png").stat().st_size > 10_000
    assert capsys.readouterr().out.strip().splitlines()[-1].startswith("grasp_success: ")
    (tmp_path / "grasp_success.md").unlink()
    json_path = tmp_path / "benchmarks" / "grasp_success.json"
    assert bench.main(["--from-json", str(json_path), "--out", str(tmp_path)]) == 0
    assert (tmp_path / "grasp_success.md").read_text() == table


def test_grasp_success_failure_split_blames_the_object_only_if_no_method_held_it():
    bench = _script("grasp_success")
    report = {
        "methods": {
            "a": {"sets": {"kuka-test": {"by_object": {"kuka_000": [0, 2], "kuka_010": [1, 2]}}}},
            "b": {"sets": {"kuka-test": {"by_object": {"kuka_000": [0, 2], "kuka_010": [0, 2]}}}},
            "old": {"sets": {"novel": {"success": 0.5}}},  # a row without per-object counts
        }
    }
    assert bench.failure_split(report, "kuka-test", "a") == {"planner": 1, "object": 2}
    assert bench.failure_split(report, "kuka-test", "b") == {"planner": 2, "object": 2}
    assert bench.failure_split(report, "novel", "old") is None
    from agents.evaluation import EVALUATION_SETS

    assert bench.SETS == tuple(EVALUATION_SETS) == tuple(bench.SET_TITLES)
    rows = dict.fromkeys(["rl:qtopt", "cem:mine.pt", "antipodal", "rl:ppo", "random"], {})
    assert list(bench.table_order(rows)) == [
        "random",
        "antipodal",
        "cem:mine.pt",
        "rl:qtopt",
        "rl:ppo",
    ]


def test_reward_throughput_reports_every_reward(tmp_path, capsys):
    out = tmp_path / "reward.json"
    assert (
        _script("reward_throughput").main(["--episodes", "2", "--rounds", "1", "--out", str(out)])
        == 0
    )
    rows = json.loads(out.read_text())["rows"]
    assert set(rows) == {"sim", "critic geometry-aware", "critic baseline"}
    assert rows["sim"]["vs_sim"] == 1.0 and all(r["episodes_per_s"] > 0 for r in rows.values())
    assert capsys.readouterr().out.strip().splitlines()[-1].startswith("reward_throughput: ")


def test_rl_throughput_times_every_row_of_a_design(tmp_path, capsys):
    out = tmp_path / "rl.json"
    argv = ["--quick", "--designs", "top-down/heightmap", "--workers", "1", "--no-progress"]
    assert _script("rl_throughput").main([*argv, "--out", str(out)]) == 0
    report = json.loads(out.read_text())
    (group,) = report["groups"]
    assert (group["design"], group["observation"], group["workers"]) == ("top-down", "heightmap", 1)
    assert set(group["rows"]) == {
        "sim sb3",
        "sim gym-async",
        "critic sb3 per-env",
        "critic sb3 batched",
        "critic gym-async",
        "sim 1-process",
        "critic 1-process",
    }
    for row in group["rows"].values():  # 4 episodes in the one round, each counted once
        assert row["episodes"] == 4 and row["episodes_per_s"] > 0
        assert len(row["rounds_episodes_per_s"]) == 1
    per_env = group["rows"]["critic sb3 per-env"]["episodes_per_s"]
    batched = group["rows"]["critic sb3 batched"]["episodes_per_s"]
    assert group["batched_over_per_env"] == pytest.approx(batched / per_env, abs=0.01)
    assert len(report["load_average"]["start"]) == 3 and report["config"]["quick"] is True
    encoding = report["critic_encoding"]["batch"]
    assert list(encoding) == ["1", "2", "4", "8"]
    assert all(row["ms_per_observation"] > 0 for row in encoding.values())
    assert capsys.readouterr().out.strip().splitlines()[-1].startswith("rl_throughput: 1 worker")


def test_grasp_success_update_adds_rows_and_keeps_the_others(tmp_path):
    bench = _script("grasp_success")
    out = ["--quiet", "--out", str(tmp_path)]
    assert (
        bench.main(
            ["--methods", "random", "--novel", "2", "--train", "1", *_no_pybullet_sets(), *out]
        )
        == 0
    )
    path = tmp_path / "benchmarks" / "grasp_success.json"
    before = json.loads(path.read_text())
    update = ["--methods", "antipodal", "--novel", "2", "--train", "0", *_no_pybullet_sets()]
    assert bench.main([*update, "--update", *out]) == 0
    after = json.loads(path.read_text())
    assert after["methods"]["random"] == before["methods"]["random"]
    assert set(after["methods"]["antipodal"]["sets"]) == {"novel"}  # train left out
    assert after["sets"] == before["sets"] and len(after["commands"]) == 2
    assert "| - |" in (tmp_path / "grasp_success.md").read_text()
    assert bench.main([*update, "--update", *out]) == 0  # rerun
    assert json.loads(path.read_text())["commands"] == after["commands"]  # listed once
    with pytest.raises(SystemExit):  # another episode set than the report's
        bench.main(["--methods", "antipodal", "--novel", "3", "--update", "--out", str(tmp_path)])
    # A report from before the Kuka sets: its "custom" set is dropped, a new set is added.
    legacy = json.loads(path.read_text())
    legacy["sets"]["custom"] = 96
    legacy["custom_objects"] = ["random_urdfs/000/000.urdf"]
    legacy["methods"]["random"]["sets"]["custom"] = legacy["methods"]["random"]["sets"]["novel"]
    path.write_text(json.dumps(legacy))
    extra = [
        "--methods",
        "antipodal",
        "--novel",
        "0",
        "--train",
        "0",
        "--kuka",
        "0",
        "--extra",
        "1",
    ]
    assert bench.main([*extra, "--update", *out]) == 0
    merged = json.loads(path.read_text())
    assert merged["sets"] == {"novel": 2, "train": 1, "extra": 1} and "custom_objects" not in merged
    assert set(merged["methods"]["random"]["sets"]) == {"novel", "train"}
    assert set(merged["methods"]["antipodal"]["sets"]) == {"extra"}


def _no_pybullet_sets() -> list[str]:
    return ["--kuka", "0", "--extra", "0"]


def test_rl_learning_curves_evaluate_every_checkpoint_once(tmp_path, capsys):
    pytest.importorskip("stable_baselines3")
    from agents.rl import RLConfig, train

    run = tmp_path / "run"
    config = RLConfig(
        algo="qtopt",
        design="top-down",
        observation="heightmap",
        n_envs=1,
        vec="dummy",
        steps=32,
        checkpoint_every=16,
        algo_kwargs={
            "learning_starts": 16,
            "batch_size": 8,
            "policy_kwargs": {"hidden": 16, "cem_samples": 8, "cem_iterations": 2, "cem_elites": 2},
        },
    )
    train(config, run, progress=False)
    bench = _script("rl_learning_curves")
    cache, out = tmp_path / "cache", tmp_path / "curves.json"
    argv = ["--runs", str(run), "--episodes", "2", "--final-episodes", "3", "--quiet"]
    argv += ["--budget", "qtopt=16", "--cache", str(cache), "--out", str(out)]
    assert bench.main(argv) == 0
    report = json.loads(out.read_text())
    row = report["runs"][str(run)]
    assert [p["train_episodes"] for p in row["curve"]] == [16, 32]  # a checkpoint, the final
    assert row["headline"]["train_episodes"] == 16 and row["headline"]["episodes"] == 3
    assert report["agents"]["qtopt-sim-top-down-heightmap"]["seeds"] == [0]
    evaluated = sorted(cache.iterdir())
    assert len(evaluated) == 3  # two curve points, the headline on its own episodes
    assert bench.main(argv) == 0  # again: every evaluation read back from the cache
    assert sorted(cache.iterdir()) == evaluated
    again = json.loads(out.read_text())
    assert again["runs"] == report["runs"]
    assert capsys.readouterr().out.strip().splitlines()[-1].startswith("rl_learning_curves (3 ")


def test_rl_learning_curves_keep_features_apart():
    agent = _script("rl_learning_curves")._agent
    config = {"algo": "ppo", "reward": "sim", "design": "object-centric", "observation": "full"}
    assert agent({"config": config}) == "ppo-sim-object-centric-full"  # from before features
    assert agent({"config": {**config, "features": "grasp"}}) == "ppo-sim-object-centric-full"
    encoder = {"config": {**config, "features": "critic-encoder"}}
    assert agent(encoder) == "ppo-sim-object-centric-full-critic-encoder"


def test_camera_grid_runs_under_depth_noise():
    bench = _script("camera_grid")
    frames = {}
    for noise in ("none", "default"):
        env = bench.make_env("default", noise)
        try:
            frames[noise] = env.reset(seed=3, options={"object": "mug_03"})[0]["depth"]
        finally:
            env.close()
    changed = frames["none"] != frames["default"]  # the sensor model reaches the frames
    assert changed.mean() > 0.5  # axial noise moves (nearly) every reading
    row = bench.run_camera("default", "cem-baseline", "view", 1, False, noise="default")
    assert row["depth_noise"] == "default" and row["episodes"] == 1
    assert sum(row["outcomes"].values()) == 1


def test_camera_grid_has_cameras_aimed_off_the_trained_height_outside_its_grid():
    bench = _script("camera_grid")
    assert not set(bench.AIM_CAMERAS) & set(bench.CAMERAS)  # the grid is unchanged
    for name, height in (("aim-0.05", 0.05), ("aim-0.15", 0.15)):
        env = bench.make_env(name, "none")
        try:
            assert env.unwrapped.camera.target_height == height
        finally:
            env.close()


def test_camera_grid_runs_on_the_validation_objects():
    from grasp_env.objects import VALIDATION_OBJECTS

    bench = _script("camera_grid")
    assert bench.set_objects("validation") == list(VALIDATION_OBJECTS)
    row = bench.run_camera("fov-60", "cem-baseline", "view", 2, False, objects="validation")
    assert row["objects"] == "validation" and row["episodes"] == 2
    assert len(row["record"]) == 2 and row["record"].count("s") == row["outcomes"]["success"]
    assert set(row["by_category"]) <= {
        "bottle",
        "bowl",
        "cup",
        "mug",
        "plate",
        "sugarbowl",
        "teapot",
    }


def test_camera_accuracy_scores_the_dataset_and_its_reshoot(critic_dataset, tmp_path):
    from grasp_env.camera import CameraRanges
    from grasp_env.dataset.runner import reshoot_dataset

    bench = _script("camera_accuracy")
    cams = tmp_path / "cams"
    reshoot_dataset(critic_dataset, cams, CameraRanges(distance=(0.3, 1.0)), progress=False)
    cameras = bench.view_cameras(cams)
    assert 0.2 < cameras["distance"].min() and cameras["distance"].max() < 1.15
    assert np.ptp(cameras["distance"]) > 0.05
    assert ((cameras["fov_deg"] > 30 - 1e-3) & (cameras["fov_deg"] < 80 + 1e-3)).all()
    source = bench.view_cameras(critic_dataset)  # the default camera: 0.5 m from its aim
    np.testing.assert_allclose(source["fov_deg"], 45.0, atol=1e-3)
    assert source["view_aim_error"].max() < 1e-3  # aimed as trained: the view aim is exact
    errors = bench.view_aim_errors(cameras)  # aim heights 5-15 cm: centimetres off
    assert set(errors) == {f"{e:g}" for e in np.unique(cameras["elevation_deg"])}
    assert max(r["median_cm"] for r in errors.values()) > 1.0
    row = bench.evaluate("baseline", str(critic_dataset), str(cams), progress=False)
    for label in ("dataset_camera", "random_cameras"):
        assert 0.0 <= row[label]["accuracy"] <= 100.0 and row[label]["n"] > 0
    assert row["dataset_camera"]["n"] == row["random_cameras"]["n"]  # the same grasps
    by_distance = row["random_cameras"]["by_distance_m"]
    assert sum(b["n"] for b in by_distance.values()) == row["random_cameras"]["n"]
    assert bench.novel_units(critic_dataset) == {
        str(critic_dataset): sum(
            e["split"] == "test" for e in read_manifest(critic_dataset)["units"].values()
        )
    }


STANDING = BENCHMARKS.parent / "docs" / "benchmarks"


def _standing_records():
    folders = [STANDING, *BENCHMARKS.parent.glob("docs/*/benchmarks")]
    return sorted(p for folder in folders for p in folder.glob("*.json"))


def test_clutter_learning_curves_play_each_model_once_beside_the_reference_lines(tmp_path, capsys):
    pytest.importorskip("stable_baselines3")
    from agents.rl import RLConfig, train
    from agents.rl.training import init_model_path

    run = tmp_path / "run"
    config = RLConfig(
        design="clutter-object-centric",
        observation="heightmap",
        split="train",  # the tableware: diverse-train's objects are built on first use (minutes)
        init="ppo-object-centric",
        n_envs=1,
        vec="dummy",
        steps=16,
        checkpoint_every=8,
        algo_kwargs={"n_steps": 8, "batch_size": 8},
    )
    train(config, run, progress=False)
    bench = _script("clutter_learning_curves")
    assert [(r.split, r.scene, r.seed) for r in bench.validation_rounds(1)] == [
        (pool, scene, 10_000) for pool in ("train", "diverse-train") for scene in ("packed", "pile")
    ]
    assert [s for s, _ in bench._models(run)] == [0, 8, 16]
    work, out = tmp_path / "work", tmp_path / "curves.json"
    argv = ["--runs", str(run), "--rounds", "1", "--every", "16", "--work", str(work)]
    argv += ["--pools", "train", "--out", str(out), "--plot", str(tmp_path / "curves.png")]
    # A reference line as a stop study records one: here, the start's own rounds.
    record = tmp_path / "start.json"
    record.write_text(json.dumps({"chosen": 0.0, "cells": []}))
    with pytest.raises(SystemExit, match="holds 0 of the 2 validation rounds"):
        bench.main([*argv, "--reference", "start", str(record)])
    cached = sorted(work.iterdir())
    assert len(cached) == 2  # the start and the last model, played before the lines are read
    start = bench._digest(init_model_path("ppo-object-centric"))[:16]
    rows = json.loads(next(p for p in cached if p.name.startswith(start)).read_text())
    record.write_text(json.dumps({"chosen": 0.0, "cells": [{"noise": "clean", "rounds": rows}]}))
    assert bench.main([*argv, "--reference", "start", str(record)]) == 0
    assert sorted(work.iterdir()) == cached  # every model's rounds read back from the cache
    report = json.loads(out.read_text())
    curve = report["runs"]["run"]["curve"]
    assert [p["steps"] for p in curve] == [0, 16]  # the init policy and the end
    assert report["rounds"]["total"] == 2 and (tmp_path / "curves.png").stat().st_size > 0
    line = report["references"]["start"]  # the start's rounds as a line: the curve's step 0
    assert (line["gsr"], line["dr"], line["stop"]) == (curve[0]["gsr"], curve[0]["dr"], 0.0)
    assert capsys.readouterr().out.strip().splitlines()[-1].startswith("clutter curves: 1 runs")


def test_standing_records_come_from_standing_benchmarks_and_shipped_critics():
    import critic

    records = _standing_records()
    assert len(records) >= 20
    scripts = {p.name for p in BENCHMARKS.glob("*.py")}
    for path in records:
        report = json.loads(path.read_text())
        commands = report.get("commands") or [report.get("command") or ""]
        for command in commands:
            # a figure users read is made by a standing script or the CLI, never by a study
            assert "experiments/" not in command, (path.name, command)
            words = command.replace(";", " ").split()
            for word in words:
                if word.startswith("benchmarks/"):
                    assert word.removeprefix("benchmarks/") in scripts, (path.name, word)
                # no candidate's weights: every critic named is a shipped one
                assert not word.endswith((".pt", "/best.pt", "/export.pt")), (path.name, word)
        for name in report.get("critics", {}):
            assert name in critic.SHIPPED, (path.name, name)


def test_benchmarks_holds_only_the_standing_scripts():
    assert sorted(p.stem for p in BENCHMARKS.glob("[!_]*.py")) == [
        "camera_accuracy",
        "camera_grid",
        "clutter",
        "clutter_learning_curves",
        "critic_throughput",
        "dataset_throughput",
        "env_throughput",
        "grasp_success",
        "label_stability",
        "projection_accuracy",
        "reward_throughput",
        "rl_learning_curves",
        "rl_throughput",
    ]


def test_clutter_benchmark_writes_its_page_and_resumes_from_its_cells(tmp_path, capsys):
    bench = _script("clutter")
    work, docs = tmp_path / "work", tmp_path / "docs"
    argv = ["--rounds", "1", "--sets", "kuka-test", "--noise", "clean", "--quiet"]
    report = bench.main([*argv, "--work", str(work), "--out", str(docs)])
    assert set(report["results"]) == set(bench.METHODS)
    for method in bench.METHODS:
        entry = report["results"][method]["kuka-test"]["clean"]
        assert set(entry) >= {"all", "packed", "pile", "rounds"}
        assert [r["scene"] for r in entry["rounds"]] == ["packed", "pile"]
        summary = entry["all"]
        assert summary["rounds"] == 2 and 0.0 <= summary["gsr"] <= 1.0
        assert summary["gsr_ci95"][0] <= summary["gsr"] <= summary["gsr_ci95"][1]
        assert sum(summary["outcomes"].values()) == summary["attempts"]
    assert set(report["paired"]) == {f"{a} vs {b}" for a, b in bench.PAIRS}
    saved = json.loads((docs / "benchmarks" / "clutter.json").read_text())
    assert saved["results"] == json.loads(json.dumps(report["results"]))
    page = (docs / "clutter_results.md").read_text()
    assert "## Kuka's 100 test objects" in page and "| cem-generalist | clean |" in page
    assert f"]({bench.FIGURE})" in page and (docs / bench.FIGURE).stat().st_size > 10_000
    assert "pictures" not in report and not (docs / bench.PICTURES).exists()  # not asked for
    assert capsys.readouterr().out.rstrip().splitlines()[-1].startswith("clutter: ")

    def no_measuring(task):
        raise AssertionError(f"measured {task[:3]} again")

    bench.run_cell = no_measuring  # every cell is checkpointed: a rerun only collects
    again = bench.main([*argv, "--work", str(work)])
    assert again["results"] == report["results"]
    published = str(docs / "benchmarks" / "clutter.json")
    seeded = bench.main([*argv, "--work", str(tmp_path / "seeded"), "--from-report", published])
    assert seeded["results"] == report["results"]  # a report's rounds stand in for its cells
    with pytest.raises(ValueError, match="was measured with"):
        bench.main(
            [*argv, "--rounds", "2", "--work", str(tmp_path / "w2"), "--from-report", published]
        )
    pictured = bench.main([*argv, "--work", str(work), "--out", str(docs), "--pictures"])
    shown = pictured["pictures"]
    assert shown["set"] == "kuka-test" and shown["count"] == len(shown["shown"]) >= 1
    assert shown["matching"] == shown["count"]  # a round replays alone as it was played
    for pic in shown["shown"]:  # each method's first failed attempt, replayed
        assert pic["recorded"] in ("collision", "empty", "dropped", "multiple")
        assert pic["attempt"] >= 1 and pic["scene"] in bench.SCENES
    assert f"]({bench.PICTURES})" in (docs / "clutter_results.md").read_text()
    assert (docs / bench.PICTURES).stat().st_size > 10_000


def test_dataset_throughput_samples_clutter_units_evenly_one_of_each_scene():
    from grasp_env.dataset.presets import load_preset
    from grasp_env.dataset.units import plan_units

    bench = _script("dataset_throughput")
    preset = load_preset("clutter")
    ids = bench.sample_clutter_units(preset, 6)
    units = plan_units(preset)
    assert ids == sorted(set(ids)) and len(ids) == 6 and ids[0] == 0 and ids[-1] == len(units) - 1
    scenes = [units[i].style for i in ids]
    assert scenes.count(scenes[0]) == 3 and len(set(scenes)) == 2  # packed and pile alike
