import json
import re

import gymnasium as gym
import numpy as np
import pytest
import trimesh

from vrgrasp.cli import main


def test_assets_list_and_build(capsys):
    assert main(["assets", "list", "--split", "test", "--json"]) == 0
    names = json.loads(capsys.readouterr().out)
    assert len(names) == 21 and "mug_01" in names
    assert main(["assets", "build", "cup_03"]) == 0
    assert "1 objects ready" in capsys.readouterr().out


def test_unknown_object_exits_2_with_a_message(capsys):
    assert main(["assets", "build", "mug_99"]) == 2
    assert "mug_99" in capsys.readouterr().err


def _demo_table(out: str) -> tuple[list[str], dict[str, list[str]], str]:
    """The demo's printed table: its elevations, its rows (category -> cells), the last line."""
    lines = [line for line in out.splitlines() if line.strip()]
    start = next((k for k, line in enumerate(lines) if line.startswith("category")), None)
    assert start is not None, f"no table header in {out!r}"
    elevations = re.findall(r"(\d+) deg", lines[start])
    rows = {}
    for line in lines[start + 1 :]:
        if " grasps on " in line:
            return elevations, rows, line
        name, *cells = line.split()
        rows[name] = cells
    raise AssertionError(f"no summary line after the table in {out!r}")


def test_demo_writes_figure_and_summary(tmp_path, capsys):
    import critic

    assert main(["demo", "--out", str(tmp_path), "--objects", "mug_01", "bottle_06"]) == 0
    summary = json.loads((tmp_path / "demo.json").read_text())
    assert summary["critic"] == critic.RECOMMENDED == "generalist"  # the default critic
    assert summary["episodes"] == 8  # each object at each of the 4 elevations
    results = summary["results"]
    assert {r["object"] for r in results} == {"mug_01", "bottle_06"}
    assert {r["elevation_deg"] for r in results} == {15.0, 30.0, 45.0, 60.0}
    assert all(r["outcome"] in ("success", "collision", "empty", "dropped") for r in results)
    assert summary["success"] == sum(r["success"] for r in results) / 8
    assert all(0.0 <= r["score"] <= 1.0 for r in results)
    assert (tmp_path / "demo.png").stat().st_size > 50_000

    # Every cell of the printed table against the episodes in demo.json.
    elevations, rows, last = _demo_table(capsys.readouterr().out)
    assert elevations == ["15", "30", "45", "60"]
    assert sorted(rows) == ["bottle", "mug"]
    for category, cells in rows.items():
        mine = [r for r in results if r["category"] == category]
        assert len(cells) == len(elevations) + 1, (category, cells)
        for elevation, cell in zip(elevations, cells, strict=False):
            sub = [r for r in mine if r["elevation_deg"] == float(elevation)]
            assert cell == f"{sum(r['success'] for r in sub)}/{len(sub)}", (category, elevation)
        assert cells[-1] == f"{np.mean([r['success'] for r in mine]):.0%}", category
    # The summary line against demo.json's summary.
    low, high = summary["ci95"]
    assert last.startswith(
        f"{summary['success']:.1%} of 8 grasps on 2 objects held "
        f"(95 % CI {low:.1%}-{high:.1%}), planning {summary['plan_ms']['median']:.0f} ms"
    ), last


def test_env_accepts_a_mesh_path_as_object(tmp_path):
    mesh = trimesh.creation.cylinder(radius=0.03, height=0.12, sections=32)
    mesh.apply_translation([0, 0, 0.06])
    path = tmp_path / "can.obj"
    mesh.export(path)
    env = gym.make("VRGrasp-v0")
    obs, info = env.reset(seed=0, options={"object": str(path)})
    assert info["category"] == "custom" and info["settled"]
    assert obs["mask"].sum() > 50
    position, _ = env.unwrapped.object_pose()
    # A top-down grasp across the can: the fingers close on its 6 cm diameter.
    result = env.unwrapped.grasp(position + [0, 0, 0.10], np.array([1.0, 0.0, 0.0, 0.0]))
    assert result["outcome"] == "success", result
    assert abs(result["opening_closed"] - 0.06) < 0.004
    env.close()


def test_planners_are_listed_and_evaluated_by_name(capsys):
    assert main(["agents", "planners", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert rows["cem-geometry-aware-refined"].startswith("CEM, geometry-aware critic refined")
    assert "cem-antipodal" in rows
    args = ["agents", "evaluate", "random", "--split", "test", "--episodes", "3", "--quiet"]
    assert main(args) == 0
    out = capsys.readouterr().out
    report = json.loads(out[: out.rindex("}") + 1])
    assert report["planner"] == "random" and report["episodes"] == 3
    assert sum(report["outcomes"].values()) == 3 and "% held" in out
    assert main(["agents", "evaluate", "dexnet", "--episodes", "3"]) == 2
    assert "unknown planner 'dexnet'" in capsys.readouterr().err


def test_train_outcome_takes_the_crop_side_margin(monkeypatch, capsys):
    import critic.train

    seen = {}

    def fake_train(config, progress=True):
        seen["config"] = config
        return {"fake": True}

    monkeypatch.setattr(critic.train, "train_outcome", fake_train)
    argv = ["critic", "train-outcome", "--model", "geometry-aware", "--quiet"]
    assert main([*argv, "--crop-side-margin", "0.013"]) == 0
    assert seen["config"].model.crop.extent_m[0] == pytest.approx(0.048)
    assert main(argv) == 0
    assert seen["config"].model.crop_side_margin_m == 0.001  # the shipped critics' box


def test_critic_defaults_are_the_recommended_one_unless_a_recorded_figure_names_another(
    monkeypatch, capsys
):
    import agents.mining
    import critic
    from agents.wrappers import REWARD_CRITIC
    from vrgrasp.cli import build_parser
    from vrgrasp.critic_cli import TABLE_CRITICS

    parser = build_parser()
    assert parser.parse_args(["demo"]).critic == critic.RECOMMENDED == "generalist"
    with pytest.raises(SystemExit):
        parser.parse_args(["--help"])
    listing = " ".join(capsys.readouterr().out.split())  # argparse wraps the help lines
    assert f"CEM with the recommended critic ({critic.RECOMMENDED}) grasps" in listing
    # The Tables I/II report compares the paper's pair; the reward env and mining name theirs.
    assert parser.parse_args(["critic", "evaluate"]).critics == list(TABLE_CRITICS)
    assert TABLE_CRITICS == ("baseline", "geometry-aware")
    assert REWARD_CRITIC == agents.mining.MINING_CRITIC == "geometry-aware"

    seen = {}

    def fake_mine(critic_spec, out, config, workers=1, progress=True):
        seen.update(critic=critic_spec, out=out)
        return {"scenes": 0, "chosen_success": 0.0, "candidates": 0, "candidate_success": 0.0}

    monkeypatch.setattr(agents.mining, "mine", fake_mine)
    assert main(["agents", "mine", "--quiet"]) == 0
    assert seen == {"critic": "geometry-aware", "out": "data/mined/geometry-aware"}
    assert main(["agents", "mine", "--critic", "generalist", "--out", "x", "--quiet"]) == 0
    assert seen == {"critic": "generalist", "out": "x"}
    assert "mined 0 scenes into x" in capsys.readouterr().out
