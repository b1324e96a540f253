"""The evaluation's diverse-test section: counts that add up, training objects refused, and the
report without it exactly as before."""

import json

import numpy as np
import pytest

import critic
from critic.data import pack_scenes
from critic.evaluate import score_scenes, write_report
from critic.evaluate_diverse import (
    balanced_accuracy,
    check_diverse_test_objects,
    load_diverse_test,
)
from grasp_env.dataset.presets import load_preset
from grasp_env.dataset.runner import generate_dataset
from vrgrasp.cli import main

# Two diverse-test objects (a Kuka one, a family one) with scenes, one too wide for the gripper.
TINY = {
    "objects": ["kuka_000", "blob_042", "cylinder_003"],
    "styles": ["top_down"],
    "test_grasps_per_demo": 8,
    "test_successes_per_demo": 4,
    "test_max_draws": 200,
    "candidate_samples": 800,
}


@pytest.fixture(scope="module")
def diverse_test_dataset(tmp_path_factory):
    """The shipped ``diverse-test`` preset on three of its objects, small sets."""
    preset = load_preset("diverse-test", name="diverse-test-tiny", **TINY)
    out = tmp_path_factory.mktemp("diverse_test") / "ds"
    generate_dataset(preset, out, workers=1, progress=False)
    return out


@pytest.fixture(scope="module")
def reports(diverse_test_dataset, critic_dataset, tmp_path_factory):
    """The report of the shipped baseline without and with the diverse-test scenes."""
    baseline = critic.load("baseline")
    test = pack_scenes(critic_dataset, "test", progress=False)
    diverse = load_diverse_test(diverse_test_dataset, progress=False)
    root = tmp_path_factory.mktemp("reports")
    out = {"scenes": diverse, "critic": baseline}
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr("critic.evaluate.time.perf_counter", lambda: 0.0)  # timings equal
        for name, extra in (("without", {}), ("with", {"diverse": diverse})):
            report = write_report(
                {"baseline": baseline}, test, None, out=root / name, progress=False, **extra
            )
            out[name] = (root / name, report)
    return out


def test_the_diverse_test_section_counts_add_up(reports):
    folder, report = reports["with"]
    scenes = reports["scenes"]
    assert json.loads((folder / "benchmarks" / "critic_eval.json").read_text()) == json.loads(
        json.dumps(report)
    )
    section = report["diverse_test"]
    assert section["digest"] == scenes.digest and len(section["digest"]) == 64
    assert section["objects"] == 2 and section["objects_without_scenes"] == ["cylinder_003"]
    assert section["scenes"] == scenes.n_scenes == 2  # one demonstration per unit
    res = section["critics"]["baseline"]
    pairs = sum(len(scenes.views_of(s)) * len(scenes.grasps_of(s)) for s in range(2))
    assert res["n"] == pairs == 2 * 4 * 8  # every grasp from every view (4 elevations x 1)
    assert sum(r["n"] for r in res["by_elevation"].values()) == res["n"]
    assert sum(r["n"] for r in res["by_category"].values()) == res["n"]
    assert list(res["by_elevation"]) == ["15", "30", "45", "60"]
    assert {c: r["objects"] for c, r in res["by_category"].items()} == {"blob": 1, "kuka": 1}
    assert res["success_rate"] == 0.5  # balanced: 4 of 8 per demonstration
    rows = [res, *res["by_elevation"].values(), *res["by_category"].values()]
    assert all(0.0 <= r["accuracy"] <= 100.0 for r in rows)
    assert 0.0 <= res["balanced_accuracy"] <= 100.0
    # The same numbers scored again, computed independently of the section's code.
    scored = score_scenes(reports["critic"], scenes, progress=False)
    correct = (scored["probability"] > 0.5) == (scored["success"] > 0.5)
    assert res["accuracy"] == pytest.approx(100.0 * correct.mean())
    kuka = np.array([scenes.categories[o] == "kuka" for o in scenes.scene_object.numpy()])
    sel = kuka[scored["scene"]]
    assert res["by_category"]["kuka"]["accuracy"] == pytest.approx(100.0 * correct[sel].mean())
    markdown = (folder / "critic_results.md").read_text()
    assert "## Diverse-test objects (never trained on)" in markdown
    assert f"| **all** | 2 | {res['accuracy']:.1f} |" in markdown


def test_without_the_diverse_data_the_report_is_unchanged(reports):
    without, report = reports["without"]
    with_, report_with = reports["with"]
    assert "diverse_test" not in report
    text = (without / "benchmarks" / "critic_eval.json").read_text()
    rest = {k: v for k, v in report_with.items() if k != "diverse_test"}
    assert text == json.dumps(rest, indent=1) + "\n"  # byte for byte, the section aside
    markdown = (without / "critic_results.md").read_text()
    assert "iverse" not in markdown
    assert (with_ / "critic_results.md").read_text().startswith(markdown + "\n## Diverse-test")
    for image in (without / "images").iterdir():
        assert image.read_bytes() == (with_ / "images" / image.name).read_bytes()


