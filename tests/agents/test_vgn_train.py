"""Training VGN on clutter-small: it learns, resumes to the same weights, exports a planner."""

import dataclasses
import hashlib
import json

import numpy as np
import pytest
import torch

from agents.vgn.network import VGNConfig
from agents.vgn.train import VGNTrainConfig, planner_from_run, train_vgn

TINY = VGNTrainConfig(
    steps=6,
    batch_size=2,
    lr=3e-3,
    validate_every=3,
    checkpoint_every=3,
    validation_every=2,  # units 1 and 3 validate
    network=VGNConfig(channels=(4, 8, 8)),
)


@pytest.fixture(scope="module")
def straight(clutter_small, tmp_path_factory):
    out = tmp_path_factory.mktemp("vgn") / "straight"
    return out, train_vgn(clutter_small, out, TINY, progress=False)


def test_a_run_logs_validation_and_its_summary(straight):
    out, summary = straight
    assert summary["complete"] and summary["step"] == 6
    assert summary["train_units"] == 2 and summary["validation_units"] == 2
    rows = [json.loads(line) for line in (out / "log.jsonl").read_text().splitlines()]
    assert [r["step"] for r in rows] == [3, 6]
    for row in rows:
        assert row["grasps"] > 0 and 0 <= row["accuracy"] <= 1 and np.isfinite(row["loss"])
    assert json.loads((out / "summary.json").read_text())["validation"] == rows[-1]


def test_a_run_in_slices_ends_with_the_same_weights(straight, clutter_small, tmp_path):
    out, _ = straight
    sliced = tmp_path / "sliced"
    first = train_vgn(clutter_small, sliced, TINY, progress=False, max_steps=3)
    assert not first["complete"] and first["step"] == 3
    with (sliced / "log.jsonl").open("a") as f:  # as if stopped after a validation at 6
        f.write(json.dumps({"step": 6, "loss": 0.0}) + "\n")
    second = train_vgn(clutter_small, sliced, TINY, progress=False)
    assert second["complete"] and second["step"] == 6
    steps = [json.loads(line)["step"] for line in (sliced / "log.jsonl").read_text().splitlines()]
    assert steps == [3, 6]  # the stale row redone, not kept twice
    a = torch.load(out / "checkpoint.pt", weights_only=True)["state_dict"]
    b = torch.load(sliced / "checkpoint.pt", weights_only=True)["state_dict"]
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


def test_a_folder_of_another_configuration_is_refused(straight, clutter_small):
    out, _ = straight
    with pytest.raises(ValueError, match="another configuration"):
        train_vgn(clutter_small, out, dataclasses.replace(TINY, steps=7))


def test_the_run_exports_a_planner(straight):
    out, _ = straight
    planner = planner_from_run(out)
    assert planner.net.config == TINY.network and planner.card["step"] == 6


def test_bad_configs_are_refused():
    for bad in ({"steps": 0}, {"batch_size": 0}, {"lr": 0.0}, {"width_weight": -1.0}):
        with pytest.raises(ValueError):
            VGNTrainConfig(**bad)


def test_the_command_line_trains_in_slices_and_exports(clutter_small, tmp_path, capsys):
    from agents.vgn.planner import load_vgn
    from vrgrasp.cli import main

    run, planner = tmp_path / "run", tmp_path / "vgn.pt"
    args = ["vgn", "train", "--data", str(clutter_small), "--out", str(run), "--quiet"]
    args += ["--steps", "2", "--batch-size", "1", "--validate-every", "2", "--max-steps", "1"]
    # clutter-small has 4 units: one in 10 validating leaves none, and that is refused
    assert main(args) == 2 and "0 validation units" in capsys.readouterr().err
    args += ["--validation-every", "2"]
    assert main(args) == 0 and "step 1 of 2, paused" in capsys.readouterr().out
    assert main(args) == 0 and "step 2 of 2, done" in capsys.readouterr().out
    record = tmp_path / "stop.json"
    record.write_text(json.dumps({"rule": "max GSR + DR", "command": "c", "rounds": 8}))
    export = ["vgn", "export", "--run", str(run), "--out", str(planner), "--threshold", "0.7"]
    export += ["--data", str(clutter_small), "--threshold-record", str(record)]
    assert main(export) == 0
    loaded = load_vgn(planner)
    assert loaded.readout.threshold == 0.7 and loaded.card["step"] == 2
    digest = json.loads((clutter_small / "manifest.json").read_text())["digest"]
    assert loaded.card["data"] == {"preset": "clutter-small", "digest": digest}
    assert loaded.card["threshold"]["rule"] == "max GSR + DR"
    assert loaded.card["validation"]["step"] == 2  # the run's last validation
    card = json.loads(planner.with_suffix(".json").read_text())
    assert card["sha256"] == hashlib.sha256(planner.read_bytes()).hexdigest()
    assert card["bytes"] == planner.stat().st_size and card["readout"] == {"threshold": 0.7}
    assert main(["vgn", "export", "--run", str(tmp_path), "--out", str(planner)]) == 2
    assert "no VGN checkpoint" in capsys.readouterr().err
