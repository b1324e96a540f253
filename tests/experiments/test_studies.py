"""The studies' drivers import from their new home and run their own logic on tiny budgets."""

import json
import pathlib

import numpy as np
import pytest

SCRIPTS = sorted(
    p.stem for p in (pathlib.Path(__file__).resolve().parents[2] / "experiments").glob("*.py")
)


def test_every_study_script_is_here():
    assert SCRIPTS == [
        "aim_agreement",
        "cem_ablation",
        "clutter_stop",
        "clutter_targets",
        "design_ceiling",
        "plan_times",
        "planner_diagnostics",
        "proposal_ablation",
        "rl_designs",
        "selection_rule",
    ]


@pytest.mark.parametrize("name", SCRIPTS)
def test_every_study_imports_its_helpers_and_prints_its_help(name, experiment, capsys):
    module = experiment(name)
    with pytest.raises(SystemExit) as done:
        module.main(["--help"])
    assert done.value.code == 0
    assert capsys.readouterr().out.startswith("usage: ")


def test_clutter_targets_chooses_the_largest_gsr_plus_dr_ties_to_the_centre(
    tmp_path, monkeypatch, capsys, experiment
):
    study = experiment("clutter_targets")

    def row(successes, attempts, cleared):
        record = "s" * successes + "c" * (attempts - successes)
        return {
            "scene": "pile", "split": "train", "num_objects": 5, "seed": 10_000, "placed": 5,
            "cleared": cleared, "attempts": attempts, "successes": successes, "record": record,
            "ended": "failures", "plan_ms": [1.0] * attempts, "scores": [float("nan")] * attempts,
            "carried": [1] * successes + [0] * (attempts - successes),
        }  # fmt: skip

    played = {"centre": row(2, 4, 2), "highest": row(3, 4, 3), "largest": row(2, 4, 2)}
    monkeypatch.setattr(
        study,
        "run_order",
        lambda task: {"order": task[0], "seconds": 0.0, "rounds": [played[task[0]]]},
    )
    out = tmp_path / "targets.json"
    record = study.main(["--rounds", "1", "--out", str(out)])
    assert record["chosen"] == "highest" and json.loads(out.read_text())["chosen"] == "highest"
    assert record["summaries"]["highest"]["gsr"] == 0.75
    played["highest"] = row(2, 4, 2)  # all equal: the centre, the targeted planner's order
    assert study.main(["--rounds", "1", "--out", str(out)])["chosen"] == "centre"
    assert "chosen: centre" in capsys.readouterr().out


def test_design_ceiling_bounds_the_random_policy(tmp_path, capsys, experiment):
    bench = experiment("design_ceiling")
    out = tmp_path / "ceiling.json"
    argv = ["--tries", "3", "--episodes", "2", "--quiet", "--out", str(out)]
    assert bench.main(argv) == 0
    rows = json.loads(out.read_text())["categories"]
    assert rows["all"]["episodes"] == 2
    for row in rows.values():
        assert 0.0 <= row["per_try"] <= row["held_by_any_try"] <= 1.0
    assert capsys.readouterr().out.strip().splitlines()[-1].startswith("design_ceiling (")


