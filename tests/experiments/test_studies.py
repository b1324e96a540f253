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