def test_balanced_accuracy_weighs_both_outcomes_alike():
    p = np.array([0.9, 0.9, 0.9, 0.1])
    y = np.array([1.0, 1.0, 1.0, 0.0])
    assert balanced_accuracy(p, y) == 100.0
    assert balanced_accuracy(np.array([0.9, 0.9, 0.9, 0.9]), y) == 50.0
    assert balanced_accuracy(np.array([0.9, 0.1]), np.array([1.0, 1.0])) == 50.0  # one class


def test_training_split_objects_are_refused(critic_dataset, train_scenes, tmp_path):
    for names in (["kuka_010", "box_001"], ["kuka_001"], ["bottle_00"]):
        with pytest.raises(ValueError, match="training split"):
            check_diverse_test_objects(names)
    for names in (["kuka_010", "bottle_06"], ["pybullet_duck"], ["my_thing"]):
        with pytest.raises(ValueError, match="only diverse-test objects"):
            check_diverse_test_objects(names)
    with pytest.raises(ValueError, match="no objects"):
        check_diverse_test_objects([])
    check_diverse_test_objects(["kuka_010", "box_009"])
    # critic-tiny holds bottle_00 and mug_00 (train) beside bottle_06 (test).
    with pytest.raises(ValueError, match=r"2 object\(s\) of a training split.*bottle_00, mug_00"):
        load_diverse_test(critic_dataset)
    with pytest.raises(ValueError, match="training split"):
        write_report({}, train_scenes, None, out=tmp_path / "r", diverse=train_scenes)
    assert not (tmp_path / "r").exists()  # refused before anything is written


def test_diverse_test_scenes_without_any_scene_are_refused(diverse_test_dataset, tmp_path):
    empty = pack_scenes(diverse_test_dataset, "diverse-test", objects=["cylinder_003"], cache=False)
    assert empty.n_scenes == 0 and empty.objects == ["cylinder_003"]
    with pytest.raises(ValueError, match="empty"):
        write_report({}, empty, None, out=tmp_path / "r", diverse=empty, progress=False)
    assert not (tmp_path / "r").exists()


def test_a_planned_training_object_is_refused_too(diverse_test_dataset, tmp_path):
    """An unfinished dataset whose preset plans a training object: no unit of it exists yet."""
    folder = tmp_path / "ds"
    folder.mkdir()
    manifest = json.loads((diverse_test_dataset / "manifest.json").read_text())
    manifest["preset"]["objects"].append("box_001")
    (folder / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(ValueError, match=r"training split.*box_001"):
        load_diverse_test(folder)
    manifest["preset"]["objects"] = []  # the 101 tableware objects
    (folder / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(ValueError, match="101 tableware objects"):
        load_diverse_test(folder)


def test_the_cli_reports_and_records_the_diverse_test_accuracy(
    diverse_test_dataset, critic_dataset, tmp_path, monkeypatch, capsys
):
    recorded = []
    monkeypatch.setattr("critic.api.record_metrics", lambda path, m: recorded.append(m))
    base = ["critic", "evaluate", "--data", str(critic_dataset), "--critics", "baseline"]
    base += ["--train-scenes", "0", "--record", "--quiet"]
    extra = ["--diverse-data", str(diverse_test_dataset)]
    assert main([*base, "--out", str(tmp_path / "a"), *extra]) == 0
    assert "baseline: 2 diverse-test objects" in capsys.readouterr().out
    report = json.loads((tmp_path / "a" / "benchmarks" / "critic_eval.json").read_text())
    res = report["diverse_test"]["critics"]["baseline"]
    (metrics,) = recorded
    figures = metrics["diverse_test_accuracy"]
    assert figures["all"] == round(res["accuracy"], 2) and figures["objects"] == 2
    assert set(figures["by_elevation"]) == {"15", "30", "45", "60"}
    assert set(figures["by_category"]) == {"blob", "kuka"}
    assert metrics["diverse_test_digest"] == report["diverse_test"]["digest"]
    assert main([*base, "--out", str(tmp_path / "b")]) == 0
    assert set(recorded[1]) == set(metrics) - {"diverse_test_accuracy", "diverse_test_digest"}
    # A dataset of training objects: refused before anything is scored or written.
    bad = [*base, "--out", str(tmp_path / "c"), "--diverse-data", str(critic_dataset)]
    assert main(bad) == 2
    assert "training split" in capsys.readouterr().err
    assert not (tmp_path / "c").exists() and len(recorded) == 2
