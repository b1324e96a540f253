"""The selection rule's logic, and the committed candidates' records judged by it.

These figures are the studies' (experiments/README.md, "The selection rule" and the candidates
after it): the product's tests (tests/test_benchmarks.py) read none of them.
"""

import json
import pathlib

import pytest


def test_selection_rule_counts_the_committed_candidates(tmp_path, experiment, records):
    bench = experiment("selection_rule")
    folder = records
    objects = ("validation", "diverse-validation")
    for name, validation, grid, passes in (
        ("mined_{}_a", 276, 1407, (True, False)),
        ("mined_{}_b", 273, 1378, (True, False)),
        ("mined_{}_full", 275, 1395, (True, False)),
        ("union_{}", 277, 1408, (True, False)),
        ("crop_{}", 270, 1415, (False, True)),
    ):
        grids = [str(folder / (name.format(f"grid_{o}") + ".json")) for o in objects]
        out = tmp_path / (name.format("rule") + ".json")
        args = [
            "--validation",
            str(folder / (name.format("validation") + ".json")),
            "--grids",
            *grids,
        ]
        assert bench.main([*args, "--out", str(out)]) == 0
        report = json.loads(out.read_text())
        assert (report["validation_total"], report["grid_total"]) == (validation, grid)
        assert report["passes"] == dict(zip(("validation", "grid"), passes, strict=True))
        assert not report["replaces_shipped"]
        if name in ("union_{}", "crop_{}"):  # the index's totals over every validation episode
            assert (
                report["all_validation_episodes_held"] == {"union_{}": 1843, "crop_{}": 1841}[name]
            )
    shipped = [folder / f"cams_grid_{o}_stage2.json" for o in objects]
    assert sum(bench.grid_held(path) for path in shipped) == bench.SHIPPED_GRID
    shipped_all = sum(bench.grid_held(path, default_camera=True) for path in shipped)
    assert shipped_all + 275 == 1848  # stage 2 over every validation episode
    stage2 = bench.validation_held(folder / "refinement_validation_stage2_auto.json")
    assert sum(stage2.values()) == 275


def _rule_jsons(folder, name, records):
    """A proposal_ablation and two camera_grid JSONs whose rows carry these records."""

    def row(record):
        return {
            "episodes": len(record),
            "success": record.count("s") / len(record),
            "record": record,
        }

    validation = folder / f"validation_{name}.json"
    sets = {"validation": row(records[0]), "diverse-validation": row(records[1])}
    validation.write_text(json.dumps({"rows": {"critic / shipped": {"sets": sets}}}))
    grids = []
    for i, record in enumerate(records[2:]):
        grids.append(folder / f"grid_{i}_{name}.json")
        cameras = {"default/view": row(record[:4]), "fov-60/view": row(record[4:])}
        grids[-1].write_text(json.dumps({"cameras": cameras}))
    return ["--validation", str(validation), "--grids", *map(str, grids)]