def test_proposal_ablation_draws_its_validation_sets_from_the_held_out_objects(
    tmp_path, experiment
):
    from grasp_env.objects import (
        DIVERSE_VALIDATION_OBJECTS,
        TRAINING_SPLITS,
        VALIDATION_OBJECTS,
        split_of,
    )

    bench = experiment("proposal_ablation")
    assert bench.set_objects("validation") == list(VALIDATION_OBJECTS)
    assert bench.set_objects("diverse-validation") == list(DIVERSE_VALIDATION_OBJECTS)
    for name in ("validation", "diverse-validation"):  # held out, but of training splits
        assert {split_of(o) for o in bench.set_objects(name)} <= set(TRAINING_SPLITS)
    argv = ["--critic", "baseline", "--sets", "validation", "diverse-validation"]
    argv += ["--validation", "2", "--diverse-validation", "1", "--antipodal-weights", "0"]
    argv += ["--proposals", "shipped", "antipodal-10", "--quiet"]
    argv += ["--cem", '{"robust_spacing": [0.01, 0.25], "iterations": 1}']
    out = tmp_path / "ablation.json"
    assert bench.main([*argv, "--out", str(out)]) == 0
    report = json.loads(out.read_text())
    assert report["episodes"] == {"validation": 2, "diverse-validation": 1}
    assert report["cem"] == {"robust_spacing": [0.01, 0.25], "iterations": 1}
    from agents import PoseBumpScorer

    bump = PoseBumpScorer(np.array([0.0, 0.0, 0.1, 0.0, 0.0, 0.0, 1.0]))
    planner = bench.make_planner(bump, 0, "antipodal-10", report["cem"])
    assert planner.config.robust_spacing == (0.01, 0.25) and planner.config.iterations == 1
    assert planner.config.antipodal_fraction == 0.1  # the mix is kept
    for bad in ("[0.01]", "{not json"):
        with pytest.raises(SystemExit, match="--cem must be a JSON object"):
            bench.cem_changes(bad)
    assert set(report["rows"]) == {
        "antipodal heuristic",
        "critic / shipped",
        "critic / antipodal-10",
    }
    assert report["rows"]["critic / antipodal-10"]["proposals"]["antipodal_fraction"] == 0.1
    for row in report["rows"].values():
        for summary in row["sets"].values():
            assert sum(summary["outcomes"].values()) == summary["episodes"]
            record = summary["record"]  # one letter per episode, in the set's order
            assert len(record) == summary["episodes"]
            assert record.count("s") == summary["outcomes"]["success"]


def test_aim_agreement_measures_how_far_the_two_aims_lie_apart(experiment):
    bench = experiment("aim_agreement")
    found = bench.offsets("novel", 2, "default")
    trained = found["gap_m"]  # the view's point is exact there
    assert trained.shape == (2,) and (trained < 0.06).all()
    assert (np.abs(found["along_m"]) <= trained + 1e-9).all()  # a component of the gap
    assert (bench.offsets("novel", 2, "aim-0.15")["gap_m"] > trained).all()  # aimed 6 cm high


def test_clutter_stop_hands_every_cell_its_critic_and_pairs_two_records(
    tmp_path, experiment, monkeypatch
):
    study = experiment("clutter_stop")
    tasks = []

    def one_round(task):  # stands in for playing a cell: one round, a success then a failure
        method, pool, noise, rounds, vgn, critic_path = task
        tasks.append(task)
        row = {"scene": "packed", "split": pool, "num_objects": 5, "seed": 10_000, "placed": 2}
        row |= {"cleared": 1, "attempts": 2, "successes": 1, "record": "sc", "ended": "failures"}
        row |= {"plan_ms": [1.0, 1.0], "scores": [0.9, 0.3], "carried": [1, 0]}
        return {"pool": pool, "noise": noise, "seconds": 0.0, "rounds": [row]}

    monkeypatch.setattr(study, "run_cell", one_round)
    first = tmp_path / "first.json"
    base = study.main(["--method", "cem-clutter", "--rounds", "1", "--out", str(first)])
    assert len(tasks) == 4 and all(t[-1] is None for t in tasks)  # 2 pools x clean, noisy
    assert base["chosen"] == 0.35  # the lowest threshold that stops before the 0.3 failure
    again = study.main(
        ["--method", "cem-clutter", "--critic", "other.pt", "--paired-with", str(first)]
        + ["--out", str(tmp_path / "second.json")]
    )
    assert [t[-1] for t in tasks[4:]] == ["other.pt"] * 4 and again["critic"] == "other.pt"
    assert again["paired"]["dr"]["ties"] == 4  # the same rounds: no round won or lost