def test_selection_rule_pairs_a_candidate_with_the_baseline(tmp_path, monkeypatch, experiment):
    bench = experiment("selection_rule")
    monkeypatch.setattr(bench, "MIN_VALIDATION", 5)
    baseline = _rule_jsons(tmp_path, "base", ["s" * 6 + "dd", "sssd", "ssss" + "dddd", "ssssdsdd"])
    # the candidate holds every episode the baseline holds, and 9 more
    candidate = _rule_jsons(tmp_path, "cand", ["s" * 8, "ssss", "ssss" + "sssd", "sssssssd"])
    paired = ["--baseline-validation", baseline[1], "--baseline-grids", *baseline[3:]]
    out = tmp_path / "rule.json"
    assert bench.main([*candidate, *paired, "--out", str(out)]) == 0
    report = json.loads(out.read_text())["paired"]
    assert (report["wins"], report["losses"], report["episodes"]) == (8, 0, 28)
    assert report["p_one_sided"] == 2.0**-8 and report["passes_P1_P2"]
    assert report["held"] == json.loads(out.read_text())["all_validation_episodes_held"]
    # the same measurements against themselves: nothing won, no pass
    assert bench.main([*baseline, *paired, "--out", str(out)]) == 0
    report = json.loads(out.read_text())["paired"]
    assert (report["wins"], report["losses"], report["p_one_sided"]) == (0, 0, 1.0)
    assert not report["passes"]["P1_sign_test"] and not report["passes_P1_P2"]
    with pytest.raises(SystemExit):  # a baseline needs both parts
        bench.main([*candidate, "--baseline-validation", baseline[1]])
    # a JSON measured before records were kept is refused, naming what to do
    stale = json.loads(pathlib.Path(baseline[1]).read_text())
    del stale["rows"]["critic / shipped"]["sets"]["validation"]["record"]
    pathlib.Path(baseline[1]).write_text(json.dumps(stale))
    with pytest.raises(SystemExit, match="measure again"):
        bench.main([*candidate, *paired])


def _rule_args(folder, prefix):
    """A measurement's three JSONs: the validation sets', then the two validation grids'."""
    grids = [str(folder / f"{prefix}_grid_{o}.json") for o in ("validation", "diverse-validation")]
    return [str(folder / f"{prefix}_validation.json"), *grids]


def test_the_committed_stage_2_records_are_the_recorded_stage_2(tmp_path, experiment, records):
    bench = experiment("selection_rule")
    stage2 = _rule_args(records, "paired_stage2")
    out = tmp_path / "base.json"
    assert bench.main(["--validation", stage2[0], "--grids", *stage2[1:], "--out", str(out)]) == 0
    again = json.loads(out.read_text())  # re-measured with records: the same totals
    assert (again["validation_total"], again["grid_total"]) == (275, bench.SHIPPED_GRID)
    assert again["all_validation_episodes_held"] == 1848


@pytest.mark.parametrize(
    ("name", "held", "wins", "losses", "totals"),
    [
        ("ensemble", 1857, 56, 47, (279, 1420)),  # the mean of stage 2 and the union candidate
        ("robust_quantile", 1837, 27, 38, (273, 1404)),  # the robust pick by the 25th percentile
        ("robust_wide", 1823, 33, 58, (272, 1392)),  # robust perturbations twice as wide
    ],
)
def test_the_committed_candidates_fail_the_paired_rule(
    tmp_path, experiment, records, name, held, wins, losses, totals
):
    bench = experiment("selection_rule")
    folder = records
    candidate, stage2 = _rule_args(folder, name), _rule_args(folder, "paired_stage2")
    out = tmp_path / "rule.json"
    argv = ["--validation", candidate[0], "--grids", *candidate[1:]]
    argv += ["--baseline-validation", stage2[0], "--baseline-grids", *stage2[1:]]
    if name == "ensemble":  # the only candidate measured on the novel set, for the record
        argv += ["--novel", str(folder / "ensemble_novel.json")]
        argv += [str(folder / "paired_stage2_novel.json")]
    assert bench.main([*argv, "--out", str(out)]) == 0
    report = json.loads(out.read_text())
    if name == "ensemble":
        novel = report["novel_for_the_record"]
        assert (novel["held"], novel["baseline_held"], novel["wins"], novel["losses"]) == (
            243,
            235,
            15,
            7,
        )
    paired = report["paired"]
    assert (paired["held"], paired["baseline_held"], paired["episodes"]) == (held, 1848, 1982)
    assert (paired["wins"], paired["losses"]) == (wins, losses)
    assert paired["p_one_sided"] > 0.2  # the ensemble's 0.215 is the lowest: no pass at 0.05
    assert not paired["passes"]["P1_sign_test"] and not paired["passes_P1_P2"]
    assert (report["validation_total"], report["grid_total"]) == totals
